"""Free space for the reveal's occlusion rays and the Action layer's edge rules (Sec. 3.2).

Every free-space query of dsgnav reduces to a 2D signed distance grid (an ESDF slice at the
robot's height, metres, negative inside obstacles) and Bresenham lines over its cells:

- `EsdfFreeSpace`: the simulator's ESDF slice, or a `nav_msgs/OccupancyGrid` turned into one
  by a distance transform (`from_occupancy`);
- `PlaceBallFreeSpace`: with no grid at all (a Hydra graph alone), the union of the place
  balls (position, clearance `distance`) rasterised to the same kind of grid, where the
  value of a cell is max_i(r_i - |x - p_i|): positive inside the union.

The cell convention is the contract's: cell [r, c] covers x in [ox + c*res, ox + (c+1)*res)
and y in [oy + r*res, oy + (r+1)*res). Points outside the grid read `OUTSIDE_DISTANCE`
(an obstacle): the robot never sees or moves beyond the map.
"""

from __future__ import annotations

import numpy as np
from numba import njit

OUTSIDE_DISTANCE = -1.0  # metres: what a query outside the grid reads


@njit(cache=True)
def cell_of(x: float, y: float, res: float, ox: float, oy: float) -> tuple[int, int]:
    """(row, col) of the cell containing map point (x, y); may lie outside the grid."""
    return int(np.floor((y - oy) / res)), int(np.floor((x - ox) / res))


@njit(cache=True)
def _line_start(r0: int, c0: int, r1: int, c1: int) -> tuple[int, int, int, int, int]:
    """The Bresenham line from (r0, c0) to (r1, c1): |dr|, |dc|, their steps, the error."""
    dr = abs(r1 - r0)
    dc = abs(c1 - c0)
    return dr, dc, 1 if r1 > r0 else -1, 1 if c1 > c0 else -1, dc - dr


@njit(cache=True)
def _line_step(
    r: int, c: int, err: int, dr: int, dc: int, sr: int, sc: int
) -> tuple[int, int, int]:
    """The next cell of a Bresenham line (8-connected) and its error term."""
    e2 = 2 * err
    if e2 > -dr:
        err -= dr
        c += sc
    if e2 < dc:
        err += dc
        r += sr
    return r, c, err


@njit(cache=True)
def line_free(esdf: np.ndarray, r0: int, c0: int, r1: int, c1: int, thr: float) -> bool:
    """Bresenham line from cell (r0, c0) to (r1, c1), both ends included: every cell inside
    the grid with value > thr, compared in float32 like the grid (a cell holding exactly
    the threshold is blocked). Stops at the first blocked cell."""
    h, w = esdf.shape
    thr = np.float32(thr)
    dr, dc, sr, sc, err = _line_start(r0, c0, r1, c1)
    r, c = r0, c0
    while True:
        if r < 0 or c < 0 or r >= h or c >= w or esdf[r, c] <= thr:
            return False
        if r == r1 and c == c1:
            return True
        r, c, err = _line_step(r, c, err, dr, dc, sr, sc)


@njit(cache=True)
def line_cells(r0: int, c0: int, r1: int, c1: int) -> np.ndarray:
    """int64[L, 2] the cells `line_free` visits from (r0, c0) to (r1, c1) (plots, tests):
    one per step of the major axis, L = max(|dr|, |dc|) + 1."""
    dr, dc, sr, sc, err = _line_start(r0, c0, r1, c1)
    out = np.empty((max(dr, dc) + 1, 2), dtype=np.int64)
    r, c = r0, c0
    for n in range(out.shape[0]):
        out[n, 0] = r
        out[n, 1] = c
        r, c, err = _line_step(r, c, err, dr, dc, sr, sc)
    return out


@njit(cache=True)
def _distance_at(esdf, res, ox, oy, xy, out):
    h, w = esdf.shape
    for m in range(xy.shape[0]):
        r, c = cell_of(xy[m, 0], xy[m, 1], res, ox, oy)
        if 0 <= r < h and 0 <= c < w:
            out[m] = esdf[r, c]
        else:
            out[m] = OUTSIDE_DISTANCE


@njit(cache=True)
def _segments_free(esdf, res, ox, oy, a, b, thr, out):
    for m in range(a.shape[0]):
        r0, c0 = cell_of(a[m, 0], a[m, 1], res, ox, oy)
        r1, c1 = cell_of(b[m, 0], b[m, 1], res, ox, oy)
        out[m] = line_free(esdf, r0, c0, r1, c1, thr)


