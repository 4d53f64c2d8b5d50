"""Proximal Policy Optimisation, CleanRL style, for any agent and observation type.

Read top to bottom: the hyperparameters (`PPOConfig`, named configs `paper` and
`default`), seeding, the rollout storage (`RolloutBuffer`), GAE (`compute_gae`), rollout
collection over a vectorized environment (`RolloutCollector`), the learner update
(`ppo_update`), and the loop that joins them (`train`).

Collection and learning meet only in the buffer, so rollouts can later come from remote
workers, and the buffer keeps its time-major `[T, N]` layout with episode starts so that
recurrent baselines can cut it into sequences. Observations are never stacked here: the
buffer keeps a list of per-environment observations (graph observations differ in size)
and a `collate(list_of_obs)` function turns any subset into the agent's input, e.g.
`policy_node.gcn.batch_graphs` for graphs or `np.stack` for vectors.

The agent exposes CleanRL's API: `get_value(x) -> [B, 1]` and
`get_action_and_value(x, action=None) -> (action, log_prob, entropy, value)`.
The vectorized environment follows gymnasium's `VectorEnv` API with same-step autoreset
(`autoreset_mode=AutoresetMode.SAME_STEP`: the observation after a finished episode is
the next episode's first, and `infos["final_obs"]` holds the last one).

Action sampling draws from one generator per environment (`ActionSampler`), seeded from
(seed, environment index), not from torch's global RNG: so the batch does not depend on
how the environments are split across collectors (`dsgnav_lab.distributed` steps shares
of them on Ray workers and merges their buffers with `merge_buffers`). This changed the
in-process draws too (issue 14): a run trained before it is not replayed step for step.
"""

from __future__ import annotations

import dataclasses
import random
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import torch
from torch import nn

from dsgnav.config import (
    MAX_COUNT,
    MAX_ENVS,
    MAX_SEED,
    MAX_STEPS,
    check_ranges,
    ranged,
    replace,
    to_dict,
)
from policy_node.inference import fast_forward_for, log_softmax

Collate = Callable[[list[Any]], Any]


# ---- hyperparameters ----------------------------------------------------------------------


