"""`dsgnav bench train`: the report's fields, from a real (one-update) training per method."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dsgnav_lab.cli import main

REPO = Path(__file__).resolve().parents[1]


def test_bench_train_reports_each_method_once(capsys, monkeypatch) -> None:
    monkeypatch.chdir(REPO)
    assert main(["bench", "train", "--methods", "esdf", "--updates", "1", "--json"]) == 0
    r = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert list(r["methods"]) == ["esdf"]
    m = r["methods"]["esdf"]
    assert m["config"] == "configs/baselines/esdf.yaml" and m["batch_size"] == 512
    assert m["timed_updates"] == 1 and m["parameters"] > 2_000_000
    # end-to-end = one batch over rollout + update time
    rollout_s = m["batch_size"] / m["rollout_steps_per_s"]
    expect = m["batch_size"] / (rollout_s + m["update_s_per_batch"])
    assert m["train_steps_per_s"] == pytest.approx(expect, rel=0.01)
    assert m["train_steps_per_s"] < m["rollout_steps_per_s"]


@pytest.mark.parametrize(
    "args, message",
    [(["--methods", "lidar"], "--methods: lidar"), (["--updates", "0"], "--updates: must be >= 1")],
)
def test_bench_train_refuses_bad_arguments_in_one_line(args, message, capsys, monkeypatch) -> None:
    monkeypatch.chdir(REPO)
    assert main(["bench", "train", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_the_command_line_starts_without_torch() -> None:
    """Registering `bench train` (and every command) imports no torch: `dsgnav --help`
    and a Ctrl-C right after start stay fast (a replay stopped in torch's import once)."""
    import subprocess
    import sys

    code = (
        "import sys; from dsgnav_lab.cli import build_parser; build_parser(); "
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
