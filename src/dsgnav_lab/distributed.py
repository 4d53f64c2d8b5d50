"""Rollouts on Ray: workers step shares of the vectorized environments, one learner.

`dsgnav train CONFIG --ray --workers N` (docs/scaling.md). What moves: the rollout. Each
of N Ray actors (`RolloutWorker`) owns a contiguous share of the `ppo.num_envs`
environments and a copy of the policy, and fills a `RolloutBuffer` of its share with the
same `RolloutCollector` the in-process path runs. What stays: the learner, in the driver
(`ppo.train` with `make_collector=`): once per update its weights go out through the
object store (one `ray.put`, read by every worker) and the workers' buffers come back and
are merged side by side (`rollout.merge_buffers`) into the batch the learner sees, with
what the collector records per step beside the observations (episode seeds, the robot's
room type, an asymmetric critic's privileged inputs: a worker's collector switches its
environments' report of those on itself, as the in-process one does).

The batch does not depend on the split: environment i's episode seeds come from
(seed, i) (`ObjectSearchVectorEnv(first_env=...)`) and its action draws from its own
generator (`rollout.ActionSampler`), so one worker of 8 environments, two of 4 and the
in-process collector produce the same observations, actions, rewards and episodes
(log-probabilities and values agree to float rounding: the forward pass batches
differently).

Faults: an actor that dies is restarted by Ray (`max_restarts`); the driver sees the
failed rollout, resubmits it, and the fresh actor re-seeds its environments from
(`ppo.update_seed(seed, update)`, environment index) before redoing the update's
rollout (a worker that dies before its first rollout finished simply replays the
start). The other workers' rollouts of that update are kept.

Nothing here imports Ray at module level: without `--ray` Ray is never imported.
"""

from __future__ import annotations

import functools
import logging
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import torch

from dsgnav.config import ConfigError
from dsgnav_lab.ppo import PPOConfig, update_seed
from dsgnav_lab.rollout import RolloutBuffer, RolloutCollector, merge_buffers


@dataclass(frozen=True)
class RayOptions:
    """How `dsgnav train --ray` runs its rollouts."""

    workers: int = 2
    """Rollout actors; `ppo.num_envs` is split among them in contiguous shares."""
    address: str | None = None
    """A running cluster to join (`ray start --head` prints it); None starts an embedded
    local instance for this run and shuts it down at the end."""
    num_cpus: int | None = None
    """CPUs of the embedded instance (default: max(workers, this machine's cores))."""
    max_restarts: int = 3
    """Restarts Ray grants each worker actor (and rollouts the driver redoes per update)."""
    worker_threads: int = 1
    """torch threads of each worker."""
    actor_cpus: float = 1.0
    """CPUs each worker actor requests from Ray (one core for one torch thread)."""

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ValueError(f"workers: must be >= 1, got {self.workers}")
        if self.max_restarts < 0:
            raise ValueError(f"max_restarts: must be >= 0, got {self.max_restarts}")


def split_envs(num_envs: int, workers: int) -> list[tuple[int, int]]:
    """(first environment, count) of each worker: contiguous, sizes differ by at most 1."""
    if not 1 <= workers <= num_envs:
        raise ValueError(f"workers: need 1 <= workers <= num_envs ({num_envs}), got {workers}")
    base, extra = divmod(num_envs, workers)
    shares, first = [], 0
    for k in range(workers):
        n = base + (k < extra)
        shares.append((first, n))
        first += n
    return shares


class RolloutWorker:
    """One rollout actor: a share of the environments, a policy copy, a collector.

    Plain Python (Ray wraps it in `RayCollector`; tests also run it in-process).
    `collect(weights, update)` loads the learner's weights and returns the share's
    buffer (no advantages: the driver computes them on the merged batch) and the
    episodes it finished. A worker that is asked for another update than the one it
    expects is a fresh actor after a restart: it re-seeds from (seed, update) first.
    """

    def __init__(
        self,
        make_envs: Callable[[int, int], Any],
        make_agent: Callable[[], Any],
        config: PPOConfig,
        first_env: int,
        num_envs: int,
        start_update: int = 0,
        torch_threads: int = 1,
    ) -> None:
        torch.set_num_threads(max(1, torch_threads))
        self.config, self.first_env = config, first_env
        self.envs = make_envs(first_env, num_envs)
        self.agent = make_agent()
        self.agent.eval()
        self.collector = RolloutCollector(
            self.envs, self.agent, self.agent.collate, config, first_env=first_env
        )
        self.buffer = RolloutBuffer(config.rollout_steps, num_envs)
        self.next_update = start_update
        self.reseeded: list[int] = []

    def collect(
        self, weights: dict[str, torch.Tensor], update: int
    ) -> tuple[RolloutBuffer, list[dict[str, Any]]]:
        if update != self.next_update:
            self.collector.reset(update_seed(self.config.seed, update))
            self.reseeded.append(update)
        self.agent.load_state_dict(weights)
        finished = self.collector.collect(self.buffer, advantages=False)
        self.next_update = update + 1
        return self.buffer, finished

    def pid(self) -> int:
        """The actor's process id (tests kill it)."""
        return os.getpid()

    def reseeded_updates(self) -> list[int]:
        """Updates at which this actor re-seeded its environments (after a restart)."""
        return list(self.reseeded)


def _say(msg: str) -> None:
    print(f"dsgnav train: {msg}", file=sys.stderr, flush=True)


