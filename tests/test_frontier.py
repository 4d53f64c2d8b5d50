"""The frontier planner: its map, its plans, that it reads nothing unobserved, both drivers."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dsg_node.observation import ObservationConfig
from dsgnav_lab import env as env_module
from dsgnav_lab.env import EnvConfig, ObjectSearchEnv
from dsgnav_lab.evaluate import episode_seed, run_episodes
from dsgnav_lab.scenes import observation_inputs
from policy_node.frames import SensedGraph
from policy_node.frontier import FrontierPolicy, stamp_crop
from policy_node.policies import policy_rng
from policy_node.spec import resolve_policy
from sim_node.sim import SimConfig

BIN = Path(sys.executable).parent
STEPS = 150


def _env(steps: int = STEPS) -> ObjectSearchEnv:
    frontier = resolve_policy("frontier")
    return ObjectSearchEnv(
        EnvConfig(
            scenes=("office-2",),
            sim=SimConfig(sensors=(), max_steps=steps),
            observation=frontier.observation,
            graph_sensors=frontier.graph_sensors,
        )
    )


def _episode(env: ObjectSearchEnv, seed: int, move_targets: bool = False):
    """(actions, ids of every node observed, final info) of one frontier episode."""
    obs, _ = env.reset(seed=seed, options={"scene": "office-2"})
    if move_targets:  # the ground truth the planner must not read: every target elsewhere
        env.sim._targets[:] = env.sim._targets[::-1] + np.array([0.7, -0.4])
    policy, rng, collided = FrontierPolicy(), policy_rng(seed), False
    policy.reset(seed)
    actions, seen = [], set()
    while True:
        assert isinstance(obs, SensedGraph)
        seen |= {int(i) for i in obs.graph.node_ids[obs.graph.num_action_nodes :]}
        a = policy.act(obs, rng, collided)
        actions.append(a)
        obs, _, term, trunc, info = env.step(a)
        collided = bool(info["collision"])
        if term or trunc:
            return actions, seen, info


def test_stamp_crop_puts_each_crop_cell_where_it_lies():
    """A crop of a linear ESDF field, taken at an arbitrary pose, lands in the map cells of
    the same field (bilinear resampling of a linear function is exact)."""
    field = lambda x, y: 0.3 * x - 0.2 * y + 1.0  # noqa: E731
    x, y, yaw, res, n = 1.3, -0.7, 0.6, 0.1, 64
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    fwd, left = (0.5 * n - 0.5 - i) * res, (0.5 * n - 0.5 - j) * res
    wx = x + fwd * math.cos(yaw) - left * math.sin(yaw)
    wy = y + fwd * math.sin(yaw) + left * math.cos(yaw)
    crop = field(wx, wy).astype(np.float32)
    esdf = np.full((200, 200), -1.0, np.float32)
    known = np.zeros((200, 200), np.bool_)
    stamp_crop(esdf, known, -10.0, -10.0, res, crop, res, x, y, yaw)
    r, c = np.nonzero(known)
    cx, cy = -10.0 + (c + 0.5) * res, -10.0 + (r + 0.5) * res
    assert np.allclose(esdf[r, c], field(cx, cy), atol=1e-4)
    # the crop's footprint: a 6.3 m square (between its outer cell centres), rotated
    assert abs(known.sum() * res * res - (n - 1) ** 2 * res * res) < 1.5
    assert np.hypot(cx - x, cy - y).max() <= (n - 1) * res / math.sqrt(2) + res


def test_frontier_plans_stay_in_observed_free_space():
    """On an office it moves (and covers target floor) without a single collision: every
    forward move it plans lies in the known ESDF's free space."""
    env = _env()
    actions, _, info = _episode(env, episode_seed(0, 0))
    m = info["episode_metrics"]
    assert len(actions) == STEPS
    assert actions.count(0) > 30  # it goes places, not only turns
    assert m.collisions == 0
    assert m.target_floor_covered_m2 > 20.0


def test_frontier_reads_nothing_unobserved(monkeypatch):
    """The same decisions when everything the robot never observed is changed: the
    targets (all moved) and every scene-graph node it never saw (other classes, other
    clearances and boxes); a change to what it did see changes them (the test can fail)."""
    seed = episode_seed(0, 1)
    base, seen, _ = _episode(_env(), seed)
    graph, free = observation_inputs("office-2", 2)

    def changed(rows: np.ndarray):
        g = replace(graph, cache={})
        g.semantic = graph.semantic.copy()
        g.clearance = graph.clearance.copy()
        g.bbox = graph.bbox.copy()
        has_class = g.semantic >= 1
        g.semantic[rows & has_class] = 1 + (g.semantic[rows & has_class] % 5)
        g.clearance[rows] = g.clearance[rows] * 0.5
        g.bbox[rows] = g.bbox[rows] * 2.0
        return g

    unseen = ~np.isin(graph.ids.astype(np.int64), np.array(sorted(seen), np.int64))
    assert 0 < unseen.sum() < unseen.size  # some of the office was never observed
    monkeypatch.setattr(env_module, "observation_inputs", lambda *a: (changed(unseen), free))
    other, _, _ = _episode(_env(), seed, move_targets=True)
    assert other == base
    monkeypatch.setattr(env_module, "observation_inputs", lambda *a: (changed(~unseen), free))
    control, _, _ = _episode(_env(), seed)
    assert control != base


def test_a_run_with_a_real_dsg_source_is_refused_in_one_line():
    out = subprocess.run(
        [str(BIN / "dsgnav"), "run", "--policy", "frontier", "--dsg-source", "hydra"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode != 0
    assert "esdf_crop" in out.stderr and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_frontier_is_labelled_classical_not_privileged():
    spec = resolve_policy("frontier")
    assert not spec.privileged and spec.observation == ObservationConfig(prune=False)
    assert spec.graph_sensors == ("esdf_crop",) and spec.sensors == ("esdf_crop",)
    from policy_node.spec import policy_tag

    assert policy_tag("frontier") == "classical, non-privileged"
    assert policy_tag("sweeper") == "privileged" and policy_tag("explorer") == ""


@pytest.mark.ros
def test_frontier_on_the_node_graph_equals_in_process():
    """policy_node on the graph observation + esdf_crop + odom, matched by stamp: the
    same episodes (actions and metrics) as in-process."""
    from dsgnav_lab.node_graph import RunSpec, run_node_graph

    policy = resolve_policy("frontier")
    spec = RunSpec(
        policy=policy,
        scene="office-2",
        episodes=2,
        seed=7,
        observation=policy.observation,
        extra_params={"sim_node": {"max_steps": 120}},
    )
    ros = run_node_graph(spec)
    env = EnvConfig(
        scenes=("office-2",),
        sim=SimConfig(sensors=(), max_steps=120),
        observation=policy.observation,
        graph_sensors=policy.graph_sensors,
    )
    local = run_episodes(policy.make, "office-2", [episode_seed(7, i) for i in range(2)], env, 1)
    assert [r.actions for r in ros] == [r.actions for r in local]
    assert [r.metrics for r in ros] == [r.metrics for r in local]
    assert ros[0].actions.count(0) > 10
