"""PPO end to end on graph observations: a contextual bandit read off the action nodes."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dsgnav_lab.ppo import PPOConfig, train
from dsgnav_lab.synthetic import prune_k_hop, synthetic_observation
from policy_node.model import GraphPolicy, ModelConfig


class ActionNodeBandit:
    """Vector env: the rewarded action is the action node whose traversal flag is set."""

    metadata = {"autoreset_mode": "SAME_STEP"}

    def __init__(self, num_envs: int, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.pool = []
        for _ in range(24):
            o = prune_k_hop(synthetic_observation(rng, num_nodes=int(rng.integers(40, 90))))
            target = int(rng.integers(3))
            o.features[:8, 8] = 0.0
            o.features[target, 8] = 1.0
            self.pool.append((o, target))
        self.rng = rng
        self.num_envs = num_envs

    def _draw(self) -> list:
        self.current = [self.pool[i] for i in self.rng.integers(len(self.pool), size=self.num_envs)]
        return [o for o, _ in self.current]

    def reset(self, seed=None):
        return self._draw(), {}

    def step(self, action):
        reward = np.array(
            [float(a == t) for a, (_, t) in zip(action, self.current, strict=True)], np.float32
        )
        done = np.ones(self.num_envs, bool)
        return self._draw(), reward, done, np.zeros(self.num_envs, bool), {}


@pytest.fixture
def one_torch_thread():
    """Tiny models run fastest single-threaded (and the 2 shared cores stay usable)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def test_ppo_learns_to_read_the_action_nodes(one_torch_thread) -> None:
    """PPO teaches the GNN policy to pick the action whose action node is flagged."""
    torch.manual_seed(0)
    model = GraphPolicy(ModelConfig(gcn_channels=16, mlp_hidden=(64,)))
    cfg = PPOConfig(
        total_steps=3072,
        num_envs=8,
        batch_size=128,
        minibatch_size=64,
        update_epochs=4,
        learning_rate=3e-3,
        ent_coef=0.0,
        vf_clip=None,
    )
    env = ActionNodeBandit(cfg.num_envs)
    history = []
    train(
        cfg,
        env,
        model,
        model.collate,
        on_update=lambda u, stats, eps: history.append(np.mean([e["return"] for e in eps])),
    )
    with torch.no_grad():
        greedy = model.logits(model.collate([o for o, _ in env.pool])).argmax(1).numpy()
    accuracy = float(np.mean(greedy == np.array([t for _, t in env.pool])))
    assert np.mean(history[:2]) < 0.6
    assert np.mean(history[-3:]) > 0.75 and accuracy >= 0.8  # chance: 1/3


def test_a_training_run_is_its_seed(tmp_path, one_torch_thread) -> None:
    """`dsgnav train` twice from one config: the same weights (the initial ones included:
    they were once drawn before the seed was set, so each run started elsewhere); another
    seed, other weights."""
    from dsgnav.config import replace
    from dsgnav_lab.train import run_training
    from dsgnav_lab.train_config import TrainConfig

    cfg = TrainConfig()
    cfg = replace(
        cfg,
        ppo=replace(cfg.ppo, total_steps=512, num_envs=2, batch_size=256, minibatch_size=128),
        torch_threads=1,
    )
    other = replace(cfg, ppo=replace(cfg.ppo, seed=1))
    weights = []
    for i, c in enumerate((cfg, cfg, other)):
        run_training(c, tmp_path / str(i), quiet=True)
        weights.append(
            torch.load(tmp_path / str(i) / "policy.pt", weights_only=True)["model_state"]
        )
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    assert not all(torch.equal(weights[0][k], weights[2][k]) for k in weights[0])
