"""The learner study's options (issue 12): scene ranges, scene repeats, the collision
penalty variant, unit feature scaling and the entropy schedule."""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest
import torch

from dsg_node.observation import F_CATEGORY, F_CLASS, F_POSITION
from dsgnav_lab.cli.options import CliError, parse_scenes
from dsgnav_lab.env import EnvConfig, ObjectSearchEnv, ObjectSearchVectorEnv
from dsgnav_lab.ppo import PPOConfig, entropy_coef_at
from dsgnav_lab.synthetic import synthetic_observations
from policy_node.gcn import batch_graphs
from policy_node.model import NODE_CATEGORIES, POSITION_SCALE_M, GraphPolicy, ModelConfig
from sim_node.scene import expand_scene_names, load_scene
from sim_node.sim import SCENES_KEPT, OfficeSim, SimConfig


def test_scene_ranges_are_spelled_out_in_order() -> None:
    assert expand_scene_names(["office-1", "gen-7..gen-9", "gen-3..3"]) == (
        "office-1",
        "gen-7",
        "gen-8",
        "gen-9",
        "gen-3",
    )
    assert len(expand_scene_names("gen-10000..gen-10999")) == 1000
    with pytest.raises(ValueError, match="A <= B"):
        expand_scene_names(["gen-9..gen-7"])
    assert parse_scenes("office-2, gen-1..gen-2") == ("office-2", "gen-1", "gen-2")
    with pytest.raises(CliError, match="--scenes"):
        parse_scenes("gen-5..gen-1")
    cfg = EnvConfig(scenes=("office-1", "gen-20..gen-22"))
    assert cfg.scene_names == ("office-1", "gen-20", "gen-21", "gen-22")
    assert cfg.scenes == ("office-1", "gen-20..gen-22")  # the config keeps what was written
    with pytest.raises(ValueError, match="unknown scene"):
        EnvConfig(scenes=("gen-1..office-3",))


def _scene_sequence(cfg: EnvConfig, episodes: int) -> list[tuple[str, int]]:
    """(scene, seed) of the first `episodes` episodes that vector env slot 0 plays, as its
    simulator started them (each start read after the reset or the autoreset)."""
    venv = ObjectSearchVectorEnv(1, cfg)
    _, infos = venv.reset(seed=5)
    out: list[tuple[str, int]] = []
    while True:
        start = venv.envs[0].sim.episode
        assert start is not None and start.seed == infos["episode_seed"][0]
        out.append((start.scene, start.seed))
        if len(out) == episodes:
            return out
        term = trunc = np.zeros(1, bool)
        while not (term[0] or trunc[0]):  # turn in place until the step limit
            _, _, term, trunc, infos = venv.step(np.array([1]))


def test_scene_repeat_keeps_a_drawn_scene_for_k_episodes() -> None:
    sim = SimConfig(sensors=(), max_steps=5)
    scenes = ("office-1", "office-2", "office-3", "office-4")
    once = _scene_sequence(EnvConfig(scenes=scenes, sim=sim), 9)
    thrice = _scene_sequence(EnvConfig(scenes=scenes, sim=sim, scene_repeat=3), 9)
    runs = [thrice[i : i + 3] for i in range(0, 9, 3)]
    assert all(len({s for s, _ in r}) == 1 for r in runs)  # one scene per run of 3
    assert len({seed for _, seed in thrice}) == 9  # every episode a new seed
    assert len({s for s, _ in once}) > 1
    with pytest.raises(ValueError, match="scene_repeat"):
        EnvConfig(scene_repeat=0)


def test_collision_penalty_is_added_on_colliding_steps_only() -> None:
    sim = SimConfig(sensors=(), max_steps=80)
    plain = ObjectSearchEnv(EnvConfig(scenes=("office-1",), sim=sim))
    penal = ObjectSearchEnv(EnvConfig(scenes=("office-1",), sim=sim, collision_reward=-0.25))
    plain.reset(seed=3)
    penal.reset(seed=3)
    hits = 0
    for _ in range(80):  # forward into whatever lies ahead: some steps collide
        _, r0, *_, info0 = plain.step(0)
        _, r1, *_, info1 = penal.step(0)
        assert info0["collision"] == info1["collision"]
        assert r1 == pytest.approx(r0 - (0.25 if info0["collision"] else 0.0))
        hits += info0["collision"]
    assert hits > 0
    with pytest.raises(ValueError, match="penalty"):
        EnvConfig(collision_reward=0.1)


def test_unit_feature_scaling_scales_positions_and_one_hots_the_category() -> None:
    torch.manual_seed(0)
    model = GraphPolicy(ModelConfig(class_encoding="onehot", feature_scaling="unit"))
    x = torch.tensor([[2.0, -5.0, 0.5, 0.1, 0.2, 0.3, 3.0, -1.0, 1.0, 0.4]])
    enc = model.encode(x)
    assert enc.shape[1] == model.config.input_width == model.gcn[0].lin.in_features
    torch.testing.assert_close(enc[0, :3], x[0, F_POSITION] / POSITION_SCALE_M)
    cats = enc[0, -len(NODE_CATEGORIES) :]
    assert cats.tolist() == [1.0 if c == 3 else 0.0 for c in NODE_CATEGORIES]
    kept = [k for k in range(10) if k not in (F_CATEGORY, F_CLASS)]  # neither kept as a scalar
    torch.testing.assert_close(enc[0, 3 : len(kept)], x[0, kept[3:]])
    obs = synthetic_observations(4, seed=1)
    with torch.no_grad():
        planned = model.logits(batch_graphs(obs, readout_layers=3))
        plain = model.logits(batch_graphs(obs, readout_layers=None))
    torch.testing.assert_close(planned, plain, rtol=1e-4, atol=1e-6)
    with pytest.raises(ValueError, match="feature_scaling"):
        ModelConfig(feature_scaling="zscore")  # type: ignore[arg-type]


def test_entropy_schedule_is_linear_from_first_to_last_update() -> None:
    cfg = PPOConfig(total_steps=4096 * 5, ent_coef=0.03, ent_coef_final=0.003)
    coefs = [entropy_coef_at(cfg, u) for u in range(cfg.num_updates)]
    assert coefs[0] == pytest.approx(0.03) and coefs[-1] == pytest.approx(0.003)
    assert np.allclose(np.diff(coefs), (0.003 - 0.03) / 4)
    assert entropy_coef_at(PPOConfig(), 7) == PPOConfig().ent_coef
    with pytest.raises(ValueError, match="ent_coef"):
        PPOConfig(ent_coef_final=-0.1)


def test_a_simulator_keeps_only_its_latest_scenes() -> None:
    """A simulator cycling through a pool of offices holds on to its last SCENES_KEPT
    scenes only: once the process-wide scene cache lets go too, the older ones are freed
    (a pool of 1,000 offices must not pile up in each environment)."""
    sim = OfficeSim(SimConfig(sensors=(), max_steps=5))
    names = [f"gen-{k}" for k in range(SCENES_KEPT + 2)]
    held = []
    for n in names:
        sim.reset(n, 0)
        held.append(weakref.ref(sim.scene))
    load_scene.cache_clear()  # now only the simulator can keep a scene alive
    gc.collect()
    alive = [ref() is not None for ref in held]
    assert alive == [False] * 2 + [True] * SCENES_KEPT
    again, fresh = sim.reset(names[0], 0), OfficeSim(sim.config).reset(names[0], 0)
    assert (again.x, again.y, again.yaw) == (fresh.x, fresh.y, fresh.yaw)  # reloads alike
    np.testing.assert_array_equal(again.target_positions, fresh.target_positions)
