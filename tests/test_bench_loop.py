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

from dsgnav.steptime import ENV, PROFILE_ENV, StepTimes, read_breakdown, read_traffic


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


def test_traffic_counts_calls_and_the_bytes_of_raw_messages(tmp_path):
    """Counted publishers and callbacks count every call, and the bytes of CDR bytes only
    (a message object is a call); disabled, both wrappers give back what they got."""
    off = StepTimes(None)
    pub, cb = SimpleNamespace(topic_name="/odom", publish=lambda m: None), lambda m: None
    assert off.counted_publisher(pub) is pub and off.counted_callback("odom", cb) is cb
    t = StepTimes(str(tmp_path))
    sent, got = [], []
    counted = t.counted_publisher(SimpleNamespace(topic_name="/odom", publish=sent.append))
    assert counted.topic_name == "/odom"  # the rest is the publisher's
    counted.publish(b"abc")
    counted.publish(SimpleNamespace(header=None))
    take = t.counted_callback("/episode/status", got.append)
    take(b"12345")
    assert len(sent) == 2 and got == [b"12345"]
    t.step()
    t.step()
    t.dump("role")
    assert read_traffic(tmp_path) == {
        "role": {
            "publish": {"odom": {"calls": 2, "raw": 1, "bytes": 3}},
            "take": {"episode/status": {"calls": 1, "raw": 1, "bytes": 5}},
        }
    }


def test_relay_keeps_every_message_and_a_fallback_not_above_the_mean_size(tmp_path):
    """Per topic every recorded message in order (what the relay sends) and, for one the
    bag lacks, the message nearest the mean size from below (never more bytes than the
    loop's); the plan holds the episodes' lengths."""
    from dsgnav_lab.bench.relay import PLAN, message_file, pick_messages, read_messages

    sizes_in = (10, 22, 30)
    raw = [SimpleNamespace(topic="/odom", data=bytes([n]) * n) for n in sizes_in]
    raw.append(SimpleNamespace(topic="/camera/color/image_raw", data=b"xy"))
    sizes = pick_messages(raw, tmp_path, [400, 37])
    assert sizes == {"odom": 10, "camera/color/image_raw": 2}  # mean 20.7: 22 is above
    assert message_file(tmp_path, "camera/color/image_raw").read_bytes() == b"xy"
    every = read_messages(message_file(tmp_path, "odom", ".all"))
    assert every == [bytes([n]) * n for n in sizes_in]
    assert json.loads((tmp_path / PLAN).read_text()) == {"episode_steps": [400, 37]}


def test_relay_writes_the_nodes_bytes_with_its_stamp_and_ids():
    """The relay's bytes of a step are the nodes' writers' bytes for that stamp (and, for
    the observation, that episode and step): a header's stamp and the ids patched in."""
    import numpy as np

    from dsg_node.observation import GraphObservation
    from dsg_node.ros_convert import graph_observation, observation_cdr
    from dsgnav_lab.bench.relay import _Stamped
    from sim_node.ros_convert import image_cdr

    image = np.arange(12 * 16 * 3, dtype=np.uint8).reshape(12, 16, 3)
    a, b = 1_000_000_000, 123 * 500_000_000
    assert _Stamped(image_cdr("rgb", image, a)).build(b) == image_cdr("rgb", image, b)
    n = 9
    obs = GraphObservation(
        features=np.ones((n, 10), np.float32),
        edge_index=np.array([[0, 1], [1, 0]], np.int64),
        edge_weight=np.array([0.5, 0.5], np.float32),
        num_action_nodes=8,
        node_layer=np.zeros(n, np.uint8),
        node_ids=np.arange(n, dtype=np.uint64),
        step=3,
        pruned=True,
        full_num_nodes=20,
        full_num_edges=40,
    )
    stamped = _Stamped(observation_cdr(obs, 2, a, 3), ids=True).build(b, 5, 17)
    obs.step = 17
    assert stamped == observation_cdr(obs, 5, b, 3)
    stamp, episode, back = graph_observation(stamped)
    assert (stamp, episode, back.step) == (b, 5, 17)


@pytest.fixture(scope="module")
def short_bench(tmp_path_factory):
    """One short `dsgnav bench loop` (2 episodes, so the per-episode messages repeat),
    shared by the tests below."""
    from dsgnav_lab.bench.loop import run_bench_loop

    logs = tmp_path_factory.mktemp("bench_loop") / "logs"
    return run_bench_loop(episodes=2, steps=20, logs=str(logs)), logs


