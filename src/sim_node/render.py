"""The robot's camera and ESDF crop: a 2.5D raycaster over the 0.1 m block grid, in numba.

Each image column casts one ray through the block grid (Amanatides-Woo traversal).
A block is a wall (floor to ceiling: the ray stops) or an object cell with its own
z range; the rows it covers are the union of its front face and, seen from above or
below, its top or bottom face. Blocks are visited front to back, so the first writer
of a pixel is the nearest surface. Rows left empty see the floor or the ceiling,
whose distance is known in closed form. Depth is z-depth along the optical axis, in
metres; semantic ids are those of `dsgnav.labels`, colours from `sim_node.semantics`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim_node.physics import esdf_at
from sim_node.semantics import CEILING, FLOOR, WALL


@njit(cache=True)
def raycast_images(
    blocks,
    block_z,
    block_class,
    colors,
    ox,
    oy,
    res,
    x,
    y,
    yaw,
    cam_h,
    ceil_h,
    hfov,
    far,
    rgb,
    depth,
    sem,
    want_rgb,
):
    """Render rgb[H, W, 3] uint8, depth[H, W] float32 and sem[H, W] uint8 in place."""
    hgt, wid = depth.shape
    gh, gw = blocks.shape
    f = 0.5 * wid / math.tan(0.5 * hfov)
    cx = 0.5 * wid
    cy = 0.5 * hgt
    cyaw = math.cos(yaw)
    syaw = math.sin(yaw)
    filled = np.zeros(hgt, dtype=np.bool_)
    px = (x - ox) / res
    py = (y - oy) / res
    for j in range(wid):
        xc = (j + 0.5 - cx) / f
        # unnormalised ray: unit forward component, so ray parameter t is z-depth
        dx = cyaw + xc * syaw
        dy = syaw - xc * cyaw
        gdx = dx / res
        gdy = dy / res
        ci = int(math.floor(px))
        ri = int(math.floor(py))
        step_c = 1 if gdx > 0 else -1
        step_r = 1 if gdy > 0 else -1
        inv_x = 1.0 / gdx if abs(gdx) > 1e-12 else 1e30
        inv_y = 1.0 / gdy if abs(gdy) > 1e-12 else 1e30
        tmax_x = ((ci + (1 if step_c > 0 else 0)) - px) * inv_x
        tmax_y = ((ri + (1 if step_r > 0 else 0)) - py) * inv_y
        tdx = abs(inv_x)
        tdy = abs(inv_y)
        filled[:] = False
        nfilled = 0
        t_enter = 0.0
        side = 0
        while nfilled < hgt and t_enter < far:
            t_exit = min(tmax_x, tmax_y)
            if ci < 0 or ri < 0 or ci >= gw or ri >= gh:
                break
            b = blocks[ri, ci]
            if b != 0 and t_enter > 1e-3:
                z0 = block_z[b, 0]
                z1 = block_z[b, 1]
                te = t_enter
                tx = t_exit if b != 1 else t_enter
                top = min(cy - f * (z1 - cam_h) / te, cy - f * (z1 - cam_h) / tx)
                bot = max(cy - f * (z0 - cam_h) / te, cy - f * (z0 - cam_h) / tx)
                front_top = cy - f * (z1 - cam_h) / te
                r0 = max(0, int(math.ceil(top - 0.5)))
                r1 = min(hgt - 1, int(math.floor(bot - 0.5)))
                cls = block_class[b]
                shade = (0.8 if side == 1 else 1.0) / (1.0 + 0.04 * te)
                for r in range(r0, r1 + 1):
                    if filled[r]:
                        continue
                    filled[r] = True
                    nfilled += 1
                    d = te
                    s = shade
                    rc = r + 0.5
                    if z1 < cam_h and rc < front_top and rc > cy:  # top face, from above
                        d = f * (cam_h - z1) / (rc - cy)
                        s = 1.1 / (1.0 + 0.04 * d)
                    depth[r, j] = d
                    sem[r, j] = cls
                    if want_rgb:
                        for k in range(3):
                            rgb[r, j, k] = min(255, int(colors[cls, k] * s))
                if b == 1:
                    break
            t_enter = t_exit
            if tmax_x < tmax_y:
                tmax_x += tdx
                ci += step_c
                side = 0
            else:
                tmax_y += tdy
                ri += step_r
                side = 1
        for r in range(hgt):  # what no block covered: floor below the horizon, else ceiling
            if filled[r]:
                continue
            rc = r + 0.5
            if rc > cy:
                d = f * cam_h / (rc - cy)
                cls = FLOOR
            else:
                d = f * (ceil_h - cam_h) / max(cy - rc, 1e-6)
                cls = CEILING
            d = min(d, far)
            depth[r, j] = d
            sem[r, j] = cls
            if want_rgb:
                s = 1.0 / (1.0 + 0.04 * d)
                if cls == FLOOR:
                    wx = x + dx * d
                    wy = y + dy * d
                    if (int(math.floor(wx * 2.0)) + int(math.floor(wy * 2.0))) & 1:
                        s *= 0.9
                for k in range(3):
                    rgb[r, j, k] = min(255, int(colors[cls, k] * s))


@njit(cache=True)
def esdf_crop(esdf, ox, oy, res, x, y, yaw, crop_res, out):
    """Robot-centred, heading-aligned ESDF crop: row 0 ahead, column 0 to the left."""
    n_r, n_c = out.shape
    c = math.cos(yaw)
    s = math.sin(yaw)
    for i in range(n_r):
        fwd = (0.5 * n_r - 0.5 - i) * crop_res
        for j in range(n_c):
            left = (0.5 * n_c - 0.5 - j) * crop_res
            out[i, j] = esdf_at(esdf, ox, oy, res, x + fwd * c - left * s, y + fwd * s + left * c)


def block_classes(scene) -> np.ndarray:
    """Semantic id of each raycast block id (0 free, 1 wall, 2 + k object k)."""
    out = np.zeros(len(scene.objects) + 2, dtype=np.uint8)
    out[1] = WALL
    for o in scene.objects:
        out[2 + o.index] = o.label
    return out