@njit(cache=True)
def _rasterise_balls(centres, radii, res, ox, oy, h, w, margin):
    grid = np.full((h, w), -margin, dtype=np.float32)
    for i in range(centres.shape[0]):
        px, py, rad = centres[i, 0], centres[i, 1], radii[i]
        reach = rad + margin
        r_lo = max(int(np.floor((py - reach - oy) / res)), 0)
        r_hi = min(int(np.floor((py + reach - oy) / res)), h - 1)
        c_lo = max(int(np.floor((px - reach - ox) / res)), 0)
        c_hi = min(int(np.floor((px + reach - ox) / res)), w - 1)
        for r in range(r_lo, r_hi + 1):
            cy = oy + (r + 0.5) * res
            for c in range(c_lo, c_hi + 1):
                cx = ox + (c + 0.5) * res
                v = rad - np.sqrt((cx - px) ** 2 + (cy - py) ** 2)
                if v > grid[r, c]:
                    grid[r, c] = v
    return grid


class EsdfFreeSpace:
    """Free space from a 2D ESDF grid (float32[H, W], metres, negative in obstacles)."""

    def __init__(self, esdf: np.ndarray, resolution: float, origin: tuple[float, float]):
        self.esdf = np.ascontiguousarray(esdf, dtype=np.float32)
        if self.esdf.ndim != 2 or self.esdf.size == 0:
            raise ValueError(f"ESDF must be a non-empty 2D grid, got shape {self.esdf.shape}")
        if not resolution > 0:
            raise ValueError(f"ESDF resolution must be positive, got {resolution}")
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))

    @classmethod
    def from_occupancy(
        cls,
        data: np.ndarray,
        resolution: float,
        origin: tuple[float, float],
        occupied_threshold: int = 50,
        unknown_is_obstacle: bool = True,
    ) -> EsdfFreeSpace:
        """From `nav_msgs/OccupancyGrid` values int8[H, W] (100 occupied, 0 free, -1 unknown;
        row-major from the origin cell, as the message) by a Euclidean distance transform."""
        from scipy.ndimage import distance_transform_edt

        data = np.asarray(data)
        blocked = data >= occupied_threshold
        if unknown_is_obstacle:
            blocked |= data < 0
        if not blocked.any():
            dist = np.full(data.shape, float(max(data.shape)) * resolution, dtype=np.float32)
        else:
            outside = distance_transform_edt(~blocked) * resolution
            inside = distance_transform_edt(blocked) * resolution if (~blocked).any() else 0.0
            dist = np.where(blocked, -inside, outside).astype(np.float32)
        return cls(dist, resolution, origin)

    def distance(self, xy: np.ndarray) -> np.ndarray:
        """Signed distance to the nearest obstacle at points xy float[M, 2] -> float32[M]
        (compare it with a threshold in float32: `d > np.float32(t)`)."""
        xy = np.ascontiguousarray(np.atleast_2d(xy)[:, :2], dtype=np.float64)
        out = np.empty(xy.shape[0], dtype=np.float32)
        _distance_at(self.esdf, self.resolution, *self.origin, xy, out)
        return out

    def segment_free(self, a: np.ndarray, b: np.ndarray, threshold: float) -> np.ndarray:
        """bool[M]: every Bresenham cell from a[m] to b[m] has distance > threshold."""
        a = np.atleast_2d(a)[:, :2]
        b = np.atleast_2d(b)[:, :2]
        a, b = np.broadcast_arrays(a, b)
        a = np.ascontiguousarray(a, dtype=np.float64)
        b = np.ascontiguousarray(b, dtype=np.float64)
        out = np.empty(a.shape[0], dtype=np.bool_)
        _segments_free(self.esdf, self.resolution, *self.origin, a, b, float(threshold), out)
        return out


class PlaceBallFreeSpace(EsdfFreeSpace):
    """Free space as the union of place balls (x-y of `position`, radius = `distance`)."""

    def __init__(
        self,
        positions: np.ndarray,
        radii: np.ndarray,
        resolution: float = 0.05,
        margin: float = 1.0,
    ):
        positions = np.asarray(positions, dtype=np.float64)
        radii = np.asarray(radii, dtype=np.float64)
        keep = np.isfinite(radii) & np.all(np.isfinite(positions[:, :2]), axis=1)
        centres = np.ascontiguousarray(positions[keep, :2])
        radii = np.ascontiguousarray(np.maximum(radii[keep], 0.0))
        if centres.shape[0] == 0:
            raise ValueError("PlaceBallFreeSpace needs at least one place with a finite distance")
        lo = (centres - radii[:, None]).min(axis=0) - margin
        hi = (centres + radii[:, None]).max(axis=0) + margin
        h = int(np.ceil((hi[1] - lo[1]) / resolution))
        w = int(np.ceil((hi[0] - lo[0]) / resolution))
        grid = _rasterise_balls(centres, radii, resolution, lo[0], lo[1], h, w, margin)
        super().__init__(grid, resolution, (float(lo[0]), float(lo[1])))
