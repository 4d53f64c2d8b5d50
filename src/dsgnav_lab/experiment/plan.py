"""The jobs of an experiment and their keys: one training job per (run, training seed),
one evaluation job per (row, training seed), each with a directory in the cache named by
the sha256 of everything its result depends on (`job_key`)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from dsg_node.observation import OBS_FLAGS
from dsgnav.config import ConfigError, from_dict, to_dict
from dsgnav.files import read_json
from dsgnav_lab.experiment.spec import (
    EvalSpec,
    ExperimentSpec,
    RunSpec,
    export_name,
    load_spec,
    spec_path,
)
from policy_node.atarinet import VisuomotorConfig
from policy_node.spec import named_kind, policy_names


@dataclass
class Job:
    """One training run or one evaluation, cached in `dir` under its key."""

    kind: Literal["train", "eval"]
    name: str
    dir: Path
    key: str
    inputs: dict[str, Any]
    """everything the key hashes"""
    work: dict[str, Any]
    """what running it needs beyond the inputs"""
    cost: str
    """kind of work for the throughput table (train:gcn, eval:<policy kind>)"""
    units: int
    """training steps or evaluation episodes"""
    command: str
    """the stand-alone dsgnav command that does the same"""
    deps: list[Job] = field(default_factory=list)
    export: Path | None = None
    """an evaluation's report is also copied here once done (the spec's `export`); a
    training's files into this folder (its run's `export`)"""


@dataclass
class Row:
    spec: EvalSpec
    evals: dict[int | None, Job]
    """training seed (None: the policy was not trained here) -> evaluation job"""
    trains: dict[int, Job] = field(default_factory=dict)
    checkpoint: str | None = None


@dataclass
class Plan:
    name: str
    path: Path
    spec: ExperimentSpec
    runs_dir: Path
    trains: dict[tuple[str, int], Job]
    rows: list[Row]

    @property
    def jobs(self) -> list[Job]:
        return [*self.trains.values(), *(j for r in self.rows for j in r.evals.values())]


NEUTRAL_FIELDS: dict[str, Any] = {
    "ppo.seq_len": 0,  # recurrent agents (issue 13); 0 = what the GCN always did
    "env.visual": "",  # image observations (issue 13); "" = graph observations
    # the image network (issue 13): a graph run does not use it, so only its defaults
    # are neutral (a changed image network is a new key even for a graph run)
    "visuomotor": json.loads(json.dumps(to_dict(VisuomotorConfig()))),
    # the learner's round 2 (issue 27): each off = the observation and training before it
    "env.coverage_reward": 0.0,
    "env.graph_sensors": [],
    "model.critic_privileged": 0,
    "env.observation.reveal_neighbours": False,
    "env.observation.frontier_feature": False,
    "env.observation.room_memory": False,
    "env.observation.room_links": False,
    "dagger": {"rounds": 0, "episodes_per_round": 8, "expert_decay": 0.5},
}
"""TrainConfig fields added after results were cached, with the value that does what the
code did before the field existed: a config holding that value is keyed as if the field
were not there, so a new option does not make every cached run stale (another value is
a new key). Never list a field whose neutral value changes behaviour."""


def keyed_train_config(cfg: dict[str, Any]) -> dict[str, Any]:
    """A resolved TrainConfig dict without the `NEUTRAL_FIELDS` at their neutral values
    (what a training job's key hashes; from_dict restores them as defaults)."""
    out = json.loads(json.dumps(cfg))
    for dotted, neutral in NEUTRAL_FIELDS.items():
        *parents, leaf = dotted.split(".")
        d = out
        for k in parents:
            d = d.get(k, {}) if isinstance(d, dict) else {}
        if isinstance(d, dict) and leaf in d and d[leaf] == neutral:
            del d[leaf]
    return out


def method_of(train_config: dict[str, Any]) -> str:
    """The kind of policy a training config makes, for its cost: gcn, gcn_unpruned (a
    mean-pool readout: whole graphs, nothing pruned) or the image input."""
    visual = train_config.get("env", {}).get("visual")
    if visual:
        return str(visual)
    return "gcn_unpruned" if train_config.get("model", {}).get("readout") == "mean_pool" else "gcn"


def job_key(inputs: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()


def versions(generator: int) -> dict[str, Any]:
    """What a result depends on beyond its config: the generator and the observation."""
    from dsg_node.observation import OBSERVATION_VERSION
    from sim_node.layout import GENERATORS

    if generator not in GENERATORS:
        raise ConfigError(f"generator version {generator} is unknown (known: {list(GENERATORS)})")
    return {
        "generator": generator,
        "generator_params": to_dict(GENERATORS[generator]),
        "observation": OBSERVATION_VERSION,
    }


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def resolve_run(name: str, run: RunSpec, seed: int) -> Any:
    """The full TrainConfig of run `name` with training seed `seed` (ConfigError naming
    the key when the config, an override or the combination is bad)."""
    from dsgnav_lab.train_config import TrainConfig, model_config, train_config

    try:
        base = to_dict(train_config(run.config))
    except ConfigError as e:
        raise ConfigError(f"runs.{name}.config: {e}") from e
    merged = _merge(base, run.overrides)
    merged["ppo"] = {**merged.get("ppo", {}), "seed": seed}
    cfg = from_dict(TrainConfig, merged, prefix=f"runs.{name}.overrides.")
    try:
        model_config(cfg)
    except ConfigError as e:
        raise ConfigError(f"runs.{name}: {e}") from e
    return cfg


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _eval_command(policy: str, e: EvalSpec, out: Path) -> str:
    flags = [
        f"--policy {policy}",
        f"--scenes {','.join(e.scenes)}",
        f"--episodes {e.episodes}",
        f"--seed {e.seed}",
        f"--generator {e.generator}",
        f"--num-envs {e.num_envs}",
    ]
    if e.greedy:
        flags.append("--greedy")
    for k, v in e.observation.items():
        flag = "--" + k.replace("_", "-")
        if k in OBS_FLAGS:
            flags += [flag] if v else []
        else:
            flags.append(f"{flag} {v}")
    return "dsgnav eval " + " ".join(flags) + f" --json {out / 'eval.json'}"


def cached_dir(d: Path, key: str) -> Path:
    """A job's directory: its own or, if it has none yet, a finished one of the same key
    made under another name (the same work, e.g. a row another spec shares)."""
    if d.is_dir():
        return d
    for other in sorted(d.parent.glob(f"*-{key[:12]}")):
        meta = read_json(other / "job.json")
        if meta and meta.get("key") == key and (other / "done.json").is_file():
            return other
    return d


def plan(name: str, runs_dir: str | Path = "runs") -> Plan:
    """Every job of experiment `name` (a spec name or a .yaml path), checked; errors name
    the spec file (ConfigError)."""
    path = spec_path(name)
    spec = load_spec(path)
    runs_dir = Path(runs_dir)
    try:
        trains = {
            (run, seed): _train_job(run, rs, seed, runs_dir)
            for run, rs in spec.runs.items()
            for seed in rs.seeds
        }
        rows = [_row(spec, i, trains, runs_dir) for i in range(len(spec.evals))]
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from e
    return Plan(path.stem, path, spec, runs_dir, trains, rows)


def _train_job(run: str, rs: RunSpec, seed: int, runs_dir: Path) -> Job:
    """The training of `run` with one training seed, keyed by its resolved config."""
    cfg = resolve_run(run, rs, seed)
    inputs = {
        "train_config": keyed_train_config(to_dict(cfg)),
        "versions": versions(cfg.env.sim.generator),
    }
    key = job_key(inputs)
    d = cached_dir(runs_dir / f"{run}-seed{seed}-{key[:12]}", key)
    return Job(
        kind="train",
        name=f"{run}-seed{seed}",
        dir=d,
        key=key,
        inputs=inputs,
        work={},
        cost=f"train:{method_of(to_dict(cfg))}",
        units=cfg.ppo.total_steps,
        command=f"dsgnav train {d / 'config.yaml'} --out {d}",
        export=Path(rs.export.format(run=run, seed=seed)) if rs.export else None,
    )


def _row(spec: ExperimentSpec, i: int, trains: dict[tuple[str, int], Job], runs_dir: Path) -> Row:
    """Row `i` of the spec: one evaluation job per training seed of its policy (one for a
    policy not trained here), keyed by its settings and its policy's key (its training
    job's key, a checkpoint file's sha256 or a policy name)."""
    from sim_node.scene import parse_scene_name

    e = spec.evals[i]
    try:
        vers = versions(e.generator)
        for s in e.scenes:
            parse_scene_name(s, e.generator)
    except ValueError as err:
        raise ConfigError(f"evals[{i}]: {err}") from err
    settings = {
        "scenes": list(e.scenes),
        "episodes": e.episodes,
        "seed": e.seed,
        "generator": e.generator,
        "num_envs": e.num_envs,
        "greedy": e.greedy,
        "observation": dict(e.observation),
        "versions": vers,
    }
    pattern = e.export or spec.export
    row = Row(e, {})
    if e.policy in spec.runs:
        targets = [(s, trains[(e.policy, s)]) for s in spec.runs[e.policy].seeds]
    elif e.weights != "policy":
        raise ConfigError(
            f"evals[{i}].weights: {e.weights!r} needs a run of this spec as its policy, "
            f"not {e.policy!r}"
        )
    elif named_kind(e.policy) is not None:
        targets = [(None, None)]
    elif Path(e.policy).is_file():
        targets = [(None, None)]
        row.checkpoint = e.policy
    else:
        raise ConfigError(
            f"evals[{i}].policy: {e.policy!r} is neither a run of this spec, a "
            f"policy name ({', '.join(policy_names())}) nor a checkpoint file"
        )
    for seed, train in targets:
        if train is not None:
            policy, policy_key = str(train.dir / "policy.pt"), f"run:{train.key}"
            if e.weights == "checkpoint":  # keys of `policy` rows stay as they were
                policy, policy_key = str(train.dir / "checkpoint.pt"), f"{policy_key}:ckpt"
            cost = method_of(train.inputs["train_config"])
            row.trains[seed] = train
        elif row.checkpoint is not None:
            policy, cost = e.policy, "gcn"
            policy_key = f"checkpoint:{file_sha256(Path(e.policy))}"
        else:
            policy, policy_key, cost = e.policy, f"name:{e.policy}", e.policy
        inputs = {"policy": policy_key, **settings}
        key = job_key(inputs)
        job_name = e.name if seed is None else f"{e.name}-seed{seed}"
        d = cached_dir(runs_dir / "eval" / f"{job_name}-{key[:12]}", key)
        row.evals[seed] = Job(
            kind="eval",
            name=job_name,
            dir=d,
            key=key,
            inputs=inputs,
            work={"policy": policy},
            cost=f"eval:{cost}",
            units=e.episodes * len(e.scenes),
            command=_eval_command(policy, e, d),
            deps=[train] if train is not None else [],
            export=Path(export_name(pattern, e, seed)) if pattern else None,
        )
    return row


_MISSING = object()


def _flat(d: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(d, dict):
        return {prefix.rstrip("."): d}
    out: dict[str, Any] = {}
    for k, v in d.items():
        out.update(_flat(v, f"{prefix}{k}."))
    return out


def short(v: Any) -> str:
    text = json.dumps(v)
    return text if len(text) <= 24 else text[:21] + "..."


def describe_changes(old: dict[str, Any], new: dict[str, Any]) -> str:
    """What differs between two jobs' inputs: `key: old -> new` for the first two keys."""
    a, b = _flat(old), _flat(new)
    keys = sorted(k for k in a.keys() | b.keys() if a.get(k, _MISSING) != b.get(k, _MISSING))

    def change(k: str) -> str:
        if k == "policy" and str(b.get(k)).startswith("run:"):
            return "policy: its run changed"
        return (
            f"{k.removeprefix('train_config.')}: {short(a.get(k, '-'))} -> {short(b.get(k, '-'))}"
        )

    parts = [change(k) for k in keys[:2]]
    return "; ".join(parts) + (f" (+{len(keys) - 2} more)" if len(keys) > 2 else "")
