"""Recurrent PPO (dsgnav_lab.ppo with a GRU agent): CartPole with its velocities masked,
which a feed-forward policy cannot balance, and the sequence minibatches' bookkeeping."""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch import nn
from torch.distributions import Categorical

from dsgnav.config import replace
from dsgnav_lab.ppo import PPOConfig, _minibatches, train
from dsgnav_lab.rollout import RolloutBuffer, RolloutCollector
from policy_node.atarinet import gru_unroll
from policy_node.model import layer_init

MASKED_STEPS = 200_000
GRU_GOAL, FF_CEILING = 150.0, 80.0


class MaskVelocity(gym.ObservationWrapper):
    """CartPole observing only cart position and pole angle (no velocities)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)

    def observation(self, obs: np.ndarray) -> np.ndarray:
        return obs[[0, 2]].astype(np.float32)


def masked_envs(n: int) -> gym.vector.SyncVectorEnv:
    return gym.vector.SyncVectorEnv(
        [lambda: MaskVelocity(gym.make("CartPole-v1")) for _ in range(n)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )


def collate(obs: list[np.ndarray]) -> torch.Tensor:
    return torch.as_tensor(np.stack(obs), dtype=torch.float32)


class GRUAgent(nn.Module):
    """Linear 64 + tanh, GRU 64, linear actor and critic: the recurrent agent API."""

    recurrent = True

    def __init__(self, obs_dim: int = 2, hidden: int = 64) -> None:
        super().__init__()
        self.encoder = nn.Sequential(layer_init(nn.Linear(obs_dim, hidden)), nn.Tanh())
        self.gru = nn.GRU(hidden, hidden)
        self.actor = layer_init(nn.Linear(hidden, 2), std=0.01)
        self.critic = layer_init(nn.Linear(hidden, 1), std=1.0)

    def initial_state(self, n: int) -> torch.Tensor:
        return torch.zeros(1, n, self.gru.hidden_size)

    def memory(self, x, state, episode_start):
        b = state.shape[1]
        feats = self.encoder(x).view(-1, b, self.gru.input_size)
        out, state = gru_unroll(self.gru, feats, state, episode_start.view(-1, b))
        return out.reshape(-1, self.gru.hidden_size), state

    def get_value(self, x, state, episode_start):
        return self.critic(self.memory(x, state, episode_start)[0])

    def get_action_and_value(self, x, action=None, state=None, episode_start=None):
        hidden, state = self.memory(x, state, episode_start)
        dist = Categorical(logits=self.actor(hidden))
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action), dist.entropy(), self.critic(hidden), state


class FFAgent(nn.Module):
    """The same encoder and heads without memory."""

    def __init__(self, obs_dim: int = 2, hidden: int = 64) -> None:
        super().__init__()
        self.body = nn.Sequential(
            layer_init(nn.Linear(obs_dim, hidden)),
            nn.Tanh(),
            layer_init(nn.Linear(hidden, hidden)),
            nn.Tanh(),
        )
        self.actor = layer_init(nn.Linear(hidden, 2), std=0.01)
        self.critic = layer_init(nn.Linear(hidden, 1), std=1.0)

    def get_value(self, x):
        return self.critic(self.body(x))

    def get_action_and_value(self, x, action=None):
        h = self.body(x)
        dist = Categorical(logits=self.actor(h))
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action), dist.entropy(), self.critic(h)


MASKED = PPOConfig(  # the CartPole settings of test_ppo_cartpole, in sequences of 16 steps
    total_steps=MASKED_STEPS,
    num_envs=8,
    batch_size=256,
    minibatch_size=64,
    update_epochs=10,
    learning_rate=1e-3,
    anneal_lr=True,
    gamma=0.98,
    gae_lambda=0.8,
    clip_coef=0.2,
    vf_clip=None,
    vf_coef=0.5,
    ent_coef=0.0,
    max_grad_norm=0.5,
    seq_len=16,
)


def train_masked(agent: nn.Module, seed: int, stop_at: float | None = None) -> tuple[float, int]:
    """(best mean return of 50 consecutive training episodes, steps when it was reached);
    training stops early once that mean reaches `stop_at`."""
    config = replace(MASKED, seed=seed)
    envs = masked_envs(config.num_envs)
    returns: list[float] = []
    best = (0.0, 0)

    def log(update: int, stats: dict, finished: list) -> bool:
        nonlocal best
        returns.extend(e["return"] for e in finished)
        if len(returns) >= 50:
            mean = float(np.mean(returns[-50:]))
            if mean > best[0]:
                best = (mean, int(stats["charts/global_step"]))
        return stop_at is not None and best[0] >= stop_at

    train(config, envs, agent, collate, on_update=log)
    envs.close()
    return best


@pytest.fixture
def one_torch_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _masked_run(job: tuple[str, int]) -> tuple[str, int, float, int, float]:
    """One training of `train_masked` in a worker process: (agent, seed, best mean return,
    step it was reached, seconds)."""
    kind, seed = job
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    t0 = time.perf_counter()
    if kind == "gru":
        best, step = train_masked(GRUAgent(), seed, stop_at=GRU_GOAL)
    else:
        best, step = train_masked(FFAgent(), seed)
    return kind, seed, best, step, time.perf_counter() - t0


@pytest.mark.slow
@pytest.mark.timeout(900)  # 5 min on a quiet machine; more under load
def test_gru_balances_masked_cartpole_where_feed_forward_cannot() -> None:
    """Within 2 x 10^5 steps the GRU policy's mean return (50 episodes) reaches 150 for
    seeds 0 and 1; the feed-forward one, same settings and budget, stays below 80. The
    four trainings run two at a time (one per core: about 4.5 min on a quiet machine)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    jobs = [("ff", 0), ("ff", 1), ("gru", 0), ("gru", 1)]  # the longest first
    with ProcessPoolExecutor(max_workers=2, mp_context=mp.get_context("fork")) as pool:
        results = list(pool.map(_masked_run, jobs))
    for kind, seed, best, step, secs in results:
        print(f"{kind} seed {seed}: best 50-episode mean {best:.1f} at {step} steps ({secs:.0f} s)")
    for kind, seed, best, _, _ in results:
        if kind == "gru":
            assert best >= GRU_GOAL, f"GRU seed {seed}: {best:.1f} < {GRU_GOAL}"
        else:
            assert best < FF_CEILING, f"feed-forward seed {seed}: {best:.1f} >= {FF_CEILING}"


