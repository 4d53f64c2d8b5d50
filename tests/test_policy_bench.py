"""`dsgnav bench policy` end to end on a small synthetic batch, and its timer."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import pytest

from dsgnav_lab.cli import build_parser


def test_bench_policy_prints_json_last(capsys) -> None:
    """The last line is JSON with the speed measures and the PyG agreement check; every
    time is finite and positive, and each derived field (speedups, the goals' verdict)
    is what the reported times give."""
    from dsgnav_lab.bench.policy import GOAL_INFER_MS, GOAL_SPEEDUP

    args = build_parser().parse_args(
        [
            "bench",
            "policy",
            "--json",
            "--batch",
            "16",
            "--repeats",
            "2",
            "--infer-calls",
            "20",
            "--source",
            "synthetic",
        ]
    )
    assert args.func(args) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (out["source"], out["batch"], out["threads"]) == ("synthetic", 16, 1)
    assert out["max_abs_diff_action_nodes"] <= 1e-5 and out["symmetric"] is True
    assert out["nodes_mean_pruned"] < out["nodes_mean_full"]
    assert out["edges_mean_pruned"] <= out["edges_mean_full"]
    times = ("train_step_ms_ours", "train_step_ms_pyg", "kernel_ms_ours", "kernel_ms_pyg")
    for k in (*times, "infer_ms_p50", "infer_ms_p90"):
        assert math.isfinite(out[k]) and out[k] > 0, (k, out)
    assert out["speedup_vs_pyg"] == out["train_step_ms_pyg"] / out["train_step_ms_ours"]
    assert out["kernel_speedup_vs_pyg"] == out["kernel_ms_pyg"] / out["kernel_ms_ours"]
    assert out["infer_ms_p50"] <= out["infer_ms_p90"]
    want = out["infer_ms_p50"] <= GOAL_INFER_MS and out["speedup_vs_pyg"] >= GOAL_SPEEDUP
    assert out["goals_met"] is want


def test_median_ms_times_each_function_and_resists_one_slow_repeat(monkeypatch) -> None:
    """Under a clock that moves only when the timed functions run, `median_ms` reports
    each function's own cost (a 4x slower one reads 4x), runs them in alternation, and
    one repeat slowed 100x (another process taking the core) leaves the median alone."""
    from dsgnav_lab.bench import policy as bench

    now = [0.0]
    calls: list[str] = []
    monkeypatch.setattr(bench, "time", SimpleNamespace(perf_counter=lambda: now[0]))

    def costing(name: str, seconds: list[float]):
        def fn() -> None:
            calls.append(name)
            now[0] += seconds.pop(0)

        return fn

    fast = costing("fast", [1e-3] * 8)
    slow = costing("slow", [4e-3] * 5 + [0.4] + [4e-3] * 2)  # 3 warm-up calls, 5 repeats
    assert bench.median_ms([fast, slow], repeats=5) == pytest.approx([1.0, 4.0])
    assert calls == ["fast", "slow"] * 8
