"""Where an episode goes: path measures on hand-made paths, and replays of real reports."""

from __future__ import annotations

import numpy as np
import pytest

from dsgnav_lab.episode_paths import PATHS, ReplayMismatch, path_measures, report_paths
from dsgnav_lab.evaluate import evaluate
from dsgnav_lab.privileged import ROOM_DISTRACTOR, ROOM_HALLWAY, ROOM_TARGET
from policy_node.spec import resolve_policy


def test_path_measures_of_a_hand_made_path():
    """10 steps east along a hallway (0.5 m each), into a target room at step 6, then 40
    turns on the spot (confined), then back west over visited cells."""
    fwd, turn = 0, 1
    actions = [fwd] * 10 + [turn] * 40 + [fwd] * 4
    xs = np.concatenate([np.arange(11) * 0.5, np.full(40, 5.0), 5.0 - np.arange(1, 5) * 0.5])
    poses = np.stack([xs + 0.25, np.full(xs.size, 0.5)], axis=1)
    rooms = np.array([ROOM_HALLWAY] * 6 + [ROOM_TARGET] * (xs.size - 6))
    m = path_measures(poses, rooms, actions)
    assert set(m) == set(PATHS)
    assert m["first_target_room_step"] == 6 and m["never_target_room_pct"] == 0
    assert m["hallway_steps_pct"] == pytest.approx(100 * 5 / 54)
    assert m["distractor_steps_pct"] == 0
    # windows of 40 poses within 1 m: those ending at step 49 (only the last 0-1 forward
    # poses and the turns) up to the end: steps 49..54 minus those spanning > 1 m
    spans = [np.ptp(xs[t - 39 : t + 1]) for t in range(39, xs.size)]
    assert m["confined_steps_pct"] == pytest.approx(100 * sum(s <= 1.0 for s in spans) / 54)
    # the 4 moves back west all end in cells visited on the way east; the first 10 each
    # enter a cell at most once: x = 0.75, 1.25 (cell 1, new then old), ...
    cells = np.floor(xs + 0.25).astype(int)
    east = sum(cells[t + 1] in cells[: t + 1] for t in range(10))
    assert m["revisit_forward_pct"] == pytest.approx(100 * (east + 4) / 14)
    never = path_measures(poses, np.full(xs.size, ROOM_DISTRACTOR), actions)
    assert never["first_target_room_step"] == 54 and never["never_target_room_pct"] == 100


def test_a_report_replays_to_its_own_targets(tmp_path):
    report = evaluate(resolve_policy("explorer"), ["office-2"], 2, seed=3, generator=2, quiet=True)
    paths = report_paths(report, tmp_path / "paths.json")
    assert len(paths) == 2 and all(set(p) == set(PATHS) for p in paths)
    assert report_paths(report, tmp_path / "paths.json") == paths  # read back, not replayed
    report["episodes"][0]["metrics"]["targets_found"] += 1  # not what its actions find
    with pytest.raises(ReplayMismatch, match="office-2 seed"):
        report_paths(report)
