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


# Layout of the float64 episode state vector shared by `sim_step` and `OfficeSim`.
S_X, S_Y, S_YAW, S_STEP, S_COLL, S_PATH, S_FOUND, S_CELLS, S_DONE, S_VX, S_VY, S_WZ = range(12)
STATE_SIZE = 12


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
):
    """One whole task step: motion, collision, target collection, area, termination.

    `visited` is a bool grid of 1 m cells with origin (vox, voy); `found` marks collected
    targets; `found_now[k]` receives the indices collected this step. Returns
    (reward, collided, n_found_now).
    """
    x = state[S_X]
    y = state[S_Y]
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
    state[S_X] = x
    state[S_Y] = y
    state[S_YAW] = yaw
    state[S_STEP] += 1.0
    state[S_PATH] += path
    if collided:
        state[S_COLL] += 1.0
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
    if state[S_STEP] >= max_steps or state[S_FOUND] >= targets.shape[0]:
        state[S_DONE] = 1.0
    return reward, collided, n_now
