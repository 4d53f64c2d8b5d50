"""The visuomotor baselines' pieces (issue 13): observation packing, the image
environment, the AtariNet + GRU network and one recurrent PPO update on it."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
import torch

from dsgnav_lab.env import EnvConfig, ObjectSearchVectorEnv
from dsgnav_lab.ppo import PPOConfig, ppo_update
from dsgnav_lab.rollout import RolloutBuffer, RolloutCollector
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


def test_bfloat16_cnn_matches_float32_and_keeps_the_rest_float32() -> None:
    """`cnn_dtype: bfloat16` changes what the CNN computes in, not what it computes: its
    features and every weight's gradient point the same way as in float32."""
    torch.manual_seed(0)
    f32 = AtariNetGRUPolicy(VisuomotorConfig(inputs="rgbd_sem"))
    bf16 = AtariNetGRUPolicy(VisuomotorConfig(inputs="rgbd_sem", cnn_dtype="bfloat16"))
    bf16.load_state_dict(f32.state_dict())
    rng = np.random.default_rng(0)
    obs = [
        {
            "image": rng.integers(0, 256, (5, 120, 160), dtype=np.uint8),
            "pose": rng.normal(size=3).astype(np.float32),
        }
        for _ in range(4)
    ]
    x = collate_visual(obs)
    grads = []
    for model in (f32, bf16):
        _, logp, _, value, state = model.get_action_and_value(x, torch.tensor([0, 1, 2, 0]))
        assert value.dtype == state.dtype == logp.dtype == torch.float32
        (logp.sum() + value.sum()).backward()
        grads.append(torch.cat([p.grad.flatten() for p in model.parameters()]))
        assert all(p.dtype == torch.float32 for p in model.parameters())
    a, b = f32.features(x), bf16.features(x)
    assert torch.nn.functional.cosine_similarity(a.flatten(), b.flatten(), dim=0) > 0.999
    assert not torch.equal(a, b)  # it did compute in bfloat16
    assert torch.nn.functional.cosine_similarity(grads[0], grads[1], dim=0) > 0.99
    with pytest.raises(ValueError, match="cnn_dtype"):
        VisuomotorConfig(cnn_dtype="float16")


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
    # every loss is finite (an explained variance per room type is NaN where a batch of
    # 32 steps holds fewer than two steps of that room type)
    losses = {k: v for k, v in stats.items() if "explained_variance_" not in k}
    assert np.isfinite(list(losses.values())).all(), losses
    assert any(not torch.equal(a, b) for a, b in zip(before, agent.parameters(), strict=True))


# ---- checkpoints, the image policy, the node's frame matching, image messages -------------


def test_image_checkpoint_round_trip_in_float16_and_the_policy_keeps_its_state(tmp_path) -> None:
    from dsg_node.observation import ObservationConfig
    from policy_node.policies import ImagePolicy, load_checkpoint, save_checkpoint
    from policy_node.spec import PolicyKind, resolve_policy

    torch.manual_seed(0)
    model = AtariNetGRUPolicy(VisuomotorConfig(inputs="esdf"))
    save_checkpoint(tmp_path / "f32.pt", model, ObservationConfig())
    save_checkpoint(tmp_path / "f16.pt", model, ObservationConfig(), half=True)
    f32, f16 = (tmp_path / "f32.pt").stat().st_size, (tmp_path / "f16.pt").stat().st_size
    assert f16 < 0.55 * f32
    with zipfile.ZipFile(tmp_path / "f16.pt") as z:  # deflated too (torch stores entries)
        assert {e.compress_type for e in z.infolist()} == {zipfile.ZIP_DEFLATED}
    ck = load_checkpoint(tmp_path / "f16.pt")
    assert ck.raw["model_kind"] == "visuomotor" and ck.model.config.inputs == "esdf"
    for (name, a), b in zip(
        model.state_dict().items(), ck.model.state_dict().values(), strict=True
    ):
        assert b.dtype == a.dtype, name  # loads as float32
        torch.testing.assert_close(b, a.half().to(a.dtype), rtol=0, atol=0)
    spec = resolve_policy(str(tmp_path / "f16.pt"))
    assert spec.kind is PolicyKind.IMAGE and spec.visual == "esdf" and spec.observation is None
    policy = spec.make()
    assert isinstance(policy, ImagePolicy) and policy.visual == "esdf"
    sim = OfficeSim(SimConfig(generator=2))
    sim.reset("office-1", 0)
    obs = pack_observation("esdf", sim.render(("esdf_crop",)), sim.pose)
    rng = np.random.default_rng(0)
    policy.reset(0)
    policy.act(obs, rng)
    after_one = policy.state.clone()
    policy.act(obs, rng)
    assert not torch.equal(policy.state, after_one)  # the GRU state moves with the episode
    policy.reset(1)
    assert not policy.state.any()


