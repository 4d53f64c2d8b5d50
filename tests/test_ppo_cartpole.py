"""End-to-end correctness of dsgnav_lab.ppo: a small MLP learns CartPole-v1."""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch import nn
from torch.distributions import Categorical

from dsgnav.config import replace
from dsgnav_lab.ppo import PPOConfig, train
from policy_node.model import layer_init

SOLVED = 475.0
MAX_STEPS = 100_000


class MLPAgent(nn.Module):
    """CleanRL's CartPole agent: separate 64-64 tanh actor and critic."""

    def __init__(self, obs_dim: int, num_actions: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(
            layer_init(nn.Linear(obs_dim, 64)),
            nn.Tanh(),
            layer_init(nn.Linear(64, 64)),
            nn.Tanh(),
            layer_init(nn.Linear(64, 1), std=1.0),
        )
        self.actor = nn.Sequential(
            layer_init(nn.Linear(obs_dim, 64)),
            nn.Tanh(),
            layer_init(nn.Linear(64, 64)),
            nn.Tanh(),
            layer_init(nn.Linear(64, num_actions), std=0.01),
        )

    def get_value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x)

    def get_action_and_value(self, x, action=None):
        dist = Categorical(logits=self.actor(x))
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action), dist.entropy(), self.critic(x)


def collate_vectors(obs: list[np.ndarray]) -> torch.Tensor:
    return torch.as_tensor(np.stack(obs), dtype=torch.float32)


def make_envs(n: int) -> gym.vector.SyncVectorEnv:
    return gym.vector.SyncVectorEnv(
        [lambda: gym.make("CartPole-v1") for _ in range(n)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )


def greedy_returns(agent: MLPAgent, episodes: int = 20, seed: int = 10_000) -> np.ndarray:
    """Returns of `episodes` greedy episodes, all run at once."""
    envs = gym.vector.SyncVectorEnv(
        [lambda: gym.make("CartPole-v1") for _ in range(episodes)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    obs, _ = envs.reset(seed=seed)
    returns, alive = np.zeros(episodes), np.ones(episodes, bool)
    with torch.inference_mode():
        while alive.any():
            action = agent.actor(collate_vectors(list(obs))).argmax(1).numpy()
            obs, reward, term, trunc, _ = envs.step(action)
            returns += reward * alive
            alive &= ~(term | trunc)
    envs.close()
    return returns


# Fast CartPole settings (small batches, many epochs, annealed step size).
CARTPOLE = PPOConfig(
    total_steps=MAX_STEPS,
    num_envs=8,
    batch_size=256,
    minibatch_size=64,
    update_epochs=10,
    learning_rate=2.5e-3,
    anneal_lr=True,
    gamma=0.98,
    gae_lambda=0.8,
    clip_coef=0.2,
    vf_clip=None,
    vf_coef=0.5,
    ent_coef=0.0,
    max_grad_norm=0.5,
)


@pytest.fixture
def one_torch_thread():
    """Tiny models run fastest single-threaded (and the 2 shared cores stay usable)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_ppo_solves_cartpole(seed: int, one_torch_thread) -> None:
    """PPO + MLP reaches a greedy mean return >= 475 on CartPole-v1 within 10^5 steps."""
    config = replace(CARTPOLE, seed=seed)
    envs = make_envs(config.num_envs)
    torch.manual_seed(seed)
    agent = MLPAgent(4, 2)
    best = {"mean": 0.0, "step": None}
    t0 = time.perf_counter()

    def check(update: int, stats: dict, finished: list) -> bool:
        # evaluate greedily every 10 updates once training returns look good
        if update % 10 or stats.get("charts/episodic_return", 0.0) < 200:
            return False
        mean = float(greedy_returns(agent).mean())
        if mean > best["mean"]:
            best.update(mean=mean, step=stats["charts/global_step"])
        return mean >= SOLVED

    train(config, envs, agent, collate_vectors, on_update=check)
    envs.close()
    print(
        f"seed {seed}: greedy mean {best['mean']:.1f} at step {best['step']}, "
        f"wall {time.perf_counter() - t0:.1f} s"
    )
    assert best["mean"] >= SOLVED
