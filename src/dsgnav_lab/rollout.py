"""Rollouts: the per-environment action sampler, the batch storage (`RolloutBuffer`,
GAE) and its collection over a vectorized environment (`RolloutCollector`), what
`dsgnav_lab.ppo` learns from, in-process or on Ray workers (`dsgnav_lab.distributed`).

Collection and learning meet only in the buffer, so rollouts can come from remote workers,
and the buffer keeps its time-major `[T, N]` layout with episode starts so that recurrent
baselines can cut it into sequences. Observations are never stacked here: the buffer
keeps a list of per-environment observations (graph observations differ in size) and a
`collate(list_of_obs)` function turns any subset into the agent's input.

Action sampling draws from one generator per environment (`ActionSampler`), seeded from
(seed, environment index), not from torch's global RNG: so the batch does not depend on
how the environments are split across collectors (`merge_buffers` joins the shares).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import torch

from policy_node.inference import fast_forward_for, inverse_cdf, log_prob_of

if TYPE_CHECKING:
    from dsgnav_lab.ppo import PPOConfig

Collate = Callable[[list[Any]], Any]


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
        u = np.array([rng.random() for rng in self.rngs])
        z = np.ascontiguousarray(logits)
        return inverse_cdf(z if z.dtype in (np.float32, np.float64) else z.astype(np.float64), u)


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
    privileged: np.ndarray | None = None
    """`[T, N, P]` the asymmetric critic's privileged inputs of each step's observation
    (`infos["privileged"]`, `dsgnav_lab.privileged`), when the agent's critic reads them:
    the learner passes them to the value, never to the actor."""
    room_types: np.ndarray | None = None
    """`[T, N]` int8 room type of the robot at each step's observation, when the
    environment reports it (`infos["room_type"]`; for the per-room explained variance)."""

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
        self.episode_seeds = self.privileged = self.room_types = None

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
    for name in ("episode_seeds", "privileged", "room_types"):
        if all(getattr(p, name) is not None for p in parts):
            setattr(buffer, name, np.concatenate([getattr(p, name) for p in parts], axis=1))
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

    An agent whose critic reads privileged inputs (`privileged_size > 0`, the GCN's
    `ModelConfig.critic_privileged`) switches the environments' report of them on
    (`envs.privileged = True`, before their first reset), stores them per step in the
    buffer and passes them to every value it asks for (acting, the truncation bootstrap,
    the batch's last step); the actor never sees them.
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
        self.privileged_size = int(getattr(agent, "privileged_size", 0) or 0)
        if self.privileged_size:
            if self.recurrent or not hasattr(envs, "privileged"):
                raise ValueError(
                    "RolloutCollector: the agent's critic reads privileged inputs, which "
                    + ("a recurrent agent cannot" if self.recurrent else "these envs do not report")
                )
            envs.privileged = True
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
        self.next_privileged = self._privileged(infos)
        self.next_room_types = _room_types(infos)
        self.next_episode_start = np.ones(self.num_envs, bool)
        self.episode_return = np.zeros(self.num_envs)
        self.episode_length = np.zeros(self.num_envs, np.int64)

    def _privileged(self, infos: Any) -> np.ndarray | None:
        """The environments' privileged inputs float32[N, P] where the agent reads them."""
        if not self.privileged_size:
            return None
        priv = infos.get("privileged") if isinstance(infos, dict) else None
        if priv is None or np.shape(priv)[1:] != (self.privileged_size,):
            got = "none" if priv is None else f"shape {np.shape(priv)}"
            raise ValueError(
                f"RolloutCollector: the critic reads {self.privileged_size} privileged "
                f"inputs, the environments report {got}"
            )
        return np.asarray(priv, np.float32).copy()

    def _final_privileged(self, infos: dict[str, Any]) -> np.ndarray:
        """The privileged inputs of the finished episodes' final observations (the
        truncation bootstrap's value), float32[N, P]."""
        final = infos.get("final_privileged")
        if final is None:
            raise ValueError("RolloutCollector: the environments report no final_privileged")
        return np.asarray(final, np.float32)

    def act(
        self, obs: list[Any], privileged: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A feed-forward agent's actions, their log-probabilities and the values of one
        vector step's observations (the fast path where the agent has one), sampled with
        the environments' generators; `privileged` reaches the value only."""
        if self.fast is not None:
            logits, value = self.fast.decide(obs, privileged)
            action = self.sampler.draw(logits)
            return action, log_prob_of(logits, action), value
        kwargs: dict[str, Any] = {"sample": self.sampler} if self.takes_sample else {}
        if privileged is not None:
            kwargs["privileged"] = torch.from_numpy(privileged)
        action, logprob, _, value = self.agent.get_action_and_value(self.collate(obs), **kwargs)
        return action.numpy(), logprob.numpy(), value.reshape(-1).numpy()

    def _value(
        self,
        obs: list[Any],
        rows: np.ndarray | None = None,
        privileged: np.ndarray | None = None,
    ) -> np.ndarray:
        """V(obs) for the environments `rows` (all by default), with their privileged
        inputs where the critic reads them; a recurrent agent reads them with its
        current state, not as episode starts."""
        if self.fast is not None:
            return self.fast.decide(obs, privileged)[1]
        if not self.recurrent:
            priv = {} if privileged is None else {"privileged": torch.from_numpy(privileged)}
            return self.agent.get_value(self.collate(obs), **priv).reshape(-1).numpy()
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
        shape = (buffer.num_steps, self.num_envs)
        if self.next_seeds is not None:
            buffer.episode_seeds = np.zeros(shape, np.int64)
        if self.next_privileged is not None:
            buffer.privileged = np.zeros((*shape, self.privileged_size), np.float32)
        if self.next_room_types is not None:
            buffer.room_types = np.zeros(shape, np.int8)
        for t in range(buffer.num_steps):
            obs, priv = self.next_obs, self.next_privileged
            t0 = time.perf_counter()
            if self.recurrent:
                buffer.states[t] = self.state
                start = torch.from_numpy(self.next_episode_start)
                action, logprob, _, value, self.state = self.agent.get_action_and_value(
                    self.collate(obs), state=self.state, episode_start=start, **sample
                )
            else:
                action, logprob, value = self.act(obs, priv)
            self.policy_s += time.perf_counter() - t0
            if buffer.episode_seeds is not None:
                buffer.episode_seeds[t] = self.next_seeds
            if buffer.privileged is not None:
                buffer.privileged[t] = priv
            if buffer.room_types is not None:
                buffer.room_types[t] = self.next_room_types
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
                    fp = None if priv is None else self._final_privileged(infos)[cut]
                    boot[cut] += cfg.gamma * self._value(final, cut, fp)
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
            self.next_privileged = self._privileged(infos)
            self.next_room_types = _room_types(infos)
            self.next_episode_start = done
            self.global_step += self.num_envs
        if self.recurrent:
            start = torch.from_numpy(self.next_episode_start)
            x = self.collate(self.next_obs)
            buffer.next_value = self.agent.get_value(x, self.state, start).reshape(-1).numpy()
        else:
            buffer.next_value = self._value(self.next_obs, privileged=self.next_privileged)
        buffer.next_episode_start = self.next_episode_start.copy()
        if advantages:
            buffer.compute_advantages(cfg.gamma, cfg.gae_lambda)
        return finished


def _room_types(infos: Any) -> np.ndarray | None:
    """The robot's room type in each environment, where the vector env reports it."""
    rooms = infos.get("room_type") if isinstance(infos, dict) else None
    return None if rooms is None else np.asarray(rooms, np.int8).copy()


def _episode_seeds(infos: Any) -> np.ndarray | None:
    """The environments' current episode seeds, where the vector env reports them."""
    seeds = infos.get("episode_seed") if isinstance(infos, dict) else None
    return None if seeds is None else np.asarray(seeds, np.int64).copy()
