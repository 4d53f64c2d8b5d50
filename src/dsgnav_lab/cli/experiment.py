"""`dsgnav experiment NAME`: reproduce a results table, cached, resumable, with its cost."""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path
from typing import Any

from dsgnav_lab.cli.errors import CliError
from dsgnav_lab.cli.options import positive_int

DESCRIPTION = """\
Reproduce the table of configs/experiments/NAME.yaml: train the runs that are missing
(or resume them from their last checkpoint), evaluate every row, and write
docs/results/NAME.md, NAME.json and the figures. Every training run and every evaluation
is a job cached under runs/ by a hash of its fully resolved config, the office generator
version and the observation version: a second call does nothing but render the page, and
a changed field reruns exactly what it changes. --dry-run lists every job with its state
(done | done-at-older-commit | partial: resumes | stale: made from another config, the
changed fields in brackets | missing) and its estimated CPU time from the throughput
measured here (runs/.throughput.json; * = a default rate). Ctrl-C (or SIGTERM) leaves
each job resumable: run the command again.

--adopt DIR takes `dsgnav eval --json` reports already made (DIR: *.json, recursively)
as the results of the evaluations that are not done, where a report is exactly the
job's: the same policy (a checkpoint: the same file), scenes in order, episodes, seed,
generator, greedy, observation overrides, num_envs for a learned policy, and every
episode with its seed. One line per adopted job and per refused candidate, with why.
It adopts trainings first: a folder in DIR holding a training's exported files
(policy.pt, train_config.yaml, train_log.csv: a run's `export:`, e.g. the committed
models/) whose config resolves to the job's, saved at its total_steps, so a fresh clone
renders a page from the committed models (`--adopt models/`) without training again.
With --dry-run it only says what it would adopt. A spec's `export:` copies each
finished report to a file too (e.g. the committed docs/calibration/v2/office_gcn.json).

It runs in the repository root wherever it is started: the nearest checkout at or above
the current directory, else the one this dsgnav is installed from. So NAME (its
configs/experiments/NAME.yaml), the spec's paths (config:, export:, checkpoints), the
job cache runs/ and docs/results/ are the repository's; the paths given on the command
line (a spec path, --runs, --results, --adopt) are read from where it is started."""

EPILOG = """a spec (dsgnav_lab.experiment.ExperimentSpec; see configs/experiments/):
  title: ...
  runs:     # trained once per seed; a row of the run: mean over the seeds
    gcn: {config: configs/gcn_default.yaml, overrides: {ppo: {total_steps: 200000}},
          seeds: [0, 1]}
  evals:    # the rows
    - {name: gcn, policy: gcn, scenes: [office-5, office-6, office-7], episodes: 50,
       seed: 0, generator: 2, observation: {position_noise_sd: 1.0}}
    - {name: oracle, policy: oracle}   # or random | bump | explorer | sweeper | CKPT.pt
  table: {columns: [targets_found_pct, collisions], diagnostics: true,
          paper: {gcn: {targets_found_pct: [44.2, 42.7, 45.7]}}}
  figures: [{kind: curves, runs: [gcn], out: gcn_curves.png}]
  export: docs/out/{group}_{label}_v{generator}.json   # optional: a copy of each report"""


