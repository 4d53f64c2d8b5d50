"""PPO pieces: GAE, buffer layout, episode masks, truncation bootstrap, configs, update."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dsgnav.config import ConfigError, from_dict, replace, to_dict
from dsgnav_lab.ppo import (
    PPOConfig,
    hyperparameter_table,
    learning_rate_at,
    make_optimizer,
    ppo_update,
)
from dsgnav_lab.rollout import RolloutBuffer, RolloutCollector, compute_gae
from dsgnav_lab.train_config import TrainConfig, train_config


def test_gae_matches_hand_computation() -> None:
    """GAE over 3 steps x 2 envs, with an episode start inside env 1, by hand."""
    g, lam = 0.5, 0.5
    rewards = np.array([[1.0, 0.0], [0.0, 1.0], [2.0, 0.0]], np.float32)
    values = np.array([[0.5, 1.0], [1.0, 0.0], [0.0, 2.0]], np.float32)
    starts = np.array([[True, True], [False, False], [False, True]])
    next_value = np.array([4.0, 8.0], np.float32)
    next_start = np.array([False, True])
    adv, ret = compute_gae(rewards, values, starts, next_value, next_start, g, lam)
    # env 0: no cut; deltas d2 = 2 + .5*4 - 0 = 4, d1 = 0 + .5*0 - 1 = -1, d0 = 1 + .5*1 - .5 = 1
    a2 = 4.0
    a1 = -1.0 + 0.25 * a2
    a0 = 1.0 + 0.25 * a1
    # env 1: step 2 starts an episode, and so does the step after the batch
    b2 = 0.0 - 2.0  # no bootstrap (next obs starts a new episode)
    b1 = 1.0 - 0.0  # successor starts a new episode: no bootstrap, no carry
    b0 = 0.0 + 0.5 * 0.0 - 1.0 + 0.25 * b1
    np.testing.assert_allclose(adv, [[a0, b0], [a1, b1], [a2, b2]], rtol=1e-6)
    np.testing.assert_allclose(ret, adv + values)


def test_buffer_flat_order_matches_reshape() -> None:
    """flat_obs()[k] belongs to actions.reshape(-1)[k] (time-major, t * N + e)."""
    buf = RolloutBuffer(num_steps=3, num_envs=2)
    for t in range(3):
        obs = [f"o{t}{e}" for e in range(2)]
        buf.add(
            t,
            obs,
            np.zeros(2, bool),
            np.array([10 * t, 10 * t + 1]),
            np.zeros(2),
            np.zeros(2),
            np.zeros(2),
        )
    flat = buf.flat_obs()
    acts = buf.actions.reshape(-1)
    assert [f"o{a // 10}{a % 10}" for a in acts] == flat
    with pytest.raises(IndexError):
        buf.add(
            5, ["x", "y"], np.zeros(2, bool), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2)
        )


class CountingEnv:
    """Vector env: obs = step count; reward 1; env 0 terminates at 3, env 1 truncates at 2."""

    metadata = {"autoreset_mode": "SAME_STEP"}

    def __init__(self) -> None:
        self.t = np.zeros(2, np.int64)

    def reset(self, seed=None):
        self.t[:] = 0
        return self.t.astype(np.float32)[:, None].copy(), {}

    def step(self, action):
        self.t += 1
        term = np.array([self.t[0] == 3, False])
        trunc = np.array([False, self.t[1] == 2])
        done = term | trunc
        final = self.t.astype(np.float32)[:, None].copy()
        self.t[done] = 0
        return (
            self.t.astype(np.float32)[:, None].copy(),
            np.ones(2, np.float32),
            term,
            trunc,
            {"final_obs": list(final)},
        )


class ConstantAgent(torch.nn.Module):
    """Value = 10 * obs; always action 0 with probability 1/2."""

    def get_value(self, x):
        return 10.0 * x

    def get_action_and_value(self, x, action=None):
        n = x.shape[0]
        a = torch.zeros(n, dtype=torch.long) if action is None else action
        return a, torch.full((n,), np.log(0.5)), torch.full((n,), np.log(2.0)), 10.0 * x


def test_collector_masks_and_truncation_bootstrap() -> None:
    """Episode starts follow done flags; a truncation adds gamma * V(final obs) to its reward."""
    cfg = PPOConfig(num_envs=2, batch_size=8, minibatch_size=4, gamma=0.9)
    collector = RolloutCollector(
        CountingEnv(), ConstantAgent(), lambda obs: torch.as_tensor(np.stack(obs)), cfg
    )
    buf = RolloutBuffer(4, 2)
    finished = collector.collect(buf)
    np.testing.assert_array_equal(buf.episode_starts[:, 0], [True, False, False, True])
    np.testing.assert_array_equal(buf.episode_starts[:, 1], [True, False, True, False])
    # env 1 truncated at step index 1 with final obs 2 -> reward 1 + 0.9 * 20
    np.testing.assert_allclose(buf.rewards[:, 1], [1.0, 1.0 + 0.9 * 20.0, 1.0, 1.0 + 18.0])
    np.testing.assert_allclose(buf.rewards[:, 0], [1.0, 1.0, 1.0, 1.0])
    assert sorted((e["env"], e["return"], e["length"]) for e in finished) == [
        (0, 3.0, 3),
        (1, 2.0, 2),
        (1, 2.0, 2),
    ]
    np.testing.assert_allclose(buf.next_value, [10.0, 0.0])
    assert buf.advantages is not None and collector.global_step == 8


def test_collector_rejects_next_step_autoreset() -> None:
    """A vector env with next-step autoreset would misalign actions and observations."""
    env = CountingEnv()
    env.metadata = {"autoreset_mode": "NEXT_STEP"}
    with pytest.raises(ValueError, match="SAME_STEP"):
        RolloutCollector(
            env,
            ConstantAgent(),
            lambda o: torch.as_tensor(np.stack(o)),
            PPOConfig(num_envs=2, batch_size=8, minibatch_size=4),
        )


def test_named_configs_and_validation() -> None:
    """`paper` carries the paper's numbers; configs round-trip through dsgnav.config."""
    p = train_config("paper").ppo
    assert (p.learning_rate, p.batch_size, p.minibatch_size, p.update_epochs) == (
        1e-4,
        4096,
        128,
        30,
    )
    assert (p.gamma, p.gae_lambda, p.clip_coef, p.vf_coef, p.vf_clip, p.ent_coef) == (
        0.99,
        0.9,
        0.3,
        0.25,
        25.0,
        0.01,
    )
    default = train_config("default").ppo
    assert default == TrainConfig().ppo == PPOConfig()  # the field defaults are `default`
    assert from_dict(PPOConfig, to_dict(default)) == default
    assert replace(p, seed=3).seed == 3
    assert "|clip_coef|0.3|" in hyperparameter_table(p).splitlines()
    with pytest.raises(ConfigError, match="neither a preset"):
        train_config("fast")
    with pytest.raises(ConfigError, match="num_envs"):
        from_dict(PPOConfig, {"batch_size": 100, "num_envs": 8})