# published by dsg_node's 1 s timer: the relay publishes them where the loop's recorder saw
# them, so it may publish fewer (one the loop published after its recorder stopped)
TIMED = ("dsg/accumulated", "dsg/markers")


@pytest.mark.ros
def test_relay_does_the_loops_transport_and_no_more(short_bench):
    """Per role, kind and topic, the relay publishes and takes as often as the loop's
    nodes, in the same mode (CDR bytes or messages), the same bytes (the recorder's takes
    from the bags; the timer's topics: at most the loop's); the
    loop's counts hold every lockstep topic (so a node that stops counting, or a node
    whose transport changes without the relay's, fails here)."""
    r, _ = short_bench
    assert r["dropped"] == 0 and r["ceiling_dropped"] == 0, r
    assert r["ceiling_steps"] == r["steps"] == 40
    loop, relay = r["transport_per_step"], r["ceiling_transport_per_step"]
    assert set(loop) == set(relay) == {"sim_node", "dsg_node", "policy_node", "recorder"}
    step_topics = {
        ("sim_node", "publish"): {"odom", "imu", "episode/status", "esdf/crop"},
        ("sim_node", "take"): {"command"},
        ("dsg_node", "publish"): {"graph_observation"},
        ("dsg_node", "take"): {"odom", "episode/status"},
        ("policy_node", "publish"): {"command"},
        ("policy_node", "take"): {"graph_observation", "episode/status"},
    }
    once = {"sim_node": {"esdf/slice", "dsg/ground_truth", "episode/info"}}
    for (role, kind), names in step_topics.items():
        for name in names:  # raw every step, and once more per episode (its step 0)
            assert loop[role][kind][name]["raw"] == pytest.approx(42 / 40, abs=1e-3), (
                role,
                kind,
                name,
            )
    for name in once["sim_node"]:  # a message, not bytes
        assert loop["sim_node"]["publish"][name]["raw"] == 0
    for role in loop:
        for kind in ("publish", "take"):
            mine, theirs = relay[role].get(kind, {}), loop[role].get(kind, {})
            assert set(mine) - set(TIMED) == set(theirs) - set(TIMED), (role, kind)
            for name, c in mine.items():
                base = theirs[name]
                if name in TIMED:
                    assert c["calls"] <= base["calls"], (role, kind, name)
                    assert c["bytes"] <= base["bytes"], (role, kind, name)
                else:  # nothing dropped: the relay sends every message the loop recorded
                    assert c == base, (role, kind, name)
    assert r["ceiling_transport_excess"] == []


@pytest.mark.ros
@pytest.mark.slow
def test_bench_loop_reports_the_ceiling_and_the_breakdown(short_bench):
    """A short `dsgnav bench loop`: the loop and the relay both complete with nothing
    dropped, ratio_to_ceiling is loop / ceiling, every role has its ms per step, and the
    critical path is the three nodes' work."""
    r, logs = short_bench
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
    work = {
        "sim_node": ("sim", "render", "convert"),
        "dsg_node": ("observe", "convert"),
        "policy_node": ("convert", "policy"),
    }
    by_role = r["critical_path_ms_by_role"]
    for role, phases in work.items():
        assert by_role[role] == pytest.approx(sum(loop[role][p] for p in phases), abs=1e-3)
    assert r["critical_path_ms_per_step"] == pytest.approx(sum(by_role.values()), abs=1e-3)
    assert r["critical_path_steps_per_s"] == round(1000 / r["critical_path_ms_per_step"], 1)
    lower = min(r["ceiling_steps_per_s"], r["critical_path_steps_per_s"])
    assert r["bound"] == ("transport" if lower == r["ceiling_steps_per_s"] else "work")
    for key, cpu in (("breakdown", "cpu"), ("ceiling_breakdown", "ceiling_cpu")):
        summed = sum(parts["process_cpu"] for parts in r[f"{key}_ms_per_step"].values())
        assert r[f"{cpu}_ms_per_step"] == pytest.approx(summed, abs=1e-3)
    sizes = r["ceiling_message_bytes"]
    assert sizes["camera/color/image_raw"] == 120 * 160 * 3 + 56  # rgb8 + header fields
    assert Path(logs / "relay" / "sim_node.log").is_file()
