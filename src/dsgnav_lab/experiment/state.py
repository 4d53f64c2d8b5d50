"""Where each job stands (`job_state`: done, partial, stale, missing, with what is left)
and what the rest will cost (`dry_run`: CPU seconds per unit measured here in
`runs/.throughput.json`, or `default_costs.yaml` until a kind of work was measured)."""

from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from dsgnav.config import load_yaml
from dsgnav.files import read_json, write_json_atomic
from dsgnav_lab.experiment.plan import Job, Plan, describe_changes

THROUGHPUT = ".throughput.json"
UNITS = {"train": "steps", "eval": "episodes"}
DONE, OLDER, PARTIAL, STALE, MISSING = "done", "done-at-older-commit", "partial", "stale", "missing"


@dataclass
class DefaultCosts:
    """default_costs.yaml: measured rates with their dates, in a data file of their own."""

    cost: dict[str, float] = field(default_factory=dict)
    """CPU seconds per unit of a kind of work (`train:gcn` steps, `eval:<policy>` episodes)"""
    relative: dict[str, list[Any]] = field(default_factory=dict)
    """kind -> [another kind, factor]: estimated from that kind's rate until measured"""


@cache
def default_costs() -> DefaultCosts:
    return load_yaml(DefaultCosts, Path(__file__).with_name("default_costs.yaml"))


def _git(where: Path | str, *args: str) -> str:
    """The output of `git -C where ARGS` (CalledProcessError, OSError when it fails)."""
    return subprocess.run(
        ["git", "-C", str(where), *args], capture_output=True, text=True, check=True
    ).stdout.strip()


@cache
def git_commit() -> str:
    """HEAD of the code's repository, `-dirty` if tracked files differ; `unknown` outside git."""
    root = Path(__file__).resolve().parents[3]  # the repository
    try:
        head = _git(root, "rev-parse", "HEAD")
        dirty = _git(root, "status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("-dirty" if dirty else "")


def file_commit(path: Path) -> str:
    """The commit `path` was last committed at (`git log -1 --format=%H -- PATH`), or
    `uncommitted` when it is not tracked, differs from that commit or is outside git."""
    path = path.resolve()
    try:
        log = _git(path.parent, "log", "-1", "--format=%H", "--", path.name)
        changed = _git(path.parent, "status", "--porcelain", "--", path.name)
    except (OSError, subprocess.CalledProcessError):
        return "uncommitted"
    return log if log and not changed else "uncommitted"


@dataclass
class State:
    state: str
    detail: str = ""
    left: int = 0
    """units still to do"""

    @property
    def done(self) -> bool:
        return self.state in (DONE, OLDER)


def trained_step(d: Path) -> int:
    from policy_node.policies import CheckpointError, load_checkpoint

    try:
        return int(load_checkpoint(d / "checkpoint.pt").raw.get("global_step", 0))
    except CheckpointError:
        return 0


def scenes_done(d: Path) -> dict[str, list]:
    from dsgnav_lab.evaluate import EpisodeRecord

    out = {}
    for p in sorted((d / "scenes").glob("*.json")):
        recs = read_json(p)
        if recs is not None:
            out[p.stem] = [EpisodeRecord(**r) for r in recs]
    return out


def job_state(job: Job, experiment: str) -> State:
    """done | done-at-older-commit | partial | stale | missing, with what is left to do."""
    done = read_json(job.dir / "done.json")
    if done is not None:
        if done.get("adopted_from"):
            return State(DONE, f"adopted from {done['adopted_from']}")
        if done.get("commit") != git_commit():
            return State(OLDER, f"made at {str(done.get('commit'))[:12]}")
        return State(DONE)
    if job.kind == "train" and (job.dir / "checkpoint.pt").is_file():
        step = trained_step(job.dir)
        return State(PARTIAL, f"checkpoint at step {step:,}", max(0, job.units - step))
    if job.kind == "eval":
        n = len(scenes_done(job.dir))
        if n:
            per = job.units // len(job.inputs["scenes"])
            left = job.units - n * per
            return State(PARTIAL, f"{n}/{len(job.inputs['scenes'])} scenes", left)
    older = []
    pattern = re.compile(re.escape(job.name) + r"-[0-9a-f]{12}$")
    for d in job.dir.parent.glob(f"{job.name}-*"):
        meta = read_json(d / "job.json")
        if d != job.dir and pattern.match(d.name) and meta and meta.get("experiment") == experiment:
            older.append((d.stat().st_mtime, meta))
    if older:
        meta = max(older, key=lambda t: t[0])[1]
        return State(STALE, describe_changes(meta["inputs"], job.inputs), job.units)
    return State(MISSING, "", job.units)


def _rates(runs_dir: Path) -> dict[str, dict[str, float]]:
    return read_json(runs_dir / THROUGHPUT) or {}


def cost_per_unit(runs_dir: Path, kind: str) -> tuple[float, bool]:
    """CPU seconds per unit of a kind of work, and whether it was measured here."""
    r = _rates(runs_dir).get(kind)
    if r and r.get("units", 0) > 0 and r.get("cpu_s", 0) > 0:
        return r["cpu_s"] / r["units"], True
    defaults = default_costs()
    if kind in defaults.relative:
        base, factor = defaults.relative[kind]
        return cost_per_unit(runs_dir, base)[0] * factor, False
    return defaults.cost.get(kind, defaults.cost["eval:gcn"]), False


def record_throughput(runs_dir: Path, job: Job) -> None:
    done = read_json(job.dir / "done.json") or {}
    if not done.get("cpu_s"):
        return
    rates = _rates(runs_dir)
    r = rates.setdefault(job.cost, {"units": 0, "cpu_s": 0.0})
    r["units"] += done.get("work_units", job.units)
    r["cpu_s"] = round(r["cpu_s"] + done["cpu_s"], 3)
    write_json_atomic(runs_dir / THROUGHPUT, rates)


def duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def dry_run(p: Plan, jobs: int = 1, adoptable: dict[str, Path] | None = None) -> str:
    """One line per job: state, what it is, work left and its estimated CPU time; a job in
    `adoptable` (job key -> report, what `adopt(write=False)` found) shows as done."""
    lines, total, defaults, todo = [], 0.0, set(), 0
    for job in p.jobs:
        st = job_state(job, p.name)
        if not st.done and job.key in (adoptable or {}):
            st = State(DONE, f"would adopt {adoptable[job.key]}")
        todo += not st.done
        est = ""
        if not st.done:
            per, measured = cost_per_unit(p.runs_dir, job.cost)
            total += st.left * per
            est = f"~{duration(st.left * per)}" + ("" if measured else "*")
            if not measured:
                defaults.add(job.cost)
        left = f"{st.left:,} {UNITS[job.kind]}" if not st.done else "-"
        detail = f"  ({st.detail})" if st.detail else ""
        lines.append(
            f"  {st.state:<20} {job.kind:<5} {job.name:<26} {left:>15} {est:>10}  {job.dir}{detail}"
        )
    head = (
        f"experiment {p.name} ({p.path}): {len(p.jobs)} jobs, {todo} to run, estimated CPU "
        f"time {duration(total)}"
    )
    if jobs > 1 and todo:
        head += f" (with --jobs {jobs}: at best {duration(total / min(jobs, todo))} wall)"
    out = [head, *lines]
    if defaults:
        out.append(
            f"  * default rate: nothing measured yet for {', '.join(sorted(defaults))} "
            f"(measured rates go to {p.runs_dir / THROUGHPUT})"
        )
    return "\n".join(out)
