"""`train_log.csv`, one row per PPO update, as a resumed run leaves it.

A run killed hard (SIGKILL, a lost machine) keeps its log rows past the last checkpoint;
resuming redoes those updates from the checkpoint and logs them again. TensorBoard drops
the superseded events (`purge_step`), and so does `dsgnav train` for the CSV; logs made
before it did, e.g. in `models/`, are read the same way here. `wall_s` counts the
training's wall time over its segments (a resumed segment goes on from the last kept row;
logs made before did restart it at 0, which the reader adds up).
"""

from __future__ import annotations

import csv
from pathlib import Path


def tidy_rows(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    """Rows superseded by a resume dropped (a row whose `global_step` is not above the one
    before it starts a resumed segment: the earlier rows from its step on were redone) and
    `wall_s` made cumulative over the segments."""
    kept: list[dict[str, str]] = []
    offset = 0.0
    for row in rows:
        step = int(float(row["global_step"]))
        if kept and step <= int(float(kept[-1]["global_step"])):
            while kept and int(float(kept[-1]["global_step"])) >= step:
                kept.pop()
        if kept and _wall(row) is not None and _wall(kept[-1]) is not None:
            if _wall(row) + offset < _wall(kept[-1]):  # a segment that restarted at 0
                offset = _wall(kept[-1])
        if offset and _wall(row) is not None:
            row = {**row, "wall_s": f"{_wall(row) + offset:.2f}"}
        kept.append(row)
    return kept


def _wall(row: dict[str, str]) -> float | None:
    v = row.get("wall_s")
    return None if v in (None, "", "None") else float(v)


def read_train_log(path: str | Path) -> list[dict[str, str]]:
    """The rows of a `train_log.csv`, tidied (`tidy_rows`)."""
    with Path(path).open(newline="") as f:
        return tidy_rows(list(csv.DictReader(f)))
