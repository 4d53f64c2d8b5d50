"""The visuomotor baselines' pieces (issue 13): observation packing, the image
environment, the AtariNet + GRU network and one recurrent PPO update on it."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dsgnav_lab.env import EnvConfig, ObjectSearchVectorEnv
from dsgnav_lab.ppo import PPOConfig, RolloutBuffer, RolloutCollector, ppo_update
from policy_node.atarinet import (
    DEPTH_MAX_M,
    AtariNetGRUPolicy,
    VisuomotorConfig,
    collate_visual,
    pack_observation,
)
from sim_node.sim import OfficeSim, SimConfig


def test_packing_keeps_channels_and_quantises_depth() -> None:
    sim = OfficeSim(SimConfig(generator=2))
    sim.reset("office-1", 0)
    images = sim.render(("rgb", "depth", "semantic", "esdf_crop"))
    pose = sim.pose
    rgb = pack_observation("rgb", images, pose)
    assert rgb["image"].shape == (3, 120, 160) and rgb["image"].dtype == np.uint8
    np.testing.assert_array_equal(rgb["image"].transpose(1, 2, 0), images["rgb"])
    sem = pack_observation("rgbd_sem", images, pose)["image"]
    assert sem.shape == (5, 120, 160)
    np.testing.assert_array_equal(sem[4], images["semantic"])
    depth = np.clip(np.nan_to_num(images["depth"], nan=DEPTH_MAX_M), 0, DEPTH_MAX_M)
    assert np.abs(sem[3] * DEPTH_MAX_M / 255 - depth).max() <= DEPTH_MAX_M / 255 / 2 + 1e-6
    esdf = pack_observation("esdf", images, pose)
    assert esdf["image"].shape == (1, 64, 64) and esdf["image"].dtype == np.float32
    np.testing.assert_allclose(esdf["pose"], pose, rtol=1e-6)
    with pytest.raises(ValueError, match="inputs"):
        pack_observation("lidar", images, pose)  # type: ignore[arg-type]


@pytest.mark.parametrize(("inputs", "shape"), [("rgb", (3, 120, 160)), ("esdf", (1, 64, 64))])
def test_image_env_renders_in_the_step(inputs: str, shape: tuple) -> None:
    env = ObjectSearchVectorEnv(2, EnvConfig(visual=inputs, sim=SimConfig(sensors=())))
    obs, _ = env.reset(seed=1)
    obs, *_ = env.step(np.zeros(2, np.int64))
    assert [o["image"].shape for o in obs] == [shape, shape]
    np.testing.assert_allclose(obs[0]["pose"], env.envs[0].sim.pose, rtol=1e-6)
    with pytest.raises(ValueError, match="visual"):
        EnvConfig(visual="thermal")


def test_network_shapes_and_parameters() -> None:
    model = AtariNetGRUPolicy(VisuomotorConfig(inputs="rgb"))
    # 64 x 15 x 20 after the CNN: the linear layer alone holds 19,200 x 512 + 512 weights
    assert model.linear[0].in_features == 64 * 15 * 20
    assert 10.4e6 < model.num_parameters() < 10.6e6
    esdf = AtariNetGRUPolicy(VisuomotorConfig(inputs="esdf"))
    x = collate_visual(
        [{"image": np.zeros((1, 64, 64), np.float32), "pose": np.zeros(3, np.float32)}] * 3
    )
    a, logp, ent, v, state = esdf.get_action_and_value(x)
    assert a.shape == logp.shape == ent.shape == (3,) and v.shape == (3, 1)
    assert state.shape == (1, 3, 256)


def test_one_recurrent_ppo_update_on_the_esdf_baseline() -> None:
    torch.manual_seed(0)
    cfg = PPOConfig(num_envs=2, batch_size=32, minibatch_size=16, update_epochs=1, seq_len=8)
    env = ObjectSearchVectorEnv(2, EnvConfig(visual="esdf", sim=SimConfig(sensors=())))
    agent = AtariNetGRUPolicy(VisuomotorConfig(inputs="esdf"))
    collector = RolloutCollector(env, agent, collate_visual, cfg)
    buf = RolloutBuffer(cfg.rollout_steps, cfg.num_envs)
    collector.collect(buf)
    before = [p.detach().clone() for p in agent.parameters()]
    opt = torch.optim.Adam(agent.parameters(), lr=1e-3)
    stats = ppo_update(agent, opt, buf, cfg, collate_visual, np.random.default_rng(0))
    assert np.isfinite(list(stats.values())).all()
    assert any(not torch.equal(a, b) for a, b in zip(before, agent.parameters(), strict=True))
