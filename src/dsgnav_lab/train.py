"""`dsgnav train`: PPO on the in-process environment, with logs, checkpoints and resume.

A run directory holds `config.yaml` (the full `TrainConfig` it ran with),
`train_log.csv` (one row per update: steps, steps/s, episode return, targets found,
losses), TensorBoard events under `tb/`, and `checkpoint.pt` (latest; written
atomically every `checkpoint_every_steps` and at the end), which `--resume` continues
from. The learning algorithm is `dsgnav_lab.ppo`; this module only wires it to the
environment, the GNN and the files; with `ray=RayOptions(...)` the rollouts run on Ray
workers (`dsgnav_lab.distributed`) and the learner stays here.
"""

from __future__ import annotations

import csv
import io
import sys
import time
from contextlib import ExitStack
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from dsgnav.config import ConfigError, load_yaml, save_yaml, to_dict
from dsgnav.files import DirClaim, claim_dir, write_bytes_atomic
from dsgnav_lab.env import ObjectSearchVectorEnv
from dsgnav_lab.ppo import make_optimizer, seed_everything, train
from dsgnav_lab.privileged import ROOM_TYPES
from dsgnav_lab.train_config import TrainConfig, build_model
from dsgnav_lab.train_log import read_train_log
from policy_node.policies import load_checkpoint, model_kind, save_checkpoint

if TYPE_CHECKING:
    from dsgnav_lab.distributed import RayOptions

LOG_FIELDS = (
    "update",
    "global_step",
    "wall_s",
    "sps",
    "episodes",
    "episodic_return",
    "targets_found_pct",
    "collisions",
    "area_explored",
    "learning_rate",
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clipfrac",
    # the critic's explained variance over the batch, then over the steps of each room
    # type of the robot (`dsgnav_lab.ppo.explained_variances`; NaN: too few steps there)
    "explained_variance",
    *(f"explained_variance_{room}" for room in ROOM_TYPES),
)
"""Columns of train_log.csv, in order (new ones go last: readers index the first ones)."""
LOSS_FIELDS = LOG_FIELDS[LOG_FIELDS.index("policy_loss") :]
"""The columns that are `ppo_update`'s statistics `losses/<column>`."""


def _rows_up_to(path: Path, step: int) -> list[dict[str, str]]:
    """The log rows a checkpoint at `step` holds (tidied: `dsgnav_lab.train_log`)."""
    if not path.is_file():
        return []
    return [r for r in read_train_log(path) if int(float(r["global_step"])) <= step]


