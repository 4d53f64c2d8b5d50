"""`dsgnav bench policy` end to end on a small synthetic batch."""

from __future__ import annotations

import json

from dsgnav_lab.cli import build_parser


def test_bench_policy_prints_json_last(capsys) -> None:
    """The last line is JSON with the speed measures and the PyG agreement check."""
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
    assert out["source"] == "synthetic" and out["batch"] == 16
    assert out["max_abs_diff_action_nodes"] <= 1e-5
    assert out["nodes_mean_pruned"] < out["nodes_mean_full"]
    for k in ("speedup_vs_pyg", "kernel_speedup_vs_pyg", "infer_ms_p50"):
        assert out[k] > 0