def test_each_train_config_owns_its_ppo_config() -> None:
    """Changing one run's PPO config in place changes neither another run's nor a preset."""
    a, b = TrainConfig(), TrainConfig()
    a.ppo.learning_rate = 1.0
    assert b.ppo.learning_rate == PPOConfig().learning_rate
    assert TrainConfig().ppo.learning_rate == PPOConfig().learning_rate
    paper = train_config("paper")
    paper.ppo.seed = 7
    assert train_config("paper").ppo.seed == 0


def test_linear_learning_rate_anneal() -> None:
    """With anneal_lr the step size falls linearly from lr to lr / num_updates."""
    cfg = PPOConfig(total_steps=4096 * 4, anneal_lr=True, learning_rate=1.0)
    assert [learning_rate_at(cfg, u) for u in range(4)] == [1.0, 0.75, 0.5, 0.25]
    assert learning_rate_at(PPOConfig(learning_rate=0.3), 3) == 0.3


def test_ppo_update_on_graphs_improves_the_surrogate() -> None:
    """One update on graph observations raises the probability of advantaged actions."""
    from dsgnav_lab.synthetic import prune_k_hop, synthetic_observations
    from policy_node.model import GraphPolicy

    torch.manual_seed(0)
    model = GraphPolicy()
    obs = [prune_k_hop(o) for o in synthetic_observations(16, seed=11)]
    buf = RolloutBuffer(8, 2)
    # steps with odd t were good (action 1, advantage +1), even t bad (action 2, -1)
    actions = torch.tensor([1 if (k // 2) % 2 else 2 for k in range(16)])
    with torch.no_grad():
        b = model.collate(obs)
        _, logp, _, value = model.get_action_and_value(b, actions)
    for t in range(8):
        sl = slice(2 * t, 2 * t + 2)
        buf.add(
            t,
            obs[sl],
            np.zeros(2, bool),
            actions[sl].numpy(),
            logp[sl].numpy(),
            value[sl, 0].numpy(),
            np.ones(2),
        )
    buf.advantages = np.ones((8, 2), np.float32)
    buf.advantages[::2] = -1.0
    buf.returns = buf.values + 1.0
    cfg = PPOConfig(
        num_envs=2,
        batch_size=16,
        minibatch_size=8,
        update_epochs=4,
        learning_rate=1e-3,
        ent_coef=0.0,
    )
    opt = make_optimizer(model, cfg.learning_rate, cfg.adam_eps)
    stats = ppo_update(model, opt, buf, cfg, model.collate, np.random.default_rng(0))
    assert all(np.isfinite(v) for k, v in stats.items() if k != "losses/explained_variance")
    assert {
        "losses/policy_loss",
        "losses/value_loss",
        "losses/entropy",
        "losses/approx_kl",
        "losses/clipfrac",
    } <= stats.keys()
    with torch.no_grad():
        _, new_logp, _, _ = model.get_action_and_value(b, actions)
    gain = (new_logp - logp).reshape(8, 2)
    assert float(gain[1::2].mean()) > 0 > float(gain[::2].mean())
