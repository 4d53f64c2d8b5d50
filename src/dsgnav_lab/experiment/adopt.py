"""Results made elsewhere taken as a plan's own: `adopt` takes `dsgnav eval --json`
reports that are exactly an evaluation job's result (`adoption_problems`), and
`adopt_trainings` a run's exported folder (`--adopt models/`) that is exactly a training
job's (`train_adoption_problems`), so the same work is never computed twice; their
done.json says where they came from."""

from __future__ import annotations

import functools
import hashlib
import json
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from dsgnav.config import ConfigError, from_dict, load_yaml, to_dict
from dsgnav.files import write_bytes_atomic, write_json_atomic
from dsgnav_lab import stats
from dsgnav_lab.experiment.export import RUN_EXPORT_FILES
from dsgnav_lab.experiment.plan import (
    Job,
    Plan,
    describe_changes,
    file_sha256,
    keyed_train_config,
    short,
)
from dsgnav_lab.experiment.state import file_commit, job_state
from dsgnav_lab.experiment.worker import start_job
from policy_node.spec import named_kind

REPORT_KEYS = ("policy", "settings", "overall", "scenes", "episodes")
"""the keys of a `dsgnav eval --json` report"""
_MISSING = object()


def learned_policy(policy: str) -> bool:
    """Whether a row's or report's policy text is a checkpoint (not a policy name)."""
    return named_kind(policy) is None


def _reports(source: Path) -> list[tuple[Path, dict[str, Any]]]:
    """Every `dsgnav eval` report in `source` (a report, or a folder: *.json, recursively)."""
    if source.is_file():
        files = [source]
    elif source.is_dir():
        files = sorted(source.rglob("*.json"))
    else:
        raise FileNotFoundError(f"--adopt {source}: no such file or folder")
    out = []
    for f in files:
        try:
            report = json.loads(f.read_bytes())
        except (OSError, ValueError):
            continue
        if isinstance(report, dict) and all(k in report for k in REPORT_KEYS):
            if isinstance(report["settings"], dict) and isinstance(report["episodes"], list):
                out.append((f, report))
    return out


def _candidate(job: Job, report: dict[str, Any]) -> bool:
    """A report of the job's policy on the job's scenes (in any order): worth a reason
    when it is refused."""
    policy, scenes = report["policy"], report["settings"].get("scenes")
    mine = job.work["policy"]
    if not isinstance(policy, str) or not isinstance(scenes, list):
        return False
    if learned_policy(mine):
        same = learned_policy(policy) and _same_checkpoint(job, Path(policy))
    else:
        same = policy == mine
    return same and sorted(map(str, scenes)) == sorted(job.inputs["scenes"])


def _same_checkpoint(job: Job, theirs: Path) -> bool:
    """Whether a report's checkpoint path is the job's: the same file, or the same file of a
    training of the job's key in another job cache (`--runs`): a report names its policy
    by the cache it was made in (`runs/<job directory>/policy.pt`), and a training's job
    directory ends in its key. The file's sha256 is compared after (`adoption_problems`)."""
    mine = Path(job.work["policy"])
    if theirs.resolve() == mine.resolve():
        return True
    train = job.deps[0] if job.deps else None
    return (
        train is not None
        and theirs.name == mine.name
        and theirs.parent.name.endswith(f"-{train.key[:12]}")
    )


