"""The task-calibration tables of docs/task-calibration.md, built from `dsgnav eval` JSONs.

`scripts/calibrate` runs every agent on the test offices and on the generated offices
gen-2000..2019 under a generator version and writes one eval JSON per (agent, scene
set) into docs/calibration/v<N>/; this module reads them back and renders the
before/after tables (mean and 95% bootstrap CI of `dsgnav_lab.stats`) and the bands of
the calibration, so the document's numbers are the evals' numbers.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dsgnav_lab import stats
from policy_node.spec import is_privileged

AGENTS = ("oracle", "sweeper", "gcn", "explorer", "bump", "random")
"""Rows, the privileged reference agents first."""
SCENE_SETS = {"office": "office-5..7 x 50 episodes", "gen": "gen-2000..2019 x 10 episodes"}
COLUMNS = (
    "targets_found_pct",
    "target_floor_covered_pct",
    "area_explored",
    "collisions",
    "targets_per_cell",
    "target_room_steps_pct",
    "turn_steps_pct",
)
HEADERS = {**stats.METRICS, **stats.DIAGNOSTICS}
SWEEPER_BAND = (50.0, 60.0)
SWEEPER_SCENE_BAND = (40.0, 70.0)
ORACLE_MIN = 70.0
TARGET_FLOOR_BAND_M2 = (200.0, 530.0)


def load(root: Path, version: int, agent: str, scenes: str) -> dict[str, Any] | None:
    """The eval report of `agent` on scene set `scenes` under a version, or None."""
    path = Path(root) / f"v{version}" / f"{scenes}_{agent}.json"
    return json.loads(path.read_text()) if path.is_file() else None


def _cell(summary: dict[str, Any], key: str) -> str:
    m = summary.get(key)
    if not isinstance(m, dict):
        return "-"
    digits = 3 if key == "targets_per_cell" else 1
    return f"{m['mean']:.{digits}f}"


def agents_table(root: Path, versions: tuple[int, ...], scenes: str) -> str:
    """Markdown: one row per (agent, version), the paper's measures and the diagnostics."""
    head = "| agent | generator | " + " | ".join(HEADERS[c] for c in COLUMNS) + " |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 2)]
    for agent in AGENTS:
        for v in versions:
            rep = load(root, v, agent, scenes)
            if rep is None:
                continue
            name = f"{agent} (privileged)" if is_privileged(agent) else agent
            o = rep["overall"]
            found = o["targets_found_pct"]
            lo, hi = found["ci95"]
            first = f"{found['mean']:.1f} ({lo:.1f}, {hi:.1f})"
            rest = " | ".join(_cell(o, c) for c in COLUMNS[1:])
            lines.append(f"| {name} | v{v} | {first} | {rest} |")
    return "\n".join(lines)


def per_scene(root: Path, version: int, agent: str, scenes: str) -> dict[str, float]:
    """Mean targets found % per scene of one report."""
    rep = load(root, version, agent, scenes)
    if rep is None:
        return {}
    return {s: v["targets_found_pct"]["mean"] for s, v in rep["scenes"].items()}


def bands(root: Path, version: int) -> list[tuple[str, bool, str]]:
    """The calibration's bands on one version: (what, holds, measured)."""
    out: list[tuple[str, bool, str]] = []
    for scenes in SCENE_SETS:
        sw, orc = load(root, version, "sweeper", scenes), load(root, version, "oracle", scenes)
        if sw is None or orc is None:
            continue
        pooled = sw["overall"]["targets_found_pct"]["mean"]
        lo, hi = SWEEPER_BAND
        out.append(
            (
                f"sweeper pooled {scenes} in [{lo:.0f}, {hi:.0f}]",
                lo <= pooled <= hi,
                f"{pooled:.1f}",
            )
        )
        each = per_scene(root, version, "sweeper", scenes)
        lo, hi = SWEEPER_SCENE_BAND
        bad = {s: v for s, v in each.items() if not lo <= v <= hi}
        named = ", ".join(f"{s} {v:.1f}" for s, v in list(bad.items())[:4])
        more = f" and {len(bad) - 4} more" if len(bad) > 4 else ""
        span = f"{min(each.values()):.1f} .. {max(each.values()):.1f}"
        out.append(
            (
                f"sweeper per scene {scenes} in [{lo:.0f}, {hi:.0f}]",
                not bad,
                span + (f"; {len(bad)} of {len(each)} outside: {named}{more}" if bad else ""),
            )
        )
        o = orc["overall"]["targets_found_pct"]["mean"]
        out.append((f"oracle pooled {scenes} >= {ORACLE_MIN:.0f}", o >= ORACLE_MIN, f"{o:.1f}"))
    return out