class RayCollector:
    """`RolloutCollector`'s interface (`collect(buffer)`, `global_step`) over Ray actors.

    `agent` is the learner's network: its weights go out at the start of each collect.
    `make_envs(first_env, n)` and `make_agent()` run on the workers (they must pickle:
    module-level functions or `functools.partial`s of them).
    """

    def __init__(
        self,
        agent: torch.nn.Module,
        make_envs: Callable[[int, int], Any],
        make_agent: Callable[[], Any],
        config: PPOConfig,
        workers: int,
        start_update: int = 0,
        max_restarts: int = 3,
        worker_threads: int = 1,
        say: Callable[[str], None] = _say,
        actor_cpus: float = 1.0,
    ) -> None:
        import ray

        self.agent, self.config, self.say = agent, config, say
        self.max_restarts = max_restarts
        self.shares = split_envs(config.num_envs, workers)
        # an actor that asks for more CPUs than the cluster has waits forever: say so
        cpus = ray.cluster_resources().get("CPU", 0)
        if workers * actor_cpus > cpus:
            raise ConfigError(
                f"--workers: {workers} x {actor_cpus:g} CPUs do not fit the Ray cluster's {cpus:g}"
            )
        actor = ray.remote(num_cpus=actor_cpus, max_restarts=max_restarts, max_task_retries=0)(
            RolloutWorker
        )
        self.actors = [
            actor.remote(make_envs, make_agent, config, first, n, start_update, worker_threads)
            for first, n in self.shares
        ]
        self.update = start_update
        self.global_step = 0
        self.restarts = 0
        self.weights_bytes = sum(t.numel() * t.element_size() for t in agent.state_dict().values())

    def collect(self, buffer: RolloutBuffer) -> list[dict[str, Any]]:
        """Fill `buffer` with one rollout of every worker (redoing any whose actor died)."""
        import ray

        weights = ray.put({k: v.detach().clone() for k, v in self.agent.state_dict().items()})
        refs = [a.collect.remote(weights, self.update) for a in self.actors]
        parts: list[RolloutBuffer] = []
        finished: list[dict[str, Any]] = []
        for k, ref in enumerate(refs):
            for attempt in range(self.max_restarts + 1):
                try:
                    part, episodes = ray.get(ref)
                    break
                except ray.exceptions.RayActorError as e:
                    first, n = self.shares[k]
                    where = f"worker {k} (environments {first}..{first + n - 1})"
                    if attempt == self.max_restarts:
                        raise RuntimeError(
                            f"{where} died {attempt + 1} times in update {self.update}: "
                            f"{type(e).__name__}"
                        ) from e
                    self.restarts += 1
                    self.say(
                        f"{where} died in update {self.update} ({type(e).__name__}); Ray "
                        "restarts it, its environments are re-seeded and its rollout redone"
                    )
                    self._wait_restarted(k, where)
                    ref = self.actors[k].collect.remote(weights, self.update)
            parts.append(part)
            finished += episodes
        merge_buffers(buffer, parts)
        buffer.compute_advantages(self.config.gamma, self.config.gae_lambda)
        self.global_step += buffer.num_steps * buffer.num_envs
        self.update += 1
        return finished

    def _wait_restarted(self, k: int, where: str, timeout_s: float = 600.0) -> None:
        """Block until Ray has restarted actor k: calls to an actor that is restarting
        fail at once (`ActorUnavailableError`) instead of queueing, so ping it."""
        import ray

        deadline = time.monotonic() + timeout_s
        while True:
            try:
                ray.get(self.actors[k].pid.remote())
                return
            except ray.exceptions.ActorUnavailableError:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"{where}: not restarted within {timeout_s:.0f} s") from None
                time.sleep(0.2)
            except ray.exceptions.RayActorError as e:  # out of restarts: dead for good
                raise RuntimeError(f"{where} died and was not restarted: {e}") from None

    def close(self) -> None:
        """Stop the actors (their processes exit; the Ray instance stays up)."""
        import ray

        for a in self.actors:
            ray.kill(a, no_restart=True)
        self.actors = []


@contextmanager
def ray_session(options: RayOptions) -> Iterator[Any]:
    """Ray, initialised for this block and shut down after it (Ctrl-C included): an
    embedded local instance, or the cluster at `options.address`. A Ray the caller
    had already initialised is used as is and left running."""
    import ray

    if ray.is_initialized():
        yield ray
        return
    kwargs: dict[str, Any] = {"include_dashboard": False, "logging_level": logging.WARNING}
    if options.address:
        ray.init(address=options.address, **kwargs)
    else:
        cpus = options.num_cpus or max(options.workers, os.cpu_count() or 1)
        ray.init(num_cpus=cpus, **kwargs)
    try:
        yield ray
    finally:
        ray.shutdown()


def object_search_envs(env_config: Any, first_env: int, num_envs: int) -> Any:
    """A worker's share of `ObjectSearchVectorEnv` (the training environment)."""
    from dsgnav_lab.env import ObjectSearchVectorEnv

    return ObjectSearchVectorEnv(num_envs, env_config, first_env=first_env)


def train_collector(
    cfg: Any, agent: torch.nn.Module, options: RayOptions
) -> Callable[[PPOConfig, int], RayCollector]:
    """`ppo.train`'s `make_collector` for a `TrainConfig`: workers build its environments
    and its network (`train_config.build_model`) themselves."""
    from dsgnav_lab.train_config import build_model

    def make(config: PPOConfig, start_update: int) -> RayCollector:
        return RayCollector(
            agent,
            functools.partial(object_search_envs, cfg.env),
            functools.partial(build_model, cfg),
            config,
            options.workers,
            start_update,
            options.max_restarts,
            options.worker_threads,
            actor_cpus=options.actor_cpus,
        )

    return make
