"""The experiment page's critic table: explained variance by room type from train logs."""

from __future__ import annotations

import math
from pathlib import Path

from dsgnav_lab.experiment.report import EV_COLUMNS, critic_explained_variance, critic_table


def _log(path: Path, rows: list[list[str]]) -> Path:
    header = ["update", "global_step", *EV_COLUMNS]
    path.write_text("\n".join(",".join(r) for r in [header, *rows]) + "\n")
    return path


def test_last_quarter_of_updates_nan_skipped(tmp_path: Path) -> None:
    # 8 updates: the last quarter is updates 7 and 8; a NaN (no step in a doorway) is skipped
    rows = [[str(i), str(i * 10), "0.0", "0.0", "0.0", "0.0", "0.0"] for i in range(1, 7)]
    rows += [["7", "70", "0.5", "0.2", "0.4", "0.1", "nan"]]
    rows += [["8", "80", "0.7", "0.4", "0.6", "0.3", "0.9"]]
    ev = critic_explained_variance(_log(tmp_path / "train_log.csv", rows))
    assert ev is not None
    assert math.isclose(ev["overall"], 0.6)
    assert math.isclose(ev["target"], 0.3)
    assert math.isclose(ev["hallway"], 0.5)
    assert math.isclose(ev["distractor"], 0.2)
    assert math.isclose(ev["doorway"], 0.9)


def test_old_log_without_columns_is_named(tmp_path: Path) -> None:
    old = tmp_path / "old.csv"
    old.write_text("update,global_step,entropy\n1,10,0.9\n")
    assert critic_explained_variance(old) is None
    new = _log(tmp_path / "new.csv", [["1", "10", "0.5", "0.1", "0.2", "0.3", "0.4"]])
    trainings = [
        {"run": "control", "explained_variance": critic_explained_variance(old)},
        {"run": "combo", "explained_variance": critic_explained_variance(new)},
        {"run": "combo", "explained_variance": {k: 0.1 for k in ev_keys()}},
    ]
    page = "\n".join(critic_table(trainings))
    assert "| combo | 2 | 0.30 [0.10, 0.50] |" in page
    assert "Not logged by: control" in page
    assert "| control |" not in page


def ev_keys() -> list[str]:
    return ["overall", "target", "hallway", "distractor", "doorway"]


def test_a_resumed_runs_superseded_updates_are_dropped(tmp_path: Path) -> None:
    # updates 3-4 were logged, the run was killed, resumed from step 20 and redid them: the
    # redone rows count, the superseded ones (EV 0.9) do not
    rows = [[str(i), str(i * 10), "0.1", "0.1", "0.1", "0.1", "0.1"] for i in (1, 2)]
    rows += [[str(i), str(i * 10), "0.9", "0.9", "0.9", "0.9", "0.9"] for i in (3, 4)]
    rows += [[str(i), str(i * 10), "0.3", "0.3", "0.3", "0.3", "0.3"] for i in (3, 4)]
    ev = critic_explained_variance(_log(tmp_path / "train_log.csv", rows))
    assert ev is not None and math.isclose(ev["overall"], 0.3)
