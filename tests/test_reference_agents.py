"""The privileged reference agents `oracle` and `sweeper` (dsgnav_lab.reference).

They bound the task and calibrate the office generator, so what they promise is tested:
plans replay exactly through the simulator, the oracle collects everything given time,
the sweeper's incremental gain bookkeeping equals a recomputation, the sweeper covers at
least as much target-room floor as the explorer, and no robot-facing driver runs them.
"""

from __future__ import annotations

import numpy as np
import pytest

from dsgnav_lab.agents import build_policy
from dsgnav_lab.env import EnvConfig
from dsgnav_lab.evaluate import run_episodes
from dsgnav_lab.reference import AGENTS, disc_gain, make_reference
from policy_node.policies import policy_rng
from policy_node.spec import PRIVILEGED, PolicySpecError, resolve_policy
from sim_node.sim import OfficeSim, SimConfig


def _episode(sim: OfficeSim, agent, scene: str, seed: int) -> list[int]:
    sim.reset(scene, seed)
    agent.reset(seed)
    agent.attach(sim)
    rng, actions = policy_rng(seed), []
    while not sim.done:
        actions.append(agent.act(None, rng, False))
        sim.step(actions[-1])
    return actions


def test_oracle_collects_every_target_of_a_small_scene_given_enough_steps():
    sim = OfficeSim(SimConfig(sensors=(), max_steps=5000, num_targets=12))
    oracle = make_reference("oracle")
    _episode(sim, oracle, "office-1", 3)
    m = sim.metrics
    assert m.targets_found == m.num_targets == 12
    assert m.collisions == 0  # plans use collision-free moves only, and replay exactly
    assert m.steps < 5000


def test_oracle_beats_the_sweeper_which_beats_random_on_the_same_seeds():
    sim = OfficeSim(SimConfig(sensors=(), generator=1))
    found = {}
    for name in ("oracle", "sweeper"):
        agent = make_reference(name)
        found[name] = [None] * 3
        for s in range(3):
            _episode(sim, agent, "office-5", s)
            found[name][s] = sim.metrics.targets_found
    rand = resolve_policy("random").make()
    found["random"] = []
    for s in range(3):
        sim.reset("office-5", s)
        rng = policy_rng(s)
        while not sim.done:
            sim.step(rand.act(None, rng))
        found["random"].append(sim.metrics.targets_found)
    assert sum(found["oracle"]) > sum(found["sweeper"]) > sum(found["random"])


def test_sweeper_gain_bookkeeping_equals_a_recomputation():
    sim = OfficeSim(SimConfig(sensors=(), max_steps=120))
    sweeper = make_reference("sweeper")
    _episode(sim, sweeper, "office-2", 1)
    s = sim.scene
    assert sweeper._covered.any()
    expect = disc_gain(sweeper._target & ~sweeper._covered, s.resolution, 2.0)
    np.testing.assert_array_equal(sweeper._gain, expect)
    # the sweeper's own coverage (cell of the pose) and the simulator's diagnostic
    # (exact pose) differ by at most a rim of cells
    own = sweeper._covered.sum() * s.resolution**2
    assert abs(own - sim.metrics.target_floor_covered_m2) < 0.1 * own


def test_sweeper_covers_at_least_as_much_target_floor_as_the_explorer():
    cfg = EnvConfig(scenes=("office-5",), sim=SimConfig(sensors=(), generator=1))
    seeds = [0, 1]
    cov = {}
    for name in ("sweeper", "explorer"):
        make, obs_cfg = build_policy(resolve_policy(name), False, {})
        recs = run_episodes(make, "office-5", seeds, EnvConfig(cfg.scenes, cfg.sim, obs_cfg))
        cov[name] = [r.metrics["target_floor_covered_pct"] for r in recs]
    for s, (a, b) in enumerate(zip(cov["sweeper"], cov["explorer"], strict=True)):
        assert a >= b, f"seed {seeds[s]}: sweeper {a:.1f}% < explorer {b:.1f}%"


def test_privileged_agents_are_refused_where_a_robot_would_run_them(capsys):
    from dsgnav_lab.cli import main

    assert tuple(AGENTS) == PRIVILEGED  # every privileged name has its agent, and no other
    for name in PRIVILEGED:
        spec = resolve_policy(name)
        assert spec.privileged and not spec.learned
        with pytest.raises(PolicySpecError, match="privileged"):
            spec.make()  # what policy_node builds its policy with
    assert main(["run", "--policy", "oracle"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "privileged" in err[0] and "dsgnav eval" in err[0]


def test_privileged_rows_are_labelled_in_the_eval_table(capsys):
    from dsgnav_lab.cli import main

    rc = main(["eval", "--policy", "oracle", "--scenes", "office-1", "--episodes", "1", "--quiet"])
    assert rc == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| oracle")]
    assert rows and all("(privileged)" in line for line in rows)
