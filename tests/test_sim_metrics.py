"""The step's task-difficulty diagnostics (sim_node.metrics): turns, steps in target
rooms, slide vs blocked collisions, target floor covered, each against a recomputation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dsgnav.actions import FORWARD_M, TURN_RAD, Action
from sim_node import physics
from sim_node.physics import (
    S_COLL,
    S_COLL_BLOCKED,
    S_COLL_SLIDE,
    S_X,
    S_Y,
    S_YAW,
    STATE_SIZE,
    cover_disc,
    sim_step,
)
from sim_node.scene import signed_esdf
from sim_node.sim import OfficeSim, SimConfig, target_floor_cells

R = 0.125


def _forward_into_wall(x: float, yaw_deg: float) -> tuple[np.ndarray, bool]:
    """One forward sim_step from (x, 5) at `yaw_deg` in a 10 m world walled at x >= 5 m."""
    occ = np.zeros((100, 100), dtype=bool)
    occ[:, 50:] = True
    esdf = signed_esdf(occ, 0.1)
    st = np.zeros(STATE_SIZE)
    st[S_X], st[S_Y], st[S_YAW] = x, 5.0, math.radians(yaw_deg)
    far = np.full((30, 2), -100.0)
    _, collided, _ = sim_step(
        esdf,
        0.0,
        0.0,
        0.1,
        st,
        int(Action.FORWARD),
        far,
        np.zeros(30, np.bool_),
        np.zeros((10, 10), np.bool_),
        0.0,
        0.0,
        R,
        FORWARD_M,
        TURN_RAD,
        2.0,
        -0.01,
        400,
        np.zeros(30, np.int64),
        np.zeros((100, 100), np.uint8),
    )
    return st, collided


@pytest.mark.parametrize(
    ("x", "yaw_deg", "kind"),
    [
        (4.7, 0.0, "blocked"),  # head-on, contact after 0.175 m: most of the step lost
        (4.8, 10.0, "blocked"),  # nearly head-on: the tangential rest is short
        (4.85, 75.0, "slide"),  # 15 degrees into the wall: slides on for most of 0.5 m
        (4.5, 0.0, "slide"),  # head-on but contact after 0.375 m: over half travelled
    ],
)
def test_slide_vs_blocked(x, yaw_deg, kind):
    """A colliding forward move is blocked when it travelled < half the forward distance."""
    st, collided = _forward_into_wall(x, yaw_deg)
    assert collided and st[S_COLL] == 1
    assert (st[S_COLL_BLOCKED], st[S_COLL_SLIDE]) == ((1, 0) if kind == "blocked" else (0, 1))


def test_free_move_is_neither():
    st, collided = _forward_into_wall(3.0, 0.0)
    assert not collided and st[S_COLL] == st[S_COLL_BLOCKED] == st[S_COLL_SLIDE] == 0


def _random_episode(scene: str, seed: int, steps: int, p_forward: float = 0.7):
    # version-1 offices: most starts lie in or beside a target room, so a short random
    # walk meets target floor (on version 2 the target rooms are one wing)
    sim = OfficeSim(SimConfig(generator=1))
    sim.reset(scene, seed)
    rng = np.random.default_rng(seed)
    poses = [sim.pose]
    actions, results, metrics = [], [], [sim.metrics]
    for a in rng.choice(3, size=steps, p=[p_forward, (1 - p_forward) / 2, (1 - p_forward) / 2]):
        r = sim.step(int(a))
        actions.append(int(a))
        results.append(r)
        poses.append(r.pose)
        metrics.append(r.metrics)
    return sim, np.asarray(poses), actions, results, metrics


def test_counts_match_the_recorded_episode():
    """Turns, collision split and steps in target rooms, recounted from the trajectory."""
    sim, poses, actions, results, ms = _random_episode("office-2", 5, 300)
    s, m = sim.scene, sim.metrics
    assert m.turns == sum(a != Action.FORWARD for a in actions) > 0
    blocked = slide = 0
    for r, before, after in zip(results, ms[:-1], ms[1:], strict=True):
        path = after.path_length_m - before.path_length_m
        if r.collision:
            blocked += path < 0.5 * FORWARD_M
            slide += path >= 0.5 * FORWARD_M
        assert after.collisions == after.collisions_slide + after.collisions_blocked
    assert (m.collisions_blocked, m.collisions_slide) == (blocked, slide)
    assert blocked > 0 and slide > 0 and m.collisions == blocked + slide
    in_target = np.isin(s.room_of(poses[1:, :2]), s.target_room_ids)
    assert m.target_room_steps == int(in_target.sum())
    assert 0 < m.target_room_steps < m.steps  # this episode goes in and out of them
    assert m.turn_steps_pct == pytest.approx(100 * m.turns / m.steps)
    assert m.target_room_steps_pct == pytest.approx(100 * m.target_room_steps / m.steps)
    assert m.targets_per_cell == pytest.approx(m.targets_found / m.area_explored_m2)


def _brute_force_covered(sim: OfficeSim, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Target-floor cells within the collection radius of any pose, by full numpy."""
    s = sim.scene
    cells = target_floor_cells(s, sim.config.robot_radius_m)
    rc = np.stack([cells // s.room_map.shape[1], cells % s.room_map.shape[1]], axis=1)
    centre = s.cell_centers(rc)
    r2 = sim.config.collect_radius_m * sim.config.collect_radius_m
    covered = np.zeros(len(cells), dtype=bool)
    for x, y in poses[:, :2]:
        dx, dy = centre[:, 0] - x, centre[:, 1] - y
        covered |= dx * dx + dy * dy <= r2
    return cells, covered


@pytest.mark.parametrize(("scene", "seed"), [("office-2", 5), ("office-6", 1)])
def test_coverage_equals_brute_force(scene, seed):
    """Target floor covered: monotone, growing, and exactly the brute-force recomputation
    from the recorded poses (cells and area)."""
    sim, poses, _, _, ms = _random_episode(scene, seed, 150)
    res2 = sim.scene.resolution * sim.scene.resolution
    cells, want = _brute_force_covered(sim, poses)
    got = sim.covered
    assert np.array_equal(got.ravel()[cells], want)
    assert got.sum() == want.sum()  # nothing outside the target floor
    m = sim.metrics
    assert m.target_floor_m2 == len(cells) * res2
    assert m.target_floor_covered_m2 == int(want.sum()) * res2
    covered = [x.target_floor_covered_m2 for x in ms]
    assert all(b >= a for a, b in zip(covered, covered[1:], strict=False))
    assert covered[-1] > covered[0] > 0  # the start disc counts; moving adds to it
    assert 0 < m.target_floor_covered_pct < 100
    assert m.target_floor_covered_pct == pytest.approx(100 * want.sum() / len(cells))


def test_coverage_restarts_with_reset_and_set_pose():
    """A new episode, or a scripted start pose, counts only its own start disc."""
    sim, poses, _, _, _ = _random_episode("office-2", 5, 60)
    first = sim.metrics.target_floor_covered_m2
    start = sim.reset("office-2", 6)
    _, want = _brute_force_covered(sim, np.array([[start.x, start.y]]))
    m0 = sim.metrics
    assert m0.target_floor_covered_m2 == int(want.sum()) * sim.scene.resolution**2
    assert m0.target_floor_covered_m2 < first
    x, y = poses[-1, :2]
    sim.set_pose(float(x), float(y), 0.0)
    _, want = _brute_force_covered(sim, np.array([[x, y]]))
    assert sim.covered.sum() == want.sum()
    assert (m0.turns, m0.target_room_steps, m0.collisions_slide) == (0, 0, 0)


def test_cover_disc_crescent_equals_the_full_test():
    """`cover_disc` skips the previous disc's interior: on random walks (steps 0..0.6 m,
    grid edges included) it flags exactly the cells the plain test over the grid does."""
    rng = np.random.default_rng(0)
    floor = rng.random((120, 90)) < 0.6
    cells = floor.astype(np.uint8) * physics.CELL_TARGET_FLOOR
    ox, oy, res, radius = -1.3, 2.1, 0.1, 2.0
    cy, cx = np.mgrid[0:120, 0:90]
    cx = ox + (cx + 0.5) * res
    cy = oy + (cy + 0.5) * res
    want = np.zeros_like(floor)
    x, y = ox + 4.5, oy + 6.0
    px = py = math.nan
    for _ in range(400):
        n_before = int(want.sum())
        want |= floor & ((cx - x) * (cx - x) + (cy - y) * (cy - y) <= radius * radius)
        n = cover_disc(cells, ox, oy, res, x, y, radius, px, py)
        assert n == int(want.sum()) - n_before
        assert np.array_equal((cells & physics.CELL_COVERED) != 0, want)
        px, py = x, y
        a, d = rng.uniform(-math.pi, math.pi), rng.uniform(0.0, 0.6)
        x = float(np.clip(x + d * math.cos(a), ox - 1.0, ox + 10.0))
        y = float(np.clip(y + d * math.sin(a), oy - 1.0, oy + 13.0))
    assert want.sum() > 0.3 * floor.sum()  # the walk went about the grid
