"""A spec's `export`: every finished report copied to a file of its own (e.g. the
committed docs/calibration/v2/office_gcn.json), and every finished training's files to a
folder (e.g. models/ablations/{run}/seed{seed}), rewritten only when they changed."""

from __future__ import annotations

import sys
from pathlib import Path

from dsgnav.files import give_umask_mode, write_bytes_atomic
from dsgnav_lab.experiment.plan import Job, Plan

RUN_EXPORT_FILES = {"policy.pt": "policy.pt", "config.yaml": "train_config.yaml",
                    "train_log.csv": "train_log.csv"}  # fmt: skip
"""a training's files a run's `export` folder receives (file in the run -> name there;
the log last), with `learning_curve.png` drawn from the log"""


def _copy_if_changed(src: Path, dst: Path) -> bool:
    """Copy `src` to `dst` (atomically) unless `dst` already holds the same bytes."""
    data = src.read_bytes()
    if dst.is_file() and dst.read_bytes() == data:
        return False
    write_bytes_atomic(dst, data)
    return True


def export_job(job: Job) -> bool:
    """Copy a done evaluation's report to its export file, or a done training's files
    into its export folder, where they differ; True if anything was written."""
    if job.export is None or not (job.dir / "done.json").is_file():
        return False
    if job.kind == "eval":
        return _copy_if_changed(job.dir / "eval.json", job.export)
    wrote = [_copy_if_changed(job.dir / a, job.export / b) for a, b in RUN_EXPORT_FILES.items()]
    curve = job.export / "learning_curve.png"
    if wrote[-1] or not curve.is_file():  # a new log, or no picture of it yet
        from dsgnav_lab.figures.curves import plot_learning_curves

        cmd = f"dsgnav plot curve {job.export} --labels {job.name} --out {curve}"
        plot_learning_curves([job.export], [job.name], curve, command=cmd)
        give_umask_mode(curve)
        wrote.append(True)
    return any(wrote)


def print_export(job: Job) -> None:
    if export_job(job):
        print(f"experiment: exported {job.kind} {job.name} to {job.export}", file=sys.stderr)


def export(p: Plan) -> list[Path]:
    """Copy every done evaluation's report to its export file (the spec's `export`)
    where that file lacks it; returns the files written."""
    written = []
    for job in p.jobs:
        if export_job(job):
            written.append(job.export)
    return written