def adoption_problems(
    job: Job, report: dict[str, Any], checkpoint: Path | None = None
) -> tuple[list[str], list[str]]:
    """Why `report` (of the job's policy and scenes, `_candidate`) is not the result of
    evaluation `job`: empty when it is exactly, with notes on what differs without
    changing a result (a scripted policy's num_envs; a checkpoint known by its path only).

    Compared: scenes and their order, episodes, episode seed, generator version, greedy,
    the observation overrides, num_envs for a learned policy (its batched inference can
    change the sampled actions; a scripted or privileged policy keeps its own state and
    random stream per episode, `dsgnav_lab.evaluate.run_episodes`), the checkpoint's
    sha256 and training generator where the report records them, and every episode:
    scene x episode_seed(seed, i) in order, its metrics, the report's actions digest and
    every measure the results page reads. `checkpoint`: the file the job's policy will be
    (a training about to be adopted), where it is not there yet."""
    from dsgnav_lab.evaluate import EpisodeRecord, actions_digest, episode_seed

    s, want = report["settings"], job.inputs
    problems, notes = [], []
    for key, theirs in (
        ("scenes", "scenes"),
        ("episodes", "episodes"),
        ("seed", "seed"),
        ("generator", "generator"),
        ("greedy", "greedy"),
        ("observation", "observation_overrides"),
    ):
        got = s.get(theirs, _MISSING)
        if got is _MISSING:
            problems.append(f"no {theirs} recorded")
        elif got != want[key]:
            if key == "scenes":
                problems.append("the scenes in another order")
            else:
                problems.append(f"{theirs} {short(got)}, the job's {short(want[key])}")
    n_envs = s.get("num_envs")
    if n_envs != want["num_envs"]:
        if learned_policy(job.work["policy"]):
            problems.append(
                f"num_envs {n_envs}, the job's {want['num_envs']}: a learned policy's batched "
                "inference can change its sampled actions"
            )
        else:
            notes.append(
                f"num_envs {n_envs} (the job's {want['num_envs']}: a scripted policy's "
                "episodes do not depend on it)"
            )
    if learned_policy(job.work["policy"]):
        ckpt = checkpoint or Path(job.work["policy"])
        weights = ckpt.with_name("policy.pt")  # a checkpoint.pt row: its training's weights
        if ckpt.is_file():
            sha = s.get("checkpoint_sha256")
            if sha is None:
                notes.append("the checkpoint matched by its path (the report records no sha256)")
            elif sha != file_sha256(ckpt):
                problems.append(f"checkpoint_sha256 {sha[:12]}: another file than {ckpt}")
        elif ckpt.name == "checkpoint.pt" and weights.is_file() and "checkpoint_sha256" not in s:
            # an adopted training keeps no checkpoint.pt (its export has none); its run
            # directory, which the report names, is named by the training's key
            notes.append(f"{ckpt} matched by its path (not kept by the adopted training)")
            ckpt = weights
        else:
            problems.append(f"no checkpoint {ckpt} to compare")
        trained = s.get("trained_on_generator")
        if ckpt.is_file() and trained is not None:
            from policy_node.policies import load_checkpoint

            if trained != load_checkpoint(ckpt).generator:
                problems.append(f"trained_on_generator {trained}: another checkpoint")
    episodes = report["episodes"]
    n = len(want["scenes"]) * want["episodes"]
    expected = [
        (scene, episode_seed(want["seed"], i))
        for scene in want["scenes"]
        for i in range(want["episodes"])
    ]
    got = [(e.get("scene"), e.get("seed")) if isinstance(e, dict) else None for e in episodes]
    if problems:  # its settings differ: what its episodes are follows from them
        pass
    elif len(episodes) != n:
        problems.append(f"{len(episodes)} episodes, the job's {n}")
    elif got != expected:
        k = next(i for i, (a, b) in enumerate(zip(got, expected, strict=True)) if a != b)
        problems.append(
            f"episode {k} is {got[k]}, not {expected[k]} (scene, episode_seed(seed, i))"
        )
    elif not all(isinstance(e.get("metrics"), dict) and e["metrics"] for e in episodes):
        problems.append("an episode without metrics")
    elif "actions_digest" in s and s["actions_digest"] != actions_digest(
        [EpisodeRecord(e["scene"], e["seed"], e.get("actions", [])) for e in episodes]
    ):
        problems.append("its episodes do not give its actions_digest (edited or mixed up)")
    missing = [k for k in (*stats.METRICS, *stats.DIAGNOSTICS) if k not in report["overall"]]
    if missing:
        problems.append(f"no {missing[0]} (an older dsgnav eval's report)")
    return problems, notes


def adopt(p: Plan, source: str | Path, write: bool = True) -> tuple[dict[str, Path], list[str]]:
    """Take the trainings exported in `source` (`adopt_trainings`), then the `dsgnav eval`
    reports in it (a report or a folder of them) as the
    results of the evaluations of `p` that are not done and whose report one is exactly
    (`adoption_problems`): its bytes become the job's eval.json, with a done.json that
    records `adopted_from` (the file), `commit` (the commit that file was last committed
    at, or `uncommitted`) and no wall or CPU time (unknown). A report of the job's export
    file is preferred. `write=False` (--dry-run) only finds them.

    Returns {job key: the report} and one line per adopted job and, for a job left
    without a report, one per refused candidate (a report of its policy on its scenes)
    with the reasons. The report does not record the office generator's parameters or
    the observation version: adopting takes them to be this code's (done.json says so)."""
    reports = _reports(Path(source))
    adopted, lines = adopt_trainings(p, source, write)
    for job in p.jobs:
        if job.kind != "eval" or job.key in adopted or job_state(job, p.name).done:
            continue
        found = [(f, r) for f, r in reports if _candidate(job, r)]
        if job.export is not None:
            found.sort(key=lambda c: c[0].resolve() != job.export.resolve())
        refused, match = [], None
        dep = job.deps[0] if job.deps else None
        ckpt = None  # a training adopted only in a dry run: its files are not copied yet
        if dep is not None and dep.key in adopted and not write:
            ckpt = adopted[dep.key] / Path(job.work["policy"]).name
        for f, r in found:
            problems, notes = adoption_problems(job, r, ckpt)
            if not problems:
                match = f, notes
                break
            refused.append(f"experiment: refused {f} for eval {job.name}: {'; '.join(problems)}")
        if match is None:
            lines += refused
            continue
        f, notes = match
        commit = file_commit(f)
        if write:
            _adopt(job, p.name, f, commit, notes)
        adopted[job.key] = f
        where = "uncommitted" if commit == "uncommitted" else f"committed at {commit[:12]}"
        lines.append(
            f"experiment: {'adopted' if write else 'would adopt'} {f} ({where}) as eval "
            f"{job.name}" + "".join(f"; {n}" for n in notes)
        )
    return adopted, lines