def register(root: Any) -> None:
    """`dsgnav experiment`."""
    p = root.add_parser(
        "experiment",
        help="reproduce a results table: train what is missing, evaluate, write the page",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("name", metavar="NAME", help="spec configs/experiments/NAME.yaml (or a path)")
    p.add_argument(
        "--dry-run", action="store_true", help="list the jobs, their states and cost; run nothing"
    )
    p.add_argument(
        "--partial",
        action="store_true",
        help="write the page of the rows that are done, naming the others; train and "
        "evaluate nothing (a study that finishes across sessions)",
    )
    p.add_argument(
        "--jobs",
        type=positive_int,
        default=1,
        metavar="N",
        help="run independent jobs as parallel processes on up to N CPUs (a training "
        "takes its torch_threads, an evaluation one; 1: one after another, in this process)",
    )
    p.add_argument(
        "--ray",
        action="store_true",
        help="run the jobs as Ray tasks, each with its CPU request (a training: its "
        "torch_threads), on an embedded local instance unless --ray-address",
    )
    p.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="with --ray: a running cluster (its machines need this checkout and --runs "
        "at the same paths)",
    )
    p.add_argument(
        "--runs",
        metavar="DIR",
        help="the job cache (default: runs/ of the repository root, wherever it is started)",
    )
    p.add_argument(
        "--adopt",
        metavar="DIR",
        help="take the trainings exported in DIR (recursively) and matching `dsgnav eval "
        "--json` reports in it as the results of jobs not done yet, instead of running them",
    )
    p.add_argument(
        "--results",
        metavar="DIR",
        help="where NAME.md, NAME.json and the figures go (default: docs/results of the "
        "repository root)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_experiment)


def _given_here(path: str | None, here: Path) -> str | None:
    """A path of the command line, read from where the command was started (made
    absolute: the command runs in the repository root)."""
    return str((here / path).resolve()) if path else None


def _experiment(args: argparse.Namespace) -> int:
    from dsgnav_lab.experiment.spec import repository_root

    here = Path.cwd().resolve()
    root = repository_root() or here  # no checkout anywhere: the current directory
    if here != root:
        name = args.name
        if ("/" in name or name.endswith((".yaml", ".yml"))) and Path(name).is_file():
            args.name = _given_here(name, here)
        args.adopt = _given_here(args.adopt, here)
        args.runs = _given_here(args.runs, here) or str(root / "runs")
        args.results = _given_here(args.results, here) or str(root / "docs" / "results")
    args.runs = args.runs or "runs"
    args.results = args.results or "docs/results"
    with contextlib.chdir(root):
        return _experiment_in_root(args)


def _experiment_in_root(args: argparse.Namespace) -> int:
    """The command, run in the repository root (`_experiment` made the paths fit)."""
    if args.ray_address and not args.ray:
        raise CliError("--ray-address: only with --ray")
    if args.ray and args.jobs != 1:
        raise CliError("--ray and --jobs exclude each other (Ray runs as many jobs as it has CPUs)")
    from dsgnav_lab import experiment

    plan = experiment.plan(args.name, args.runs)
    adoptable = {}
    if args.adopt:
        adoptable, lines = experiment.adopt(plan, args.adopt, write=not args.dry_run)
        for line in lines:
            print(line, file=sys.stderr)
    if args.dry_run:
        print(experiment.dry_run(plan, args.jobs, adoptable))
        return 0
    if args.partial and (args.dry_run or args.ray or args.jobs != 1):
        raise CliError("--partial writes a page and runs no job: not with --dry-run, --jobs, --ray")
    if args.partial:  # the page of what is done; nothing runs
        from dsgnav_lab.experiment.report import partial_plan

        done, missing = partial_plan(plan)
        if not done.rows:
            raise CliError(f"--partial: no row of {args.name} is done yet")
        md, js = experiment.render(done, args.results, missing)
        print(f"wrote {md} and {js} ({len(missing)} rows not done yet)")
        return 0
    for path in experiment.export(plan):  # done before, e.g. adopted just now
        print(f"experiment: exported {path}", file=sys.stderr)
    ray = None
    if args.ray:
        from dsgnav_lab.distributed import RayOptions

        ray = RayOptions(workers=1, address=args.ray_address)
    failed = experiment.run(plan, args.jobs, args.quiet, ray=ray)
    if failed:
        names = ", ".join(f"{j.kind} {j.name}" for j in failed)
        print(f"dsgnav experiment: not done: {names}; no page written", file=sys.stderr)
        return 1
    md, js = experiment.render(plan, args.results)
    print(f"wrote {md} and {js}")
    return 0
