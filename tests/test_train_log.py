"""train_log.csv after resumes: superseded rows dropped, wall time summed over segments."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from dsgnav_lab.train import LOG_FIELDS, _RunLog
from dsgnav_lab.train_log import read_train_log, tidy_rows


def rows(*pairs: tuple[int, float]) -> list[dict[str, str]]:
    return [{"global_step": str(s), "wall_s": str(w)} for s, w in pairs]


def test_a_hard_kill_after_the_checkpoint_drops_the_redone_rows() -> None:
    # checkpoint at 200; the killed segment logged 300 and 400; the resumed one redid 300
    log = rows((100, 10), (200, 20), (300, 30), (400, 40), (300, 5), (400, 15))
    out = tidy_rows(log)
    assert [int(r["global_step"]) for r in out] == [100, 200, 300, 400]
    assert [float(r["wall_s"]) for r in out] == [10, 20, 25, 35]  # 20 s + the new segment's


def test_a_clean_resume_only_sums_the_wall_time() -> None:
    out = tidy_rows(rows((100, 10), (200, 20), (300, 4), (400, 9), (500, 2)))
    assert [int(r["global_step"]) for r in out] == [100, 200, 300, 400, 500]
    assert [float(r["wall_s"]) for r in out] == [10, 20, 24, 29, 31]
    already = rows((100, 10), (200, 20), (300, 24))  # written by a resume that goes on
    assert tidy_rows(already) == already


def test_resuming_rewrites_the_log_up_to_the_checkpoint(tmp_path: Path) -> None:
    path = tmp_path / "train_log.csv"
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=LOG_FIELDS)
        w.writeheader()
        for u, (s, t) in enumerate([(512, 3.0), (1024, 6.0), (1536, 9.0)]):
            w.writerow({"update": u, "global_step": s, "wall_s": t, "sps": 100})
    log = _RunLog(tmp_path, total_steps=2048, start_step=1024, quiet=True)
    log.update(2, {"charts/SPS": 100.0}, [], 1536)
    log.close()
    got = read_train_log(path)
    assert [r["global_step"] for r in got] == ["512", "1024", "1536"]
    assert float(got[-1]["wall_s"]) >= 6.0  # goes on from the checkpoint's row
    assert path.read_text().splitlines()[0] == ",".join(LOG_FIELDS)
    assert path.read_text().count("1536") == 1


def test_the_log_has_the_critics_explained_variance_by_room_type(tmp_path: Path) -> None:
    from dsgnav_lab.privileged import ROOM_TYPES

    cols = ["explained_variance", *(f"explained_variance_{r}" for r in ROOM_TYPES)]
    assert list(LOG_FIELDS[-len(cols) :]) == cols  # new columns go last
    stats = {f"losses/{c}": 0.1 * k for k, c in enumerate(cols)}
    stats["losses/explained_variance_doorway"] = float("nan")  # no step in a doorway
    log = _RunLog(tmp_path, total_steps=1024, start_step=0, quiet=True)
    log.update(0, {"charts/SPS": 100.0, **stats}, [], 512)
    log.close()
    (row,) = read_train_log(tmp_path / "train_log.csv")
    assert float(row["explained_variance_target"]) == pytest.approx(0.1)
    assert row["explained_variance_doorway"] == "nan"
    assert float(row["explained_variance"]) == 0.0
