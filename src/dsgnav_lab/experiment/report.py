"""The results page of an experiment: docs/results/NAME.md, NAME.json and its figures,
rendered from the cached jobs (`render`): the table (mean and 95% CI per row, a row of
several training seeds as their mean [min, max]), the paper's numbers and orderings
beside ours, the figures, and how each row was made (commands, wall time, commits)."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from dsgnav.config import to_dict
from dsgnav.files import read_json, write_bytes_atomic, write_json_atomic
from dsgnav_lab import stats
from dsgnav_lab.episode_paths import PATHS, report_paths
from dsgnav_lab.experiment.plan import Job, Plan, Row
from dsgnav_lab.experiment.state import duration, file_commit
from dsgnav_lab.privileged import ROOM_TYPES
from dsgnav_lab.train_log import read_train_log
from policy_node.spec import is_privileged, policy_tag

DIAGNOSTICS_NOTE = (
    "Diagnostics (`sim_node.metrics`): *target floor covered* is the share of the target "
    "rooms' floor the agent brought within collection range, the targets found % to expect "
    "of an agent that does not know where the targets are (the privileged oracle, which "
    "walks to them, finds more than it covers); *targets per m^2 explored* is how well "
    "exploring paid off."
)


PATHS_NOTE = (
    "Where the episodes went (`dsgnav_lab.episode_paths`, each episode replayed through the "
    "simulator from its recorded actions): the steps before the robot first stood in a "
    "target room (the episode's length when it never did), the share of episodes that never "
    "did, the steps in hallways and in distractor rooms, *confined* steps (the last 40 poses "
    "within 1 m of their centroid) and the forward moves that ended in a 1 m cell visited "
    "before."
)


def _seed_means(report: dict[str, Any], keys: list[str]) -> dict[str, Any]:
    return {
        "overall": report["overall"],
        "scenes": {  # per scene: the report's own measures (the path measures: overall only)
            s: {k: v[k]["mean"] for k in keys if k in v} for s, v in report["scenes"].items()
        },
    }


def row_result(p: Plan, row: Row) -> dict[str, Any]:
    """A row of NAME.json: per-seed numbers, the mean over seeds with min/max/SD, and how
    it was made (commands, training steps, seeds, wall time, commits)."""
    keys = [*stats.METRICS, *stats.DIAGNOSTICS]
    if p.spec.table.paths:
        keys += list(PATHS)
    per_seed, jobs = {}, list(row.trains.values()) + list(row.evals.values())
    for seed, job in row.evals.items():
        report = json.loads((job.dir / "eval.json").read_text())
        if p.spec.table.paths:  # where the episodes went, replayed once per evaluation
            paths = report_paths(report, job.dir / "paths.json")
            report["overall"] = {**report["overall"], **stats.summarize(paths, list(PATHS))}
        per_seed["-" if seed is None else str(seed)] = _seed_means(report, keys)
    means = {k: [s["overall"][k]["mean"] for s in per_seed.values()] for k in keys}
    done = [read_json(j.dir / "done.json") or {} for j in jobs]
    e = row.spec
    out: dict[str, Any] = {
        "name": e.name,
        "label": e.label,
        "group": e.group,
        "policy": e.policy,
        "privileged": is_privileged(e.policy),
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


def row_name(r: dict[str, Any]) -> str:
    """A privileged or classical row's label says so, once (a spec's label may say it)."""
    tag = "privileged" if r["privileged"] else policy_tag(r.get("policy", ""))
    if tag and tag not in r["label"]:
        return f"{r['label']} ({tag})"
    return r["label"]


def _row_id(r: dict[str, Any]) -> str:
    return row_name(r) if r["label"] == r["name"] else f"{row_name(r)} `{r['name']}`"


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
        "| Method | " + " | ".join({**stats.HEADERS, **PATHS}[k] for k in keys) + " |",
        "|---|" + "---|" * len(keys),
    ]
    for r in rows:
        seeds = f", {len(r['per_seed'])} seeds" if "min" in r else ""
        lines.append(f"| {row_name(r)}{seeds} | " + " | ".join(_cell(r, k) for k in keys) + " |")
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
        done = read_json(job.dir / "done.json")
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
                "explained_variance": critic_explained_variance(job.dir / "train_log.csv"),
            }
        )
    return out


EV_COLUMNS = ("explained_variance", *(f"explained_variance_{r}" for r in ROOM_TYPES))
EV_TAIL = 0.25  # the share of a run's last updates its critic is judged on


def critic_explained_variance(log: Path) -> dict[str, float] | None:
    """The critic's explained variance over the last quarter of a run's PPO updates,
    overall and where the robot stood (`dsgnav_lab.ppo.explained_variances`): the mean
    of the updates that measured it (a batch without a room type has NaN there). None:
    a log without these columns (a run trained before they were logged)."""
    if not log.is_file():
        return None
    logged = read_train_log(log)  # a resumed run's superseded rows dropped
    if not logged or not set(EV_COLUMNS) <= set(logged[0]):
        return None
    rows = np.array([[float(r[c] or "nan") for c in EV_COLUMNS] for r in logged], dtype=np.float64)
    tail = rows[-max(1, int(round(len(rows) * EV_TAIL))) :]
    out = {}
    for j, c in enumerate(EV_COLUMNS):
        vals = tail[:, j][np.isfinite(tail[:, j])]
        out[c.removeprefix("explained_variance").lstrip("_") or "overall"] = (
            float(vals.mean()) if len(vals) else float("nan")
        )
    return out


def critic_table(trainings: list[dict[str, Any]]) -> list[str]:
    """Per training run: the critic's explained variance by where the robot stood, the
    mean over its seeds [min, max]; a run whose logs lack it is left out, named."""
    by_run: dict[str, list[dict[str, float]]] = {}
    missing = []
    for t in trainings:
        ev = t.get("explained_variance")
        if ev is None:
            missing.append(t["run"])
        else:
            by_run.setdefault(t["run"], []).append(ev)
    if not by_run:
        return []
    keys = ["overall", *ROOM_TYPES]
    parts = [
        "### The critic: explained variance by where the robot stood (training)",
        "",
        "| run | seeds | " + " | ".join(k if k == "overall" else f"in {k}s" for k in keys) + " |",
        "|---|---|" + "---|" * len(keys),
    ]
    for run, evs in by_run.items():
        cells = []
        for k in keys:
            v = np.array([e[k] for e in evs], dtype=np.float64)
            v = v[np.isfinite(v)]
            if not len(v):
                cells.append("-")
            elif len(v) == 1:
                cells.append(f"{v[0]:.2f}")
            else:
                cells.append(f"{v.mean():.2f} [{v.min():.2f}, {v.max():.2f}]")
        parts.append(f"| {run} | {len(evs)} | " + " | ".join(cells) + " |")
    parts += [
        "",
        "1 - Var(return - value) / Var(return) of each PPO batch's GAE returns, over the "
        f"last {EV_TAIL:.0%} of a run's updates (train_log.csv), split by the room type the "
        "robot stood in (`dsgnav_lab.privileged.ROOM_TYPES`); 1: the critic predicts the "
        "return, 0: no better than a constant."
        + (
            f" Not logged by: {', '.join(sorted(set(missing)))} (trained before the "
            "columns existed)."
            if missing
            else ""
        ),
        "",
    ]
    return parts


def partial_plan(p: Plan) -> tuple[Plan, list[str]]:
    """The plan cut to the rows whose every job is done (their trainings with them, the
    orderings and curves of those rows only), and the names of the rows left out: a
    page of a study that finishes across sessions, before it has. Nothing is trained or
    evaluated (a `paths` table replays the evaluations it shows, once)."""
    from dataclasses import replace

    from dsgnav_lab.experiment.state import job_state

    def done(jobs: list[Job]) -> bool:
        return all(job_state(j, p.name).done for j in jobs)

    rows = [r for r in p.rows if done([*r.trains.values(), *r.evals.values()])]
    names = {r.spec.name for r in rows}
    kept = {(r.spec.policy, s) for r in rows for s in r.trains}  # the rows' trainings
    curves = {(r, s) for f in p.spec.figures if f.kind == "curves" for r in f.runs
              for s in p.spec.runs[r].seeds}  # fmt: skip
    trains = {k: j for k, j in p.trains.items() if (k in kept or k in curves) and done([j])}
    table = replace(
        p.spec.table,
        orderings=[o for o in p.spec.table.orderings if {o.higher, o.lower} <= names],
    )
    figures = []
    for f in p.spec.figures:
        if f.kind == "curves":
            runs = [r for r in f.runs if all((r, s) in trains for s in p.spec.runs[r].seeds)]
            if runs:
                figures.append(replace(f, runs=runs))
        elif set(getattr(f, "rows", [])) <= names:
            figures.append(f)
    spec = replace(p.spec, table=table, figures=figures)
    missing = [r.spec.name for r in p.rows if r.spec.name not in names]
    return replace(p, spec=spec, rows=rows, trains=trains), missing


def render(
    p: Plan, results_dir: str | Path = "docs/results", missing: list[str] | None = None
) -> tuple[Path, Path]:
    """docs/results/NAME.md, NAME.json and the figures, from the cached jobs (all done:
    `missing`, the rows `partial_plan` left out, are named on the page); each file
    written atomically."""
    results_dir = Path(results_dir)
    results_dir.mkdir(parents=True, exist_ok=True)
    spec = p.spec
    rows = [row_result(p, r) for r in p.rows]
    parts = _head(p, rows)
    if missing:
        parts += [
            f"**Partial page** (`dsgnav experiment {p.name} --partial`): "
            f"{len(missing)} rows are not done yet and left out: {', '.join(missing)}. "
            f"`dsgnav experiment {p.name}` finishes them.",
            "",
        ]
    parts += _tables(p, rows)
    orderings = ordering_results(p, rows)
    if orderings:
        parts += orderings_table(orderings, rows)
    trainings = _training_runs(p)
    if spec.table.diagnostics:
        parts += critic_table(trainings)
    parts += _figures(p, rows, results_dir)
    parts += _provenance(rows, trainings)
    md, js = results_dir / f"{p.name}.md", results_dir / f"{p.name}.json"
    write_bytes_atomic(md, ("\n".join(parts) + "\n").encode())
    write_json_atomic(
        js,
        {
            "experiment": p.name,
            "title": spec.title,
            "spec": str(p.path),
            "table": to_dict(spec.table),
            "rows": rows,
            "trainings": trainings,
            **({"orderings": orderings} if orderings else {}),
            **({"not_done": missing} if missing else {}),
        },
    )
    return md, js


def _head(p: Plan, rows: list[dict[str, Any]]) -> list[str]:
    """The title, the description and how the page was made."""
    spec = p.spec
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
    return parts


def _tables(p: Plan, rows: list[dict[str, Any]]) -> list[str]:
    """The calibration tables, or the metrics table (and the diagnostics) per group of rows."""
    spec = p.spec
    if spec.table.kind == "calibration":
        parts = _calibration_tables(p, p.rows)
    else:
        parts = []
        groups = list(dict.fromkeys(r["group"] for r in rows))
        tables = [(spec.table.columns, "")]
        if spec.table.diagnostics:
            tables.append((list(stats.DIAGNOSTICS), "Diagnostics (the task's difficulty)"))
        if spec.table.paths:
            tables.append((list(PATHS), "Where the episodes went (replayed)"))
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
        if spec.table.paths:
            parts += [PATHS_NOTE, ""]
    if spec.table.note:
        parts += [spec.table.note.strip(), ""]
    return parts


def _figures(p: Plan, rows: list[dict[str, Any]], results_dir: Path) -> list[str]:
    """Each figure of the spec drawn beside the page; the page's lines that show them."""
    if not p.spec.figures:
        return []
    from dsgnav_lab.figures.curves import plot_learning_curves, plot_noise
    from dsgnav_lab.figures.trajectory import plot_trajectories, report_trajectories

    spec, parts = p.spec, []
    by_name = {r["name"]: r for r in rows}
    command = f"dsgnav experiment {p.name}"
    for f in spec.figures:
        out = results_dir / f.out
        if f.kind == "noise":
            plot_noise([by_name[n] for n in f.rows], f.x, f.columns, f.paper, out, command=command)
        elif f.kind == "trajectory":
            trs = []
            for name in f.rows:
                row = next(r for r in p.rows if r.spec.name == name)
                job = row.evals[min(row.evals, key=lambda k: -1 if k is None else k)]
                trs += report_trajectories(job.dir / "eval.json", [f.episode], row.spec.label)
            plot_trajectories(trs, out, command, "paper")
        else:
            runs = [(r, s) for r in f.runs for s in spec.runs[r].seeds]
            plot_learning_curves(
                [p.trains[k].dir for k in runs],
                [f"{r} seed {s}" for r, s in runs],
                out,
                groups=[r for r, _ in runs] if f.spread else None,
                command=command,
            )
        parts += [f"![{f.out}]({f.out})", ""]
    return parts


def _provenance(rows: list[dict[str, Any]], trainings: list[dict[str, Any]]) -> list[str]:
    """How each row was made, the training runs' wall and CPU time, and the commands."""
    parts = [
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
    return parts
