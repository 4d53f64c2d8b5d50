"""The spec of an experiment, `configs/experiments/NAME.yaml`: its runs, rows, table and
figures, read by the one config system and checked before anything runs, each error
naming the file and the key (`ConfigError`)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from dsg_node.observation import OBS_VALUES, check_override
from dsgnav.config import (
    MAX_COUNT,
    MAX_ENVS,
    MAX_SEED,
    ConfigError,
    check_ranges,
    load_yaml,
    ranged,
)
from dsgnav_lab import stats
from policy_node.spec import named_kind
from sim_node.layout import GENERATOR_VERSION

SPEC_DIR = Path("configs/experiments")
TEST_OFFICES = ["office-5", "office-6", "office-7"]
NAME = re.compile(r"^[A-Za-z0-9_]+$")
EXPORT_FIELDS = ("name", "label", "group", "generator", "seed", "episodes", "train_seed")
"""what an `export` pattern may name: the row's fields, its training seed ("-" if none)"""


@dataclass
class RunSpec:
    """One training run, trained once per seed."""

    config: str = "default"
    """TrainConfig YAML file (relative to the repository root, where `dsgnav experiment`
    runs) or a preset (`default`, `paper`)"""
    overrides: dict[str, Any] = field(default_factory=dict)
    """nested TrainConfig fields that replace the config's, e.g. {ppo: {total_steps: 2048}}"""
    seeds: list[int] = ranged(default_factory=lambda: [0], ge=0, le=MAX_SEED)
    """training seeds (ppo.seed); a row of this run reports the mean over them"""
    export: str = ""
    """also copy each finished training (its `policy.pt`, `train_log.csv` and config as
    `train_config.yaml`, and draw its `learning_curve.png`) to this folder: a pattern of
    {run} and {seed}, e.g. `models/ablations/{run}/seed{seed}`, so the committed
    checkpoints are what the experiment trained (`dsgnav train` from that config)"""

    def __post_init__(self) -> None:
        check_ranges(self)
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError("seeds: give distinct training seeds, at least one")


@dataclass
class EvalSpec:
    """One row of the table: a policy evaluated on fixed episode seeds."""

    name: str = ""
    """unique row id (letters, digits, _): names the job directories and the JSON row"""
    policy: str = ""
    """a run of this spec, a policy name (`policy_node.spec`: random | bump | explorer, the
    privileged oracle | sweeper) or a checkpoint path"""
    label: str = ""
    """what the table calls the row (default: the name)"""
    group: str = ""
    """the table section of the row (the calibration table: the scene set, office | gen)"""
    scenes: list[str] = field(default_factory=lambda: list(TEST_OFFICES))
    episodes: int = ranged(50, ge=1, le=MAX_COUNT)
    """episodes per scene"""
    seed: int = ranged(0, ge=0, le=MAX_SEED)
    """base seed of the episode seeds (episode i: seed * 100000 + i, as `dsgnav eval`)"""
    generator: int = GENERATOR_VERSION
    """office generator version the scene names are read under"""
    observation: dict[str, Any] = field(default_factory=dict)
    """observation overrides, the flags of `dsgnav eval` (no_memory: true,
    position_noise_sd: 1.0, ...)"""
    greedy: bool = False
    num_envs: int = ranged(8, ge=1, le=MAX_ENVS)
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
        check_ranges(self)
        if not NAME.match(self.name):
            raise ValueError(f"name: {self.name!r} must be letters, digits and _ only")
        if self.weights not in ("policy", "checkpoint"):
            raise ValueError(f"weights: {self.weights!r} is not policy or checkpoint")
        if not self.policy:
            raise ValueError("policy: required (a run name, a policy name or a checkpoint)")
        self.label = self.label or self.name
        if not self.scenes:
            raise ValueError("scenes: give at least one scene")
        twice = sorted({s for s in self.scenes if self.scenes.count(s) > 1})
        if twice:  # its episodes would count twice in the row's mean
            raise ValueError(f"scenes: {twice[0]} named twice")
        for k, v in self.observation.items():
            try:
                check_override(k, v)
            except ValueError as e:
                raise ValueError(f"observation.{k}: {e}") from e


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
    paths: bool = False
    """metrics table: add the table of where the episodes went (`dsgnav_lab.episode_paths`,
    each evaluation's episodes replayed once)"""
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
    episode: int = ranged(0, ge=0)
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