def test_image_evaluation_decides_for_its_environments_in_one_forward_pass(tmp_path) -> None:
    """`dsgnav eval --num-envs 3` of an image policy: one GRU state per episode slot, one
    forward pass per step for all of them, the same episodes as --num-envs 1."""
    from dsg_node.observation import ObservationConfig
    from dsgnav_lab.evaluate import episode_seed, run_episodes
    from policy_node.policies import ImagePolicy, save_checkpoint
    from policy_node.spec import resolve_policy

    torch.manual_seed(0)
    model = AtariNetGRUPolicy(VisuomotorConfig(inputs="esdf", cnn_dtype="bfloat16"))
    save_checkpoint(tmp_path / "esdf.pt", model, ObservationConfig(), half=True)
    env = EnvConfig(scenes=("office-1",), visual="esdf", sim=SimConfig(sensors=(), max_steps=30))
    seeds = [episode_seed(3, i) for i in range(3)]
    forwards = []

    def make() -> ImagePolicy:
        policy = resolve_policy(str(tmp_path / "esdf.pt")).make()
        memory = policy.model.memory
        policy.model.memory = lambda x, *a: forwards.append(len(x)) or memory(x, *a)
        return policy

    one = run_episodes(make, "office-1", seeds, env, num_envs=1)
    assert forwards == [1] * sum(len(r.actions) for r in one)
    forwards.clear()
    many = run_episodes(make, "office-1", seeds, env, num_envs=3)
    assert forwards[0] == 3 and len(forwards) == max(len(r.actions) for r in many)
    assert [r.actions for r in one] == [r.actions for r in many]
    assert [r.metrics for r in one] == [r.metrics for r in many]

    # each slot keeps its own state: a group of two equals each alone
    a = resolve_policy(str(tmp_path / "esdf.pt")).make()
    b, solo_a, solo_b = a.sibling(), a.sibling(), a.sibling()
    sim = OfficeSim(SimConfig(generator=2))
    obs = []
    for seed in (0, 1):
        sim.reset("office-1", seed)
        obs.append(pack_observation("esdf", sim.render(("esdf_crop",)), sim.pose))
    for _ in range(3):
        ImagePolicy.act_group([a, b], obs, [np.random.default_rng(0)] * 2)
        solo_a.act(obs[0], np.random.default_rng(0))
        solo_b.act(obs[1], np.random.default_rng(0))
    torch.testing.assert_close(a.state, solo_a.state, atol=1e-3, rtol=0)
    torch.testing.assert_close(b.state, solo_b.state, atol=1e-3, rtol=0)
    assert not torch.allclose(a.state, b.state)
    with pytest.raises(ValueError, match="share one network"):
        ImagePolicy.act_group(
            [a, resolve_policy(str(tmp_path / "esdf.pt")).make()], obs, [None, None]
        )


def test_a_gcn_checkpoint_cannot_warm_start_an_image_run(tmp_path) -> None:
    from dsg_node.observation import ObservationConfig
    from dsgnav.config import ConfigError, replace
    from dsgnav_lab.train import run_training
    from dsgnav_lab.train_config import TrainConfig
    from policy_node.model import GraphPolicy, ModelConfig
    from policy_node.policies import save_checkpoint

    save_checkpoint(tmp_path / "gcn.pt", GraphPolicy(ModelConfig()), ObservationConfig())
    cfg = TrainConfig()
    cfg = replace(cfg, env=replace(cfg.env, visual="esdf"))
    with pytest.raises(ConfigError, match="seq_len"):
        run_training(cfg, tmp_path / "a", quiet=True)
    cfg = replace(cfg, ppo=replace(cfg.ppo, seq_len=16, total_steps=4096))
    with pytest.raises(ConfigError, match="holds a gcn policy"):
        run_training(cfg, tmp_path / "b", init_checkpoint=tmp_path / "gcn.pt", quiet=True)


def test_frame_sync_answers_each_step_once_in_order_when_all_its_frames_are_here() -> None:
    from policy_node.frames import FrameSync

    sync = FrameSync(("esdf_crop",))
    sync.add_status(100, 0, 0, False, False)
    sync.add_frame(100, "pose", (0.0, 0.0, 0.0))
    assert sync.drain() == []  # the crop is missing
    sync.add_status(200, 0, 1, True, False)  # step 1 before step 0's crop: waits in order
    sync.add_frame(200, "pose", (1.0, 0.0, 0.0))
    sync.add_frame(200, "esdf_crop", "c1")
    assert sync.drain() == []
    sync.add_frame(100, "esdf_crop", "c0")
    assert sync.drain(lambda ep: False) == []  # the episode's seed is not here yet
    steps = sync.drain()
    assert [(s.episode_id, s.step, s.collided, s.frames["esdf_crop"]) for s in steps] == [
        (0, 0, False, "c0"),
        (0, 1, True, "c1"),
    ]
    assert sync.drain() == [] and not sync.frames and not sync.statuses
    sync.add_status(300, 0, 2, False, True)  # the last step of an episode needs no answer
    sync.add_frame(300, "pose", (2.0, 0.0, 0.0))
    assert sync.drain() == [] and not sync.statuses and not sync.frames


def test_image_messages_decode_to_the_rendered_arrays() -> None:
    from dsgnav.ros_convert import image_array
    from sim_node.ros_convert import image_msg

    sim = OfficeSim(SimConfig(generator=2))
    sim.reset("office-3", 1)
    images = sim.render(("rgb", "depth", "semantic", "esdf_crop"))
    for sensor, image in images.items():
        back = image_array(image_msg(sensor, image, 0))
        assert back.dtype == image.dtype and back.shape == image.shape
        np.testing.assert_array_equal(back, image)
    msg = image_msg("semantic", images["semantic"], 0)
    msg.encoding = "bgr8"
    with pytest.raises(ValueError, match="bgr8"):
        image_array(msg)
