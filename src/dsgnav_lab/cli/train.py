"""`dsgnav train CONFIG --out runs/NAME`: PPO (or behaviour cloning) of the GCN policy."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dsgnav_lab.cli.errors import CliError
from dsgnav_lab.cli.options import envs_int, parse_scenes, seed_int, steps_int

if TYPE_CHECKING:
    from dsgnav.files import DirClaim
    from dsgnav_lab.distributed import RayOptions
    from dsgnav_lab.train_config import TrainConfig

# what a run directory holds (dsgnav_lab.train, dsgnav_lab.offline): one of them = a run
RUN_FILES = ("checkpoint.pt", "policy.pt", "config.yaml", "train_log.csv")


def register(root: Any) -> None:
    """`dsgnav train`."""
    _register_train(root)


def _register_train(root: Any) -> None:
    p = root.add_parser(
        "train",
        help="train the GNN policy with PPO (in-process, office-1..4)",
        description="Train the paper's GCN policy with PPO on the in-process environment. "
        "CONFIG is a TrainConfig YAML file (see configs/) or a preset: default, paper. "
        "Writes config.yaml, train_log.csv, TensorBoard events (tb/) and checkpoint.pt "
        "(atomically, every checkpoint_every_steps and at the end) into --out.",
    )
    p.add_argument("config", metavar="CONFIG", help="YAML file or preset name")
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="run directory (runs/NAME), held for the run's life: a second command on it "
        "is refused",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue from DIR/checkpoint.pt (the same config; with --steps N, a finished "
        "run is extended to N steps)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="train afresh into a DIR that already holds a run (overwrites it)",
    )
    p.add_argument(
        "--init",
        metavar="CHECKPOINT",
        help="start from these weights (e.g. behaviour cloning), fresh optimiser",
    )
    p.add_argument("--steps", type=steps_int, help="override ppo.total_steps")
    p.add_argument("--seed", type=seed_int, help="override ppo.seed")
    p.add_argument("--num-envs", type=envs_int, help="override ppo.num_envs")
    p.add_argument("--scenes", help="override env.scenes (comma-separated)")
    p.add_argument(
        "--offline",
        metavar="FILE",
        help="behaviour cloning on a `dsgnav dataset` file instead of PPO (CONFIG's "
        "bc: section); the checkpoint is an --init for PPO",
    )
    p.add_argument(
        "--ray",
        action="store_true",
        help="collect the rollouts on Ray workers (an embedded local instance unless "
        "--ray-address); the learner stays in this process (docs/scaling.md)",
    )
    p.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="with --ray: join this running cluster (`ray start --head` prints it)",
    )
    p.add_argument(
        "--workers",
        type=envs_int,
        metavar="N",
        help="with --ray: rollout actors, each stepping num_envs / N environments (default 2)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_train)


def ray_options(args: argparse.Namespace, num_envs: int) -> Any:
    """--ray / --ray-address / --workers as `RayOptions` (None without --ray); one line
    for a flag given without --ray or a worker count the environments cannot fill."""
    if not args.ray:
        for flag, v in (("--ray-address", args.ray_address), ("--workers", args.workers)):
            if v is not None:
                raise CliError(f"{flag}: only with --ray")
        return None
    from dsgnav_lab.distributed import RayOptions

    workers = 2 if args.workers is None else args.workers
    if not 1 <= workers <= num_envs:
        raise CliError(f"--workers: must be in 1..num_envs ({num_envs}), got {workers}")
    return RayOptions(workers=workers, address=args.ray_address)


def existing_run(out: str | Path) -> list[str]:
    """The run files already in `out` (empty for a new or empty directory)."""
    return [f for f in RUN_FILES if (Path(out) / f).exists()]


def _check_out(args: argparse.Namespace) -> Path:
    """--out before any work: a directory this command can write, where neither --init's
    checkpoint nor --offline's dataset is one of the files the run writes."""
    from dsgnav.files import OutputPathError, check_output_dir

    if args.resume and args.force:
        raise CliError("--resume and --force exclude each other")
    try:
        out = check_output_dir(args.out, what="--out")
    except OutputPathError as e:
        raise CliError(str(e)) from e
    writes = {(out / name).resolve() for name in (*RUN_FILES, "bc_log.csv")}
    for flag, given in (("--init", args.init), ("--offline", args.offline)):
        if given and Path(given).resolve() in writes:
            raise CliError(
                f"{flag}: {given} is a file this run writes into {out}; give a copy outside it"
            )
    return out


