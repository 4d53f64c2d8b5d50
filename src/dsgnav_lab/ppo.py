"""Proximal Policy Optimisation, CleanRL style, for any agent and observation type.

Read top to bottom: the hyperparameters (`PPOConfig`, named configs `paper` and
`default`), seeding, the learner update (`ppo_update`), and the loop that joins it to the
rollouts (`train`). The rollouts themselves, their storage (`RolloutBuffer`, GAE), the
per-environment action sampler and their collection over a vectorized environment
(`RolloutCollector`), are `dsgnav_lab.rollout`: collection and learning meet only in the
buffer. A `collate(list_of_obs)` function turns any subset of a buffer's observations into
the agent's input, e.g. `policy_node.gcn.batch_graphs` for graphs or `np.stack` for vectors.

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

import math
import random
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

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
from dsgnav_lab.privileged import ROOM_TYPES
from dsgnav_lab.rollout import Collate, RolloutBuffer, RolloutCollector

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


def seed_everything(seed: int) -> None:
    """Seed python, numpy and torch in one place."""
    random.seed(seed)
    np.random.seed(seed)  # noqa: NPY002  (the legacy global, for third-party envs)
    torch.manual_seed(seed)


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
    b_priv = None  # an asymmetric critic's inputs: to the value only (`GraphPolicy.heads`)
    if buffer.privileged is not None:
        b_priv = torch.from_numpy(buffer.privileged.reshape(-1, buffer.privileged.shape[-1]))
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
                priv = {} if b_priv is None else {"privileged": b_priv[mb_t]}
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(
                    x, b_actions[mb_t], **priv
                )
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
    stats = explained_variances(buffer)
    return {
        "losses/value_loss": float(v_loss.item()),
        "losses/policy_loss": float(pg_loss.item()),
        "losses/entropy": float(entropy_loss.item()),
        "losses/old_approx_kl": float(old_approx_kl.item()),
        "losses/approx_kl": float(approx_kl.item()),
        "losses/clipfrac": float(np.mean(clipfracs)) if clipfracs else 0.0,
        **stats,
    }


def explained_variance(values: np.ndarray, returns: np.ndarray) -> float:
    """1 - Var(returns - values) / Var(returns): how much of the returns' variance the
    critic explains (1 perfect, 0 no better than their mean, NaN with under 2 samples
    or constant returns: `math.nan` itself, so equal statistics compare equal)."""
    if values.size < 2:
        return math.nan
    var_y = float(np.var(returns))
    return math.nan if var_y == 0 else 1.0 - float(np.var(returns - values)) / var_y


def explained_variances(buffer: RolloutBuffer) -> dict[str, float]:
    """The critic's explained variance over the batch (values at collection time against
    the GAE returns), `losses/explained_variance`, and, where the environment reported
    the robot's room type per step (`buffer.room_types`), over the steps of each room type
    of `dsgnav_lab.privileged.ROOM_TYPES` (`losses/explained_variance_target`, ...): a
    critic that fits hallways but not target rooms shows here, not in the total."""
    y_pred, y_true = buffer.values.reshape(-1), buffer.returns.reshape(-1)
    out = {"losses/explained_variance": explained_variance(y_pred, y_true)}
    if buffer.room_types is not None:
        rooms = buffer.room_types.reshape(-1)
        for k, name in enumerate(ROOM_TYPES):
            sel = rooms == k
            out[f"losses/explained_variance_{name}"] = explained_variance(y_pred[sel], y_true[sel])
    return out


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