def floor_rows(version: int, scenes: list[str]) -> list[dict[str, Any]]:
    """Floor area, free target-room floor (the cells targets are drawn from) and target
    rooms of each scene under a version: the band no agent can move."""
    from sim_node.scene import load_scene
    from sim_node.sim import SimConfig, target_floor_cells

    radius = SimConfig().robot_radius_m
    rows = []
    for name in scenes:
        s = load_scene(name, version)
        tf = len(target_floor_cells(s, radius)) * s.resolution**2
        rows.append(
            {
                "scene": name,
                "floor_m2": round(s.floor_area_m2, 1),
                "target_floor_m2": round(tf, 1),
                "target_floor_share": round(tf / s.floor_area_m2, 3),
                "target_rooms": len(s.target_room_ids),
                "rooms": len(s.rooms),
            }
        )
    return rows


def floor_table(versions: tuple[int, ...], scenes: list[str]) -> str:
    """Markdown: floor and free target-room floor per scene, one column pair per version."""
    per = {v: {r["scene"]: r for r in floor_rows(v, scenes)} for v in versions}
    head = "| scene | " + " | ".join(
        f"v{v} floor m^2 | v{v} target floor m^2 (share) | v{v} target rooms" for v in versions
    )
    lines = [head + " |", "|" + "---|" * (1 + 3 * len(versions))]
    lo, hi = TARGET_FLOOR_BAND_M2
    for name in scenes:
        cells = []
        for v in versions:
            r = per[v][name]
            flag = "" if lo <= r["target_floor_m2"] <= hi else " **out of band**"
            cells += [
                f"{r['floor_m2']:.0f}",
                f"{r['target_floor_m2']:.0f} ({100 * r['target_floor_share']:.0f}%){flag}",
                str(r["target_rooms"]),
            ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def report(root: Path, versions: tuple[int, ...] = (1, 2)) -> str:
    """Every table of the calibration (what scripts/calibrate writes to tables.md)."""
    offices = [f"office-{k}" for k in range(1, 8)]
    gens = [f"gen-{k}" for k in range(2000, 2020)]
    parts = [
        "# Task calibration tables",
        "",
        "Made by `scripts/calibrate` from the eval JSONs "
        "beside this file (`dsgnav eval ... --seed 0`).",
        "",
    ]
    for scenes, what in SCENE_SETS.items():
        parts += [f"## Agents, {what}", "", agents_table(root, versions, scenes), ""]
    for v in versions:
        rows = bands(root, v)
        if rows:
            parts += [
                f"## Bands, generator v{v}",
                "",
                "| band | holds | measured |",
                "|---|---|---|",
            ]
            parts += [f"| {w} | {'yes' if ok else 'no'} | {m} |" for w, ok, m in rows]
            parts.append("")
    for scenes in SCENE_SETS:
        for agent in ("sweeper", "oracle"):
            cols = {v: per_scene(root, v, agent, scenes) for v in versions}
            names = sorted({s for c in cols.values() for s in c}, key=_scene_key)
            if not names:
                continue
            parts += [
                f"## {agent} (privileged) per scene, {SCENE_SETS[scenes]}",
                "",
                "| scene | " + " | ".join(f"v{v} targets found %" for v in versions) + " |",
                "|" + "---|" * (1 + len(versions)),
            ]
            for s in names:
                vals = " | ".join(f"{cols[v][s]:.1f}" if s in cols[v] else "-" for v in versions)
                parts.append(f"| {s} | {vals} |")
            parts.append("")
    parts += ["## Floor per office", "", floor_table(versions, offices), ""]
    parts += ["## Floor per generated office", "", floor_table(versions, gens), ""]
    return "\n".join(parts)


def _scene_key(name: str) -> tuple[str, int]:
    head, _, num = name.rpartition("-")
    return (head, int(num))