@dataclass
class PPOConfig:
    """Every PPO hyperparameter, one field each (batch sizes count environment steps).

    The field defaults are the `default` preset, so a partial config file changes only
    what it names; `PPO_CONFIGS["paper"]` holds the paper's values.
    """

    total_steps: int = ranged(1_000_000, ge=1, le=MAX_STEPS)
    """Environment steps to train for, summed over all environments (paper: 10^6)."""
    num_envs: int = ranged(8, ge=1, le=MAX_ENVS)
    """Environments stepped together by the collector."""
    batch_size: int = ranged(4096, ge=1, le=MAX_COUNT)
    """Steps per update (= num_envs * rollout steps per env; paper: 4096)."""
    minibatch_size: int = ranged(1024, ge=1, le=MAX_COUNT)
    """Steps per SGD minibatch (paper: 128)."""
    update_epochs: int = ranged(4, ge=1, le=10_000)
    """SGD passes over each batch (paper: 30 SGD iterations)."""
    learning_rate: float = ranged(5e-4, gt=0)
    """Adam step size (paper: 1e-4)."""
    anneal_lr: bool = False
    """Anneal the learning rate linearly to 0 over `total_steps`."""
    adam_eps: float = ranged(1e-5, gt=0)
    """Adam epsilon (CleanRL's value)."""
    gamma: float = ranged(0.99, ge=0, le=1)
    """Discount factor (paper: 0.99)."""
    gae_lambda: float = ranged(0.9, ge=0, le=1)
    """GAE lambda (paper: 0.9)."""
    clip_coef: float = ranged(0.3, gt=0)
    """Surrogate clipping epsilon for the probability ratio (authors' code: 0.3)."""
    vf_clip: float | None = ranged(25.0, gt=0)
    """Value clipping: the new value may move at most this far (absolute, in return units)
    from the value at collection time, RLlib's `vf_clip_param` (authors' code: 25);
    None disables it."""
    vf_coef: float = ranged(0.25, ge=0)
    """Weight of the value loss (authors' code: 0.25; the loss is the plain mean squared
    error, RLlib's convention, without CleanRL's extra factor 0.5)."""
    ent_coef: float = ranged(0.03, ge=0)
    """Weight of the entropy bonus (authors' code: 0.01); the first update's with
    `ent_coef_final`."""
    ent_coef_final: float | None = ranged(None, ge=0)
    """Anneal the entropy weight linearly from `ent_coef` (first update) to this (last
    update); None keeps it constant. Exploration early, a sharper policy late."""
    norm_adv: bool = True
    """Normalise advantages per minibatch to zero mean, unit std."""
    max_grad_norm: float | None = ranged(0.5, gt=0)
    """Clip the global gradient norm to this (not given by the paper; CleanRL's 0.5)."""
    target_kl: float | None = ranged(None, gt=0)
    """Stop the epochs of an update early once the approximate KL exceeds this."""
    bootstrap_truncated: bool = True
    """On a time-limit truncation add gamma * V(final obs) to the last reward, so that the
    400-step episode limit is not learned as a terminal state."""
    seed: int = ranged(0, ge=0, le=MAX_SEED)
    """Seeds python, numpy, torch, the environments and the minibatch shuffling."""
    seq_len: int = ranged(0, ge=0, le=MAX_COUNT)
    """Recurrent agents: steps of one training sequence; a minibatch is
    `minibatch_size / seq_len` sequences, each replayed from the state stored at its first
    step (0: each environment's whole rollout is one sequence). Unused by others."""

    def __post_init__(self) -> None:
        check_ranges(self)  # the fields' ranges (`ranged`), then how they combine
        if self.batch_size % self.num_envs:
            raise ValueError(
                f"batch_size {self.batch_size} is not a multiple of num_envs {self.num_envs}"
            )
        if self.minibatch_size > self.batch_size:
            raise ValueError("minibatch_size must be in [1, batch_size]")
        if self.seq_len and self.rollout_steps % self.seq_len:
            raise ValueError(
                f"seq_len {self.seq_len} must be 0 or divide the rollout steps per "
                f"environment ({self.rollout_steps})"
            )
        if self.seq_len and self.minibatch_size % self.seq_len:
            raise ValueError(f"minibatch_size must be a multiple of seq_len {self.seq_len}")

    @property
    def rollout_steps(self) -> int:
        """Steps each environment contributes to one batch."""
        return self.batch_size // self.num_envs

    @property
    def num_updates(self) -> int:
        """Learner updates in the whole run (enough for at least `total_steps`)."""
        return max(1, -(-self.total_steps // self.batch_size))  # ceil: at least total_steps


PPO_CONFIGS: dict[str, PPOConfig] = {
    # The paper's hyperparameters (and its authors' code for the ones the paper omits).
    "paper": PPOConfig(minibatch_size=128, update_epochs=30, learning_rate=1e-4, ent_coef=0.01),
    # The fastest config that learned at least as well as `paper` over the same steps
    # (2-core sweep, 150k-300k steps on office-1..4, see models/dsgnav_gcn_v1/README.md):
    # 8x larger minibatches and 7.5x fewer SGD passes make an update ~5x cheaper; the
    # higher step size makes up for fewer steps, and a 3x entropy bonus keeps the policy
    # from collapsing onto "forward" in the first 100k steps (seen with 0.01).
    "default": PPOConfig(),
}


def hyperparameter_table(config: PPOConfig) -> str:
    """The config as a markdown table, logged once as TensorBoard text."""
    rows = "\n".join(f"|{k}|{v}|" for k, v in to_dict(config).items())
    return "|param|value|\n|-|-|\n" + rows


def update_seed(seed: int, update: int) -> int:
    """The seed of a run that (re)starts at update `update`: resume (`train`'s
    `start_update`) and a restarted Ray worker both re-seed from it, so neither replays
    the draws of update 0."""
    return seed * 1_000_003 + update


ACTION_STREAM = 0xAC7
"""Third word of an action generator's seed, so that environment i's action draws are
not the stream its episode seeds come from (`ObjectSearchVectorEnv` seeds from
(seed, i))."""


class ActionSampler:
    """One numpy generator per environment, seeded from (seed, environment index).

    Sampling row i of a logits batch with environment `env_ids[i]`'s generator makes an
    action depend on that environment's history only, not on which other environments
    share the batch, so one collector over 8 environments and two over 4 each draw the
    same actions. Inverse-CDF sampling in float64 (one uniform per row): the rows'
    logits agree to ~1e-7 across batch compositions, far from flipping a draw.
    """

    def __init__(self, seed: int, env_ids: Sequence[int]) -> None:
        self.env_ids = list(env_ids)
        self.rngs = [np.random.default_rng([int(seed), int(i), ACTION_STREAM]) for i in env_ids]

    def __call__(self, logits: torch.Tensor) -> torch.Tensor:
        return torch.from_numpy(self.draw(logits.detach().numpy()))

    def draw(self, logits: np.ndarray) -> np.ndarray:
        """int64[B] actions of float logits[B, A] (the torch path's and the fast path's
        one sampler: the same logits and generators give the same actions)."""
        if logits.shape[0] != len(self.rngs):
            raise ValueError(
                f"ActionSampler: {logits.shape[0]} rows for {len(self.rngs)} environments"
            )
        z = np.asarray(logits, np.float64)
        probs = np.exp(z - z.max(axis=1, keepdims=True))
        cdf = np.cumsum(probs / probs.sum(axis=1, keepdims=True), axis=1)
        u = np.array([rng.random() for rng in self.rngs]) * cdf[:, -1]
        return np.minimum((cdf <= u[:, None]).sum(axis=1), probs.shape[1] - 1).astype(np.int64)


def seed_everything(seed: int) -> None:
    """Seed python, numpy and torch in one place."""
    random.seed(seed)
    np.random.seed(seed)  # noqa: NPY002  (the legacy global, for third-party envs)
    torch.manual_seed(seed)


# ---- storage ------------------------------------------------------------------------------


@dataclass
class RolloutBuffer:
    """One batch of experience, time-major `[T, N]`.

    `episode_starts[t, e]` is True when `obs[t][e]` begins a new episode (CleanRL's
    `dones`); `next_obs`/`next_episode_start`/`next_value` bootstrap the step after the
    batch. `obs[t]` is the list of the N environments' observations at step t. For a
    recurrent agent `states[t]` is its state before step t (before the reset of an
    episode that starts there: the agent applies `episode_starts`).
    """

    num_steps: int
    num_envs: int
    obs: list[list[Any]] = field(default_factory=list)
    actions: np.ndarray = field(init=False)
    logprobs: np.ndarray = field(init=False)
    rewards: np.ndarray = field(init=False)
    episode_starts: np.ndarray = field(init=False)
    values: np.ndarray = field(init=False)
    next_value: np.ndarray = field(init=False)
    next_episode_start: np.ndarray = field(init=False)
    advantages: np.ndarray | None = None
    returns: np.ndarray | None = None
    states: torch.Tensor | None = None
    episode_seeds: np.ndarray | None = None
    """`[T, N]` seed of the episode each step belongs to, when the environment reports it
    (`infos["episode_seed"]`; a record for checks, the learner ignores it)."""

    def __post_init__(self) -> None:
        shape = (self.num_steps, self.num_envs)
        self.actions = np.zeros(shape, np.int64)
        self.logprobs = np.zeros(shape, np.float32)
        self.rewards = np.zeros(shape, np.float32)
        self.episode_starts = np.zeros(shape, bool)
        self.values = np.zeros(shape, np.float32)
        self.next_value = np.zeros(self.num_envs, np.float32)
        self.next_episode_start = np.zeros(self.num_envs, bool)

    def clear(self) -> None:
        self.obs = []
        self.advantages = self.returns = None
        self.episode_seeds = None

    def add(
        self,
        t: int,
        obs: list[Any],
        episode_start: np.ndarray,
        action: np.ndarray,
        logprob: np.ndarray,
        value: np.ndarray,
        reward: np.ndarray,
    ) -> None:
        """Store step t of every environment."""
        if t != len(self.obs):
            raise IndexError(f"RolloutBuffer.add: expected step {len(self.obs)}, got {t}")
        self.obs.append(list(obs))
        self.episode_starts[t] = episode_start
        self.actions[t] = action
        self.logprobs[t] = logprob
        self.values[t] = value
        self.rewards[t] = reward

    def compute_advantages(self, gamma: float, gae_lambda: float) -> None:
        self.advantages, self.returns = compute_gae(
            self.rewards,
            self.values,
            self.episode_starts,
            self.next_value,
            self.next_episode_start,
            gamma,
            gae_lambda,
        )

    def flat_obs(self) -> list[Any]:
        """Observations in flat index order `t * N + e` (matches `.reshape(-1)`)."""
        return [o for step in self.obs for o in step]

    def __getstate__(self) -> dict[str, Any]:
        """Pickled (a Ray worker's buffer on its way to the learner) with the observations
        packed field by field into a few flat arrays: 4,096 graph observations of 5
        arrays each pickle ~10x faster as 5 arrays than as 20,480 (`pack_observations`)."""
        state = self.__dict__.copy()
        state["obs"] = pack_observations(self.flat_obs())
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        flat = unpack_observations(state["obs"])
        n = state["num_envs"]
        state["obs"] = [flat[i : i + n] for i in range(0, len(flat), n)]
        self.__dict__.update(state)


def pack_observations(obs: list[Any]) -> tuple[Any, ...]:
    """A list of like observations (dataclasses or dicts of numpy arrays, e.g.
    `GraphObservation`, the image policies' dicts) as one flat array plus the shapes per
    array field, the rest as lists; `unpack_observations` inverts it exactly (the arrays
    come back as views of the flat one). Anything else stays a list."""
    first = obs[0] if obs else None
    if dataclasses.is_dataclass(first) and not isinstance(first, type):
        kind: Any = type(first)
        rows = [vars(o) for o in obs]
    elif isinstance(first, dict):
        kind, rows = dict, obs
    else:
        return ("list", list(obs))
    fields: dict[str, tuple[Any, ...]] = {}
    for key in rows[0]:
        vals = [r[key] for r in rows]
        arrays = all(isinstance(v, np.ndarray) for v in vals)
        if arrays and len({(v.dtype, v.ndim) for v in vals}) == 1:
            shapes = np.array([v.shape for v in vals], np.int64).reshape(len(vals), -1)
            fields[key] = ("array", np.concatenate([v.ravel() for v in vals]), shapes)
        else:
            fields[key] = ("list", vals)
    return ("packed", kind, len(obs), fields)


def unpack_observations(packed: tuple[Any, ...]) -> list[Any]:
    """The observations `pack_observations` packed, in order."""
    if packed[0] == "list":
        return list(packed[1])
    _, kind, count, fields = packed
    columns: dict[str, list[Any]] = {}
    for key, field_ in fields.items():
        if field_[0] == "list":
            columns[key] = field_[1]
            continue
        _, flat, shapes = field_
        ends = np.cumsum(np.prod(shapes, axis=1))
        starts = ends - np.prod(shapes, axis=1)
        columns[key] = [
            flat[a:b].reshape(tuple(shape))
            for a, b, shape in zip(starts, ends, shapes.tolist(), strict=True)
        ]
    return [kind(**{k: v[i] for k, v in columns.items()}) for i in range(count)]


def merge_buffers(buffer: RolloutBuffer, parts: Sequence[RolloutBuffer]) -> RolloutBuffer:
    """Fill `buffer` with `parts` side by side along the environment axis (part k's
    environments after part k-1's), as if one collector had stepped them all; advantages
    are left to `compute_advantages` (they are per environment, so the same either way)."""
    if sum(p.num_envs for p in parts) != buffer.num_envs or any(
        p.num_steps != buffer.num_steps for p in parts
    ):
        raise ValueError("merge_buffers: the parts do not tile the buffer's [T, N]")
    buffer.clear()
    buffer.obs = [[o for p in parts for o in p.obs[t]] for t in range(buffer.num_steps)]
    for name in ("actions", "logprobs", "rewards", "episode_starts", "values"):
        setattr(buffer, name, np.concatenate([getattr(p, name) for p in parts], axis=1))
    buffer.next_value = np.concatenate([p.next_value for p in parts])
    buffer.next_episode_start = np.concatenate([p.next_episode_start for p in parts])
    if parts[0].states is not None:  # [T, layers, n, hidden]
        buffer.states = torch.cat([p.states for p in parts], dim=2)
    if all(p.episode_seeds is not None for p in parts):
        buffer.episode_seeds = np.concatenate([p.episode_seeds for p in parts], axis=1)
    return buffer


def compute_gae(
    rewards: np.ndarray,
    values: np.ndarray,
    episode_starts: np.ndarray,
    next_value: np.ndarray,
    next_episode_start: np.ndarray,
    gamma: float,
    gae_lambda: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimation over `[T, N]` arrays; returns (advantages, returns).

    A step whose successor starts a new episode does not bootstrap from the successor's
    value (truncations are handled by the collector's reward bootstrap instead).
    """
    num_steps = rewards.shape[0]
    advantages = np.zeros_like(rewards, dtype=np.float32)
    last_gae = np.zeros(rewards.shape[1], np.float32)
    for t in reversed(range(num_steps)):
        if t == num_steps - 1:
            next_nonterminal = 1.0 - next_episode_start.astype(np.float32)
            next_values = next_value
        else:
            next_nonterminal = 1.0 - episode_starts[t + 1].astype(np.float32)
            next_values = values[t + 1]
        delta = rewards[t] + gamma * next_values * next_nonterminal - values[t]
        last_gae = delta + gamma * gae_lambda * next_nonterminal * last_gae
        advantages[t] = last_gae
    return advantages, advantages + values


# ---- rollout collection -------------------------------------------------------------------


class Agent(Protocol):
    def get_value(self, x: Any) -> torch.Tensor: ...

    def get_action_and_value(
        self, x: Any, action: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, ...]: ...


def _takes_sample(agent: Any) -> bool:
    """Whether `agent.get_action_and_value` accepts `sample=` (a logits -> actions
    function); one that does not samples from torch's global RNG, which ties its draws
    to the batch composition."""
    import inspect

    try:
        params = inspect.signature(agent.get_action_and_value).parameters
    except (TypeError, ValueError):
        return False
    return "sample" in params or any(p.kind is p.VAR_KEYWORD for p in params.values())


class RolloutCollector:
    """Steps a vectorized environment with the current policy and fills `RolloutBuffer`s.

    Keeps the environments' state between batches; returns the episodes finished while
    collecting (`{"return", "length"}` plus the env's `infos["episode_metrics"]` entry when
    it provides one).
    """

    def __init__(
        self, envs: Any, agent: Agent, collate: Collate, config: PPOConfig, first_env: int = 0
    ) -> None:
        mode = getattr(envs, "metadata", {}).get("autoreset_mode")
        if mode is not None and getattr(mode, "name", str(mode)) != "SAME_STEP":
            raise ValueError(
                "RolloutCollector needs a vector env with same-step autoreset "
                f"(autoreset_mode=AutoresetMode.SAME_STEP), got {mode}"
            )
        if getattr(envs, "first_env", first_env) != first_env:
            raise ValueError(
                f"RolloutCollector: first_env {first_env} but the envs start at {envs.first_env}"
            )
        self.envs, self.agent, self.collate, self.config = envs, agent, collate, config
        # a share of config.num_envs on a Ray worker
        self.num_envs = int(getattr(envs, "num_envs", config.num_envs))
        self.first_env = first_env  # global index of envs[0]: seeds its action generator
        self.recurrent = bool(getattr(agent, "recurrent", False))
        self.takes_sample = _takes_sample(agent)
        # the GCN acts through its numpy forward (policy_node.inference), its weights
        # copied from the agent at the start of every batch
        self.fast = None if self.recurrent else fast_forward_for(agent)
        self.global_step = 0
        self.policy_s = 0.0
        """seconds spent choosing actions (collate, forward, sampling) since the start"""
        self.reset(config.seed)

    def reset(self, seed: int) -> None:
        """Start every environment afresh from `seed` (episodes, action generators,
        recurrent state); the constructor's reset, and a restarted worker's re-seed."""
        env_ids = range(self.first_env, self.first_env + self.num_envs)
        self.sampler = ActionSampler(seed, env_ids)
        self.state = self.agent.initial_state(self.num_envs) if self.recurrent else None
        obs, infos = self.envs.reset(seed=seed)
        self.next_obs = list(obs)
        self.next_seeds = _episode_seeds(infos)
        self.next_episode_start = np.ones(self.num_envs, bool)
        self.episode_return = np.zeros(self.num_envs)
        self.episode_length = np.zeros(self.num_envs, np.int64)

    def act(self, obs: list[Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A feed-forward agent's actions, their log-probabilities and the values of one
        vector step's observations (the fast path where the agent has one), sampled with
        the environments' generators."""
        if self.fast is not None:
            logits, value = self.fast.forward(self.collate(obs))
            action = self.sampler.draw(logits)
            return action, log_softmax(logits)[np.arange(len(action)), action], value
        sample = {"sample": self.sampler} if self.takes_sample else {}
        action, logprob, _, value = self.agent.get_action_and_value(self.collate(obs), **sample)
        return action.numpy(), logprob.numpy(), value.reshape(-1).numpy()

    def _value(self, obs: list[Any], rows: np.ndarray | None = None) -> np.ndarray:
        """V(obs) for the environments `rows` (all by default); a recurrent agent reads
        them with its current state, not as episode starts."""
        if self.fast is not None:
            return self.fast.forward(self.collate(obs))[1]
        if not self.recurrent:
            return self.agent.get_value(self.collate(obs)).reshape(-1).numpy()
        state = self.state if rows is None else self.state[:, torch.from_numpy(rows)]
        start = torch.zeros(len(obs), dtype=torch.bool)
        return self.agent.get_value(self.collate(obs), state, start).reshape(-1).numpy()

    @torch.inference_mode()
    def collect(self, buffer: RolloutBuffer, advantages: bool = True) -> list[dict[str, Any]]:
        """Fill `buffer` with `buffer.num_steps` steps of every environment (and its
        advantages, unless a merge computes them: `merge_buffers`)."""
        cfg, finished = self.config, []
        buffer.clear()
        if self.fast is not None:
            self.fast.load(self.agent)
        sample = {"sample": self.sampler} if self.takes_sample else {}
        if self.recurrent:
            buffer.states = torch.zeros((buffer.num_steps, *self.state.shape))
        if self.next_seeds is not None:
            buffer.episode_seeds = np.zeros((buffer.num_steps, self.num_envs), np.int64)
        for t in range(buffer.num_steps):
            obs = self.next_obs
            t0 = time.perf_counter()
            if self.recurrent:
                buffer.states[t] = self.state
                start = torch.from_numpy(self.next_episode_start)
                action, logprob, _, value, self.state = self.agent.get_action_and_value(
                    self.collate(obs), state=self.state, episode_start=start, **sample
                )
            else:
                action, logprob, value = self.act(obs)
            self.policy_s += time.perf_counter() - t0
            if buffer.episode_seeds is not None:
                buffer.episode_seeds[t] = self.next_seeds
            action_np = np.asarray(action)
            next_obs, reward, terminated, truncated, infos = self.envs.step(action_np)
            reward = np.asarray(reward, np.float32)
            self.episode_return += reward
            self.episode_length += 1
            done = np.logical_or(terminated, truncated)
            boot = reward.copy()
            if cfg.bootstrap_truncated:
                cut = np.flatnonzero(np.logical_and(truncated, np.logical_not(terminated)))
                if len(cut):
                    final = [infos["final_obs"][i] for i in cut]
                    boot[cut] += cfg.gamma * self._value(final, cut)
            buffer.add(
                t,
                obs,
                self.next_episode_start,
                action_np,
                np.asarray(logprob),
                np.asarray(value).reshape(-1),
                boot,
            )
            for i in np.flatnonzero(done):
                ep = {
                    "return": float(self.episode_return[i]),
                    "length": int(self.episode_length[i]),
                    "env": self.first_env + int(i),
                }
                if self.next_seeds is not None:
                    ep["seed"] = int(self.next_seeds[i])
                metrics = infos.get("episode_metrics") if isinstance(infos, dict) else None
                if metrics is not None and metrics[i] is not None:
                    ep["metrics"] = metrics[i]
                finished.append(ep)
            self.episode_return[done] = 0.0
            self.episode_length[done] = 0
            self.next_obs = list(next_obs)
            self.next_seeds = _episode_seeds(infos)
            self.next_episode_start = done
            self.global_step += self.num_envs
        if self.recurrent:
            start = torch.from_numpy(self.next_episode_start)
            x = self.collate(self.next_obs)
            buffer.next_value = self.agent.get_value(x, self.state, start).reshape(-1).numpy()
        else:
            buffer.next_value = self._value(self.next_obs)
        buffer.next_episode_start = self.next_episode_start.copy()
        if advantages:
            buffer.compute_advantages(cfg.gamma, cfg.gae_lambda)
        return finished


def _episode_seeds(infos: Any) -> np.ndarray | None:
    """The environments' current episode seeds, where the vector env reports them."""
    seeds = infos.get("episode_seed") if isinstance(infos, dict) else None
    return None if seeds is None else np.asarray(seeds, np.int64).copy()


# ---- learner ------------------------------------------------------------------------------


def ppo_update(
    agent: nn.Module,
    optimizer: torch.optim.Optimizer,
    buffer: RolloutBuffer,
    config: PPOConfig,
    collate: Collate,
    rng: np.random.Generator,
    ent_coef: float | None = None,
) -> dict[str, float]:
    """`update_epochs` passes of minibatch SGD on the clipped PPO objective, with entropy
    weight `ent_coef` (default `config.ent_coef`; the loop passes `entropy_coef_at`).

    Returns TensorBoard-ready scalars (`losses/...`).
    """
    if buffer.advantages is None or buffer.returns is None:
        raise ValueError("ppo_update: buffer has no advantages (call compute_advantages)")
    cfg = config
    ent_coef = cfg.ent_coef if ent_coef is None else ent_coef
    b_obs = buffer.flat_obs()
    b_actions = torch.from_numpy(buffer.actions.reshape(-1))
    b_logprobs = torch.from_numpy(buffer.logprobs.reshape(-1))
    b_advantages = torch.from_numpy(buffer.advantages.reshape(-1))
    b_returns = torch.from_numpy(buffer.returns.reshape(-1))
    b_values = torch.from_numpy(buffer.values.reshape(-1))
    clipfracs, approx_kl, old_approx_kl = [], torch.zeros(()), torch.zeros(())
    pg_loss = v_loss = entropy_loss = torch.zeros(())
    agent.train()
    recurrent = bool(getattr(agent, "recurrent", False))
    if recurrent and buffer.states is None:
        raise ValueError("ppo_update: a recurrent agent needs the buffer's states")
    # the agent's own collate packs the batch once (`GraphPolicy.pack`): each minibatch is
    # then gathered in one call, the same batch as `collate` of its observations
    packed = agent.pack(b_obs) if hasattr(agent, "pack") and collate == agent.collate else None
    for _epoch in range(cfg.update_epochs):
        for mb, seqs in _minibatches(buffer, cfg, rng, recurrent):
            mb_t = torch.from_numpy(mb)
            x = packed.batch(mb) if packed is not None else collate([b_obs[i] for i in mb])
            if seqs is None:
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(x, b_actions[mb_t])
            else:  # mb is time-major over the sequences: replay each from its stored state
                t0, env = seqs
                state = buffer.states[t0, :, env].transpose(0, 1).contiguous()
                starts = torch.from_numpy(buffer.episode_starts.reshape(-1)[mb])
                _, newlogprob, entropy, newvalue, _ = agent.get_action_and_value(
                    x, b_actions[mb_t], state=state, episode_start=starts
                )
            logratio = newlogprob - b_logprobs[mb_t]
            ratio = logratio.exp()
            with torch.no_grad():  # diagnostics (CleanRL's k3 estimator)
                old_approx_kl = (-logratio).mean()
                approx_kl = ((ratio - 1) - logratio).mean()
                clipfracs.append(((ratio - 1.0).abs() > cfg.clip_coef).float().mean().item())
            mb_adv = b_advantages[mb_t]
            if cfg.norm_adv and len(mb) > 1:
                mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8)
            # clipped surrogate objective
            pg_loss = torch.max(
                -mb_adv * ratio, -mb_adv * ratio.clamp(1 - cfg.clip_coef, 1 + cfg.clip_coef)
            ).mean()
            # value loss, clipped around the value at collection time
            newvalue = newvalue.reshape(-1)
            v_unclipped = (newvalue - b_returns[mb_t]) ** 2
            if cfg.vf_clip is not None:
                v_clipped = b_values[mb_t] + (newvalue - b_values[mb_t]).clamp(
                    -cfg.vf_clip, cfg.vf_clip
                )
                v_loss = torch.max(v_unclipped, (v_clipped - b_returns[mb_t]) ** 2).mean()
            else:
                v_loss = v_unclipped.mean()
            entropy_loss = entropy.mean()
            loss = pg_loss - ent_coef * entropy_loss + cfg.vf_coef * v_loss
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.max_grad_norm is not None:
                nn.utils.clip_grad_norm_(agent.parameters(), cfg.max_grad_norm)
            optimizer.step()
        if cfg.target_kl is not None and approx_kl.item() > cfg.target_kl:
            break
    y_pred, y_true = buffer.values.reshape(-1), buffer.returns.reshape(-1)
    var_y = float(np.var(y_true))
    explained_var = float("nan") if var_y == 0 else 1.0 - float(np.var(y_true - y_pred)) / var_y
    return {
        "losses/value_loss": float(v_loss.item()),
        "losses/policy_loss": float(pg_loss.item()),
        "losses/entropy": float(entropy_loss.item()),
        "losses/old_approx_kl": float(old_approx_kl.item()),
        "losses/approx_kl": float(approx_kl.item()),
        "losses/clipfrac": float(np.mean(clipfracs)) if clipfracs else 0.0,
        "losses/explained_variance": explained_var,
    }


def _minibatches(
    buffer: RolloutBuffer, cfg: PPOConfig, rng: np.random.Generator, recurrent: bool
) -> Any:
    """One epoch's minibatches: (flat indices t * N + e, None) drawn by one permutation,
    or for a recurrent agent (indices time-major over whole sequences, (first step,
    environment) of each sequence) from a permutation of the sequences."""
    t_len, n_env = buffer.num_steps, buffer.num_envs
    if not recurrent:
        order = rng.permutation(t_len * n_env)
        for start in range(0, len(order), cfg.minibatch_size):
            yield order[start : start + cfg.minibatch_size], None
        return
    seq = cfg.seq_len or t_len
    per_env = t_len // seq
    order = rng.permutation(per_env * n_env)  # sequence k: env k % N, chunk k // N
    per_mb = max(1, cfg.minibatch_size // seq)
    for start in range(0, len(order), per_mb):
        ks = order[start : start + per_mb]
        env, t0 = ks % n_env, (ks // n_env) * seq
        steps = t0[None, :] + np.arange(seq)[:, None]  # [L, B]
        yield (steps * n_env + env[None, :]).reshape(-1), (t0, env)


def make_optimizer(model: nn.Module, learning_rate: float, eps: float = 1e-5) -> torch.optim.Adam:
    """The one optimizer of dsgnav's training (PPO and behaviour cloning): Adam as CleanRL
    sets it up; the fused kernel (one pass over all parameters) is about 3x faster than
    the per-tensor loop on CPU for the 0.5 M parameters of the readout."""
    return torch.optim.Adam(model.parameters(), lr=learning_rate, eps=eps, fused=True)


def learning_rate_at(config: PPOConfig, update: int) -> float:
    """Step size for update `update` (0-based): constant, or linear to 0 with `anneal_lr`."""
    if not config.anneal_lr:
        return config.learning_rate
    return config.learning_rate * (1.0 - update / config.num_updates)


def entropy_coef_at(config: PPOConfig, update: int) -> float:
    """Entropy weight of update `update` (0-based): constant, or linear from `ent_coef`
    at the first update to `ent_coef_final` at the last."""
    if config.ent_coef_final is None or config.num_updates == 1:
        return config.ent_coef
    frac = update / (config.num_updates - 1)
    return config.ent_coef + frac * (config.ent_coef_final - config.ent_coef)


# ---- the loop -----------------------------------------------------------------------------


def train(
    config: PPOConfig,
    envs: Any,
    agent: nn.Module,
    collate: Collate,
    optimizer: torch.optim.Optimizer | None = None,
    writer: Any = None,
    on_update: Callable[[int, dict[str, float], Sequence[dict]], bool | None] | None = None,
    start_update: int = 0,
    start_step: int = 0,
    make_collector: Callable[[PPOConfig, int], Any] | None = None,
) -> dict[str, float]:
    """Collect, learn, repeat for `config.num_updates` updates; returns the last stats.

    `writer` is anything with `add_scalar(tag, value, step)` (a TensorBoard
    `SummaryWriter`); `on_update(update, stats, finished_episodes)` may return True to
    stop early (evaluation, checkpointing and progress bars hook in there).
    `start_update` / `start_step` continue a run (resume): the environments and the
    minibatch order are then seeded from (seed, start_update), not replayed from 0.
    The writer also gets the config as the text `hyperparameters` (as given, before that
    reseeding). `make_collector(config, start_update)` replaces the in-process
    `RolloutCollector` over `envs` by anything with its `collect(buffer)` and
    `global_step` (`dsgnav_lab.distributed.RayCollector`: workers step the envs).
    A Ctrl-C during an update is held until the update and `on_update` are done, so
    the weights a checkpoint then writes are those of the last finished update.
    """
    if writer is not None and hasattr(writer, "add_text"):
        writer.add_text("hyperparameters", hyperparameter_table(config))
    if start_update:
        config = replace(config, seed=update_seed(config.seed, start_update))
    seed_everything(config.seed)
    optimizer = optimizer or make_optimizer(agent, config.learning_rate, config.adam_eps)
    if make_collector is None:
        collector = RolloutCollector(envs, agent, collate, config)
    else:
        collector = make_collector(config, start_update)
    collector.global_step = start_step
    buffer = RolloutBuffer(config.rollout_steps, config.num_envs)
    rng = np.random.default_rng(config.seed)
    stats: dict[str, float] = {}
    t_start = time.perf_counter()
    for update in range(start_update, config.num_updates):
        lr = learning_rate_at(config, update)
        for group in optimizer.param_groups:
            group["lr"] = lr
        agent.eval()
        policy_s = getattr(collector, "policy_s", None)
        t0 = time.perf_counter()
        finished = collector.collect(buffer)
        t1 = time.perf_counter()
        ent_coef = entropy_coef_at(config, update)
        with _interrupts_held():  # an update, its stats and its checkpoint go together
            stats = ppo_update(agent, optimizer, buffer, config, collate, rng, ent_coef)
            stats["time/rollout_s"] = t1 - t0
            if policy_s is not None:  # the policy's share (an in-process collector's)
                stats["time/policy_s"] = collector.policy_s - policy_s
            stats["time/update_s"] = time.perf_counter() - t1
            stats["charts/learning_rate"] = lr
            stats["charts/ent_coef"] = ent_coef
            stats["charts/global_step"] = collector.global_step
            elapsed = time.perf_counter() - t_start
            stats["charts/SPS"] = (collector.global_step - start_step) / elapsed
            if finished:
                stats["charts/episodic_return"] = float(np.mean([e["return"] for e in finished]))
                stats["charts/episodic_length"] = float(np.mean([e["length"] for e in finished]))
            if writer is not None:
                for k, v in stats.items():
                    writer.add_scalar(k, v, collector.global_step)
            if on_update is not None and on_update(update, stats, finished):
                break
    return stats


@contextmanager
def _interrupts_held() -> Iterator[None]:
    """Hold SIGINT (Ctrl-C) until the block ends, then deliver it: a learner update
    interrupted halfway would leave weights that belong to no update, and the
    checkpoint written on the way out would label them with the last finished one.
    Only the main thread can install a handler; elsewhere the block runs as is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: pending.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if pending and previous is not signal.SIG_IGN:
        if callable(previous):
            previous(signal.SIGINT, None)
        raise KeyboardInterrupt