def _run_folders(source: Path) -> list[Path]:
    """Every folder in `source` holding an exported training (policy.pt, train_config.yaml)."""
    if not source.is_dir():
        return []
    found = {
        f.parent for f in source.rglob("train_config.yaml") if (f.parent / "policy.pt").is_file()
    }
    return sorted(found)


def _needs_checkpoint(p: Plan, train: Job) -> bool:
    """Whether an evaluation not done yet reads this training's checkpoint.pt
    (`weights: checkpoint`), which an export does not hold, and has no exported report
    to be adopted from."""
    return any(
        train in j.deps
        and Path(j.work["policy"]).name == "checkpoint.pt"
        and not job_state(j, p.name).done
        and not (j.export is not None and j.export.is_file())
        for j in p.jobs
        if j.kind == "eval"
    )


@functools.lru_cache(maxsize=4096)
def _exported_config(path: str, size: int, mtime_ns: int) -> dict[str, Any]:
    """The keyed config of an exported train_config.yaml, read once per file version (its
    path, size and mtime): an adoption compares every job with every exported folder
    (jobs x folders reads). Compared only, never changed."""
    from dsgnav_lab.train_config import TrainConfig

    return keyed_train_config(to_dict(load_yaml(TrainConfig, path)))


def train_adoption_problems(job: Job, folder: Path, need_checkpoint: bool = False) -> list[str]:
    """Why the training exported in `folder` (a run's `export`: policy.pt, train_config.yaml,
    train_log.csv) is not the finished training `job`: empty when it is. Compared: the
    config file and the config policy.pt records, each resolved by the one config system
    and keyed as the job is (`keyed_train_config`); the step policy.pt was saved at
    against the job's total_steps; the log's last step against that step."""
    from dsgnav_lab.train_config import TrainConfig
    from dsgnav_lab.train_log import read_train_log
    from policy_node.policies import CheckpointError, load_checkpoint

    missing = [b for b in RUN_EXPORT_FILES.values() if not (folder / b).is_file()]
    if missing:
        return [f"no {missing[0]}"]
    mine = job.inputs["train_config"]
    problems = []
    try:
        f = folder / "train_config.yaml"
        st = f.stat()
        cfg = _exported_config(str(f.resolve()), st.st_size, st.st_mtime_ns)
    except ConfigError as e:
        return [f"train_config.yaml: {e}"]
    if cfg != mine:  # another training: nothing more to read (jobs x folders are tried)
        return [f"train_config.yaml: {describe_changes(cfg, mine)}"]
    try:
        ck = load_checkpoint(folder / "policy.pt")
        recorded = keyed_train_config(to_dict(from_dict(TrainConfig, ck.raw["train_config"])))
    except (CheckpointError, ConfigError, KeyError, TypeError) as e:
        return [*problems, f"policy.pt: no training config recorded ({e})"]
    if recorded != mine:
        problems.append(
            f"policy.pt was trained from another config: {describe_changes(recorded, mine)}"
        )
    # a config written before a field existed reads that field's new default: the generator
    # an old checkpoint records (version 1 when it records none) is what it was trained on
    wanted = int(mine.get("env", {}).get("sim", {}).get("generator", ck.generator))
    if ck.generator != wanted:
        problems.append(
            f"policy.pt was trained on office generator v{ck.generator}, the job's is v{wanted}"
        )
    step = int(ck.raw.get("global_step", 0))
    if step < job.units:
        problems.append(f"policy.pt saved at step {step:,}, before the job's {job.units:,}")
    rows = read_train_log(folder / "train_log.csv")
    last = int(float(rows[-1]["global_step"])) if rows else 0
    if last != step:
        problems.append(f"train_log.csv ends at step {last:,}, policy.pt at step {step:,}")
    if not problems and need_checkpoint and not (folder / "checkpoint.pt").is_file():
        problems.append(
            "an evaluation of this spec reads its checkpoint.pt (`weights: checkpoint`), "
            "which is not there"
        )
    return problems


