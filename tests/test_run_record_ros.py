"""`dsgnav run --record` records every message; replaying the sim_node
topics of that bag into a fresh dsg_node + policy_node reproduces what was recorded."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

import pytest
from rosutil import assert_plain_equal, to_plain

from dsgnav import topics as T
from dsgnav_lab.node_graph import RunSpec, run_node_graph

pytestmark = pytest.mark.ros
DSGNAV = Path(sys.executable).with_name("dsgnav")
MAX_STEPS = 80
# every per-step topic of the default profile (one message per step, steps 0..T)
PER_STEP = (
    T.ODOM,
    T.IMU,
    T.RGB,
    T.DEPTH,
    T.SEMANTIC,
    T.ESDF_CROP,
    T.GRAPH_OBSERVATION,
    T.COMMAND,
    T.EPISODE_STATUS,
)
# what sim_node publishes, and what the fresh dsg_node + policy_node answer with
SIM_TOPICS = ("odom", "esdf/slice", "episode/info", "episode/status", "dsg/ground_truth")


def _spec(bag: Path | None = None) -> RunSpec:
    from policy_node.spec import resolve_policy

    policy = resolve_policy("explorer")
    return RunSpec(
        policy=policy,
        scene="office-5",
        generator=1,  # not the default: the launcher must pass it on to sim_node
        episodes=1,
        seed=4,
        record=bag,
        observation=policy.observation,  # as `dsgnav run` configures it
        extra_params={"sim_node": {"max_steps": MAX_STEPS}},
    )


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple[Path, list]:
    """One short explorer episode on office-5 recorded through the launcher."""
    bag = tmp_path_factory.mktemp("run") / "bag"
    records = run_node_graph(_spec(bag))
    return bag, records


def _decode_both(bag: Path) -> tuple[dict[str, list], dict[str, list]]:
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader

    by_rosbags: dict[str, list] = defaultdict(list)
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            by_rosbags[conn.topic].append(to_plain(reader.deserialize(raw, conn.msgtype)))
    by_mcap: dict[str, list] = defaultdict(list)
    for m in read_ros2_messages(str(next(bag.glob("*.mcap")))):
        by_mcap[m.channel.topic].append(to_plain(m.ros_msg))
    return by_rosbags, by_mcap


def _stamp_ns(plain: dict) -> int:
    s = plain["header"]["stamp"]
    return int(s["sec"]) * 1_000_000_000 + int(s["nanosec"])


def test_run_record_bag_holds_every_step_and_decodes_with_both_readers(recorded):
    """Both readers decode every message alike; each per-step topic has steps 0..T once."""
    bag, records = recorded
    by_rosbags, by_mcap = _decode_both(bag)
    assert by_rosbags.keys() == by_mcap.keys()
    for name in by_rosbags:
        assert len(by_rosbags[name]) == len(by_mcap[name]), name
        for i, (r, m) in enumerate(zip(by_rosbags[name], by_mcap[name], strict=True)):
            assert_plain_equal(r, m, f"{name}[{i}]")
    assert {"/" + t.name for t in T.RECORD_PROFILES["default"]} <= by_rosbags.keys()

    steps = len(records[0].actions)
    assert 0 < steps <= MAX_STEPS
    [info] = by_rosbags["/episode/info"]  # no start-up episode: exactly the one that ran
    assert (info["scene_name"], info["generator_version"]) == ("office-5", 1)
    statuses = by_rosbags["/episode/status"]
    assert [s["step"] for s in statuses] == list(range(steps + 1))
    assert statuses[-1]["done"] and not any(s["done"] for s in statuses[:-1])
    assert [s["action"] for s in statuses[1:]] == records[0].actions
    for name in ("/graph_observation", "/command"):
        got = by_rosbags[name]
        assert [m["step"] for m in got] == list(range(steps + 1)), name
        assert {m["episode_id"] for m in got} == {info["episode_id"]}, name
    assert [c["action"] for c in by_rosbags["/command"][:-1]] == records[0].actions
    stamps = [_stamp_ns(s) for s in statuses]
    for t in PER_STEP:  # sensors carry their step in the stamp (the lockstep clock)
        assert [_stamp_ns(m) for m in by_rosbags["/" + t.name]] == stamps, t.name
    assert len(by_rosbags["/dsg/ground_truth"]) == len(by_rosbags["/esdf/slice"]) == 1


def test_bag_info_lists_the_recorded_episode(recorded):
    """`dsgnav bag info --json` names the episode: scene, generator version, seed, steps,
    done."""
    bag, records = recorded
    out = subprocess.run(
        [str(DSGNAV), "bag", "info", str(bag), "--json"], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout.strip().splitlines()[-1])
    [ep] = info["episodes"]
    assert (ep["scene"], ep["generator"], ep["seed"], ep["steps"], ep["done"]) == (
        "office-5",
        1,
        records[0].seed,
        len(records[0].actions),
        True,
    )
    counts = {t["name"]: t["count"] for t in info["topics"]}
    assert all(counts["/" + t.name] == ep["steps"] + 1 for t in PER_STEP)


def test_replayed_sim_topics_reproduce_observations_and_commands(recorded, tmp_path):
    """Replaying the sim_node topics of the bag (`dsgnav replay BAG --topics ...`) into a
    fresh dsg_node + policy_node (separate processes): the graph observations and
    commands they publish equal the recorded ones, field for field.

    (Not byte for byte: Fast CDR leaves alignment padding uninitialised, so two
    serialisations of one message may differ in their padding bytes.)"""
    import rclpy
    from dsgnav_msgs.msg import DiscreteCommand, GraphObservation
    from rclpy.serialization import deserialize_message

    from dsgnav.dds import ensure_profile
    from dsgnav_lab.launch import Launch
    from record_node.reader import read_raw
    from record_node.replay import replay as replay_bag

    bag, _ = recorded
    want = {n: [m.data for m in read_raw(bag, [n])] for n in ("graph_observation", "command")}
    specs = [s for s in _spec().node_specs() if s.name in ("dsg_node", "policy_node")]
    launch = Launch(specs, tmp_path / "logs")
    ensure_profile()
    rclpy.init()
    node = rclpy.create_node("test_replay_reproduce")
    got: dict[str, list[bytes]] = {"graph_observation": [], "command": []}
    subs = [
        node.create_subscription(cls, name, got[name].append, T.qos(T.STEP_QOS), raw=True)
        for name, cls in (("graph_observation", GraphObservation), ("command", DiscreteCommand))
    ]
    replay, result, stop = None, [], threading.Event()
    sent = {n: list(read_raw(bag, [n])) for n in SIM_TOPICS}
    try:
        launch.start()
        deadline = time.monotonic() + 30
        expected = {
            "odom": 1,
            "esdf/slice": 1,
            "dsg/ground_truth": 1,
            "episode/info": 2,
            "episode/status": 2,
        }  # dsg_node's and policy_node's subscriptions
        while not (
            all(node.count_subscribers(t) >= k for t, k in expected.items())
            and all(s.get_publisher_count() >= 1 for s in subs)
        ):
            launch.check()
            assert time.monotonic() < deadline, "dsg_node / policy_node not ready"
            rclpy.spin_once(node, timeout_sec=0.05)
        # discovery between the two nodes (graph_observation) is not visible from here
        settle = time.monotonic() + 2.0
        while time.monotonic() < settle:
            rclpy.spin_once(node, timeout_sec=0.05)
        # `dsgnav replay`'s code, in this process: its publishers join a participant that
        # has already discovered both nodes, so no step is published before they match
        replay = threading.Thread(
            target=lambda: result.append(
                replay_bag(bag, topics=SIM_TOPICS, delay=20.0, stop=stop, progress=False)
            )
        )
        replay.start()
        deadline = time.monotonic() + 30
        while (len(got["command"]) < len(want["command"]) or replay.is_alive()) and (
            time.monotonic() < deadline
        ):
            launch.check()
            rclpy.spin_once(node, timeout_sec=0.05)
        for _ in range(10):  # anything still in flight
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        stop.set()
        if replay is not None:
            replay.join(10)
        node.destroy_node()
        launch.stop()
        rclpy.try_shutdown()
    assert result and result[0] == sum(len(v) for v in sent.values())  # every sim message
    assert len(want["command"]) > 10  # the recording has a real episode to reproduce
    for name, cls in (("graph_observation", GraphObservation), ("command", DiscreteCommand)):
        assert len(got[name]) == len(want[name]), (name, {k: len(v) for k, v in got.items()})
        for i, (g, w) in enumerate(zip(got[name], want[name], strict=True)):
            assert_plain_equal(
                to_plain(deserialize_message(g, cls)),
                to_plain(deserialize_message(w, cls)),
                f"{name}[{i}]",
            )


def test_bench_loop_counts_a_missing_message_as_dropped(recorded, tmp_path):
    """`dsgnav bench loop`'s bag count: the launcher's bag drops none; a copy without one
    camera image and one command drops exactly two, and the steady rate is measured."""
    from dsgnav_lab.bench.loop import count_bag
    from record_node.reader import bag_topics, read_raw
    from record_node.writer import BagWriter
    from sim_node.sim import SimConfig

    bag, records = recorded
    steps, dt = [len(r.actions) for r in records], SimConfig().step_dt_s
    full = count_bag(bag, steps, dt)
    assert full["dropped"] == 0, full["dropped_per_topic"]
    assert full["steady_steps"] > 0 and full["steady_s"] > 0
    copy = BagWriter(tmp_path / "copy")
    for t in bag_topics(bag):
        copy.add_topic(t.name, t.type, t.qos)
    skip = {("/camera/depth/image_raw", 7), ("/command", 3)}
    seen: dict[str, int] = {}
    for m in read_raw(bag):
        i = seen[m.topic] = seen.get(m.topic, -1) + 1
        if (m.topic, i) not in skip:
            copy.write(m.topic, m.data, m.log_time, m.publish_time)
    copy.close()
    cut = count_bag(tmp_path / "copy", steps, dt)
    assert cut["dropped_per_topic"] == {"camera/depth/image_raw": 1, "command": 1}
