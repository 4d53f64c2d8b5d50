"""OfficeSim: capsule contact and sliding, targets, area, termination, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dsgnav.actions import FORWARD_M, TURN_RAD, Action
from sim_node.physics import capsule_move, esdf_at
from sim_node.scene import signed_esdf
from sim_node.sim import OfficeSim, SimConfig

R = 0.125


def _wall_world():
    """A 10 m x 10 m grid at 0.1 m with a wall filling x >= 5 m."""
    occ = np.zeros((100, 100), dtype=bool)
    occ[:, 50:] = True
    return signed_esdf(occ, 0.1)


def test_free_move_goes_full_length():
    """Away from obstacles a forward move covers 0.5 m and is no collision."""
    x, y, path, hit = capsule_move(_wall_world(), 0.0, 0.0, 0.1, 4.0, 5.0, 1.0, 0.0, 0.5, R)
    assert not hit and math.isclose(x, 4.5, abs_tol=1e-6) and math.isclose(path, 0.5, abs_tol=1e-6)


def test_head_on_move_stops_at_contact():
    """Straight into a wall the capsule stops touching it and the step is a collision."""
    esdf = _wall_world()
    x, y, path, hit = capsule_move(esdf, 0.0, 0.0, 0.1, 4.5, 5.0, 1.0, 0.0, 0.5, R)
    assert hit
    assert abs(x - (5.0 - R)) < 0.01 and abs(y - 5.0) < 1e-6
    assert esdf_at(esdf, 0.0, 0.0, 0.1, x, y) >= R - 1e-3


def test_oblique_move_slides_along_wall():
    """At 45 degrees the rest of the move after contact is spent sliding along the wall."""
    esdf = _wall_world()
    c = math.sqrt(0.5)
    x, y, path, hit = capsule_move(esdf, 0.0, 0.0, 0.1, 4.7, 5.0, c, c, 0.5, R)
    assert hit
    to_contact = (5.0 - R - 4.7) / c  # along the move direction
    slide = (0.5 - to_contact) * c  # tangential part of what is left
    assert abs(x - (5.0 - R)) < 0.01
    assert abs(y - (5.0 + (5.0 - R - 4.7) + slide)) < 0.02
    assert esdf_at(esdf, 0.0, 0.0, 0.1, x, y) >= R - 1e-3


def test_never_penetrates_and_counts_collisions():
    """A long random walk in an office never enters an obstacle; collisions are counted."""
    sim = OfficeSim()
    sim.reset("office-2", 5)
    s = sim.scene
    rng = np.random.default_rng(1)
    hits = 0
    for a in rng.choice(3, size=399, p=[0.8, 0.1, 0.1]):
        r = sim.step(int(a))
        hits += r.collision
        x, y, _ = r.pose
        assert esdf_at(s.esdf, s.origin[0], s.origin[1], s.resolution, x, y) >= R - 1e-9
    assert sim.metrics.collisions == hits > 0


def test_same_scene_and_seed_same_episode():
    """Same scene and seed give the same start, targets, trajectory and metrics."""
    actions = np.random.default_rng(3).choice(3, size=400).tolist()

    def run(seed):
        sim = OfficeSim()
        ep = sim.reset("gen-11", seed)
        traj = [(r.pose, r.reward, r.collision) for r in map(sim.step, actions)]
        return ep, traj, sim.metrics

    (e1, t1, m1), (e2, t2, m2), (e3, _, _) = run(4), run(4), run(5)
    assert (e1.x, e1.y, e1.yaw) == (e2.x, e2.y, e2.yaw)
    assert np.array_equal(e1.target_positions, e2.target_positions)
    assert t1 == t2 and m1 == m2
    assert (e1.x, e1.y) != (e3.x, e3.y)


def _sim_in_hallway():
    sim = OfficeSim()
    sim.reset("office-1", 0)
    s = sim.scene
    hall = max((r for r in s.rooms if r.kind == "hallway"), key=lambda r: r.x1 - r.x0)
    cy = 0.5 * (hall.y0 + hall.y1)
    sim.set_pose(hall.x0 + 1.0, cy, 0.0)
    return sim, hall


def test_collection_radius():
    """Targets within 2 m are collected (+1 each), those beyond are not; -0.01 per step."""
    sim, hall = _sim_in_hallway()
    x, y, _ = sim.pose
    far = np.array([x + 50.0, y])
    xy = np.tile(far, (30, 1))
    xy[0] = (x, y + 1.99)
    xy[1] = (x, y - 2.01)
    sim.place_targets(xy)
    r = sim.step(Action.TURN_LEFT)
    assert r.found_target_ids.tolist() == [0]
    assert math.isclose(r.reward, 1.0 - 0.01)
    assert sim.metrics.targets_found == 1
    r = sim.step(Action.TURN_LEFT)
    assert r.found_target_ids.tolist() == [] and math.isclose(r.reward, -0.01)


def test_turns_and_area_counting():
    """Turns rotate by 8 degrees in place; area is the count of distinct 1 m cells visited."""
    sim, hall = _sim_in_hallway()
    x0, y0, yaw0 = sim.pose
    with pytest.raises(ValueError, match="not free"):
        sim.set_pose(-0.05, y0, 0.0)
    r = sim.step(Action.TURN_LEFT)
    assert math.isclose(r.pose[2], yaw0 + TURN_RAD) and r.pose[:2] == (x0, y0)
    sim.step(Action.TURN_RIGHT)
    cells = {(math.floor(x0 - sim.scene.origin[0]), math.floor(y0 - sim.scene.origin[1]))}
    for _ in range(12):
        r = sim.step(Action.FORWARD)
        assert not r.collision
        cells.add(
            (
                math.floor(r.pose[0] - sim.scene.origin[0]),
                math.floor(r.pose[1] - sim.scene.origin[1]),
            )
        )
    assert math.isclose(sim.pose[0], x0 + 12 * FORWARD_M, abs_tol=1e-6)
    assert sim.metrics.area_explored_m2 == len(cells) >= 6
    assert math.isclose(sim.metrics.path_length_m, 12 * FORWARD_M, abs_tol=1e-6)


def test_episode_ends_at_400_steps_or_all_found():
    """The episode is done after 400 steps, or as soon as every target is found."""
    sim = OfficeSim(SimConfig(max_steps=400))
    sim.reset("office-1", 2)
    results = [sim.step(Action.TURN_LEFT) for _ in range(400)]
    assert not any(r.done for r in results[:-1]) and results[-1].done
    with pytest.raises(RuntimeError):
        sim.step(Action.TURN_LEFT)
    sim.reset("office-1", 2)
    x, y, _ = sim.pose
    sim.place_targets(np.tile([x + 0.5, y], (30, 1)))
    r = sim.step(Action.TURN_LEFT)
    assert r.done and len(r.found_target_ids) == 30 and math.isclose(r.reward, 30 - 0.01)
    assert r.metrics.targets_found_pct == 100.0


def test_bad_action_and_config():
    """Unknown actions and sensors are refused with a clear message."""
    sim = OfficeSim()
    sim.reset("office-1", 0)
    with pytest.raises(ValueError, match="action"):
        sim.step(3)
    with pytest.raises(ValueError, match="sensors"):
        SimConfig(sensors=("lidar",))


def test_generator_version_is_validated_and_used():
    """SimConfig refuses an unknown generator version in one line; a sim reads every scene
    name under its own version and says which in the episode; its targets are drawn from
    `target_floor_cells`."""
    from dsgnav.config import ConfigError, from_dict
    from sim_node.layout import GENERATOR_VERSION
    from sim_node.sim import target_floor_cells

    with pytest.raises(ValueError, match="generator version 9 is unknown") as e:
        SimConfig(generator=9)
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="generator version 0"):
        from_dict(SimConfig, {"generator": 0})
    assert SimConfig().generator == GENERATOR_VERSION == 2
    v1, v2 = OfficeSim(SimConfig(generator=1)), OfficeSim()
    e1, e2 = v1.reset("office-5", 0), v2.reset("office-5", 0)
    assert (e1.generator, v1.scene.generator, e2.generator, v2.scene.generator) == (1, 1, 2, 2)
    assert [r.x1 for r in v1.scene.rooms] != [r.x1 for r in v2.scene.rooms]
    cells = target_floor_cells(v1.scene, v1.config.robot_radius_m)
    w = v1.scene.room_map.shape[1]
    rc = v1.scene.world_to_cell(e1.target_positions[:, :2])
    assert np.isin(rc[:, 0] * w + rc[:, 1], cells).all()
