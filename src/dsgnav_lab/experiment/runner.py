"""Doing the jobs of a plan that are not done: one after another in this process, or as
parallel processes (`--jobs N`) or Ray tasks (`--ray`), both through one scheduling loop
(`run_jobs`) over a backend that starts a job and reports the ones that ended."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Protocol

from dsgnav_lab.experiment.export import print_export
from dsgnav_lab.experiment.plan import Job, Plan
from dsgnav_lab.experiment.state import job_state, record_throughput
from dsgnav_lab.experiment.worker import interrupt, run_job, start_job


def run(p: Plan, jobs: int = 1, quiet: bool = False, ray: Any = None) -> list[Job]:
    """Do every job that is not done (trainings before the evaluations that need them);
    returns the jobs that failed (--jobs > 1, --ray) or were skipped because a dependency
    failed. `ray` (`dsgnav_lab.distributed.RayOptions`): every job a Ray task."""
    states = {j.name + j.kind: job_state(j, p.name) for j in p.jobs}
    todo = results_first([j for j in p.jobs if not states[j.name + j.kind].done])
    in_main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGTERM, interrupt) if in_main else None
    try:
        if ray is not None:
            from dsgnav_lab.distributed import ray_session

            with ray_session(ray) as session:
                return run_jobs(p, todo, RayBackend(session), quiet)
        if jobs > 1:
            return run_jobs(p, todo, SubprocessBackend(jobs), quiet)
        for i, job in enumerate(todo, 1):
            st = states[job.name + job.kind]
            note = f" ({st.state}: {st.detail})" if st.detail else f" ({st.state})"
            print(f"experiment: [{i}/{len(todo)}] {job.kind} {job.name}{note}", file=sys.stderr)
            start_job(job, p.name)
            run_job(job.dir, quiet)
            record_throughput(p.runs_dir, job)
            print_export(job)
        return []
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)


def results_first(todo: list[Job]) -> list[Job]:
    """`todo` with each evaluation moved up to just after the last training it needs (the
    trainings keep their order; one that needs none goes first), so a row's result comes
    as soon as it can."""
    todo_ids = {id(j) for j in todo}
    evals = [j for j in todo if j.kind == "eval"]
    out: list[Job] = []

    def add_ready() -> None:
        nonlocal evals
        placed = {id(j) for j in out}
        ready = [e for e in evals if all(id(d) in placed or id(d) not in todo_ids for d in e.deps)]
        out.extend(ready)
        evals = [e for e in evals if e not in ready]

    add_ready()
    for t in (j for j in todo if j.kind != "eval"):
        out.append(t)
        add_ready()
    return out + evals


def job_cpus(job: Job) -> int:
    """The CPUs a job takes: a training its `torch_threads`, an evaluation one."""
    if job.kind == "train":
        return max(1, int(job.inputs["train_config"].get("torch_threads", 1)))
    return 1


class Backend(Protocol):
    """Where the jobs of `run_jobs` run."""

    def running(self) -> int:
        """Jobs started and not yet reported as ended."""

    def fits(self, job: Job) -> bool:
        """Whether `job` may start now (its CPUs are free)."""

    def start(self, job: Job) -> None:
        """Start `job` (its job.json is written)."""

    def ended(self) -> list[tuple[Job, str | None]]:
        """Wait a moment; the jobs that ended since, each with why it failed (None: done)."""

    def stop(self) -> None:
        """Ctrl-C: ask every running job to stop (a training writes its checkpoint) and
        wait for them."""


def run_jobs(p: Plan, todo: list[Job], backend: Backend, quiet: bool) -> list[Job]:
    """Start each job of `todo` once its dependencies are done and the backend has room
    (an evaluation whose trainings are done before any training: its row, minutes, is on
    the page hours before the last training ends); returns the jobs that failed or were
    skipped because a dependency failed."""
    from tqdm import tqdm

    waiting, failed = list(todo), []
    bar = tqdm(total=len(todo), unit="job", desc=p.name, disable=quiet, file=sys.stderr)
    try:
        while waiting or backend.running():
            for job in sorted(waiting, key=lambda j: j.kind != "eval"):
                if any(d in failed for d in job.deps):
                    waiting.remove(job)
                    failed.append(job)
                    bar.update(1)
                elif backend.fits(job) and all((d.dir / "done.json").is_file() for d in job.deps):
                    waiting.remove(job)
                    start_job(job, p.name)
                    backend.start(job)
            for job, error in backend.ended():
                bar.update(1)
                if error is None:
                    record_throughput(p.runs_dir, job)
                    print_export(job)
                else:
                    failed.append(job)
                    bar.write(f"experiment: {job.kind} {job.name} failed {error}", file=sys.stderr)
    except KeyboardInterrupt:
        backend.stop()
        raise
    finally:
        bar.close()
    return failed


class SubprocessBackend:
    """Each job in its own process (`python -m dsgnav_lab.experiment.worker DIR`), at most
    `cpus` CPUs busy at a time (`job_cpus`; one asking for more runs alone), first fit in
    order; a child dies with this process; Ctrl-C is passed on and awaited."""

    POLL_S = 0.2

    def __init__(self, cpus: int) -> None:
        self.cpus = cpus
        self.procs: dict[subprocess.Popen, Job] = {}

    def running(self) -> int:
        return len(self.procs)

    def fits(self, job: Job) -> bool:
        busy = sum(job_cpus(j) for j in self.procs.values())
        return not self.procs or busy + job_cpus(job) <= self.cpus

    def start(self, job: Job) -> None:
        from dsgnav_lab.launch import die_with_parent

        with (job.dir / "log.txt").open("a") as log:
            proc = subprocess.Popen(
                [sys.executable, "-m", "dsgnav_lab.experiment.worker", str(job.dir)],
                stdout=log,
                stderr=subprocess.STDOUT,
                preexec_fn=die_with_parent,
            )
        self.procs[proc] = job

    def ended(self) -> list[tuple[Job, str | None]]:
        time.sleep(self.POLL_S)
        out = []
        for proc, job in list(self.procs.items()):
            if proc.poll() is None:
                continue
            del self.procs[proc]
            why = f"(exit status {proc.returncode}), see {job.dir / 'log.txt'}"
            out.append((job, None if proc.returncode == 0 else why))
        return out

    def stop(self) -> None:
        for proc in self.procs:
            proc.send_signal(signal.SIGINT)  # training writes its checkpoint, then exits
        for proc in self.procs:
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()


def _ray_job(job_dir: str, cwd: str) -> None:
    """A job as a Ray task: `run_job` in the driver's working directory (relative paths
    in specs and configs; on a cluster every machine needs the checkout and the runs
    directory at the same path, e.g. a shared file system)."""
    os.chdir(cwd)
    run_job(Path(job_dir), quiet=True)


class RayBackend:
    """Each job a Ray task with its CPU request (`job_cpus`), as many at once as the
    cluster (or the embedded instance: this machine's cores) has CPUs for. Ctrl-C cancels
    the running tasks (a training gets KeyboardInterrupt and writes its checkpoint)."""

    WAIT_S = 1.0

    def __init__(self, ray: Any) -> None:
        self.ray = ray
        self.task = ray.remote(max_retries=0)(_ray_job)
        self.refs: dict[Any, Job] = {}
        self.cwd = str(Path.cwd())

    def running(self) -> int:
        return len(self.refs)

    def fits(self, job: Job) -> bool:
        return True  # Ray queues a task until its CPUs are free

    def start(self, job: Job) -> None:
        ref = self.task.options(num_cpus=job_cpus(job)).remote(str(job.dir.resolve()), self.cwd)
        self.refs[ref] = job

    def ended(self) -> list[tuple[Job, str | None]]:
        if not self.refs:
            return []
        done, _ = self.ray.wait(list(self.refs), num_returns=1, timeout=self.WAIT_S)
        out = []
        for ref in done:
            job = self.refs.pop(ref)
            try:
                self.ray.get(ref)
            except self.ray.exceptions.RayError as e:
                first = str(e).strip().splitlines()[-1] if str(e).strip() else ""
                out.append((job, f"on Ray: {first}"))
                continue
            out.append((job, None))
        return out

    def stop(self) -> None:
        for ref in self.refs:
            self.ray.cancel(ref)  # KeyboardInterrupt in the task: checkpoint, then exit
        self.ray.wait(list(self.refs), num_returns=len(self.refs), timeout=60)
