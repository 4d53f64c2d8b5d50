"""The robot's capsule collider against the 2D ESDF slice, and the whole sim step, in numba.

The capsule's vertical profile (0.475-0.925 m) is what the ESDF slice holds, so in the
plane the capsule is a disc of radius r: it is in contact where `esdf(p) = r`. A forward
move sphere-traces to contact; the rest of the move is projected onto the contact
tangent (the ESDF gradient gives the normal) and spent sliding, re-projected each short
sub-step, the way a physics engine's character controller resolves a blocked move.

ESDF values are sampled bilinearly between cell centres (cell [r, c] centre at
`origin + (c + 0.5, r + 0.5) * res`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dsgnav.actions import Action

SKIN = 1e-3  # contact tolerance, metres
# plain ints: numba folds globals into the compiled step as constants
FORWARD, TURN_LEFT = int(Action.FORWARD), int(Action.TURN_LEFT)
SLIDE_STEP = 0.025  # sliding sub-step, metres


@njit(cache=True, inline="always")
def esdf_at(esdf: np.ndarray, ox: float, oy: float, res: float, x: float, y: float) -> float:
    """Bilinear ESDF value at (x, y); outside the grid counts as deep inside an obstacle."""
    h, w = esdf.shape
    fx = (x - ox) / res - 0.5
    fy = (y - oy) / res - 0.5
    c0 = int(math.floor(fx))
    r0 = int(math.floor(fy))
    if c0 < 0 or r0 < 0 or c0 + 1 >= w or r0 + 1 >= h:
        return -1.0
    tx = fx - c0
    ty = fy - r0
    a = esdf[r0, c0] * (1.0 - tx) + esdf[r0, c0 + 1] * tx
    b = esdf[r0 + 1, c0] * (1.0 - tx) + esdf[r0 + 1, c0 + 1] * tx
    return a * (1.0 - ty) + b * ty


@njit(cache=True, inline="always")
def esdf_grad(esdf: np.ndarray, ox: float, oy: float, res: float, x: float, y: float):
    """Unit ESDF gradient (outward normal of the nearest obstacle) by central differences."""
    e = 0.5 * res
    gx = esdf_at(esdf, ox, oy, res, x + e, y) - esdf_at(esdf, ox, oy, res, x - e, y)
    gy = esdf_at(esdf, ox, oy, res, x, y + e) - esdf_at(esdf, ox, oy, res, x, y - e)
    n = math.hypot(gx, gy)
    if n < 1e-9:
        return 0.0, 0.0
    return gx / n, gy / n


@njit(cache=True)
def capsule_move(esdf, ox, oy, res, x, y, dx, dy, dist, radius):
    """Move the disc from (x, y) by `dist` along unit (dx, dy), sliding on contact.

    Returns (x, y, path_length, collided). The disc never ends closer than `radius`
    to an obstacle when it started outside one.
    """
    left = dist
    path = 0.0
    collided = False
    for _ in range(256):
        if left <= 1e-6:
            break
        d = esdf_at(esdf, ox, oy, res, x, y) - radius
        if d > 2.0 * SKIN:
            # sphere tracing: free for about d; bilinear EDT is not exactly 1-Lipschitz
            # near corners, so a step that would end inside is halved until it does not
            s = min(left, d - SKIN)
            while s > 1e-4 and esdf_at(esdf, ox, oy, res, x + dx * s, y + dy * s) < radius:
                s *= 0.5
            if s <= 1e-4:
                s = 0.0
                d = 0.0  # treat as contact below
            else:
                x += dx * s
                y += dy * s
                left -= s
                path += s
                continue
        gx, gy = esdf_grad(esdf, ox, oy, res, x, y)
        dot = dx * gx + dy * gy
        if dot < 0.0:  # pushing into the surface: keep only the tangential part
            collided = True
            tx = dx - dot * gx
            ty = dy - dot * gy
            tl = math.hypot(tx, ty)
            if tl < 1e-3:
                break  # head-on: the move ends at contact
            dx = tx / tl
            dy = ty / tl
            left *= tl
        s = min(left, SLIDE_STEP)
        nx = x + dx * s
        ny = y + dy * s
        dn = esdf_at(esdf, ox, oy, res, nx, ny) - radius
        if dn < SKIN:  # project back onto the contact surface
            g2x, g2y = esdf_grad(esdf, ox, oy, res, nx, ny)
            nx += g2x * (SKIN - dn)
            ny += g2y * (SKIN - dn)
            if esdf_at(esdf, ox, oy, res, nx, ny) - radius < 0.0:
                collided = True
                break  # a corner the slide cannot resolve: stay at contact
        path += math.hypot(nx - x, ny - y)
        x = nx
        y = ny
        left -= s
    return x, y, path, collided


@njit(cache=True)
def segment_clearance(esdf, ox, oy, res, ax, ay, bx, by, step):
    """Minimum ESDF along the segment a-b, sampled every `step` metres (ends included)."""
    length = math.hypot(bx - ax, by - ay)
    n = max(1, int(math.ceil(length / step)))
    best = 1e9
    for i in range(n + 1):
        t = i / n
        v = esdf_at(esdf, ox, oy, res, ax + (bx - ax) * t, ay + (by - ay) * t)
        if v < best:
            best = v
    return best


@njit(cache=True)
def segments_clearance(esdf, ox, oy, res, a, b, step):
    """`segment_clearance` for each row pair of a[M, 2], b[M, 2]."""
    out = np.empty(a.shape[0], dtype=np.float64)
    for i in range(a.shape[0]):
        out[i] = segment_clearance(esdf, ox, oy, res, a[i, 0], a[i, 1], b[i, 0], b[i, 1], step)
    return out


# Layout of the float64 episode state vector shared by `sim_step` and `OfficeSim`: the
# paper's measures and the step's twist, then the task-difficulty diagnostics
# (`sim_node.metrics.EpisodeMetrics`; S_COVERED counts target-floor cells, not m^2).
S_X, S_Y, S_YAW, S_STEP, S_COLL, S_PATH, S_FOUND, S_CELLS, S_DONE, S_VX, S_VY, S_WZ = range(12)
S_TURNS, S_ROOM_STEPS, S_COLL_SLIDE, S_COLL_BLOCKED, S_COVERED = range(12, 17)
STATE_SIZE = 17
BLOCKED_FRACTION = 0.5  # a colliding move that travelled less than this share is "blocked"

# Flags of the uint8 task-cell grid (the ESDF's shape, origin and resolution) the step
# reads and marks. One grid, not three bool grids: every array argument costs the
# step's dispatch about 0.3 us, and one byte load answers both questions of a cell.
CELL_TARGET_FLOOR = 1  # targets are drawn from this cell (per scene)
CELL_TARGET_ROOM = 2  # the cell lies in a target room (per scene)
CELL_COVERED = 4  # target floor that came within the collection radius (per episode)


@njit(cache=True)
def cover_disc(cells, ox, oy, res, x, y, radius, px, py):
    """Flag CELL_COVERED on the CELL_TARGET_FLOOR cells whose centre lies within `radius`
    of (x, y); return how many were newly flagged. (px, py): the centre of a disc flagged
    already (where a step started), or NaN for none.

    The test is the one `sim_step` uses for targets: `dx * dx + dy * dy <= radius**2`,
    from the cell centre `origin + (c + 0.5, r + 0.5) * res`. Only the disc's rows are
    visited, each over its analytic column span widened by a cell (the test decides);
    cells a cell or more inside the previous disc are skipped, being flagged already,
    so a forward step visits the crescent it uncovers (a few cells per row), not the
    whole disc: the cost is the same in any scene and at any coverage.
    """
    h, w = cells.shape
    inv = 1.0 / res
    r2 = radius * radius
    r0 = max(0, int(math.floor((y - radius - oy) * inv - 0.5)) - 1)
    r1 = min(h - 1, int(math.floor((y + radius - oy) * inv - 0.5)) + 1)
    has_prev = not (math.isnan(px) or math.isnan(py))
    mask = CELL_TARGET_FLOOR | CELL_COVERED
    n = 0
    for r in range(r0, r1 + 1):
        cy = oy + (r + 0.5) * res
        dy = cy - y
        dy2 = dy * dy
        if dy2 > r2:
            continue  # no cell of this row can pass: dx * dx + dy2 >= dy2
        s = math.sqrt(r2 - dy2)
        lo = max(0, int(math.floor((x - s - ox) * inv - 0.5)) - 1)
        hi = min(w - 1, int(math.floor((x + s - ox) * inv - 0.5)) + 2)
        skip_lo, skip_hi = hi + 1, hi  # none
        if has_prev:
            pdy = cy - py
            q = r2 - pdy * pdy
            if q > 0.0:
                ps = math.sqrt(q)
                a = int(math.floor((px - ps - ox) * inv - 0.5)) + 2
                b = int(math.floor((px + ps - ox) * inv - 0.5)) - 1
                if a <= b:  # then ps > res, and skipped cells lie >= 0.01 m^2 inside: no rounding
                    skip_lo, skip_hi = a, b
        for c in range(lo, min(hi, skip_lo - 1) + 1):
            if cells[r, c] & mask == CELL_TARGET_FLOOR:
                dx = ox + (c + 0.5) * res - x
                if dx * dx + dy2 <= r2:
                    cells[r, c] |= CELL_COVERED
                    n += 1
        for c in range(max(lo, skip_hi + 1), hi + 1):
            if cells[r, c] & mask == CELL_TARGET_FLOOR:
                dx = ox + (c + 0.5) * res - x
                if dx * dx + dy2 <= r2:
                    cells[r, c] |= CELL_COVERED
                    n += 1
    return n


@njit(cache=True)
def count_uncovered(cells, ox, oy, res, x, y, radius):
    """How many CELL_TARGET_FLOOR cells not yet CELL_COVERED have their centre within
    `radius` of (x, y), by `cover_disc`'s test (so within the collection radius it is 0
    after a step). Ground truth for training only (an asymmetric critic's input)."""
    h, w = cells.shape
    inv = 1.0 / res
    r2 = radius * radius
    r0 = max(0, int(math.floor((y - radius - oy) * inv - 0.5)) - 1)
    r1 = min(h - 1, int(math.floor((y + radius - oy) * inv - 0.5)) + 1)
    mask = CELL_TARGET_FLOOR | CELL_COVERED
    n = 0
    for r in range(r0, r1 + 1):
        dy = oy + (r + 0.5) * res - y
        dy2 = dy * dy
        if dy2 > r2:
            continue
        s = math.sqrt(r2 - dy2)
        lo = max(0, int(math.floor((x - s - ox) * inv - 0.5)) - 1)
        hi = min(w - 1, int(math.floor((x + s - ox) * inv - 0.5)) + 2)
        for c in range(lo, hi + 1):
            if cells[r, c] & mask == CELL_TARGET_FLOOR:
                dx = ox + (c + 0.5) * res - x
                if dx * dx + dy2 <= r2:
                    n += 1
    return n


@njit(cache=True)
def sim_step(
    esdf,
    ox,
    oy,
    res,
    state,
    action,
    targets,
    found,
    visited,
    vox,
    voy,
    radius,
    forward,
    turn,
    collect_r,
    step_reward,
    max_steps,
    found_now,
    cells,
):
    """One whole task step: motion, collision, target collection, area, termination, and
    the difficulty diagnostics (turns, steps in target rooms, slide/blocked collisions,
    target floor covered).

    `visited` is a bool grid of 1 m cells with origin (vox, voy); `found` marks collected
    targets; `found_now[k]` receives the indices collected this step; `cells` is the
    episode's task-cell grid (CELL_* flags; CELL_COVERED is marked here). Returns
    (reward, collided, n_found_now).
    """
    x = x0 = state[S_X]
    y = y0 = state[S_Y]
    yaw = state[S_YAW]
    collided = False
    path = 0.0
    if action == FORWARD:
        nx, ny, path, collided = capsule_move(
            esdf, ox, oy, res, x, y, math.cos(yaw), math.sin(yaw), forward, radius
        )
        state[S_VX] = nx - x
        state[S_VY] = ny - y
        state[S_WZ] = 0.0
        x = nx
        y = ny
    else:
        dyaw = turn if action == TURN_LEFT else -turn
        yaw = math.atan2(math.sin(yaw + dyaw), math.cos(yaw + dyaw))
        state[S_VX] = 0.0
        state[S_VY] = 0.0
        state[S_WZ] = dyaw
        state[S_TURNS] += 1.0
    state[S_X] = x
    state[S_Y] = y
    state[S_YAW] = yaw
    state[S_STEP] += 1.0
    state[S_PATH] += path
    if collided:
        state[S_COLL] += 1.0
        if path < BLOCKED_FRACTION * forward:
            state[S_COLL_BLOCKED] += 1.0
        else:
            state[S_COLL_SLIDE] += 1.0
    reward = step_reward
    n_now = 0
    r2 = collect_r * collect_r
    for k in range(targets.shape[0]):
        if not found[k]:
            ddx = targets[k, 0] - x
            ddy = targets[k, 1] - y
            if ddx * ddx + ddy * ddy <= r2:
                found[k] = True
                found_now[n_now] = k
                n_now += 1
                reward += 1.0
    state[S_FOUND] += n_now
    ci = int(math.floor(x - vox))
    ri = int(math.floor(y - voy))
    if 0 <= ri < visited.shape[0] and 0 <= ci < visited.shape[1] and not visited[ri, ci]:
        visited[ri, ci] = True
        state[S_CELLS] += 1.0
    # the pose's cell as Scene.world_to_cell / room_of find it
    fc = int(math.floor((x - ox) / res))
    fr = int(math.floor((y - oy) / res))
    if 0 <= fr < cells.shape[0] and 0 <= fc < cells.shape[1] and cells[fr, fc] & CELL_TARGET_ROOM:
        state[S_ROOM_STEPS] += 1.0
    if x != x0 or y != y0:  # a turn or a move stopped at once stays on the covered disc
        # the disc of where the step started is flagged already: only the crescent is new
        state[S_COVERED] += cover_disc(cells, ox, oy, res, x, y, collect_r, x0, y0)
    if state[S_STEP] >= max_steps or state[S_FOUND] >= targets.shape[0]:
        state[S_DONE] = 1.0
    return reward, collided, n_now
