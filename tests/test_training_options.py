"""Training options of issue 27 (item 3): the coverage reward, the asymmetric critic's
privileged inputs, and the critic's explained variance by room type."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from dsgnav.config import ConfigError, replace
from dsgnav_lab.env import EnvConfig, ObjectSearchEnv, ObjectSearchVectorEnv
from dsgnav_lab.ppo import PPOConfig, explained_variances, make_optimizer, ppo_update
from dsgnav_lab.privileged import (
    PRIVILEGED_INPUTS,
    PRIVILEGED_RADII_M,
    PRIVILEGED_SIZE,
    ROOM_DOORWAY,
    ROOM_TARGET,
    ROOM_TYPES,
    privileged_inputs,
    room_type,
)
from dsgnav_lab.rollout import RolloutBuffer, RolloutCollector
from dsgnav_lab.synthetic import synthetic_observations
from dsgnav_lab.train_config import TrainConfig, model_config
from policy_node.gcn import batch_graphs
from policy_node.model import GraphPolicy, ModelConfig
from policy_node.policies import load_checkpoint
from sim_node.sim import SimConfig, target_floor_cells

REPO = Path(__file__).resolve().parents[1]
SIM = SimConfig(sensors=(), max_steps=60)
# a fixed short episode: forward runs broken by turns, so it moves, collides and turns
ACTIONS = [0] * 6 + [1] * 3 + [0] * 8 + [2] * 5 + [0] * 10 + [1] * 2 + [0] * 6


# ---- coverage reward ------------------------------------------------------------------------


def test_coverage_reward_adds_c_per_newly_covered_square_metre() -> None:
    c = 0.05
    plain = ObjectSearchEnv(EnvConfig(scenes=("office-1",), sim=SIM))
    shaped = ObjectSearchEnv(EnvConfig(scenes=("office-1",), sim=SIM, coverage_reward=c))
    seed = next(s for s in range(100) if plain.reset(seed=s)[1]["room_type"] == ROOM_TARGET)
    plain.reset(seed=seed)  # an episode that starts in a target room: it covers floor soon
    shaped.reset(seed=seed)
    cell_m2 = plain.sim.scene.resolution**2
    before = plain.sim.metrics.target_floor_covered_m2
    gained = []
    for a in ACTIONS:
        _, r0, *_ = plain.step(a)
        _, r1, *_ = shaped.step(a)
        after = plain.sim.metrics.target_floor_covered_m2
        newly = after - before
        assert newly == pytest.approx(round(newly / cell_m2) * cell_m2)  # whole cells
        assert r1 - r0 == pytest.approx(c * newly, abs=1e-9)
        gained.append(newly)
        before = after
    assert sum(g > 0 for g in gained) >= 5 and 0.0 in gained  # turns in place cover nothing
    assert plain.sim.metrics == shaped.sim.metrics  # the simulator's measures ignore it
    assert EnvConfig().coverage_reward == 0.0
    with pytest.raises(ValueError, match="coverage_reward"):
        EnvConfig(coverage_reward=-1.0)


# ---- room types and privileged inputs --------------------------------------------------------


def test_room_type_and_privileged_inputs_follow_the_ground_truth() -> None:
    env = ObjectSearchEnv(EnvConfig(scenes=("office-2",), sim=SIM))
    env.reset(seed=0)
    sim, scene = env.sim, env.sim.scene
    kinds = {r.index: r for r in scene.rooms}
    floor = np.zeros(scene.room_map.size, bool)
    floor[target_floor_cells(scene, sim.config.robot_radius_m)] = True
    floor = floor.reshape(scene.room_map.shape)
    centres = scene.cell_centers(np.argwhere(np.ones_like(floor)))
    seen, near = set(), []
    for seed, a in [(s, a) for s in range(4) for a in [None, *ACTIONS[:20]]]:
        if a is None:  # a few short episodes: starts in several room types
            _, info = env.reset(seed=seed)
            last_time = 2.0
        else:
            *_, info = env.step(a)
        room = int(scene.room_of(np.array(sim.pose[:2]))[0])
        want = (
            ROOM_DOORWAY
            if room < 0
            else ROOM_TARGET
            if kinds[room].is_target
            else ROOM_TYPES.index("hallway" if kinds[room].kind == "hallway" else "distractor")
        )
        assert info["room_type"] == room_type(sim) == want
        seen.add(want)
        p = privileged_inputs(sim)
        assert p.shape == (PRIVILEGED_SIZE,) and p.dtype == np.float32
        assert ((p >= 0) & (p <= 1)).all()
        d = dict(zip(PRIVILEGED_INPUTS, p.tolist(), strict=True))
        # brute force over the whole grid: uncovered target floor in each disc
        dist2 = ((centres - np.array(sim.pose[:2])) ** 2).sum(1).reshape(floor.shape)
        uncovered = floor & ~sim.covered
        for r, key in zip(PRIVILEGED_RADII_M, PRIVILEGED_INPUTS[:2], strict=True):
            m2 = (uncovered & (dist2 <= r * r)).sum() * scene.resolution**2
            assert d[key] == pytest.approx(m2 / (math.pi * r * r), abs=1e-6)
        within_collect = uncovered & (dist2 <= sim.config.collect_radius_m**2)
        assert not within_collect.any()  # why the discs start beyond 2 m
        m = sim.metrics
        assert d["floor_uncovered"] == pytest.approx(
            1 - m.target_floor_covered_m2 / m.target_floor_m2, abs=1e-6
        )
        assert d["targets_left"] == pytest.approx(1 - m.targets_found / m.num_targets)
        assert d["time_left"] == pytest.approx(1 - m.steps / SIM.max_steps)
        assert d["time_left"] < last_time
        last_time = d["time_left"]
        assert d["in_target_room"] == float(want == ROOM_TARGET)
        near.append(d["uncovered_floor_3m"])
    assert ROOM_TARGET in seen and len(seen) >= 2 and max(near) > 0.05


def test_the_vector_env_reports_privileged_inputs_only_when_asked() -> None:
    cfg = EnvConfig(scenes=("office-1",), sim=replace(SIM, max_steps=5))
    quiet = ObjectSearchVectorEnv(2, cfg)
    _, infos = quiet.reset(seed=0)
    assert "privileged" not in infos and infos["room_type"].shape == (2,)
    loud = ObjectSearchVectorEnv(2, cfg, privileged=True)
    _, infos = loud.reset(seed=0)
    assert infos["privileged"].shape == (2, PRIVILEGED_SIZE)
    np.testing.assert_array_equal(infos["privileged"][:, PRIVILEGED_INPUTS.index("time_left")], 1)
    for _ in range(5):
        _, _, term, trunc, infos = loud.step(np.zeros(2, np.int64))
        _, _, _, _, plain = quiet.step(np.zeros(2, np.int64))
        np.testing.assert_array_equal(infos["room_type"], plain["room_type"])
    assert (trunc | term).all()  # the step limit: the final rows hold the last state
    time_left = PRIVILEGED_INPUTS.index("time_left")
    np.testing.assert_array_equal(infos["final_privileged"][:, time_left], 0)
    np.testing.assert_array_equal(infos["privileged"][:, time_left], 1)  # the next episodes


# ---- the asymmetric critic -------------------------------------------------------------------


def test_a_default_graph_policy_has_exactly_the_committed_parameters() -> None:
    """Old checkpoints load: a default config builds the same tensors (names, shapes) as
    the committed policy's, whose config (without `critic_privileged`) reads as 0."""
    ck = load_checkpoint(REPO / "models" / "dsgnav_gcn_r1" / "policy.pt")
    assert "critic_privileged" not in ck.raw["model_config"]
    assert ck.model.config.critic_privileged == 0
    fresh = GraphPolicy(ck.model.config).state_dict()
    saved = ck.raw["model_state"]
    assert list(fresh) == list(saved)
    assert {k: tuple(v.shape) for k, v in fresh.items()} == {
        k: tuple(v.shape) for k, v in saved.items()
    }
    plain = GraphPolicy().state_dict()
    assert tuple(plain["critic.weight"].shape) == (1, 512) and len(plain) == 14
    wide = GraphPolicy(ModelConfig(critic_privileged=PRIVILEGED_SIZE)).state_dict()
    assert list(wide) == list(plain)  # the same tensors, the critic's wider
    assert tuple(wide["critic.weight"].shape) == (1, 512 + PRIVILEGED_SIZE)
    assert all(wide[k].shape == plain[k].shape for k in plain if k != "critic.weight")


