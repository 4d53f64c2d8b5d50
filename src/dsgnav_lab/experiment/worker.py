"""One job of an experiment, done (or finished) in this process: `run_job`, also what
`python -m dsgnav_lab.experiment.worker JOB_DIR` runs for `--jobs N` and Ray.

Every job directory holds `job.json` (what the job is, written when it starts,
`start_job`), `progress.json` (one segment per process that worked on it: start, wall and
CPU time; a segment whose process was killed is closed at the next start from the files'
last write) and, written atomically last, `done.json` (git commit, wall and CPU time,
units of work). Training resumes from `checkpoint.pt` (`dsgnav_lab.train`, written every
`checkpoint_every_steps` and on Ctrl-C / SIGTERM); an evaluation keeps each finished
scene under `scenes/` and runs only the others. Evaluations run through
`dsgnav_lab.evaluate.evaluate`, the code of `dsgnav eval`."""

from __future__ import annotations

import json
import signal
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from dsgnav.config import from_dict
from dsgnav.files import read_json, write_json_atomic
from dsgnav_lab.experiment.plan import Job
from dsgnav_lab.experiment.state import git_commit, scenes_done, trained_step


def interrupt(signum: int, frame: Any) -> None:
    """A signal handler that stops the job the way Ctrl-C does (SIGTERM)."""
    raise KeyboardInterrupt


def _close_killed_segments(d: Path, segments: list[dict[str, Any]]) -> None:
    """A segment whose process was killed ends at the last write into its directory."""
    own = {"job.json", "progress.json", "log.txt"}  # rewritten by the new start itself
    files = [p for p in d.rglob("*") if p.is_file() and p.name not in own]
    last = max((p.stat().st_mtime for p in files), default=0.0)
    for s in segments:
        if "wall_s" not in s:
            s["wall_s"] = round(max(0.0, last - s["started"]), 2)
            s["cpu_s"] = s["wall_s"]  # unknown: one busy core is the honest upper bound
            s["end"] = "killed"


def run_job(job_dir: Path, quiet: bool = False) -> dict[str, Any]:
    """Do (or finish) the job described by `job_dir/job.json`; writes done.json last."""
    meta = json.loads((job_dir / "job.json").read_text())
    progress = read_json(job_dir / "progress.json") or {"segments": []}
    _close_killed_segments(job_dir, progress["segments"])
    if meta["kind"] == "train":
        start = trained_step(job_dir) if (job_dir / "checkpoint.pt").is_file() else 0
    else:
        start = sum(len(v) for v in scenes_done(job_dir).values())
    seg = {"started": time.time(), "start_units": start}
    progress["segments"].append(seg)
    write_json_atomic(job_dir / "progress.json", progress)
    t0, c0 = time.perf_counter(), time.process_time()
    seg["end"] = "failed"
    try:
        extra = _train(meta, job_dir, quiet) if meta["kind"] == "train" else _eval(job_dir, quiet)
        seg["end"] = "finished"
    except KeyboardInterrupt:
        seg["end"] = "interrupted"
        raise
    finally:
        seg["wall_s"] = round(time.perf_counter() - t0, 2)
        seg["cpu_s"] = round(time.process_time() - c0, 2)
        write_json_atomic(job_dir / "progress.json", progress)
    segs = progress["segments"]
    done = {
        "commit": git_commit(),
        "finished": datetime.now(UTC).isoformat(timespec="seconds"),
        "wall_s": round(sum(s["wall_s"] for s in segs), 2),
        "cpu_s": round(sum(s["cpu_s"] for s in segs), 2),
        "units": meta["units"],
        "work_units": meta["units"] - segs[0]["start_units"],
        "segments": len(segs),
        **extra,
    }
    write_json_atomic(job_dir / "done.json", done)
    return done


def _train(meta: dict[str, Any], d: Path, quiet: bool) -> dict[str, Any]:
    from dsgnav_lab.train import run_training
    from dsgnav_lab.train_config import TrainConfig

    cfg = from_dict(TrainConfig, meta["inputs"]["train_config"])
    resume = (d / "checkpoint.pt").is_file()
    summary = run_training(cfg, d, resume=resume, quiet=quiet)
    if not (d / "policy.pt").is_file():
        raise RuntimeError(f"{d}: training ended without policy.pt")
    return {"steps": summary["global_step"]}


def _eval(d: Path, quiet: bool) -> dict[str, Any]:
    from dataclasses import asdict

    from dsgnav_lab.evaluate import evaluate
    from policy_node.spec import resolve_policy

    meta = json.loads((d / "job.json").read_text())
    s = meta["inputs"]
    report = evaluate(
        resolve_policy(meta["work"]["policy"]),
        s["scenes"],
        episodes=s["episodes"],
        seed=s["seed"],
        generator=s["generator"],
        num_envs=s["num_envs"],
        greedy=s["greedy"],
        overrides=s["observation"],
        quiet=quiet,
        done=scenes_done(d),
        on_scene=lambda scene, recs: write_json_atomic(
            d / "scenes" / f"{scene}.json", [asdict(r) for r in recs]
        ),
    )
    write_json_atomic(d / "eval.json", report)
    return {"episodes": report["overall"]["episodes"]}


def start_job(job: Job, experiment: str) -> None:
    """Write the job's job.json: what it is, for the process that does it."""
    meta = {
        "kind": job.kind,
        "name": job.name,
        "experiment": experiment,
        "key": job.key,
        "inputs": job.inputs,
        "work": job.work,
        "cost": job.cost,
        "units": job.units,
        "command": job.command,
    }
    write_json_atomic(job.dir / "job.json", meta)


def main(argv: list[str]) -> int:
    """`python -m dsgnav_lab.experiment.worker JOB_DIR`: one job, quietly (SIGTERM = Ctrl-C).

    SIGINT is the parent's stop request, so the job takes it even where it was started
    with SIGINT ignored (an experiment launched in the background by a script inherits
    that, and an evaluation ran on until the parent killed it a minute later)."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, interrupt)
    try:
        run_job(Path(argv[0]), quiet=True)
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
