"""DAgger from the frontier planner: the expert labels the states the student visits."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dsg_node.observation import ObservationBuilder
from dsgnav.config import ConfigError, from_dict
from dsgnav_lab.dagger import Gathered, dagger_warm_start, gather_round, student_action
from dsgnav_lab.env import EnvConfig, ObjectSearchEnv
from dsgnav_lab.scenes import observation_inputs
from dsgnav_lab.train_config import TrainConfig, model_config
from policy_node.frames import SensedGraph
from policy_node.frontier import FrontierPolicy
from policy_node.model import GraphPolicy
from policy_node.policies import policy_rng
from sim_node.sim import SimConfig

STEPS = 60


def _env() -> ObjectSearchEnv:
    env = ObjectSearchEnv(
        EnvConfig(scenes=("office-2",), sim=SimConfig(sensors=(), max_steps=STEPS))
    )
    env.reset(seed=3)
    return env


def _replay(env: ObjectSearchEnv, model, seed: int, executed: list[int]):
    """Step the executed actions again: (the expert's label, the student's own sampled
    action) at each state, each from a fresh frontier planner and sampling RNG."""
    obs, _ = env.reset(seed=seed, options={"scene": "office-2"})
    graph, free = observation_inputs("office-2", env.config.sim.generator)
    builder = ObservationBuilder(FrontierPolicy.observation_config)
    builder.reset(graph, free, seed)
    expert, rng, collided = FrontierPolicy(), policy_rng(seed), False
    expert.reset(seed)
    labels, own = [], []
    for a in executed:
        x, y, yaw = env.sim.pose
        seen = SensedGraph(builder.observe(x, y, yaw), env.sim.render(("esdf_crop",)), (x, y, yaw))
        labels.append(int(expert.act(seen, rng, collided)))
        own.append(student_action(model, obs, rng))
        obs, _, _, _, info = env.step(a)
        collided = bool(info["collision"])
    return labels, own


@pytest.mark.parametrize("expert_fraction", [0.0, 1.0])
def test_the_expert_labels_the_visited_states(expert_fraction):
    """With the student driving (fraction 0) the episode goes where the student's own
    samples take it, and every label is what the frontier planner says on that state;
    with the expert driving (1) the executed actions are the labels."""
    torch.manual_seed(0)
    model = GraphPolicy(model_config(TrainConfig()))
    env = _env()
    out = Gathered()
    steps = gather_round(env, model, expert_fraction, 1, np.random.default_rng(5), out)
    assert steps == STEPS == len(out.cols["action"]) == len(out.executed)
    labels, own = _replay(_env(), model, out.episodes["seed"][0], out.executed)
    assert out.cols["action"] == labels
    if expert_fraction == 0.0:
        assert out.executed == own
        assert out.executed != labels  # an untrained student is not the expert
    else:
        assert out.executed == labels
    # the samples are the student's observations (pruned, as the GCN reads them)
    assert all(out.cols["pruned"]) and out.cols["hops"][0] == 3


def test_dagger_warm_start_fits_the_student_to_the_labels():
    cfg = from_dict(
        TrainConfig,
        {
            "env": {"scenes": ["office-2"], "sim": {"sensors": [], "max_steps": STEPS}},
            "dagger": {"rounds": 2, "episodes_per_round": 1},
            "bc": {"epochs": 10, "batch_size": 32, "learning_rate": 1.0e-3},
        },
    )
    torch.manual_seed(0)
    model = GraphPolicy(model_config(cfg))
    rows = dagger_warm_start(model, cfg)
    assert [r["round"] for r in rows] == [0, 1]
    assert [r["expert_fraction"] for r in rows] == [1.0, 0.5]
    assert [r["samples"] for r in rows] == [STEPS, 2 * STEPS]
    # fitted to the labels: far above what the untrained student agreed with
    assert rows[-1]["accuracy"] > rows[0]["agreement_before"] + 0.15


def test_dagger_config_is_range_checked():
    with pytest.raises(ConfigError, match="expert_decay"):
        from_dict(TrainConfig, {"dagger": {"expert_decay": 1.5}})
    with pytest.raises(ConfigError, match="rounds"):
        from_dict(TrainConfig, {"dagger": {"rounds": -1}})