def test_scrambled_privileged_inputs_move_the_value_only() -> None:
    torch.manual_seed(0)
    model = GraphPolicy(ModelConfig(critic_privileged=PRIVILEGED_SIZE)).eval()
    batch = batch_graphs(synthetic_observations(6, seed=2), readout_layers=3)
    rng = np.random.default_rng(0)
    a = torch.from_numpy(rng.uniform(0, 1, (6, PRIVILEGED_SIZE)).astype(np.float32))
    b = torch.from_numpy(rng.permutation(a.numpy().ravel()).reshape(6, PRIVILEGED_SIZE))
    actions = torch.tensor([0, 1, 2, 0, 1, 2])
    with torch.no_grad():
        _, lp_a, ent_a, v_a = model.get_action_and_value(batch, actions, privileged=a)
        _, lp_b, ent_b, v_b = model.get_action_and_value(batch, actions, privileged=b)
        logits = model.logits(batch)
        zeros = model.get_value(batch)
    assert torch.equal(lp_a, lp_b) and torch.equal(ent_a, ent_b)
    assert torch.equal(logits, model.logits(batch))
    assert (v_a - v_b).abs().max() > 1e-3
    torch.testing.assert_close(zeros, model.get_value(batch, torch.zeros(6, PRIVILEGED_SIZE)))
    with pytest.raises(ValueError, match="privileged"):
        model.get_value(batch, torch.zeros(6, PRIVILEGED_SIZE + 1))


