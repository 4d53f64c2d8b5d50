"""Free space: ESDF lookups, occupancy-grid distance transform, place balls, Bresenham."""

from __future__ import annotations

import numpy as np

from dsg_node.free_space import EsdfFreeSpace, PlaceBallFreeSpace, line_cells


def test_occupancy_grid_semantics():
    """OccupancyGrid 100/0/-1: occupied and unknown cells are obstacles, free cells positive."""
    occ = np.zeros((40, 60), dtype=np.int8)
    occ[:, 30] = 100
    occ[0:5, 0:5] = -1
    fs = EsdfFreeSpace.from_occupancy(occ, 0.1, (1.0, 2.0))
    d = fs.distance(np.array([[1.0 + 3.05, 2.0 + 2.05], [1.0 + 2.05, 2.0 + 2.05], [1.2, 2.2]]))
    assert d[0] <= 0 and abs(d[1] - 1.0) < 1e-6 and d[2] <= 0
    assert fs.distance(np.array([[-5.0, 0.0]]))[0] < 0  # outside the grid: not free
    assert not fs.segment_free(np.array([2.0, 4.0]), np.array([5.0, 4.0]), 0.0)[0]
    assert fs.segment_free(np.array([2.0, 4.0]), np.array([3.5, 5.0]), 0.0)[0]


def test_bresenham_cells_are_a_line():
    """Bresenham: 8-connected, one cell per major-axis step, each within half a cell."""
    rng = np.random.default_rng(0)
    for _ in range(300):
        r0, c0, r1, c1 = (int(v) for v in rng.integers(-30, 30, size=4))
        cells = line_cells(r0, c0, r1, c1)
        assert tuple(cells[0]) == (r0, c0) and tuple(cells[-1]) == (r1, c1)
        assert len(cells) == max(abs(r1 - r0), abs(c1 - c0)) + 1
        assert np.abs(np.diff(cells, axis=0)).max(initial=0) <= 1
        # distance of each cell centre from the ideal line, along the minor axis
        if abs(c1 - c0) >= abs(r1 - r0) and c1 != c0:
            ideal = r0 + (cells[:, 1] - c0) * (r1 - r0) / (c1 - c0)
            assert np.abs(cells[:, 0] - ideal).max() <= 0.5 + 1e-9
        elif r1 != r0:
            ideal = c0 + (cells[:, 0] - r0) * (c1 - c0) / (r1 - r0)
            assert np.abs(cells[:, 1] - ideal).max() <= 0.5 + 1e-9


def test_segment_free_matches_cells():
    """segment_free is True exactly when every Bresenham cell exceeds the threshold."""
    rng = np.random.default_rng(1)
    esdf = rng.uniform(-0.2, 1.0, size=(50, 50)).astype(np.float32)
    fs = EsdfFreeSpace(esdf, 0.1, (0.0, 0.0))
    a = rng.uniform(0, 5, size=(400, 2))
    b = a + rng.uniform(-0.6, 0.6, size=(400, 2))
    got = fs.segment_free(a, b, 0.05)
    for m in range(400):
        ca = np.floor(a[m, ::-1] / 0.1).astype(int)
        cb = np.floor(b[m, ::-1] / 0.1).astype(int)
        cells = line_cells(ca[0], ca[1], cb[0], cb[1])
        inside = ((cells >= 0) & (cells < 50)).all(axis=1)
        want = inside.all() and (esdf[cells[:, 0], cells[:, 1]] > 0.05).all()
        assert got[m] == want


def test_place_balls_union():
    """PlaceBallFreeSpace is positive inside some ball, negative outside all of them."""
    fs = PlaceBallFreeSpace(np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]]), np.array([1.2, 1.0]))
    d = fs.distance(np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 1.5], [5.0, 5.0]]))
    assert abs(d[0] - 1.2) < 0.05 and abs(d[1] - 1.0) < 0.05
    assert d[2] < 0 and d[3] < 0
    assert fs.segment_free(np.array([0.0, 0.0]), np.array([2.0, 0.0]), 0.05)[0]
    assert not fs.segment_free(np.array([0.0, 0.0]), np.array([0.0, 2.0]), 0.05)[0]
