"""`dsgnav bench loop`: the relay ceiling, the ratio and each role's ms per step."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from dsgnav.steptime import ENV, PROFILE_ENV, StepTimes, read_breakdown


def _spin(ns: int) -> None:
    end = time.thread_time_ns() + ns
    while time.thread_time_ns() < end:
        pass


def test_step_times_add_up_to_the_wall_time(tmp_path):
    """Phases, `other` and `wait` per step sum to the wall time per step; what comes before
    the first step and after the last stays out."""
    t = StepTimes(str(tmp_path))
    with t.phase("before"):  # start-up: not counted
        _spin(2_000_000)
    t.step()
    for _ in range(3):
        with t.phase("work"):
            _spin(1_000_000)
        _spin(300_000)  # other
        time.sleep(0.002)  # wait
        t.step()
    with t.phase("after"):  # the idle tail: not counted
        _spin(1_000_000)
    t.dump("role")
    b = read_breakdown(tmp_path)["role"]
    assert set(b) == {"work", "other", "wait", "total", "process_cpu"}
    assert b["work"] == pytest.approx(1.0, abs=0.3)
    assert b["wait"] >= 1.5
    parts = b["work"] + b["other"] + b["wait"]
    assert parts == pytest.approx(b["total"], abs=0.01)


_NODE = """
from dsgnav import steptime
steptime.step()
with steptime.phase("work"):
    sum(range(10_000))
steptime.step()
steptime.dump("role")
"""
"""What a node process does with the module-level timer: two steps, one phase, dump."""


def _node_process(cwd: Path, times: str | None, profile: str | None = None) -> None:
    """Run `_NODE` in a fresh process from `cwd`, with the bench's environment variables
    set as given (None: unset), as `dsgnav bench loop` launches the nodes."""
    env = {k: v for k, v in os.environ.items() if k not in (ENV, PROFILE_ENV)}
    env.update({k: v for k, v in ((ENV, times), (PROFILE_ENV, profile)) if v is not None})
    cwd.mkdir()
    subprocess.run([sys.executable, "-c", _NODE], cwd=cwd, env=env, check=True, timeout=60)


def test_step_times_follow_the_environment_of_a_node_process(tmp_path):
    """With DSGNAV_STEP_TIMES (and DSGNAV_PROFILE) naming folders, a process writes
    ROLE.json (and ROLE.prof) there; unset or empty, it writes nothing anywhere."""
    times, prof = tmp_path / "times", tmp_path / "prof"
    _node_process(tmp_path / "on", str(times), str(prof))
    assert sorted(p.name for p in times.iterdir()) == ["role.json"]
    assert json.loads((times / "role.json").read_text())["steps"] == 1
    assert {"work", "other", "wait", "total", "process_cpu"} == set(read_breakdown(times)["role"])
    assert sorted(p.name for p in prof.iterdir()) == ["role.prof"]
    for name, value in (("unset", None), ("empty", "")):
        _node_process(tmp_path / name, value, str(prof / name))
        assert not list((tmp_path / name).iterdir()), name  # not even in the working dir
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "on", "prof", "times", "unset"]
    assert sorted(p.name for p in prof.iterdir()) == ["role.prof"]  # profile needs times too


def test_relay_keeps_each_topics_message_nearest_its_mean_size(tmp_path):
    from dsgnav_lab.bench.relay import message_file, pick_messages

    raw = [SimpleNamespace(topic="/odom", data=bytes(n)) for n in (10, 20, 31)]
    raw.append(SimpleNamespace(topic="/camera/color/image_raw", data=b"xy"))
    sizes = pick_messages(raw, tmp_path)
    assert sizes == {"odom": 20, "camera/color/image_raw": 2}
    assert message_file(tmp_path, "camera/color/image_raw").read_bytes() == b"xy"


@pytest.mark.ros
@pytest.mark.slow
def test_bench_loop_reports_the_ceiling_and_the_breakdown(tmp_path):
    """A short `dsgnav bench loop`: the loop and the relay both complete with nothing
    dropped, ratio_to_ceiling is loop / ceiling, and every role has its ms per step."""
    from dsgnav_lab.bench.loop import run_bench_loop

    r = run_bench_loop(episodes=1, steps=40, logs=str(tmp_path / "logs"))
    json.dumps(r)  # one JSON line
    assert r["dropped"] == 0 and r["ceiling_dropped"] == 0, r
    assert r["steps_per_s"] > 0 and r["ceiling_steps_per_s"] > 0
    assert r["ratio_to_ceiling"] == round(r["steps_per_s"] / r["ceiling_steps_per_s"], 3)
    roles = {"sim_node", "dsg_node", "policy_node", "recorder", "launcher"}
    for key in ("breakdown_ms_per_step", "ceiling_breakdown_ms_per_step"):
        assert set(r[key]) == roles, (key, r[key])
        for role, parts in r[key].items():
            named = sum(v for k, v in parts.items() if k not in ("total", "process_cpu"))
            assert named == pytest.approx(parts["total"], rel=0.02, abs=0.01), (key, role)
    loop = r["breakdown_ms_per_step"]
    assert {"sim", "render", "convert", "publish"} <= set(loop["sim_node"])
    assert {"observe", "convert", "publish"} <= set(loop["dsg_node"])
    assert {"convert", "policy", "publish"} <= set(loop["policy_node"])
    assert "observe" not in r["ceiling_breakdown_ms_per_step"]["dsg_node"]
    sizes = r["ceiling_message_bytes"]
    assert sizes["camera/color/image_raw"] == 120 * 160 * 3 + 56  # rgb8 + header fields
    assert Path(tmp_path / "logs" / "relay" / "sim_node.log").is_file()
