"""`dsgnav experiment NAME`: one command that reproduces a results table, cached and resumable.

A spec, `configs/experiments/NAME.yaml` (`ExperimentSpec`, read by the one config system),
names training runs (a train config, overrides, training seeds), evaluation rows (a
policy: a run of the spec, a baseline, a privileged reference agent or a checkpoint;
scenes, episodes, the episode seed, the generator version, observation overrides) and
the outputs (a table, figures, the paper's numbers). `plan` turns it into jobs, one
training job per (run, training seed) and one evaluation job per (row, training seed),
each with a directory in the cache:

    runs/<run>-seed<k>-<key12>/          config.yaml, train_log.csv, checkpoint.pt, policy.pt
    runs/eval/<row>[-seed<k>]-<key12>/   eval.json (the report `dsgnav eval --json` writes)

The key is the sha256 of everything a result depends on: the fully resolved `TrainConfig`
(file + overrides + seed), or the evaluation settings with the key of the policy (its
training job's key, a checkpoint file's sha256, a policy name); both with the office
generator (its version and that version's parameters, `sim_node.layout.GENERATORS`) and
`dsg_node.observation.OBSERVATION_VERSION`. A changed input is a new key, so a cached
result is never reused for another config; the old directory of the same job name makes
the new one `stale`, with the fields that changed.

Every job directory holds `job.json` (what the job is, written when it starts),
`progress.json` (one segment per process that worked on it: start, wall and CPU time; a
segment whose process was killed is closed at the next start from the files' last write)
and, written atomically last, `done.json` (git commit, wall and CPU time, units of work).
Training resumes from `checkpoint.pt` (`dsgnav_lab.train`, written every
`checkpoint_every_steps` and on Ctrl-C / SIGTERM); an evaluation keeps each finished
scene under `scenes/` and runs only the others. `runs/.throughput.json` sums the CPU time
and units of every finished job per kind of work (`train:gcn` steps, `eval:<policy>`
episodes), from which `--dry-run` estimates what is left (`DEFAULT_COST` until a kind
was measured). Evaluations run through `dsgnav_lab.cli.eval.evaluate`, the code of
`dsgnav eval`; the results page is rendered by `render`.

`adopt` (`--adopt DIR`) takes reports `dsgnav eval --json` already wrote as the results
of evaluation jobs they match exactly (`adoption_problems`), so the same evaluation is
never computed twice; their done.json says where they came from. A spec's `export`
pattern copies every finished report to a file of its own (the committed
docs/calibration/v<generator>/<group>_<label>.json), rewritten only when it changed.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from functools import cache
from pathlib import Path
from typing import Any, Literal

import numpy as np

from dsgnav.config import ConfigError, from_dict, load_yaml, to_dict
from dsgnav.files import give_umask_mode, write_bytes_atomic
from dsgnav_lab import stats
from dsgnav_lab.cli.options import OBS_FLAGS, OBS_VALUES
from policy_node.atarinet import VisuomotorConfig
from policy_node.policies import POLICY_NAMES, PRIVILEGED
from sim_node.layout import GENERATOR_VERSION

SPEC_DIR = Path("configs/experiments")
TEST_OFFICES = ["office-5", "office-6", "office-7"]
THROUGHPUT = ".throughput.json"
DEFAULT_COST = {
    "train:gcn": 1 / 2000,
    "eval:random": 0.3,
    "eval:bump": 0.3,
    "eval:explorer": 0.75,
    "eval:oracle": 0.8,
    "eval:sweeper": 1.5,
    "eval:gcn": 0.5,
    # the image baselines: end-to-end training steps/s of `dsgnav bench train --updates 2`
    # on the quiet 2-core machine, side by side (2026-12-19): the committed configs
    # (bfloat16 CNN, two torch threads, ~1.5 cores busy) RGB 158.4, RGB-D + Sem 98.7, ESDF
    # 607.8 steps/s, i.e. 53 min, 84 min and 14 min of wall per 5 x 10^5 steps; float32 on
    # one thread 72.6, 56.0 and 317.9 (2026-12-15, under other load: 45.5, 28.1, 204.7).
    # CPU seconds per step: 1.5 / (steps/s)
    "train:rgb": 1.5 / 158.4,
    "train:rgbd_sem": 1.5 / 98.7,
    "train:esdf": 1.5 / 607.8,
    # batched evaluation (`ImagePolicy.act_group`, --num-envs 8), CPU-s per 400-step
    # episode, two at a time (2026-12-20: RGB 4.1, RGB-D + Sem 3.6; ESDF 1.4 alone)
    "eval:rgb": 4.0,
    "eval:rgbd_sem": 3.6,
    "eval:esdf": 1.5,
}
"""CPU seconds per unit (a training step, an evaluation episode) until one was measured."""
RELATIVE_COST = {"train:gcn_unpruned": ("train:gcn", 1.5), "eval:gcn_unpruned": ("eval:gcn", 1.5)}
"""Kinds estimated from another kind's rate until measured: a GCN without the action
layer pools every node, so nothing is pruned (its training steps/s were 0.66 x the
proposed config's, the two measured side by side by `bench_method`, 2026-12-15)."""
UNITS = {"train": "steps", "eval": "episodes"}
DONE, OLDER, PARTIAL, STALE, MISSING = "done", "done-at-older-commit", "partial", "stale", "missing"
NAME = re.compile(r"^[A-Za-z0-9_]+$")
RUN_EXPORT_FILES = {"policy.pt": "policy.pt", "config.yaml": "train_config.yaml",
                    "train_log.csv": "train_log.csv"}  # fmt: skip
"""a training's files a run's `export` folder receives (file in the run -> name there;
the log last), with `learning_curve.png` drawn from the log"""
DIAGNOSTICS_NOTE = (
    "Diagnostics (`sim_node.metrics`): *target floor covered* is the share of the target "
    "rooms' floor the agent brought within collection range, the targets found % to expect "
    "of an agent that does not know where the targets are (the privileged oracle, which "
    "walks to them, finds more than it covers); *targets per m^2 explored* is how well "
    "exploring paid off."
)
EXPORT_FIELDS = ("name", "label", "group", "generator", "seed", "episodes", "train_seed")
"""what an `export` pattern may name: the row's fields, its training seed ("-" if none)"""


# ---- the spec ------------------------------------------------------------------------------


@dataclass
class RunSpec:
    """One training run, trained once per seed."""

    config: str = "default"
    """TrainConfig YAML file (relative to where dsgnav runs, the repository root) or a
    preset (`default`, `paper`)"""
    overrides: dict[str, Any] = field(default_factory=dict)
    """nested TrainConfig fields that replace the config's, e.g. {ppo: {total_steps: 2048}}"""
    seeds: list[int] = field(default_factory=lambda: [0])
    """training seeds (ppo.seed); a row of this run reports the mean over them"""
    export: str = ""
    """also copy each finished training (its `policy.pt`, `train_log.csv` and config as
    `train_config.yaml`, and draw its `learning_curve.png`) to this folder: a pattern of
    {run} and {seed}, e.g. `models/ablations/{run}/seed{seed}`, so the committed
    checkpoints are what the experiment trained (`dsgnav train` from that config)"""

    def __post_init__(self) -> None:
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError("seeds: give distinct training seeds, at least one")


@dataclass
class EvalSpec:
    """One row of the table: a policy evaluated on fixed episode seeds."""

    name: str = ""
    """unique row id (letters, digits, _): names the job directories and the JSON row"""
    policy: str = ""
    """a run of this spec, random | bump | explorer, the privileged oracle | sweeper, or a
    checkpoint path"""
    label: str = ""
    """what the table calls the row (default: the name)"""
    group: str = ""
    """the table section of the row (the calibration table: the scene set, office | gen)"""
    scenes: list[str] = field(default_factory=lambda: list(TEST_OFFICES))
    episodes: int = 50
    """episodes per scene"""
    seed: int = 0
    """base seed of the episode seeds (episode i: seed * 100000 + i, as `dsgnav eval`)"""
    generator: int = GENERATOR_VERSION
    """office generator version the scene names are read under"""
    observation: dict[str, Any] = field(default_factory=dict)
    """observation overrides, the flags of `dsgnav eval` (no_memory: true,
    position_noise_sd: 1.0, ...)"""
    greedy: bool = False
    num_envs: int = 8
    """episodes run side by side (as `dsgnav eval --num-envs`)"""
    export: str = ""
    """also copy the finished report to this file (a pattern, see `ExperimentSpec.export`;
    default: the spec's)"""
    weights: Literal["policy", "checkpoint"] = "policy"
    """for a run of this spec, which of its files is evaluated: `policy` (policy.pt, the
    weights that get committed: float16 for the image baselines) or `checkpoint`
    (checkpoint.pt, the training's float32 weights): rows of both on the same episode
    seeds say whether float16 storage stays within noise"""

    def __post_init__(self) -> None:
        if not NAME.match(self.name):
            raise ValueError(f"name: {self.name!r} must be letters, digits and _ only")
        if self.weights not in ("policy", "checkpoint"):
            raise ValueError(f"weights: {self.weights!r} is not policy or checkpoint")
        if not self.policy:
            raise ValueError("policy: required (a run name, a policy name or a checkpoint)")
        self.label = self.label or self.name
        if self.episodes < 1 or self.num_envs < 1:
            raise ValueError("episodes and num_envs must be >= 1")
        if not self.scenes:
            raise ValueError("scenes: give at least one scene")
        for k, v in self.observation.items():
            if k in OBS_FLAGS:
                if not isinstance(v, bool):
                    raise ValueError(f"observation.{k}: expected true/false, got {v!r}")
            elif k in OBS_VALUES:
                if isinstance(v, bool) or not isinstance(v, int | float):
                    raise ValueError(f"observation.{k}: expected a number, got {v!r}")
            else:
                known = ", ".join([*OBS_FLAGS, *OBS_VALUES])
                raise ValueError(f"observation.{k}: unknown (known: {known})")


@dataclass
class OrderingSpec:
    """An ordering the paper reports: row `higher` scores above row `lower` on `measure`."""

    higher: str = ""
    lower: str = ""
    measure: str = "targets_found_pct"


@dataclass
class TableSpec:
    """The table of the results page."""

    kind: Literal["metrics", "calibration"] = "metrics"
    """metrics: one row per evaluation row, mean and 95% CI; calibration: the tables of
    `dsgnav_lab.calibration` (rows labelled by agent, grouped by scene set)"""
    columns: list[str] = field(default_factory=lambda: list(stats.METRICS))
    """measures of the metrics table (dsgnav_lab.stats.METRICS / DIAGNOSTICS names)"""
    diagnostics: bool = False
    """metrics table: add the table of the task-difficulty diagnostics"""
    floor: bool = False
    """calibration table: add the floor tables of the evaluated scenes"""
    paper: dict[str, dict[str, float | list[float]]] = field(default_factory=dict)
    """the paper's numbers, printed beside ours: row name -> measure -> mean or
    [mean, lo, hi]"""
    note: str = ""
    """text under the table"""
    orderings: list[OrderingSpec] = field(default_factory=list)
    """the paper's orderings of rows, each checked here (`stats.difference_ci`)"""


@dataclass
class FigureSpec:
    """A figure of the results page."""

    kind: Literal["curves", "noise", "trajectory"] = "curves"
    """curves: learning curves of runs (`dsgnav plot curve`); noise: measures of
    evaluation rows against one observation-noise setting (the paper's noise studies);
    trajectory: one episode of each row, replayed from its report, in the paper's
    colours (`dsgnav plot trajectory REPORT.json ... --style paper`)"""
    runs: list[str] = field(default_factory=list)
    """curves: the runs drawn"""
    spread: bool = False
    """curves: one line per run, the mean over its training seeds, shaded from their min
    to max (default: one line per run and seed)"""
    rows: list[str] = field(default_factory=list)
    """noise: evaluation rows in order of the noise level, one line through them;
    trajectory: the rows drawn, one panel each (a trained row: its first training seed)"""
    episode: int = 0
    """trajectory: which episode of each row's report (the same scene and seed in each)"""
    x: str = ""
    """noise: the observation override the rows differ in (position_noise_sd,
    label_corruption, delayed_rooms); a row without it sits at 0"""
    columns: list[str] = field(default_factory=lambda: ["targets_found_pct"])
    """noise: measures, one panel each (mean and 95% CI per row)"""
    paper: dict[str, list[float]] = field(default_factory=dict)
    """noise: the paper's values at the rows' levels, measure -> one value per row"""
    out: str = ""
    """file name, written beside the page"""


@dataclass
class ExperimentSpec:
    """configs/experiments/NAME.yaml."""

    title: str = ""
    description: str = ""
    runs: dict[str, RunSpec] = field(default_factory=dict)
    evals: list[EvalSpec] = field(default_factory=list)
    table: TableSpec = field(default_factory=TableSpec)
    figures: list[FigureSpec] = field(default_factory=list)
    anchors: dict[str, Any] = field(default_factory=dict)
    """a place for YAML anchors (`&office`) that rows merge (`<<: *office`); not read"""
    export: str = ""
    """every row's finished report (its eval.json) is also copied to this file, e.g.
    `docs/calibration/v{generator}/{group}_{label}.json` (fields: EXPORT_FIELDS; a row of
    a run with several training seeds needs {train_seed}); rewritten only when it changed"""


def spec_path(name: str) -> Path:
    """The spec file of NAME (configs/experiments/NAME.yaml), or NAME itself if a .yaml file."""
    if name.endswith((".yaml", ".yml")) and Path(name).is_file():
        return Path(name)
    path = SPEC_DIR / f"{name}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in SPEC_DIR.glob("*.yaml"))) or "none"
        raise ConfigError(f"experiment {name!r}: no spec {path} (known: {known})")
    return path


def load_spec(path: Path) -> ExperimentSpec:
    """Read and check a spec; errors name the file and the key (ConfigError)."""
    spec = load_yaml(ExperimentSpec, path)

    def bad(msg: str) -> ConfigError:
        return ConfigError(f"{path}: {msg}")

    for name in spec.runs:
        if not NAME.match(str(name)):
            raise bad(f"runs.{name}: a run name is letters, digits and _ only")
        if name in POLICY_NAMES or name in PRIVILEGED:
            raise bad(f"runs.{name}: a policy name; call the run something else")
    run_dirs: dict[str, str] = {}
    for name, rs in spec.runs.items():
        if not rs.export:
            continue
        if len(rs.seeds) > 1 and "{seed}" not in rs.export:
            raise bad(f"runs.{name}.export: {len(rs.seeds)} training seeds: add {{seed}}")
        for seed in rs.seeds:
            try:
                out = rs.export.format(run=name, seed=seed)
            except (KeyError, IndexError, ValueError, AttributeError) as err:
                known = "run, seed"
                raise bad(f"runs.{name}.export: {rs.export!r}: bad field {err} ({known})") from err
            if out in run_dirs:
                raise bad(f"runs.{name}.export: {run_dirs[out]} exports to {out} too")
            run_dirs[out] = f"{name} seed {seed}"
    names = [e.name for e in spec.evals]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise bad(f"evals: row name {dup[0]!r} appears twice")
    for key in spec.table.columns:
        if key not in stats.HEADERS:
            raise bad(f"table.columns: {key!r} unknown (known: {', '.join(stats.HEADERS)})")
    for row, values in spec.table.paper.items():
        if row not in names:
            raise bad(f"table.paper.{row}: not a row of evals")
        for key, v in values.items():
            if key not in stats.HEADERS:
                raise bad(f"table.paper.{row}.{key}: unknown measure")
            if isinstance(v, list) and len(v) != 3:
                raise bad(f"table.paper.{row}.{key}: give a mean or [mean, lo, hi]")
    for i, o in enumerate(spec.table.orderings):
        if o.higher not in names or o.lower not in names or o.higher == o.lower:
            raise bad(f"table.orderings[{i}]: higher and lower must be two rows of evals")
        if o.measure not in stats.HEADERS:
            raise bad(f"table.orderings[{i}].measure: {o.measure!r} unknown")
    if spec.table.kind == "calibration":
        from dsgnav_lab.calibration import AGENTS, SCENE_SETS

        for i, e in enumerate(spec.evals):
            if e.label not in AGENTS or e.group not in SCENE_SETS or e.policy in spec.runs:
                raise bad(
                    f"evals[{i}]: a calibration row needs label in {list(AGENTS)}, group in "
                    f"{list(SCENE_SETS)} and a policy that is not a run of the spec"
                )
    for i, f in enumerate(spec.figures):
        if f.kind in ("noise", "trajectory"):
            unknown = [r for r in f.rows if r not in names]
            if unknown or not f.rows:
                raise bad(f"figures[{i}].rows: give rows of evals (not {unknown or 'none'})")
        if f.kind == "trajectory":
            if f.episode < 0:
                raise bad(f"figures[{i}].episode: must be >= 0")
        elif f.kind == "noise":
            if f.x not in OBS_VALUES:
                raise bad(f"figures[{i}].x: {f.x!r} is not one of {', '.join(OBS_VALUES)}")
            for key, values in f.paper.items():
                if key not in f.columns or len(values) != len(f.rows):
                    raise bad(f"figures[{i}].paper.{key}: a column, with one value per row")
            for key in f.columns:
                if key not in stats.HEADERS:
                    raise bad(f"figures[{i}].columns: {key!r} unknown")
        else:
            unknown = [r for r in f.runs if r not in spec.runs]
            if unknown or not f.runs:
                raise bad(f"figures[{i}].runs: give runs of this spec (not {unknown or 'none'})")
        if not f.out.endswith(".png") or "/" in f.out:
            raise bad(f"figures[{i}].out: a file name ending in .png")
    exports: dict[str, str] = {}
    for i, e in enumerate(spec.evals):
        pattern = e.export or spec.export
        where = f"evals[{i}].export" if e.export else "export"
        seeds = spec.runs[e.policy].seeds if e.policy in spec.runs else [None]
        if not pattern:
            continue
        if len(seeds) > 1 and "{train_seed}" not in pattern:
            raise bad(f"{where}: row {e.name} has {len(seeds)} training seeds: add {{train_seed}}")
        for seed in seeds:
            try:
                out = export_name(pattern, e, seed)
            except (KeyError, IndexError, ValueError, AttributeError) as err:
                known = ", ".join(EXPORT_FIELDS)
                raise bad(f"{where}: {pattern!r}: bad field {err} (known: {known})") from err
            if out in exports:
                raise bad(f"{where}: rows {exports[out]} and {e.name} both export to {out}")
            exports[out] = e.name
    return spec


def export_name(pattern: str, e: EvalSpec, train_seed: int | None = None) -> str:
    """The file an `export` pattern names for row `e` (and one of its training seeds)."""
    return pattern.format(
        name=e.name,
        label=e.label,
        group=e.group,
        generator=e.generator,
        seed=e.seed,
        episodes=e.episodes,
        train_seed="-" if train_seed is None else train_seed,
    )


# ---- jobs ----------------------------------------------------------------------------------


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


def _method(train_config: dict[str, Any]) -> str:
    """The kind of policy a training config makes, for its cost: gcn, gcn_unpruned (a
    mean-pool readout: whole graphs, nothing pruned) or the image input."""
    visual = train_config.get("env", {}).get("visual")
    if visual:
        return str(visual)
    return "gcn_unpruned" if train_config.get("model", {}).get("readout") == "mean_pool" else "gcn"


def _key(inputs: dict[str, Any]) -> str:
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


def _file_sha256(path: Path) -> str:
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


def _cached_dir(d: Path, key: str) -> Path:
    """A job's directory: its own or, if it has none yet, a finished one of the same key
    made under another name (the same work, e.g. a row another spec shares)."""
    if d.is_dir():
        return d
    for other in sorted(d.parent.glob(f"*-{key[:12]}")):
        meta = _read_json(other / "job.json")
        if meta and meta.get("key") == key and (other / "done.json").is_file():
            return other
    return d


def plan(name: str, runs_dir: str | Path = "runs") -> Plan:
    """Every job of experiment `name` (a spec name or a .yaml path), checked."""
    from sim_node.scene import parse_scene_name

    path = spec_path(name)
    spec = load_spec(path)
    runs_dir = Path(runs_dir)
    trains: dict[tuple[str, int], Job] = {}
    for run, rs in spec.runs.items():
        for seed in rs.seeds:
            try:
                cfg = resolve_run(run, rs, seed)
            except ConfigError as e:
                raise ConfigError(f"{path}: {e}") from e
            inputs = {
                "train_config": keyed_train_config(to_dict(cfg)),
                "versions": versions(cfg.env.sim.generator),
            }
            key = _key(inputs)
            d = _cached_dir(runs_dir / f"{run}-seed{seed}-{key[:12]}", key)
            trains[(run, seed)] = Job(
                kind="train",
                name=f"{run}-seed{seed}",
                dir=d,
                key=key,
                inputs=inputs,
                work={},
                cost=f"train:{_method(to_dict(cfg))}",
                units=cfg.ppo.total_steps,
                command=f"dsgnav train {d / 'config.yaml'} --out {d}",
                export=Path(rs.export.format(run=run, seed=seed)) if rs.export else None,
            )
    rows = []
    for i, e in enumerate(spec.evals):
        try:
            vers = versions(e.generator)
            for s in e.scenes:
                parse_scene_name(s, e.generator)
        except ValueError as err:
            raise ConfigError(f"{path}: evals[{i}]: {err}") from err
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
        units = e.episodes * len(e.scenes)
        pattern = e.export or spec.export
        row = Row(e, {})
        if e.policy in spec.runs:
            targets = [(s, trains[(e.policy, s)]) for s in spec.runs[e.policy].seeds]
        elif e.weights != "policy":
            raise ConfigError(
                f"{path}: evals[{i}].weights: {e.weights!r} needs a run of this spec as "
                f"its policy, not {e.policy!r}"
            )
        elif e.policy in POLICY_NAMES or e.policy in PRIVILEGED:
            targets = [(None, None)]
        elif Path(e.policy).is_file():
            targets = [(None, None)]
            row.checkpoint = e.policy
        else:
            raise ConfigError(
                f"{path}: evals[{i}].policy: {e.policy!r} is neither a run of this spec, a "
                f"policy name ({', '.join((*POLICY_NAMES, *PRIVILEGED))}) nor a checkpoint file"
            )
        for seed, train in targets:
            if train is not None:
                policy, policy_key = str(train.dir / "policy.pt"), f"run:{train.key}"
                if e.weights == "checkpoint":  # keys of `policy` rows stay as they were
                    policy, policy_key = str(train.dir / "checkpoint.pt"), f"{policy_key}:ckpt"
                cost = _method(train.inputs["train_config"])
                row.trains[seed] = train
            elif row.checkpoint is not None:
                policy, cost = e.policy, "gcn"
                policy_key = f"checkpoint:{_file_sha256(Path(e.policy))}"
            else:
                policy, policy_key, cost = e.policy, f"name:{e.policy}", e.policy
            inputs = {"policy": policy_key, **settings}
            key = _key(inputs)
            job_name = e.name if seed is None else f"{e.name}-seed{seed}"
            d = _cached_dir(runs_dir / "eval" / f"{job_name}-{key[:12]}", key)
            row.evals[seed] = Job(
                kind="eval",
                name=job_name,
                dir=d,
                key=key,
                inputs=inputs,
                work={"policy": policy},
                cost=f"eval:{cost}",
                units=units,
                command=_eval_command(policy, e, d),
                deps=[train] if train is not None else [],
                export=Path(export_name(pattern, e, seed)) if pattern else None,
            )
        rows.append(row)
    return Plan(path.stem, path, spec, runs_dir, trains, rows)


# ---- state and estimates ---------------------------------------------------------------------


@cache
def git_commit() -> str:
    """HEAD of the code's repository, `-dirty` if tracked files differ; `unknown` outside git."""
    root = str(Path(__file__).resolve().parents[2])
    try:
        head = subprocess.run(
            ["git", "-C", root, "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", root, "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("-dirty" if dirty else "")


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def _write_json(path: Path, obj: Any) -> None:
    """Atomically (temp file + rename): a reader never sees half a file."""
    write_bytes_atomic(path, json.dumps(obj, indent=1).encode())


_NONE = object()


def _flat(d: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(d, dict):
        return {prefix.rstrip("."): d}
    out: dict[str, Any] = {}
    for k, v in d.items():
        out.update(_flat(v, f"{prefix}{k}."))
    return out


def _short(v: Any) -> str:
    text = json.dumps(v)
    return text if len(text) <= 24 else text[:21] + "..."


def _changes(old: dict[str, Any], new: dict[str, Any]) -> str:
    """What differs between two jobs' inputs: `key: old -> new` for the first two keys."""
    a, b = _flat(old), _flat(new)
    keys = sorted(k for k in a.keys() | b.keys() if a.get(k, _NONE) != b.get(k, _NONE))

    def change(k: str) -> str:
        if k == "policy" and str(b.get(k)).startswith("run:"):
            return "policy: its run changed"
        return (
            f"{k.removeprefix('train_config.')}: {_short(a.get(k, '-'))} -> {_short(b.get(k, '-'))}"
        )

    parts = [change(k) for k in keys[:2]]
    return "; ".join(parts) + (f" (+{len(keys) - 2} more)" if len(keys) > 2 else "")


@dataclass
class State:
    state: str
    detail: str = ""
    left: int = 0
    """units still to do"""

    @property
    def done(self) -> bool:
        return self.state in (DONE, OLDER)


def _trained_step(d: Path) -> int:
    from policy_node.policies import CheckpointError, load_checkpoint

    try:
        return int(load_checkpoint(d / "checkpoint.pt").raw.get("global_step", 0))
    except CheckpointError:
        return 0


def _scenes_done(d: Path) -> dict[str, list]:
    from dsgnav_lab.evaluate import EpisodeRecord

    out = {}
    for p in sorted((d / "scenes").glob("*.json")):
        recs = _read_json(p)
        if recs is not None:
            out[p.stem] = [EpisodeRecord(**r) for r in recs]
    return out


def job_state(job: Job, experiment: str) -> State:
    """done | done-at-older-commit | partial | stale | missing, with what is left to do."""
    done = _read_json(job.dir / "done.json")
    if done is not None:
        if done.get("adopted_from"):
            return State(DONE, f"adopted from {done['adopted_from']}")
        if done.get("commit") != git_commit():
            return State(OLDER, f"made at {str(done.get('commit'))[:12]}")
        return State(DONE)
    if job.kind == "train" and (job.dir / "checkpoint.pt").is_file():
        step = _trained_step(job.dir)
        return State(PARTIAL, f"checkpoint at step {step:,}", max(0, job.units - step))
    if job.kind == "eval":
        n = len(_scenes_done(job.dir))
        if n:
            per = job.units // len(job.inputs["scenes"])
            left = job.units - n * per
            return State(PARTIAL, f"{n}/{len(job.inputs['scenes'])} scenes", left)
    older = []
    pattern = re.compile(re.escape(job.name) + r"-[0-9a-f]{12}$")
    for d in job.dir.parent.glob(f"{job.name}-*"):
        meta = _read_json(d / "job.json")
        if d != job.dir and pattern.match(d.name) and meta and meta.get("experiment") == experiment:
            older.append((d.stat().st_mtime, meta))
    if older:
        meta = max(older, key=lambda t: t[0])[1]
        return State(STALE, _changes(meta["inputs"], job.inputs), job.units)
    return State(MISSING, "", job.units)


def _rates(runs_dir: Path) -> dict[str, dict[str, float]]:
    return _read_json(runs_dir / THROUGHPUT) or {}


def cost_per_unit(runs_dir: Path, kind: str) -> tuple[float, bool]:
    """CPU seconds per unit of a kind of work, and whether it was measured here."""
    r = _rates(runs_dir).get(kind)
    if r and r.get("units", 0) > 0 and r.get("cpu_s", 0) > 0:
        return r["cpu_s"] / r["units"], True
    if kind in RELATIVE_COST:
        base, factor = RELATIVE_COST[kind]
        return cost_per_unit(runs_dir, base)[0] * factor, False
    return DEFAULT_COST.get(kind, DEFAULT_COST["eval:gcn"]), False


def _record_throughput(runs_dir: Path, job: Job) -> None:
    done = _read_json(job.dir / "done.json") or {}
    if not done.get("cpu_s"):
        return
    rates = _rates(runs_dir)
    r = rates.setdefault(job.cost, {"units": 0, "cpu_s": 0.0})
    r["units"] += done.get("work_units", job.units)
    r["cpu_s"] = round(r["cpu_s"] + done["cpu_s"], 3)
    _write_json(runs_dir / THROUGHPUT, rates)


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


# ---- running -------------------------------------------------------------------------------


def _interrupt(signum: int, frame: Any) -> None:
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
    progress = _read_json(job_dir / "progress.json") or {"segments": []}
    _close_killed_segments(job_dir, progress["segments"])
    if meta["kind"] == "train":
        start = _trained_step(job_dir) if (job_dir / "checkpoint.pt").is_file() else 0
    else:
        start = sum(len(v) for v in _scenes_done(job_dir).values())
    seg = {"started": time.time(), "start_units": start}
    progress["segments"].append(seg)
    _write_json(job_dir / "progress.json", progress)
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
        _write_json(job_dir / "progress.json", progress)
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
    _write_json(job_dir / "done.json", done)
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

    from dsgnav_lab.cli.eval import evaluate

    meta = json.loads((d / "job.json").read_text())
    s = meta["inputs"]
    report = evaluate(
        meta["work"]["policy"],
        s["scenes"],
        episodes=s["episodes"],
        seed=s["seed"],
        generator=s["generator"],
        num_envs=s["num_envs"],
        greedy=s["greedy"],
        overrides=s["observation"],
        quiet=quiet,
        done=_scenes_done(d),
        on_scene=lambda scene, recs: _write_json(
            d / "scenes" / f"{scene}.json", [asdict(r) for r in recs]
        ),
    )
    _write_json(d / "eval.json", report)
    return {"episodes": report["overall"]["episodes"]}


def _start(job: Job, experiment: str) -> None:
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
    _write_json(job.dir / "job.json", meta)


def run(p: Plan, jobs: int = 1, quiet: bool = False, ray: Any = None) -> list[Job]:
    """Do every job that is not done (trainings before the evaluations that need them);
    returns the jobs that failed (--jobs > 1, --ray) or were skipped because a dependency
    failed. `ray` (`dsgnav_lab.distributed.RayOptions`): every job a Ray task instead
    (`_run_ray`)."""
    states = {j.name + j.kind: job_state(j, p.name) for j in p.jobs}
    todo = _results_first([j for j in p.jobs if not states[j.name + j.kind].done])
    in_main = hasattr(signal, "SIGTERM") and _is_main_thread()
    old = signal.signal(signal.SIGTERM, _interrupt) if in_main else None
    try:
        if ray is not None:
            return _run_ray(p, todo, ray, quiet)
        if jobs <= 1:
            for i, job in enumerate(todo, 1):
                st = states[job.name + job.kind]
                note = f" ({st.state}: {st.detail})" if st.detail else f" ({st.state})"
                print(f"experiment: [{i}/{len(todo)}] {job.kind} {job.name}{note}", file=sys.stderr)
                _start(job, p.name)
                run_job(job.dir, quiet)
                _record_throughput(p.runs_dir, job)
                _print_export(job)
            return []
        return _run_parallel(p, todo, jobs, quiet)
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)


def _results_first(todo: list[Job]) -> list[Job]:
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


def _is_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _run_parallel(p: Plan, todo: list[Job], n: int, quiet: bool) -> list[Job]:
    """Each job in its own process (`python -m dsgnav_lab.experiment DIR`), using at most
    `n` CPUs at a time (a training its `torch_threads`, `job_cpus`; one asking for more
    than `n` runs alone), first fit in order; a child dies with this process; Ctrl-C is
    passed on and awaited."""
    from tqdm import tqdm

    from dsgnav_lab.launch import _die_with_parent

    waiting, running, failed = list(todo), {}, []
    bar = tqdm(total=len(todo), unit="job", desc=p.name, disable=quiet, file=sys.stderr)

    def finished(job: Job) -> bool:
        return (job.dir / "done.json").is_file()

    def fits(job: Job) -> bool:
        busy = sum(job_cpus(j) for j in running.values())
        return not running or busy + job_cpus(job) <= n

    try:
        while waiting or running:
            # an evaluation whose trainings are done goes before any training: its row
            # (minutes) is on the page hours before the last training ends
            for job in sorted(waiting, key=lambda j: j.kind != "eval"):
                if any(d in failed for d in job.deps):
                    waiting.remove(job)
                    failed.append(job)
                    bar.update(1)
                elif fits(job) and all(finished(d) for d in job.deps):
                    waiting.remove(job)
                    _start(job, p.name)
                    log = (job.dir / "log.txt").open("a")
                    proc = subprocess.Popen(
                        [sys.executable, "-m", "dsgnav_lab.experiment", str(job.dir)],
                        stdout=log,
                        stderr=subprocess.STDOUT,
                        preexec_fn=_die_with_parent,
                    )
                    log.close()
                    running[proc] = job
            time.sleep(0.2)
            for proc, job in list(running.items()):
                if proc.poll() is None:
                    continue
                del running[proc]
                bar.update(1)
                if proc.returncode == 0:
                    _record_throughput(p.runs_dir, job)
                    _print_export(job)
                else:
                    failed.append(job)
                    bar.write(
                        f"experiment: {job.kind} {job.name} failed (exit status "
                        f"{proc.returncode}), see {job.dir / 'log.txt'}",
                        file=sys.stderr,
                    )
    except KeyboardInterrupt:
        for proc in running:
            proc.send_signal(signal.SIGINT)  # training writes its checkpoint, then exits
        for proc in running:
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
        raise
    finally:
        bar.close()
    return failed


def job_cpus(job: Job) -> int:
    """The CPUs a job asks Ray for: a training its `torch_threads`, an evaluation one."""
    if job.kind == "train":
        return max(1, int(job.inputs["train_config"].get("torch_threads", 1)))
    return 1


def _ray_job(job_dir: str, cwd: str) -> None:
    """A job as a Ray task: `run_job` in the driver's working directory (relative paths
    in specs and configs; on a cluster every machine needs the checkout and the runs
    directory at the same path, e.g. a shared file system)."""
    os.chdir(cwd)
    run_job(Path(job_dir), quiet=True)


def _run_ray(p: Plan, todo: list[Job], options: Any, quiet: bool) -> list[Job]:
    """Each job a Ray task with its CPU request (`job_cpus`), as many at once as the
    cluster (or the embedded instance: this machine's cores) has CPUs for; the same
    order, caching and files as `_run_parallel`. Ctrl-C cancels the running tasks (a
    training gets KeyboardInterrupt and writes its checkpoint) and shuts Ray down."""
    from tqdm import tqdm

    from dsgnav_lab.distributed import ray_session

    waiting, failed = list(todo), []
    bar = tqdm(total=len(todo), unit="job", desc=p.name, disable=quiet, file=sys.stderr)
    cwd = str(Path.cwd())

    def finished(job: Job) -> bool:
        return (job.dir / "done.json").is_file()

    with ray_session(options) as ray:
        task = ray.remote(max_retries=0)(_ray_job)
        running: dict[Any, Job] = {}
        try:
            while waiting or running:
                for job in sorted(waiting, key=lambda j: j.kind != "eval"):
                    if any(d in failed for d in job.deps):
                        waiting.remove(job)
                        failed.append(job)
                        bar.update(1)
                    elif all(finished(d) for d in job.deps):
                        waiting.remove(job)
                        _start(job, p.name)
                        ref = task.options(num_cpus=job_cpus(job)).remote(
                            str(job.dir.resolve()), cwd
                        )
                        running[ref] = job
                if not running:
                    continue
                done, _ = ray.wait(list(running), num_returns=1, timeout=1.0)
                for ref in done:
                    job = running.pop(ref)
                    bar.update(1)
                    try:
                        ray.get(ref)
                    except ray.exceptions.RayError as e:
                        failed.append(job)
                        first = str(e).strip().splitlines()[-1] if str(e).strip() else ""
                        bar.write(
                            f"experiment: {job.kind} {job.name} failed on Ray: {first}",
                            file=sys.stderr,
                        )
                        continue
                    _record_throughput(p.runs_dir, job)
                    _print_export(job)
        except KeyboardInterrupt:
            for ref in running:
                ray.cancel(ref)  # KeyboardInterrupt in the task: checkpoint, then exit
            ray.wait(list(running), num_returns=len(running), timeout=60)
            raise
        finally:
            bar.close()
    return failed


def _worker(argv: list[str]) -> int:
    """`python -m dsgnav_lab.experiment JOB_DIR`: one job, quietly (SIGTERM = Ctrl-C).

    SIGINT is the parent's stop request, so the job takes it even where it was started
    with SIGINT ignored (an experiment launched in the background by a script inherits
    that, and an evaluation ran on until the parent killed it a minute later)."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        run_job(Path(argv[0]), quiet=True)
    except KeyboardInterrupt:
        return 130
    return 0


# ---- adopting reports made elsewhere; exporting finished ones ---------------------------------

REPORT_KEYS = ("policy", "settings", "overall", "scenes", "episodes")
"""the keys of a `dsgnav eval --json` report"""


def _learned(policy: str) -> bool:
    return policy not in POLICY_NAMES and policy not in PRIVILEGED


def file_commit(path: Path) -> str:
    """The commit `path` was last committed at (`git log -1 --format=%H -- PATH`), or
    `uncommitted` when it is not tracked, differs from that commit or is outside git."""
    path = path.resolve()
    git = ["git", "-C", str(path.parent)]
    try:
        log = subprocess.run(
            [*git, "log", "-1", "--format=%H", "--", path.name],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        changed = subprocess.run(
            [*git, "status", "--porcelain", "--", path.name],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "uncommitted"
    return log if log and not changed else "uncommitted"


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
    if _learned(mine):
        same = _learned(policy) and _same_checkpoint(job, Path(policy))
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
        got = s.get(theirs, _NONE)
        if got is _NONE:
            problems.append(f"no {theirs} recorded")
        elif got != want[key]:
            if key == "scenes":
                problems.append("the scenes in another order")
            else:
                problems.append(f"{theirs} {_short(got)}, the job's {_short(want[key])}")
    n_envs = s.get("num_envs")
    if n_envs != want["num_envs"]:
        if _learned(job.work["policy"]):
            problems.append(
                f"num_envs {n_envs}, the job's {want['num_envs']}: a learned policy's batched "
                "inference can change its sampled actions"
            )
        else:
            notes.append(
                f"num_envs {n_envs} (the job's {want['num_envs']}: a scripted policy's "
                "episodes do not depend on it)"
            )
    if _learned(job.work["policy"]):
        ckpt = checkpoint or Path(job.work["policy"])
        weights = ckpt.with_name("policy.pt")  # a checkpoint.pt row: its training's weights
        if ckpt.is_file():
            sha = s.get("checkpoint_sha256")
            if sha is None:
                notes.append("the checkpoint matched by its path (the report records no sha256)")
            elif sha != _file_sha256(ckpt):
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
        cfg = keyed_train_config(to_dict(load_yaml(TrainConfig, folder / "train_config.yaml")))
    except ConfigError as e:
        return [f"train_config.yaml: {e}"]
    if cfg != mine:
        problems.append(f"train_config.yaml: {_changes(cfg, mine)}")
    try:
        ck = load_checkpoint(folder / "policy.pt")
        recorded = keyed_train_config(to_dict(from_dict(TrainConfig, ck.raw["train_config"])))
    except (CheckpointError, ConfigError, KeyError, TypeError) as e:
        return [*problems, f"policy.pt: no training config recorded ({e})"]
    if recorded != mine and cfg == mine:
        problems.append(f"policy.pt was trained from another config: {_changes(recorded, mine)}")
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

    _start(job, experiment)
    copies = {b: a for a, b in RUN_EXPORT_FILES.items()}
    if (folder / "checkpoint.pt").is_file():
        copies["checkpoint.pt"] = "checkpoint.pt"
    for theirs, mine in copies.items():
        write_bytes_atomic(job.dir / mine, (folder / theirs).read_bytes())
    rows = read_train_log(folder / "train_log.csv")
    wall = rows[-1].get("wall_s") if rows else None
    _write_json(
        job.dir / "done.json",
        {
            "adopted_from": str(folder),
            "commit": commit,
            "adopted": datetime.now(UTC).isoformat(timespec="seconds"),
            "sha256": _file_sha256(folder / "policy.pt"),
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
    _start(job, experiment)
    write_bytes_atomic(job.dir / "eval.json", data)
    _write_json(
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


def _copy_if_changed(src: Path, dst: Path) -> bool:
    """Copy `src` to `dst` (atomically) unless `dst` already holds the same bytes."""
    data = src.read_bytes()
    if dst.is_file() and dst.read_bytes() == data:
        return False
    write_bytes_atomic(dst, data)
    return True


def _export(job: Job) -> bool:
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


def _print_export(job: Job) -> None:
    if _export(job):
        print(f"experiment: exported {job.kind} {job.name} to {job.export}", file=sys.stderr)


def export(p: Plan) -> list[Path]:
    """Copy every done evaluation's report to its export file (the spec's `export`)
    where that file lacks it; returns the files written."""
    written = []
    for job in p.jobs:
        if _export(job):
            written.append(job.export)
    return written


# ---- the results page ------------------------------------------------------------------------


def _seed_means(report: dict[str, Any], keys: list[str]) -> dict[str, Any]:
    return {
        "overall": report["overall"],
        "scenes": {s: {k: v[k]["mean"] for k in keys} for s, v in report["scenes"].items()},
    }


def row_result(p: Plan, row: Row) -> dict[str, Any]:
    """A row of NAME.json: per-seed numbers, the mean over seeds with min/max/SD, and how
    it was made (commands, training steps, seeds, wall time, commits)."""
    keys = [*stats.METRICS, *stats.DIAGNOSTICS]
    per_seed, jobs = {}, list(row.trains.values()) + list(row.evals.values())
    for seed, job in row.evals.items():
        per_seed["-" if seed is None else str(seed)] = _seed_means(
            json.loads((job.dir / "eval.json").read_text()), keys
        )
    means = {k: [s["overall"][k]["mean"] for s in per_seed.values()] for k in keys}
    done = [_read_json(j.dir / "done.json") or {} for j in jobs]
    e = row.spec
    out: dict[str, Any] = {
        "name": e.name,
        "label": e.label,
        "group": e.group,
        "policy": e.policy,
        "privileged": e.policy in PRIVILEGED,
        "scenes": e.scenes,
        "episodes_per_scene": e.episodes,
        "episode_seed": e.seed,
        "generator": e.generator,
        "observation": e.observation,
        "greedy": e.greedy,
    }
    if row.trains:
        out["training_seeds"] = sorted(row.trains)
        out["training_steps"] = next(iter(row.trains.values())).units
    elif row.checkpoint:
        from policy_node.policies import load_checkpoint

        raw = load_checkpoint(row.checkpoint).raw
        out["training_steps"] = raw.get("global_step")
        seed = raw.get("train_config", {}).get("ppo", {}).get("seed")
        out["training_seeds"] = [seed] if seed is not None else []
        out["checkpoint_sha256"] = row.evals[None].inputs["policy"].split(":", 1)[1]
    out["mean"] = {k: float(np.mean(v)) for k, v in means.items()}
    if len(per_seed) > 1:
        out["min"] = {k: float(np.min(v)) for k, v in means.items()}
        out["max"] = {k: float(np.max(v)) for k, v in means.items()}
        out["sd"] = {k: float(np.std(v, ddof=1)) for k, v in means.items()}
    out["per_seed"] = per_seed
    adopted = []
    for j, d in zip(jobs, done, strict=True):
        if d.get("adopted_from"):
            d["commit"] = _adopted_commit(j, d)
            adopted.append({"job": j.name, "from": d["adopted_from"], "commit": d["commit"]})
    walls = [d.get("wall_s") for d in done if d.get("wall_s") is not None]
    # None: unknown (every job adopted); with `adopted`: the time of the others
    out["wall_s"] = round(sum(walls), 1) if walls or not adopted else None
    if adopted:
        out["adopted"] = adopted
    out["commits"] = sorted({d.get("commit", "unknown") for d in done})
    out["segments"] = {
        f"{j.kind} {j.name}": d.get("segments", 0) for j, d in zip(jobs, done, strict=True)
    }
    out["commands"] = [j.command for j in jobs]
    out["jobs"] = [str(j.dir) for j in jobs]
    return out


def _adopted_commit(job: Job, done: dict[str, Any]) -> str:
    """An adopted report's (or training's policy.pt's) commit; one adopted `uncommitted`
    is looked up again in the file it came from and in the job's export, where either
    holds it unchanged."""
    commit = done.get("commit") or "uncommitted"
    if commit != "uncommitted":
        return commit
    if job.kind == "train":
        data = (job.dir / "policy.pt").read_bytes()
        places = [Path(done["adopted_from"]) / "policy.pt"]
        places += [job.export / "policy.pt"] if job.export is not None else []
    else:
        data = (job.dir / "eval.json").read_bytes()
        places = [Path(done["adopted_from"]), job.export]
    for f in places:
        if f is not None and f.is_file() and f.read_bytes() == data:
            found = file_commit(f)
            if found != "uncommitted":
                return found
    return commit


def _name(r: dict[str, Any]) -> str:
    """A privileged row's label says so, once (a spec's label may say it already)."""
    if r["privileged"] and "privileged" not in r["label"]:
        return f"{r['label']} (privileged)"
    return r["label"]


def _row_id(r: dict[str, Any]) -> str:
    return _name(r) if r["label"] == r["name"] else f"{_name(r)} `{r['name']}`"


def _cell(r: dict[str, Any], k: str) -> str:
    d = stats.DIGITS.get(k, 1)
    m = r["mean"][k]
    if "min" in r:
        return f"{m:.{d}f} [{r['min'][k]:.{d}f}, {r['max'][k]:.{d}f}]"
    lo, hi = next(iter(r["per_seed"].values()))["overall"][k]["ci95"]
    return f"{m:.{d}f} ({lo:.{d}f}, {hi:.{d}f})"


def _paper_cell(v: float | list[float] | None, k: str) -> str:
    d = stats.DIGITS.get(k, 1)
    if v is None:
        return "-"
    if isinstance(v, list):
        return f"{v[0]:.{d}f} ({v[1]:.{d}f}, {v[2]:.{d}f})"
    return f"{v:.{d}f}"


def metrics_table(rows: list[dict[str, Any]], keys: list[str], paper: dict[str, Any]) -> str:
    """Markdown, one row per evaluation row (and the paper's row under it where given)."""
    lines = [
        "| Method | " + " | ".join(stats.HEADERS[k] for k in keys) + " |",
        "|---|" + "---|" * len(keys),
    ]
    for r in rows:
        seeds = f", {len(r['per_seed'])} seeds" if "min" in r else ""
        lines.append(f"| {_name(r)}{seeds} | " + " | ".join(_cell(r, k) for k in keys) + " |")
        if any(k in paper.get(r["name"], {}) for k in keys):
            cells = [_paper_cell(paper[r["name"]].get(k), k) for k in keys]
            lines.append(f"| {r['label']}, paper | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _calibration_tables(p: Plan, rows: list[Row]) -> list[str]:
    """The tables of `dsgnav_lab.calibration`, read from the cached eval JSONs laid out
    as its v<generator>/<set>_<agent>.json."""
    from dsgnav_lab import calibration

    parts: list[str] = []
    versions_ = tuple(sorted({r.spec.generator for r in rows}))
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for r in rows:
            link = root / f"v{r.spec.generator}" / f"{r.spec.group}_{r.spec.label}.json"
            link.parent.mkdir(parents=True, exist_ok=True)
            link.symlink_to((r.evals[None].dir / "eval.json").resolve())
        for scenes, what in calibration.SCENE_SETS.items():
            if any(r.spec.group == scenes for r in rows):
                parts += [
                    f"### Agents, {what}",
                    "",
                    calibration.agents_table(root, versions_, scenes),
                ]
                parts.append("")
        for v in versions_:
            bands = calibration.bands(root, v)
            if bands:
                parts += [f"### Bands, generator v{v}", "", "| band | holds | measured |"]
                parts.append("|---|---|---|")
                parts += [f"| {w} | {'yes' if ok else 'no'} | {m} |" for w, ok, m in bands]
                parts.append("")
        if p.spec.table.floor:
            for scenes, what in calibration.SCENE_SETS.items():
                names = list(
                    dict.fromkeys(s for r in rows if r.spec.group == scenes for s in r.spec.scenes)
                )
                if names:
                    parts += [f"### Floor, {what.split(' x ')[0]}", ""]
                    parts += [calibration.floor_table(versions_, names), ""]
    return parts


def _episode_values(p: Plan, name: str, measure: str) -> list[list[float]]:
    """Per training seed, the row's per-episode values of `measure`."""
    row = next(r for r in p.rows if r.spec.name == name)
    out = []
    for _, job in sorted(row.evals.items(), key=lambda kv: -1 if kv[0] is None else kv[0]):
        report = json.loads((job.dir / "eval.json").read_text())
        out.append([float(ep["metrics"][measure]) for ep in report["episodes"]])
    return out


def ordering_results(p: Plan, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each ordering of the spec with the paper's means, ours, the difference's 95%
    interval (`stats.difference_ci`) and its verdict."""
    by_name = {r["name"]: r for r in rows}
    out = []
    for o in p.spec.table.orderings:
        diff, lo, hi = stats.difference_ci(
            _episode_values(p, o.higher, o.measure), _episode_values(p, o.lower, o.measure)
        )

        def paper(name: str, measure: str = o.measure) -> float | None:
            v = p.spec.table.paper.get(name, {}).get(measure)
            return v[0] if isinstance(v, list) else v

        out.append(
            {
                "higher": o.higher,
                "lower": o.lower,
                "measure": o.measure,
                "paper": [paper(o.higher), paper(o.lower)],
                "ours": [by_name[o.higher]["mean"][o.measure], by_name[o.lower]["mean"][o.measure]],
                "difference": diff,
                "difference_ci95": [lo, hi],
                "verdict": stats.ordering_verdict(lo, hi),
            }
        )
    return out


def orderings_table(results: list[dict[str, Any]], rows: list[dict[str, Any]]) -> list[str]:
    """The page's section on the paper's orderings (markdown lines)."""
    label = {r["name"]: r["label"] for r in rows}
    lines = [
        "### The paper's orderings, here",
        "",
        "| ordering (the paper's) | measure | paper | here | here: difference (95% CI) | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for o in results:
        d = stats.DIGITS.get(o["measure"], 1)
        pa = " > ".join("-" if v is None else f"{v:.{d}f}" for v in o["paper"])
        ours = " vs ".join(f"{v:.{d}f}" for v in o["ours"])
        lo, hi = o["difference_ci95"]
        lines.append(
            f"| {label[o['higher']]} > {label[o['lower']]} | {stats.HEADERS[o['measure']]} "
            f"| {pa} | {ours} | {o['difference']:+.{d}f} ({lo:+.{d}f}, {hi:+.{d}f}) "
            f"| {o['verdict']} |"
        )
    lines += [
        "",
        "Verdict: *holds* when the 95% interval of the difference is above 0, *reversed* "
        "when below, *within noise* when it contains 0. The interval is a two-level "
        "bootstrap (training seeds with replacement, then each seed's episodes), so a row "
        "of 3 seeds counts its seed-to-seed spread, not only its episodes.",
        "",
    ]
    return lines


def _training_runs(p: Plan) -> list[dict[str, Any]]:
    """Each finished training of the plan with its wall and CPU time (its done.json)."""
    out = []
    for (run, seed), job in p.trains.items():
        done = _read_json(job.dir / "done.json")
        if done is None:
            continue
        out.append(
            {
                "run": run,
                "seed": seed,
                "dir": str(job.dir),
                "steps": int(done.get("steps", done.get("units", 0))),
                "wall_s": None if done.get("wall_s") is None else float(done["wall_s"]),
                "cpu_s": None if done.get("cpu_s") is None else float(done["cpu_s"]),
                "segments": int(done.get("segments", 1)),
                "commit": str(done.get("commit", "")),
                "adopted_from": done.get("adopted_from"),
            }
        )
    return out


def render(p: Plan, results_dir: str | Path = "docs/results") -> tuple[Path, Path]:
    """docs/results/NAME.md, NAME.json and the figures, from the cached jobs (all done)."""
    results_dir = Path(results_dir)
    results_dir.mkdir(parents=True, exist_ok=True)
    spec = p.spec
    rows = [row_result(p, r) for r in p.rows]
    parts = [f"# {spec.title or p.name}", ""]
    if spec.description:
        parts += [spec.description.strip(), ""]
    parts += [
        f"Made by `dsgnav experiment {p.name}` from `{p.path}`; the command reruns only what "
        f"its cache (`{p.runs_dir}/`) lacks. Numbers per seed: [{p.name}.json]({p.name}.json).",
        "",
    ]
    if any(r.get("adopted") for r in rows):
        parts += [
            "Rows marked adopted are `dsgnav eval` reports made before (by the command listed "
            "for them) and taken as they are (`--adopt`): their settings and every episode's "
            "seed match the row exactly; their commit is the one the report was committed at. "
            "An adopted training is a run's exported folder (its policy.pt saved at the "
            "run's total steps from the run's config, with its log; the training runs "
            "table names it).",
            "",
        ]
    if spec.table.kind == "calibration":
        parts += _calibration_tables(p, p.rows)
    else:
        groups = list(dict.fromkeys(r["group"] for r in rows))
        tables = [(spec.table.columns, "")]
        if spec.table.diagnostics:
            tables.append((list(stats.DIAGNOSTICS), "Diagnostics (the task's difficulty)"))
        for keys, title in tables:
            if title:
                parts += [f"### {title}", ""]
            for g in groups:
                if g:
                    parts += [f"**{g}**", ""]
                parts += [
                    metrics_table([r for r in rows if r["group"] == g], keys, spec.table.paper)
                ]
                parts.append("")
        parts += [
            "Mean and 95% bootstrap CI over episodes; a row of several training seeds: mean "
            "over the seeds [min, max of the per-seed means].",
            "",
        ]
        if spec.table.diagnostics:
            parts += [DIAGNOSTICS_NOTE, ""]
    if spec.table.note:
        parts += [spec.table.note.strip(), ""]
    orderings = ordering_results(p, rows)
    if orderings:
        parts += orderings_table(orderings, rows)
    by_name = {r["name"]: r for r in rows}
    for f in spec.figures:
        from dsgnav_lab.figures.curves import plot_learning_curves, plot_noise

        if f.kind == "noise":
            plot_noise(
                [by_name[n] for n in f.rows],
                f.x,
                f.columns,
                f.paper,
                results_dir / f.out,
                command=f"dsgnav experiment {p.name}",
            )
            parts += [f"![{f.out}]({f.out})", ""]
            continue
        if f.kind == "trajectory":
            from dsgnav_lab.figures.trajectory import plot_trajectories, report_trajectories

            trs = []
            for name in f.rows:
                row = next(r for r in p.rows if r.spec.name == name)
                job = row.evals[min(row.evals, key=lambda k: -1 if k is None else k)]
                trs += report_trajectories(job.dir / "eval.json", [f.episode], row.spec.label)
            plot_trajectories(trs, results_dir / f.out, f"dsgnav experiment {p.name}", "paper")
            parts += [f"![{f.out}]({f.out})", ""]
            continue
        runs = [(r, s) for r in f.runs for s in spec.runs[r].seeds]
        plot_learning_curves(
            [p.trains[k].dir for k in runs],
            [f"{r} seed {s}" for r, s in runs],
            results_dir / f.out,
            groups=[r for r, _ in runs] if f.spread else None,
            command=f"dsgnav experiment {p.name}",
        )
        parts += [f"![{f.out}]({f.out})", ""]
    parts += [
        "## How each row was made",
        "",
        "| row | scenes x episodes | training steps | training seeds | wall time | commit |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        steps = f"{r['training_steps']:,}" if r.get("training_steps") else "-"
        seeds = ", ".join(str(s) for s in r.get("training_seeds", [])) or "-"
        commits = ", ".join(
            c[:12] + ("-dirty" if c.endswith("-dirty") else "") for c in r["commits"]
        )
        scenes = (
            f"{len(r['scenes'])} x {r['episodes_per_scene']} "
            f"(seed {r['episode_seed']}, generator v{r['generator']})"
        )
        wall = "unknown" if r["wall_s"] is None else duration(r["wall_s"])
        resumed = sum(n - 1 for n in r["segments"].values() if n > 1)
        wall += f" (resumed {resumed}x)" if resumed else ""
        if r.get("adopted"):
            wall += " (adopted)"
            commits += " (an adopted job's: its files')"
        parts.append(f"| {_row_id(r)} | {scenes} | {steps} | {seeds} | {wall} | {commits} |")
    trainings = _training_runs(p)
    if trainings:
        parts += [
            "",
            "Training runs (wall and CPU time summed over a run's segments, its lost work "
            "included; an adopted run, `--adopt`: the wall time its train_log.csv records, "
            "CPU time unknown):",
            "",
            "| run | seed | steps | wall time | CPU time | segments | commit |",
            "|---|---|---|---|---|---|---|",
        ]
        for t in trainings:
            commit = t["commit"][:12] + ("-dirty" if t["commit"].endswith("-dirty") else "")
            wall = "-" if t["wall_s"] is None else duration(t["wall_s"])
            cpu = "-" if t["cpu_s"] is None else duration(t["cpu_s"])
            segments = str(t["segments"])
            if t["adopted_from"]:  # its log's wall time; CPU time and segments unknown
                wall += " (its log)"
                segments = f"adopted from {t['adopted_from']}"
                commit += " (policy.pt's)"
            parts.append(
                f"| {t['run']} | {t['seed']} | {t['steps']:,} | {wall} | {cpu} | {segments} | "
                f"{commit} |"
            )
    adopted = any(r.get("adopted") for r in rows)
    what = ", or, for an adopted row, the command of the same report" if adopted else ""
    parts += ["", f"Commands (what `dsgnav experiment` ran, in-process{what}):", ""]
    for r in rows:
        line = f"- {_row_id(r)}: " + "; ".join(f"`{c}`" for c in r["commands"])
        for a in r.get("adopted", []):
            where = a["commit"] if a["commit"] == "uncommitted" else a["commit"][:12]
            line += f"; adopted: `{a['from']}` ({where})"
        parts.append(line)
    md, js = results_dir / f"{p.name}.md", results_dir / f"{p.name}.json"
    md.write_text("\n".join(parts) + "\n")
    _write_json(
        js,
        {
            "experiment": p.name,
            "title": spec.title,
            "spec": str(p.path),
            "table": to_dict(spec.table),
            "rows": rows,
            "trainings": trainings,
            **({"orderings": orderings} if orderings else {}),
        },
    )
    return md, js


if __name__ == "__main__":
    sys.exit(_worker(sys.argv[1:]))
