"""The calibration tables (dsgnav_lab.calibration) say what the eval JSONs say."""

from __future__ import annotations

import json
from pathlib import Path

from dsgnav_lab.calibration import agents_table, bands, report


def _summary(mean: float) -> dict:
    return {"mean": mean, "ci95": [mean - 1.0, mean + 1.0]}


def _write(root: Path, version: int, agent: str, scenes: str, per_scene: dict[str, float]):
    rep = {
        "policy": agent,
        "overall": {
            "episodes": 10,
            "targets_found_pct": _summary(sum(per_scene.values()) / len(per_scene)),
        },
        "scenes": {s: {"targets_found_pct": _summary(v)} for s, v in per_scene.items()},
    }
    (root / f"v{version}").mkdir(parents=True, exist_ok=True)
    (root / f"v{version}" / f"{scenes}_{agent}.json").write_text(json.dumps(rep))


def test_bands_hold_or_fail_by_the_numbers(tmp_path):
    _write(tmp_path, 2, "sweeper", "office", {"office-5": 45.0, "office-6": 55.0, "office-7": 65.0})
    _write(tmp_path, 2, "oracle", "office", {"office-5": 70.0, "office-6": 72.0, "office-7": 80.0})
    _write(tmp_path, 1, "sweeper", "office", {"office-5": 18.0, "office-6": 15.0, "office-7": 75.0})
    _write(tmp_path, 1, "oracle", "office", {"office-5": 40.0, "office-6": 35.0, "office-7": 45.0})
    ok2 = {what: holds for what, holds, _ in bands(tmp_path, 2)}
    ok1 = {what: holds for what, holds, _ in bands(tmp_path, 1)}
    assert all(ok2.values()) and len(ok2) == 3
    assert not any(ok1.values())  # pooled 36 < 50, office-7 75 > 70 and 15 < 40, oracle 40
    measured = {what: m for what, _, m in bands(tmp_path, 1)}
    assert "office-7 75.0" in next(m for w, m in measured.items() if "per scene" in w)


def test_tables_mark_the_privileged_rows(tmp_path):
    _write(tmp_path, 2, "oracle", "office", {"office-5": 70.0})
    _write(tmp_path, 2, "random", "office", {"office-5": 3.0})
    table = agents_table(tmp_path, (1, 2), "office")
    rows = table.splitlines()[2:]
    assert rows[0].startswith("| oracle (privileged) | v2 | 70.0 (69.0, 71.0)")
    assert rows[1].startswith("| random | v2 | 3.0")
    assert len(rows) == 2  # no row for what was not evaluated
    assert "Bands, generator v2" not in report(tmp_path, (2,))  # no sweeper: no band rows