def repository_root(start: Path | None = None) -> Path | None:
    """The checkout an experiment reads its specs, configs and checkpoints from and keeps
    its runs/ in: the nearest folder at or above `start` (default: the current directory)
    that holds configs/experiments and pyproject.toml, else the checkout this code runs
    from (an editable install), else None. So the command works from anywhere."""
    here = (start or Path.cwd()).resolve()
    code = Path(__file__).resolve().parents[3]
    for d in (*[here, *here.parents], code):
        if (d / SPEC_DIR).is_dir() and (d / "pyproject.toml").is_file():
            return d
    return None


def spec_path(name: str) -> Path:
    """The spec file NAME names: a path (with a / or ending in .yaml / .yml) as given, or
    else from the repository root; a bare name is configs/experiments/NAME.yaml of the
    current directory or, not there, of the repository (`repository_root`)."""
    root = repository_root()
    if "/" in name or name.endswith((".yaml", ".yml")):
        for p in (Path(name), *([root / name] if root and not Path(name).is_absolute() else [])):
            if p.is_file():
                return p
        raise ConfigError(
            f"experiment spec {name}: no such file (a NAME without .yaml is a spec of {SPEC_DIR}/)"
        )
    dirs = [SPEC_DIR, *([root / SPEC_DIR] if root else [])]
    for d in dirs:
        if (d / f"{name}.yaml").is_file():
            return d / f"{name}.yaml"
    known = ", ".join(sorted({p.stem for d in dirs for p in d.glob("*.yaml")})) or "none"
    hint = "" if root else "; no repository here: run it in the checkout or give the spec's path"
    raise ConfigError(f"experiment {name!r}: no spec {SPEC_DIR / name}.yaml (known: {known}){hint}")


def load_spec(path: Path) -> ExperimentSpec:
    """Read and check a spec; errors name the file and the key (ConfigError)."""
    spec = load_yaml(ExperimentSpec, path)
    try:
        _check_runs(spec)
        names = _check_rows(spec)
        _check_table(spec.table, names)
        if spec.table.kind == "calibration":
            _check_calibration(spec)
        for i, f in enumerate(spec.figures):
            _check_figure(f, spec, names, f"figures[{i}]")
        _check_exports(spec)
        if not spec.runs and not spec.evals:  # nothing to do but write an empty page
            raise ValueError("no runs and no evals: nothing to train or evaluate")
    except ValueError as e:
        raise ConfigError(f"{path}: {e}") from e
    return spec


def _check_runs(spec: ExperimentSpec) -> None:
    """Run names, and export folders that no two trainings share."""
    run_dirs: dict[str, str] = {}
    for name, rs in spec.runs.items():
        if not NAME.match(str(name)):
            raise ValueError(f"runs.{name}: a run name is letters, digits and _ only")
        if named_kind(name) is not None:
            raise ValueError(f"runs.{name}: a policy name; call the run something else")
        if not rs.export:
            continue
        if len(rs.seeds) > 1 and "{seed}" not in rs.export:
            raise ValueError(f"runs.{name}.export: {len(rs.seeds)} training seeds: add {{seed}}")
        for seed in rs.seeds:
            try:
                out = rs.export.format(run=name, seed=seed)
            except (KeyError, IndexError, ValueError, AttributeError) as err:
                raise ValueError(
                    f"runs.{name}.export: {rs.export!r}: bad field {err} (run, seed)"
                ) from err
            if out in run_dirs:
                raise ValueError(f"runs.{name}.export: {run_dirs[out]} exports to {out} too")
            run_dirs[out] = f"{name} seed {seed}"