def _csv_text(rows: list[dict[str, str]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=LOG_FIELDS, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


class _RunLog:
    """CSV + TensorBoard + progress bar of one run (`ppo.train` writes its own scalars and
    the hyperparameter table to `writer`; this adds the episode metrics)."""

    def __init__(self, out: Path, total_steps: int, start_step: int, quiet: bool) -> None:
        from torch.utils.tensorboard import SummaryWriter
        from tqdm import tqdm

        self.csv_path = out / "train_log.csv"
        kept = [] if start_step == 0 else _rows_up_to(self.csv_path, start_step)
        if start_step and not kept:  # resumed past a log that is gone: say so, once
            print(
                f"dsgnav train: note: {self.csv_path} holds no rows up to step {start_step:,} "
                "(missing or emptied): the log restarts here; the curve before it is gone",
                file=sys.stderr,
            )
        # a resume redoes the updates after its checkpoint: their old rows go (as
        # TensorBoard's purge_step drops their events), wall_s goes on from the last kept
        self.wall_offset = float(kept[-1].get("wall_s") or 0.0) if kept else 0.0
        write_bytes_atomic(self.csv_path, _csv_text(kept).encode())
        self._file = self.csv_path.open("a", newline="")
        self._csv = csv.DictWriter(self._file, fieldnames=LOG_FIELDS)
        self.writer = SummaryWriter(str(out / "tb"), purge_step=start_step or None)
        self.bar = tqdm(
            total=total_steps,
            initial=start_step,
            unit="step",
            disable=quiet,
            dynamic_ncols=True,
            desc="train",
        )
        self.t0 = time.perf_counter()
        self.recent: list[dict[str, Any]] = []

    def update(
        self, update: int, stats: dict[str, float], finished: list[dict[str, Any]], global_step: int
    ) -> None:
        self.recent = (self.recent + finished)[-64:]
        row: dict[str, Any] = {
            "update": update,
            "global_step": global_step,
            "wall_s": round(self.wall_offset + time.perf_counter() - self.t0, 2),
            "sps": round(stats.get("charts/SPS", 0.0), 1),
            "episodes": len(finished),
            "learning_rate": stats.get("charts/learning_rate"),
        }
        for k in LOSS_FIELDS:
            row[k] = stats.get(f"losses/{k}")
        if finished:
            ms = [e["metrics"] for e in finished if "metrics" in e]
            row["episodic_return"] = float(np.mean([e["return"] for e in finished]))
            if ms:
                row["targets_found_pct"] = float(np.mean([m.targets_found_pct for m in ms]))
                row["collisions"] = float(np.mean([m.collisions for m in ms]))
                row["area_explored"] = float(np.mean([m.area_explored_m2 for m in ms]))
                for k in ("targets_found_pct", "collisions", "area_explored"):
                    self.writer.add_scalar(f"charts/{k}", row[k], global_step)
        self._csv.writerow(row)
        self._file.flush()
        ret = [e["return"] for e in self.recent]
        found = [e["metrics"].targets_found_pct for e in self.recent if "metrics" in e]
        self.bar.set_postfix(
            sps=f"{stats.get('charts/SPS', 0):.0f}",
            ret=f"{np.mean(ret):.2f}" if ret else "-",
            found=f"{np.mean(found):.1f}%" if found else "-",
        )
        self.bar.n = global_step
        self.bar.refresh()

    def close(self) -> None:
        self.bar.close()
        self.writer.close()
        self._file.close()


RUN_WRITES = ("config.yaml", "train_log.csv", "tb")
"""What a PPO start writes into its run folder before its first update (what a failed
start takes back; the checkpoints come only after an update)."""


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested config dict as dotted keys (`ppo.total_steps`)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict) and v:
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def config_changes(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """The fields that differ between two configs, `key: old -> new`, in key order."""
    a, b = _flat(old), _flat(new)
    missing = object()
    keys = sorted(k for k in a.keys() | b.keys() if a.get(k, missing) != b.get(k, missing))
    return [f"{k}: {a.get(k, '-')} -> {b.get(k, '-')}" for k in keys]


def _resume_point(cfg: TrainConfig, out: Path) -> Any:
    """The checkpoint `--resume` continues, after checking the run's config.yaml against
    `cfg`: equal, or differing in `ppo.total_steps` only (a run extended, or cut shorter,
    to more steps than it has). ConfigError naming the fields otherwise."""
    ckpt_path = out / "checkpoint.pt"
    if not ckpt_path.is_file():
        raise ConfigError(f"--resume: {ckpt_path} does not exist")
    saved = load_yaml(TrainConfig, out / "config.yaml")
    changes = config_changes(to_dict(saved), to_dict(cfg))
    fixed = [c for c in changes if not c.startswith("ppo.total_steps:")]
    if fixed:
        more = f" (+{len(fixed) - 3} more)" if len(fixed) > 3 else ""
        raise ConfigError(
            f"--resume: {out}/config.yaml differs from the given config in "
            f"{'; '.join(fixed[:3])}{more}; only ppo.total_steps (--steps) may change on a resume"
        )
    ck = load_checkpoint(ckpt_path)
    done = int(ck.raw["global_step"])
    if changes and cfg.ppo.total_steps <= done:
        raise ConfigError(
            f"--resume: the run already has {done} steps; --steps {cfg.ppo.total_steps} "
            f"must be more to extend it"
        )
    return ck


def _start_point(
    cfg: TrainConfig,
    out: Path,
    resume: bool,
    init_checkpoint: str | Path | None,
    model: Any,
    optimizer: Any,
) -> tuple[int, int]:
    """Load the weights a run starts from (its checkpoint, or --init's); (update, step)."""
    if resume:
        ck = _resume_point(cfg, out)
        model.load_state_dict(ck.model.state_dict())
        optimizer.load_state_dict(ck.raw["optimizer_state"])
        return int(ck.raw["update"]) + 1, int(ck.raw["global_step"])
    if init_checkpoint is not None:
        ck = load_checkpoint(init_checkpoint)  # e.g. a behaviour-cloned warm start
        if model_kind(ck.model) != model_kind(model):
            raise ConfigError(
                f"--init: {init_checkpoint} holds a {model_kind(ck.model)} policy, this config "
                f"trains a {model_kind(model)} one"
            )
        model.load_state_dict(ck.model.state_dict())
    return 0, 0


def run_training(
    cfg: TrainConfig,
    out: str | Path,
    resume: bool = False,
    init_checkpoint: str | Path | None = None,
    quiet: bool = False,
    ray: RayOptions | None = None,
    claim: DirClaim | None = None,
) -> dict[str, Any]:
    """Train with PPO into run directory `out`; returns a summary of the run.

    `out` is claimed for the run's life (`dsgnav.files.claim_dir`; pass `claim` when the
    caller holds it already, as `dsgnav train` does to check the folder under it), so two
    trainings never write one folder. A start that fails before its first update (a bad
    value, an interrupt) takes back what it wrote: the folder is as it was.

    `resume` continues `out/checkpoint.pt`; a `cfg` that differs from the run's in
    `ppo.total_steps` only extends the run to that many steps (the log goes on).

    `ray`: collect the rollouts on Ray workers (an embedded instance, or the cluster at
    `ray.address`), shut down when the run ends, Ctrl-C included; the checkpoints are
    the same files."""
    out = Path(out)
    held = claim if claim is not None else claim_dir(out)
    try:
        return _run_training(cfg, out, resume, init_checkpoint, quiet, ray, held)
    finally:
        if claim is None:
            held.release()


def _run_training(
    cfg: TrainConfig,
    out: Path,
    resume: bool,
    init_checkpoint: str | Path | None,
    quiet: bool,
    ray: RayOptions | None,
    claim: DirClaim,
) -> dict[str, Any]:
    """`run_training` under its claim of `out`: everything that can fail on the config
    (checkpoints, the environments, Ray) before the first write into `out`."""
    ckpt_path = out / "checkpoint.pt"
    try:
        torch.set_num_threads(max(1, cfg.torch_threads))
        seed_everything(cfg.ppo.seed)  # the initial weights are the seed's (not the process's)
        model = build_model(cfg)  # the GNN, or an image baseline when env.visual is set
        optimizer = make_optimizer(model, cfg.ppo.learning_rate, cfg.ppo.adam_eps)
        start_update, start_step = _start_point(cfg, out, resume, init_checkpoint, model, optimizer)
        if cfg.dagger.rounds and cfg.env.visual:
            raise ConfigError(
                "dagger.rounds: DAgger warms up the GCN policy, env.visual trains an image one"
            )
        if cfg.dagger.rounds and init_checkpoint is not None and not resume:
            print("dsgnav train: note: --init gives the start weights: no DAgger", flush=True)
        if cfg.dagger.rounds and not resume and init_checkpoint is None:
            from dsgnav_lab.dagger import dagger_warm_start

            claim.track("dagger_log.csv")  # a fresh run: imitation first, then PPO
            dagger_warm_start(model, cfg, out / "dagger_log.csv", quiet)
    except BaseException:
        claim.rollback()  # a folder the claim made goes again
        raise
    state = {"last_ckpt": start_step, "global_step": start_step, "update": start_update - 1}
    log: _RunLog | None = None

    def checkpoint(update: int, global_step: int) -> None:
        save_checkpoint(
            ckpt_path,
            model,
            cfg.env.observation,
            {
                "optimizer_state": optimizer.state_dict(),
                "update": update,
                "global_step": global_step,
                "train_config": to_dict(cfg),
                "generator_version": cfg.env.sim.generator,
            },
        )

    def on_update(update: int, stats: dict[str, float], finished: list[dict]) -> bool:
        global_step = int(stats["charts/global_step"])
        state.update(global_step=global_step, update=update)
        log.update(update, stats, finished, global_step)
        if global_step - state["last_ckpt"] >= cfg.checkpoint_every_steps:
            checkpoint(update, global_step)
            state["last_ckpt"] = global_step
        return False

    t0 = time.perf_counter()
    stack = ExitStack()  # Ray (when used) shuts down last, after the checkpoint
    failed = True
    try:
        envs, make_collector = None, None
        if ray is None:
            envs = ObjectSearchVectorEnv(cfg.ppo.num_envs, cfg.env)
        else:
            from dsgnav_lab.distributed import ray_session, train_collector

            stack.enter_context(ray_session(ray))
            make_collector = train_collector(cfg, model, ray)
        claim.track(*RUN_WRITES)  # the first write into `out` comes next
        save_yaml(cfg, out / "config.yaml")
        log = _RunLog(out, cfg.ppo.total_steps, start_step, quiet)
        train(
            cfg.ppo,
            envs,
            model,
            model.collate,
            optimizer=optimizer,
            writer=log.writer,
            on_update=on_update,
            start_update=start_update,
            start_step=start_step,
            make_collector=make_collector,
        )
        failed = False
    finally:
        started = state["update"] >= start_update
        if started:
            claim.commit()  # a run with updates: every file of it stays
            checkpoint(state["update"], state["global_step"])
            # weights + configs only (no optimizer state): small enough to commit; the
            # image baselines' ~10 M weights in float16 (checkpoint.pt keeps float32)
            save_checkpoint(
                out / "policy.pt",
                model,
                cfg.env.observation,
                {
                    "global_step": state["global_step"],
                    "train_config": to_dict(cfg),
                    "generator_version": cfg.env.sim.generator,
                },
                half=model_kind(model) == "visuomotor",
            )
        if log is not None:
            log.close()
        stack.close()
        if failed and not started:  # nothing learnt: no half-made run stays behind
            claim.rollback()
    return {
        "out": str(out),
        "global_step": state["global_step"],
        "wall_s": time.perf_counter() - t0,
        "checkpoint": str(ckpt_path),
    }
