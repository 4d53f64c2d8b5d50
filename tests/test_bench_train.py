"""`dsgnav bench train`: the report's fields, from a real (one-update) training per method."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dsgnav_lab.cli import main

REPO = Path(__file__).resolve().parents[1]


def test_bench_train_reports_each_method_once(capsys, monkeypatch) -> None:
    """The GCN's committed config (an image baseline's costs a minute of CPU per update:
    `test_a_tree_is_benched_with_its_own_code`, slow, runs ESDF)."""
    monkeypatch.chdir(REPO)
    assert main(["bench", "train", "--methods", "gcn", "--updates", "1", "--json"]) == 0
    r = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert list(r["methods"]) == ["gcn"]
    m = r["methods"]["gcn"]
    assert m["config"] == "configs/dsgnav_gcn.yaml" and m["batch_size"] == 4096
    assert m["timed_updates"] == 1 and 100_000 < m["parameters"] < 2_000_000
    # choosing actions is part of a vector step of the rollout, never more than it
    assert 0 < m["policy_ms_per_vector_step"] < 1e3 * m["num_envs"] / m["rollout_steps_per_s"]
    # end-to-end = one batch over rollout + update time
    rollout_s = m["batch_size"] / m["rollout_steps_per_s"]
    expect = m["batch_size"] / (rollout_s + m["update_s_per_batch"])
    assert m["train_steps_per_s"] == pytest.approx(expect, rel=0.01)
    assert m["train_steps_per_s"] < m["rollout_steps_per_s"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--methods", "lidar"], "--methods: lidar"),
        (["--updates", "0"], "argument --updates: must be in [1, "),
    ],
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


def test_side_by_side_takes_turns_and_reports_the_ratios(capsys, monkeypatch, tmp_path) -> None:
    """`--baseline-tree`: the trees bench in turns (this, baseline, this, baseline), and
    each speed-up is the ratio of the two trees' medians (the runs faked: what is tested
    is the bookkeeping; `test_a_tree_is_benched_with_its_own_code` runs real ones)."""
    from dsgnav_lab.bench import train as bench_train

    monkeypatch.chdir(REPO)
    order, speeds = [], {"this": [2000.0, 2400.0], "baseline": [1000.0, 1000.0]}
    configs = []

    def fake(tree: Path, config: str, updates: int, ray: bool = False) -> dict:
        name = "this" if Path(tree).resolve() == REPO else "baseline"
        order.append(name)
        configs.append(config)
        k = sum(1 for o in order if o == name) - 1
        ray_part = {}
        if ray:  # each tree's own Ray section
            ray_part = {
                "ray": {
                    "scaling_2_vs_1": 1.5 if name == "this" else 1.0,
                    "rollout_ratios": {"ray_1_vs_inprocess": 0.9 if name == "this" else 0.8},
                }
            }
        return {
            **ray_part,
            "rollout_steps_per_s": speeds[name][k],
            "update_s_per_batch": 1.0 if name == "this" else 2.0,
            "train_steps_per_s": 500.0 if name == "this" else 250.0,
            "policy_ms_per_vector_step_recorded": 0.5 if name == "this" else 2.0,
        }

    monkeypatch.setattr(bench_train, "bench_in_tree", fake)
    base = tmp_path / "old"
    (base / "src" / "dsgnav_lab").mkdir(parents=True)
    (base / "configs").mkdir()
    (base / "configs" / "dsgnav_gcn.yaml").write_text("{}\n")
    argv = ["bench", "train", "--methods", "gcn", "--baseline-tree", str(base), "--json"]
    assert main(argv) == 0
    r = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert order == ["this", "baseline", "this", "baseline"]
    g = r["methods"]["gcn"]
    assert (
        g["this"]["rollout_steps_per_s"] == 2200.0 and g["baseline"]["rollout_steps_per_s"] == 1000
    )
    assert g["speedup"] == {"rollout": 2.2, "learner": 2.0, "train": 2.0, "policy": 4.0}
    assert r["trees"]["baseline"]["path"] == str(base.resolve())
    # both trees train this checkout's config file (the same task), --gcn-config included
    assert configs == [str(REPO / "configs" / "dsgnav_gcn.yaml")] * 4
    configs.clear()
    order.clear()
    assert main([*argv, "--gcn-config", "configs/dsgnav_gcn_r1.yaml", "--rounds", "1"]) == 0
    assert configs == [str(REPO / "configs" / "dsgnav_gcn_r1.yaml")] * 2
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["configs"] == {
        "gcn": configs[0]
    }
    # --ray: both trees' Ray scaling from the same minutes, beside their training numbers
    order.clear()
    assert main([*argv, "--ray", "--rounds", "1"]) == 0
    g = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["methods"]["gcn"]
    assert (g["this"]["ray_scaling_2_vs_1"], g["baseline"]["ray_scaling_2_vs_1"]) == (1.5, 1.0)
    assert (g["this"]["ray_1_vs_inprocess"], g["baseline"]["ray_1_vs_inprocess"]) == (0.9, 0.8)


def test_a_baseline_tree_that_is_no_checkout_is_one_line(capsys, monkeypatch, tmp_path) -> None:
    monkeypatch.chdir(REPO)
    assert main(["bench", "train", "--methods", "gcn", "--baseline-tree", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "is not a dsgnav checkout" in err and "git worktree add" in err
    assert len(err.splitlines()) == 1


@pytest.mark.slow
def test_a_tree_is_benched_with_its_own_code(tmp_path) -> None:
    """`bench_in_tree` runs a tree's own modules: this checkout against itself gives the
    same fields, and a tree whose bench fails is an error naming it."""
    from dsgnav_lab.bench.train import bench_in_tree

    r = bench_in_tree(REPO, "configs/baselines/esdf.yaml", 1)
    assert r["config"] == "configs/baselines/esdf.yaml" and r["timed_updates"] == 1
    broken = tmp_path / "tree"
    (broken / "src" / "dsgnav_lab").mkdir(parents=True)
    (broken / "src" / "dsgnav_lab" / "__init__.py").write_text("raise ImportError('old')\n")
    with pytest.raises(RuntimeError, match="failed"):
        bench_in_tree(broken, "configs/baselines/esdf.yaml", 1)