def test_ppo_update_trains_an_asymmetric_critic_on_its_privileged_inputs() -> None:
    cfg = PPOConfig(num_envs=2, batch_size=2 * 24, minibatch_size=16, update_epochs=2, seed=1)
    env_cfg = EnvConfig(scenes=("office-1", "office-3"), sim=replace(SIM, max_steps=16))
    torch.manual_seed(3)
    model = GraphPolicy(ModelConfig(critic_privileged=PRIVILEGED_SIZE))
    envs = ObjectSearchVectorEnv(2, env_cfg)
    collector = RolloutCollector(envs, model, model.collate, cfg)
    assert envs.privileged  # the collector asked for them
    buffer = RolloutBuffer(cfg.rollout_steps, cfg.num_envs)
    collector.collect(buffer)
    assert buffer.privileged is not None and buffer.privileged.shape == (24, 2, PRIVILEGED_SIZE)
    assert np.ptp(buffer.privileged[..., PRIVILEGED_INPUTS.index("time_left")]) > 0.5
    before = {k: v.clone() for k, v in model.state_dict().items()}
    stats = ppo_update(
        model, make_optimizer(model, 1e-3), buffer, cfg, model.collate, np.random.default_rng(0)
    )
    assert all(np.isfinite(v) for k, v in stats.items() if "explained_variance" not in k)
    after = model.state_dict()
    moved = (after["critic.weight"] - before["critic.weight"])[0, -PRIVILEGED_SIZE:]
    assert moved.abs().max() > 0  # the privileged columns learn
    assert not torch.equal(after["actor.weight"], before["actor.weight"])


def test_an_asymmetric_critic_needs_the_environments_vector() -> None:
    cfg = TrainConfig(model=ModelConfig(critic_privileged=3))
    with pytest.raises(ConfigError, match="critic_privileged must be 0 or 6"):
        model_config(cfg)
    model_config(TrainConfig(model=ModelConfig(critic_privileged=PRIVILEGED_SIZE)))

    class PlainEnv:  # a vector env that computes no privileged inputs
        num_envs = 1

        def reset(self, seed=None):
            return synthetic_observations(1, seed=0), {}

    model = GraphPolicy(ModelConfig(critic_privileged=PRIVILEGED_SIZE))
    ppo = PPOConfig(num_envs=1, batch_size=4, minibatch_size=4)
    with pytest.raises(ValueError, match="do not report"):
        RolloutCollector(PlainEnv(), model, model.collate, ppo)
    PlainEnv.privileged = False
    with pytest.raises(ValueError, match="report none"):
        RolloutCollector(PlainEnv(), model, model.collate, ppo)


# ---- explained variance by room type ---------------------------------------------------------


def test_explained_variance_is_computed_per_room_type() -> None:
    buf = RolloutBuffer(4, 3)
    rng = np.random.default_rng(0)
    buf.returns = rng.normal(0, 1, (4, 3)).astype(np.float32)
    buf.values = (buf.returns + rng.normal(0, 0.3, (4, 3))).astype(np.float32)
    buf.room_types = np.array([[0, 1, 2]] * 3 + [[0, 0, 1]], np.int8)
    ev = explained_variances(buf)
    y, v = buf.returns.ravel(), buf.values.ravel()
    assert ev["losses/explained_variance"] == pytest.approx(1 - np.var(y - v) / np.var(y))
    for k, name in enumerate(ROOM_TYPES):
        sel = buf.room_types.ravel() == k
        got = ev[f"losses/explained_variance_{name}"]
        if sel.sum() < 2:
            assert math.isnan(got), name  # no doorway step here
        else:
            assert got == pytest.approx(1 - np.var(y[sel] - v[sel]) / np.var(y[sel]), rel=1e-5)
    buf.room_types = None  # an environment that reports no rooms: the total only
    assert list(explained_variances(buf)) == ["losses/explained_variance"]


def test_the_collector_records_the_room_type_of_each_step() -> None:
    cfg = PPOConfig(num_envs=2, batch_size=2 * 12, minibatch_size=8, seed=2)
    env_cfg = EnvConfig(scenes=("office-2",), sim=replace(SIM, max_steps=7))
    torch.manual_seed(1)
    model = GraphPolicy()
    envs = ObjectSearchVectorEnv(2, env_cfg)
    collector = RolloutCollector(envs, model, model.collate, cfg)
    rooms = []
    buffer = RolloutBuffer(cfg.rollout_steps, cfg.num_envs)
    step = envs.step

    def spy(actions):  # the room type of each env before its step (its obs'), as the env says
        rooms.append([room_type(e.sim) for e in envs.envs])
        return step(actions)

    envs.step = spy
    collector.collect(buffer)
    assert buffer.room_types is not None and buffer.privileged is None
    np.testing.assert_array_equal(buffer.room_types, np.array(rooms, np.int8))