def test_gru_unroll_equals_a_step_by_step_unroll_with_resets() -> None:
    torch.manual_seed(0)
    gru = nn.GRU(3, 5)
    feats, state = torch.randn(9, 4, 3), torch.randn(1, 4, 5)
    starts = torch.rand(9, 4) < 0.2
    starts[0, 1] = True
    out, last = gru_unroll(gru, feats, state, starts)
    h, ref = state, []
    for t in range(9):
        h = h * (~starts[t]).float().view(1, -1, 1)
        o, h = gru(feats[t : t + 1], h)
        ref.append(o)
    torch.testing.assert_close(out, torch.cat(ref))
    torch.testing.assert_close(last, h)


def test_sequence_minibatches_cover_each_step_once_in_time_order() -> None:
    buf = RolloutBuffer(8, 3)
    cfg = PPOConfig(num_envs=3, batch_size=24, minibatch_size=8, seq_len=4)
    seen = []
    for mb, (t0, env) in _minibatches(buf, cfg, np.random.default_rng(0), recurrent=True):
        steps = mb.reshape(4, -1)  # [L, B] time-major
        assert (steps[1:] - steps[:-1] == 3).all()  # consecutive steps of one environment
        assert (steps[0] == t0 * 3 + env).all()
        seen += mb.tolist()
    assert sorted(seen) == list(range(24))


def test_collector_stores_the_state_before_each_step_and_resets_it() -> None:
    torch.manual_seed(0)
    agent = GRUAgent()
    cfg = replace(MASKED, num_envs=2, batch_size=64, minibatch_size=32, seq_len=16)
    envs = masked_envs(2)
    collector = RolloutCollector(envs, agent, collate, cfg)
    buf = RolloutBuffer(cfg.rollout_steps, cfg.num_envs)
    collector.collect(buf)
    assert buf.states.shape == (32, 1, 2, 64)
    assert torch.count_nonzero(buf.states[0]) == 0  # the first episodes start from zeros
    # replaying the stored states reproduces the collection's log-probabilities
    x = collate([o for step in buf.obs for o in step])
    with torch.no_grad():
        _, logp, _, value, _ = agent.get_action_and_value(
            x,
            torch.from_numpy(buf.actions.reshape(-1)),
            state=buf.states[0],
            episode_start=torch.from_numpy(buf.episode_starts.reshape(-1)),
        )
    np.testing.assert_allclose(logp.numpy(), buf.logprobs.reshape(-1), atol=1e-5)
    np.testing.assert_allclose(value.reshape(-1).numpy(), buf.values.reshape(-1), atol=1e-5)
    envs.close()
