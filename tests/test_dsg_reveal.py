"""Simulated reveal: exactly the visible places (vs a brute-force ray check), their objects
and rooms, accumulated over the episode."""

from __future__ import annotations

import math

import numpy as np
from dsg_synthetic import office

from dsg_node.free_space import line_cells
from dsg_node.sources import RevealSource
from dsgnav.layers import OBJECTS, PLACES, ROOMS


def brute_visible(g, fs, x, y, yaw, fov_deg=90.0, thr=0.05, max_range=0.0, occlusion=True):
    """bool per place row: in view (atan2 bearing), in range, every ray cell > thr."""
    rows = np.flatnonzero(g.layer == PLACES)
    res, (ox, oy) = fs.resolution, fs.origin
    rc0 = (math.floor((y - oy) / res), math.floor((x - ox) / res))
    out = np.zeros(rows.size, dtype=bool)
    for i, r in enumerate(rows):
        px, py = g.position[r, :2]
        d = math.hypot(px - x, py - y)
        bearing = (math.atan2(py - y, px - x) - yaw + math.pi) % (2 * math.pi) - math.pi
        if d > 0 and abs(bearing) > math.radians(fov_deg) / 2:
            continue
        if max_range > 0 and d > max_range:
            continue
        if occlusion:
            cells = line_cells(*rc0, math.floor((py - oy) / res), math.floor((px - ox) / res))
            h, w = fs.esdf.shape
            ok = ((cells >= 0) & (cells < (h, w))).all()
            if not ok or not (fs.esdf[cells[:, 0], cells[:, 1]] > thr).all():
                continue
        out[i] = True
    return rows, out


def random_poses(g, fs, rng, n):
    """Poses at random free points (near places) with random headings."""
    places = np.flatnonzero(g.layer == PLACES)
    p = g.position[rng.choice(places, n), :2] + rng.uniform(-0.4, 0.4, size=(n, 2))
    return np.column_stack([p, rng.uniform(-math.pi, math.pi, n)])


def test_reveal_matches_brute_force():
    """On random episode states the accumulated places equal the brute-force union."""
    g, fs = office(0)
    rng = np.random.default_rng(0)
    for episode in range(4):
        max_range = 0.0 if episode % 2 == 0 else 6.0
        src = RevealSource(g, fs, max_range=max_range)
        seen = None
        for x, y, yaw in random_poses(g, fs, rng, 25):
            observed = src.update(x, y, yaw).copy()
            rows, vis = brute_visible(g, fs, x, y, yaw, max_range=max_range)
            seen = vis if seen is None else seen | vis
            assert np.array_equal(observed[rows], seen)
        assert seen.sum() > 10  # the check is not vacuous


def test_objects_and_rooms_follow_places():
    """Observed objects and rooms are exactly those linked to observed places."""
    g, fs = office(0)
    rng = np.random.default_rng(1)
    src = RevealSource(g, fs)
    po, ob = g.linked(PLACES, OBJECTS)
    pr, ro = g.linked(PLACES, ROOMS)
    for x, y, yaw in random_poses(g, fs, rng, 40):
        observed = src.update(x, y, yaw)
        want_obj = np.zeros(g.num_nodes, bool)
        want_obj[ob[observed[po]]] = True
        assert np.array_equal(observed & (g.layer == OBJECTS), want_obj)
        want_room = np.zeros(g.num_nodes, bool)
        want_room[ro[observed[pr]]] = True
        assert np.array_equal(observed & (g.layer == ROOMS), want_room)
    assert (observed & (g.layer == OBJECTS)).sum() > 0


def test_no_memory_and_no_occlusion():
    """Without memory only what is visible now; without occlusion every place in view."""
    g, fs = office(0)
    rng = np.random.default_rng(2)
    now = RevealSource(g, fs, memory=False)
    blind = RevealSource(g, fs, check_occlusion=False, fov_deg=60.0)
    for x, y, yaw in random_poses(g, fs, rng, 20):
        rows, vis = brute_visible(g, fs, x, y, yaw)
        assert np.array_equal(now.update(x, y, yaw)[rows], vis)
        rows, vis = brute_visible(g, fs, x, y, yaw, fov_deg=60.0, occlusion=False)
        assert np.all(blind.update(x, y, yaw)[rows] >= vis)


def test_delayed_rooms():
    """With delayed_rooms = 0.5 a room appears only once half its places were seen."""
    g, fs = office(0)
    rng = np.random.default_rng(3)
    src = RevealSource(g, fs, delayed_rooms=0.5)
    pr, ro = g.linked(PLACES, ROOMS)
    for x, y, yaw in random_poses(g, fs, rng, 40):
        observed = src.update(x, y, yaw)
        for room in np.flatnonzero(g.layer == ROOMS):
            kids = pr[ro == room]
            frac = observed[kids].mean()
            assert observed[room] == (frac >= 0.5 - 1e-9)


def test_reveal_on_a_simulator_office():
    """On the simulator's office-5 (its ground-truth DSG and ESDF) the reveal is exact too."""
    from dsgnav_lab.scenes import observation_inputs

    g, fs = observation_inputs("office-5")
    rng = np.random.default_rng(4)
    src = RevealSource(g, fs)
    seen = None
    for x, y, yaw in random_poses(g, fs, rng, 30):
        observed = src.update(x, y, yaw).copy()
        rows, vis = brute_visible(g, fs, x, y, yaw)
        seen = vis if seen is None else seen | vis
        assert np.array_equal(observed[rows], seen)
    assert seen.sum() > 30 and (observed & (g.layer == OBJECTS)).any()