def _check_run(args: argparse.Namespace, out: Path) -> None:
    """Under the claim of --out: a new run, unless --resume continues it or --force
    trains afresh over it (no other command can start one there meanwhile)."""
    found = existing_run(out)
    if found and not (args.resume or args.force):
        raise CliError(
            f"--out: {out} already holds a run ({', '.join(found)}); --resume continues it, "
            "--force trains afresh over it"
        )


def _train(args: argparse.Namespace) -> int:
    from dsgnav.config import replace
    from dsgnav.files import OutputPathError, claim_dir
    from dsgnav_lab.train_config import train_config

    out = _check_out(args)
    cfg = train_config(args.config)
    ppo = {
        k: v
        for k, v in (("total_steps", args.steps), ("seed", args.seed), ("num_envs", args.num_envs))
        if v is not None
    }
    if ppo:
        try:
            cfg = replace(cfg, ppo=replace(cfg.ppo, **ppo))
        except ValueError as e:
            raise CliError(str(e)) from e
    if args.scenes:
        cfg = replace(cfg, env=replace(cfg.env, scenes=list(parse_scenes(args.scenes))))
    if cfg.ppo.total_steps < 1:  # PPO would still run one update: a silent default
        raise CliError(f"ppo.total_steps: must be >= 1, got {cfg.ppo.total_steps}")
    if args.resume and args.init:
        raise CliError("--resume and --init exclude each other")
    ray = ray_options(args, cfg.ppo.num_envs)
    if args.offline:
        if ray is not None:
            raise CliError("--offline and --ray exclude each other")
        if args.resume:
            raise CliError("--offline and --resume exclude each other")
    try:  # one process per run folder, from the check below to the last write
        claim = claim_dir(out, what="--out")
    except OutputPathError as e:
        raise CliError(str(e)) from e
    try:
        _check_run(args, out)
        summary = _offline(args, cfg, claim) if args.offline else _ppo(args, cfg, ray, claim)
    except BaseException:  # refused, failed or interrupted before the run took hold
        claim.rollback()  # (after a commit: only an empty folder the claim made goes)
        raise
    finally:
        claim.release()
    print(json.dumps(summary))
    return 0


def _offline(args: argparse.Namespace, cfg: TrainConfig, claim: DirClaim) -> dict[str, Any]:
    """Behaviour cloning into the claimed run folder."""
    from dsgnav_lab.offline import DatasetError, run_behaviour_cloning
    from policy_node.policies import CheckpointError

    try:
        return run_behaviour_cloning(
            cfg, args.offline, claim.path, args.init, args.quiet, claim=claim
        )
    except (DatasetError, CheckpointError) as e:
        raise CliError(str(e)) from e


def _ppo(
    args: argparse.Namespace, cfg: TrainConfig, ray: RayOptions | None, claim: DirClaim
) -> dict[str, Any]:
    """PPO into the claimed run folder."""
    from dsgnav_lab.train import run_training
    from policy_node.policies import CheckpointError

    if not args.quiet:  # otherwise the bar sits at 0 steps with no word
        print(
            f"dsgnav train: building {cfg.ppo.num_envs} environments (a first run after an "
            "install also compiles the numba kernels, cached afterwards: up to ~30 s)",
            file=sys.stderr,
        )
    try:
        return run_training(
            cfg,
            claim.path,
            resume=args.resume,
            init_checkpoint=args.init,
            quiet=args.quiet,
            ray=ray,
            claim=claim,
        )
    except CheckpointError as e:  # --init / --resume: raised before any training
        flag = "--resume" if args.resume else "--init"
        raise CliError(f"{flag}: {e}") from e