def _check_rows(spec: ExperimentSpec) -> list[str]:
    """The rows' names, each once."""
    names = [e.name for e in spec.evals]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"evals: row name {dup[0]!r} appears twice")
    return names


def _check_measures(keys: Any, where: str) -> None:
    for key in keys:
        if key not in stats.HEADERS:
            raise ValueError(f"{where}: {key!r} unknown (known: {', '.join(stats.HEADERS)})")


def _check_table(table: TableSpec, names: list[str]) -> None:
    """The columns, the paper's numbers and the orderings name measures and rows."""
    _check_measures(table.columns, "table.columns")
    for row, values in table.paper.items():
        if row not in names:
            raise ValueError(f"table.paper.{row}: not a row of evals")
        _check_measures(values, f"table.paper.{row}")
        for key, v in values.items():
            if isinstance(v, list) and len(v) != 3:
                raise ValueError(f"table.paper.{row}.{key}: give a mean or [mean, lo, hi]")
    for i, o in enumerate(table.orderings):
        if o.higher not in names or o.lower not in names or o.higher == o.lower:
            raise ValueError(f"table.orderings[{i}]: higher and lower must be two rows of evals")
        _check_measures([o.measure], f"table.orderings[{i}].measure")


def _check_calibration(spec: ExperimentSpec) -> None:
    """A calibration table's rows are its agents on its scene sets."""
    from dsgnav_lab.calibration import AGENTS, SCENE_SETS

    for i, e in enumerate(spec.evals):
        if e.label not in AGENTS or e.group not in SCENE_SETS or e.policy in spec.runs:
            raise ValueError(
                f"evals[{i}]: a calibration row needs label in {list(AGENTS)}, group in "
                f"{list(SCENE_SETS)} and a policy that is not a run of the spec"
            )


def _check_figure(f: FigureSpec, spec: ExperimentSpec, names: list[str], where: str) -> None:
    """A figure names rows or runs of the spec and a .png file beside the page."""
    if f.kind in ("noise", "trajectory"):
        unknown = [r for r in f.rows if r not in names]
        if unknown or not f.rows:
            raise ValueError(f"{where}.rows: give rows of evals (not {unknown or 'none'})")
    if f.kind == "noise":
        if f.x not in OBS_VALUES:
            raise ValueError(f"{where}.x: {f.x!r} is not one of {', '.join(OBS_VALUES)}")
        for key, values in f.paper.items():
            if key not in f.columns or len(values) != len(f.rows):
                raise ValueError(f"{where}.paper.{key}: a column, with one value per row")
        _check_measures(f.columns, f"{where}.columns")
    elif f.kind == "curves":
        unknown = [r for r in f.runs if r not in spec.runs]
        if unknown or not f.runs:
            raise ValueError(f"{where}.runs: give runs of this spec (not {unknown or 'none'})")
    if not f.out.endswith(".png") or "/" in f.out:
        raise ValueError(f"{where}.out: a file name ending in .png")


def _check_exports(spec: ExperimentSpec) -> None:
    """Every row's export pattern names known fields and no two reports one file."""
    exports: dict[str, str] = {}
    for i, e in enumerate(spec.evals):
        pattern = e.export or spec.export
        where = f"evals[{i}].export" if e.export else "export"
        seeds = spec.runs[e.policy].seeds if e.policy in spec.runs else [None]
        if not pattern:
            continue
        if len(seeds) > 1 and "{train_seed}" not in pattern:
            raise ValueError(
                f"{where}: row {e.name} has {len(seeds)} training seeds: add {{train_seed}}"
            )
        for seed in seeds:
            try:
                out = export_name(pattern, e, seed)
            except (KeyError, IndexError, ValueError, AttributeError) as err:
                known = ", ".join(EXPORT_FIELDS)
                raise ValueError(f"{where}: {pattern!r}: bad field {err} (known: {known})") from err
            if out in exports:
                raise ValueError(f"{where}: rows {exports[out]} and {e.name} both export to {out}")
            exports[out] = e.name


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