def adopt_trainings(
    p: Plan, source: str | Path, write: bool = True
) -> tuple[dict[str, Path], list[str]]:
    """Take the trainings exported in `source` (a run's `export` folder, e.g. the committed
    models/) as the trainings of `p` that are not done and that one is exactly
    (`train_adoption_problems`): its files are copied into the job's directory, with a
    done.json that records `adopted_from` (the folder), `commit` (the commit its
    policy.pt was last committed at, or `uncommitted`), the training's wall time its log
    records and no CPU time (unknown). The job's export folder is preferred. Evaluations
    of the adopted policy are then run, or adopted by `adopt`, as any other. Returns
    {job key: the folder} and one line per adopted job and per refused candidate (its
    export folder, or a folder of its config)."""
    folders = _run_folders(Path(source))
    adopted: dict[str, Path] = {}
    lines = []
    for job in p.trains.values():
        if job_state(job, p.name).done:
            continue
        cands = folders
        if job.export is not None:
            mine = [f for f in folders if f.resolve() == job.export.resolve()]
            cands = mine + [f for f in folders if f not in mine]
        need = _needs_checkpoint(p, job)
        refused, match = [], None
        for f in cands:
            problems = train_adoption_problems(job, f, need)
            if not problems:
                match = f
                break
            mine = job.export is not None and f.resolve() == job.export.resolve()
            if mine or not problems[0].startswith(("train_config.yaml", "no ")):
                refused.append(  # its export, or a training of its config
                    f"experiment: refused {f} for train {job.name}: {'; '.join(problems)}"
                )
        if match is None:
            lines += refused
            continue
        commit = file_commit(match / "policy.pt")
        if write:
            _adopt_train(job, p.name, match, commit)
        adopted[job.key] = match
        where = "uncommitted" if commit == "uncommitted" else f"committed at {commit[:12]}"
        lines.append(
            f"experiment: {'adopted' if write else 'would adopt'} {match} ({where}) as train "
            f"{job.name}"
        )
    return adopted, lines


def _adopt_train(job: Job, experiment: str, folder: Path, commit: str) -> None:
    from dsgnav_lab.train_log import read_train_log

    start_job(job, experiment)
    copies = {b: a for a, b in RUN_EXPORT_FILES.items()}
    if (folder / "checkpoint.pt").is_file():
        copies["checkpoint.pt"] = "checkpoint.pt"
    for theirs, mine in copies.items():
        write_bytes_atomic(job.dir / mine, (folder / theirs).read_bytes())
    rows = read_train_log(folder / "train_log.csv")
    wall = rows[-1].get("wall_s") if rows else None
    write_json_atomic(
        job.dir / "done.json",
        {
            "adopted_from": str(folder),
            "commit": commit,
            "adopted": datetime.now(UTC).isoformat(timespec="seconds"),
            "sha256": file_sha256(folder / "policy.pt"),
            "wall_s": float(wall) if wall not in (None, "", "None") else None,
            "wall_from": "train_log.csv (the training's own wall time, summed over segments)",
            "cpu_s": None,
            "units": job.units,
            "work_units": 0,
            "segments": 0,
            "steps": int(float(rows[-1]["global_step"])) if rows else 0,
            "assumed": "the export records neither the office generator's parameters nor "
            "the observation version: taken to be those of the adopting code (inputs.versions "
            "of job.json)",
        },
    )


def _adopt(job: Job, experiment: str, report: Path, commit: str, notes: list[str]) -> None:
    data = report.read_bytes()
    start_job(job, experiment)
    write_bytes_atomic(job.dir / "eval.json", data)
    write_json_atomic(
        job.dir / "done.json",
        {
            "adopted_from": str(report),
            "commit": commit,
            "adopted": datetime.now(UTC).isoformat(timespec="seconds"),
            "sha256": hashlib.sha256(data).hexdigest(),
            "wall_s": None,
            "cpu_s": None,
            "units": job.units,
            "work_units": 0,
            "segments": 0,
            "episodes": json.loads(data)["overall"]["episodes"],
            "notes": notes,
            "assumed": "the report records neither the office generator's parameters nor "
            "the observation version: taken to be those of the adopting code (inputs.versions "
            "of job.json)",
        },
    )
