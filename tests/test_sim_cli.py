"""`dsgnav scene ...` and `dsgnav bench sim` through the real argument parser."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
import spark_dsg as sd

from dsgnav_lab.cli import build_parser
from dsgnav_lab.cli.errors import CliError
from sim_node.layout import GENERATOR_VERSION


def _run(argv):
    args = build_parser().parse_args(argv)
    return args.func(args)


def test_scene_export_writes_dsg_grids_and_metadata(tmp_path):
    """export writes the DSG .json, occupancy/esdf .npy and their resolution and origin."""
    assert _run(["scene", "export", "office-2", "--out", str(tmp_path)]) == 0
    meta = json.loads((tmp_path / "metadata.json").read_text())
    esdf = np.load(tmp_path / "esdf.npy")
    occ = np.load(tmp_path / "occupancy.npy")
    assert meta["resolution"] == 0.1 and len(meta["origin"]) == 2
    assert meta["generator"] == GENERATOR_VERSION
    assert esdf.dtype == np.float32 and occ.dtype == bool and list(esdf.shape) == meta["shape"]
    G = sd.DynamicSceneGraph.load(str(tmp_path / meta["dsg"]))
    assert G.get_layer(4).num_nodes() > 10


def test_scene_plot_and_list(tmp_path, capsys):
    """plot writes a PNG; list prints the seven offices with their areas and free
    target-room floor (the cells targets are drawn from), under a generator version."""
    from sim_node.sim import OfficeSim, SimConfig

    out = tmp_path / "o1.png"
    assert _run(["scene", "plot", "office-1", "--out", str(out), "--generator", "1"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert _run(["scene", "list", "--json"]) == 0
    rows = [json.loads(x) for x in capsys.readouterr().out.splitlines() if x.startswith("{")]
    assert [r["name"] for r in rows] == [f"office-{k}" for k in range(1, 8)]
    assert {r["generator"] for r in rows} == {GENERATOR_VERSION}
    sim = OfficeSim(SimConfig(sensors=()))
    sim.reset("office-1", 0)
    want = len(sim._scene.target_cells) * 0.01  # the floor the simulator draws targets from
    assert rows[0]["target_floor_m2"] == pytest.approx(want, abs=0.05)
    assert rows[0]["target_floor_share"] == pytest.approx(want / rows[0]["floor_area_m2"], 1e-3)
    assert all(0 < r["target_floor_share"] < 1 for r in rows)
    assert _run(["scene", "list"]) == 0  # the scenes are cached by now
    text = capsys.readouterr().out.splitlines()
    assert text[0].startswith(f"office generator version {GENERATOR_VERSION}")
    assert text[1].startswith("office-1") and f"{want:6.1f} m2" in text[1]


def test_bad_scene_name_is_a_cli_error(tmp_path):
    """A bad scene name or output name is one clear CliError, not a traceback."""
    with pytest.raises(CliError, match="unknown scene"):
        _run(["scene", "plot", "office-9", "--out", str(tmp_path / "x.png")])
    with pytest.raises(CliError, match="png"):
        _run(["scene", "plot", "office-1", "--out", str(tmp_path / "x.jpg")])
    with pytest.raises(CliError, match="--generator: generator version 9 is unknown"):
        _run(["scene", "export", "office-1", "--out", str(tmp_path), "--generator", "9"])
    with pytest.raises(CliError, match="--generator"):
        _run(["scene", "list", "--generator", "0"])


def _bench_sim(capsys, steps: int, render_steps: int, repeats: int) -> dict:
    """`dsgnav bench sim --json` in office-1 through the parser: its last line, parsed."""
    argv = ["bench", "sim", "--json", "--scene", "office-1", "--steps", str(steps)]
    argv += ["--render-steps", str(render_steps), "--repeats", str(repeats)]
    assert _run(argv) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_bench_sim_prints_json_last(capsys):
    """bench sim prints one JSON line last: what was asked, finite rates, and the derived
    fields (us per step, the goals' verdict) consistent with them."""
    r = _bench_sim(capsys, 500, 50, 1)
    assert (r["scene"], r["steps"], r["render_steps"], r["repeats"]) == ("office-1", 500, 50, 1)
    for rate, us in (("steps_per_s", "us_per_step"), ("steps_per_s_render", "us_per_step_render")):
        assert math.isfinite(r[rate]) and r[rate] > 0, r
        assert r[us] == pytest.approx(1e6 / r[rate], rel=1e-3), r
    goals = (r["goal_steps_per_s"], r["goal_steps_per_s_render"])
    want = r["steps_per_s"] >= goals[0] and r["steps_per_s_render"] >= goals[1]
    assert r["meets_goals"] is want


def test_bench_sim_rates_are_the_steps_over_their_time(capsys, monkeypatch):
    """Under a clock that moves only when the simulator steps (40 us) or renders (960 us),
    the bench reports exactly 25,000 and 1,000 steps/s, times the steps it was asked for,
    and renders in (only) the rendered run: a bench that skips the rendering, miscounts
    steps or times the wrong span reports other numbers, whatever the machine's load."""
    from dsgnav_lab.bench import sim as bench_sim
    from sim_node.sim import OfficeSim

    clock = {"us": 0, "steps": 0, "renders": 0}
    reads: list[tuple[int, int]] = []  # (steps, renders) so far at each clock read

    def costing(method, count: str, us: int):
        def timed(self, *args, **kwargs):
            clock["us"] += us
            clock[count] += 1
            return method(self, *args, **kwargs)

        return timed

    def perf_counter() -> float:
        reads.append((clock["steps"], clock["renders"]))
        return clock["us"] / 1e6

    monkeypatch.setattr(OfficeSim, "step", costing(OfficeSim.step, "steps", 40))
    monkeypatch.setattr(OfficeSim, "render", costing(OfficeSim.render, "renders", 960))
    monkeypatch.setattr(bench_sim, "time", SimpleNamespace(perf_counter=perf_counter))
    r = _bench_sim(capsys, 300, 40, 2)
    assert (r["steps_per_s"], r["us_per_step"]) == (25_000.0, 40.0)
    assert (r["steps_per_s_render"], r["us_per_step_render"]) == (1_000.0, 1_000.0)
    assert r["scene_load_s"] == 0.0 and r["meets_goals"] is False
    # the timed spans, between consecutive clock reads: per repeat 300 plain, 40 rendered
    spans = [(b[0] - a[0], b[1] - a[1]) for a, b in zip(reads[::2], reads[1::2], strict=True)]
    assert spans[-4:] == [(300, 0), (40, 40)] * 2, spans
