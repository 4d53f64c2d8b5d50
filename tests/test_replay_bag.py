"""`dsgnav replay` publishes a bag's messages, byte for byte, in order, on time."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from record_peer import PROFILE, make_message, message_class, schedule

pytestmark = pytest.mark.ros

DSGNAV = Path(sys.executable).with_name("dsgnav")
STEPS, STEP_NS = 40, 25_000_000  # a 1 s bag at 40 steps/s


def write_bag(path: Path) -> dict[str, list[bytes]]:
    """A bag of one episode of every default-profile topic; per-topic CDR in order."""
    from rclpy.serialization import serialize_message

    from record_node.definitions import qos_profiles
    from record_node.writer import BagWriter

    w = BagWriter(path)
    for t in PROFILE:
        w.add_topic("/" + t.name, t.type, qos_profiles(t.qos))
    sent: dict[str, list[bytes]] = {"/" + t.name: [] for t in PROFILE}
    t0 = time.time_ns()
    for e, s, tops in schedule(1, STEPS):
        for i, t in enumerate(tops):
            data = serialize_message(make_message(t, e, max(s, 0)))
            w.write("/" + t.name, data, t0 + (s + 1) * STEP_NS + i * 1000)
            sent["/" + t.name].append(data)
    w.close()
    return sent


@pytest.fixture(scope="module")
def ros():
    import rclpy

    rclpy.init()
    node = rclpy.create_node("test_replay")
    yield node
    node.destroy_node()
    rclpy.shutdown()


def test_replay_delivers_identical_messages_in_order(ros, tmp_path):
    """A subscriber process gets every recorded message unchanged, per topic in order."""
    from rosutil import spin_until

    from dsgnav import topics as T

    bag = tmp_path / "bag"
    sent = write_bag(bag)
    got: dict[str, list[bytes]] = {k: [] for k in sent}
    times: list[float] = []

    def on(topic: str):
        def cb(data: bytes) -> None:
            got[topic].append(bytes(data))
            times.append(time.monotonic())

        return cb

    subs = [
        ros.create_subscription(
            message_class(t.type), t.name, on("/" + t.name), T.qos(t.qos), raw=True
        )
        for t in PROFILE
    ]
    proc = subprocess.Popen(
        [DSGNAV, "replay", str(bag), "--rate", "2", "--delay", "15"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        total = sum(len(v) for v in sent.values())
        assert spin_until(ros, lambda: sum(map(len, got.values())) >= total, timeout=30), {
            k: (len(got[k]), len(v)) for k, v in sent.items()
        }
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        for s in subs:
            ros.destroy_subscription(s)
    assert proc.returncode == 0, out
    assert f"replayed {total} messages" in out
    from rclpy.serialization import deserialize_message
    from rosutil import assert_same

    types = {"/" + t.name: message_class(t.type) for t in PROFILE}
    for topic, msgs in sent.items():
        assert len(got[topic]) == len(msgs), topic
        for i, (a, b) in enumerate(zip(msgs, got[topic], strict=True)):
            # the same CDR, up to the zero padding DDS adds to a 4-byte boundary
            assert b[: len(a)] == a and set(b[len(a) :]) <= {0} and len(b) - len(a) < 4, topic
            assert_same(
                deserialize_message(a, types[topic]),
                deserialize_message(b, types[topic]),
                f"{topic}[{i}]",
            )
    span = times[-1] - times[0]  # the bag spans STEPS * 25 ms = 1 s; at --rate 2, 0.5 s
    assert 0.35 < span < 1.2, span


def test_replay_loop_stops_cleanly_on_ctrl_c(ros, tmp_path):
    """--loop runs until SIGINT, then exits 0 having published more than one pass (a
    subscriber sees the second pass before the test stops it: no sleep that a loaded
    machine could outlast before the replay has even started)."""
    from rosutil import spin_until

    from dsgnav import topics as T

    bag = tmp_path / "bag"
    sent = write_bag(bag)
    odom = next(t for t in PROFILE if t.name == "odom")
    got: list[bytes] = []
    sub = ros.create_subscription(
        message_class(odom.type),
        odom.name,
        lambda d: got.append(bytes(d)),
        T.qos(odom.qos),
        raw=True,
    )
    proc = subprocess.Popen(
        [
            DSGNAV,
            "replay",
            str(bag),
            "--loop",
            "--rate",
            "4",
            "--topics",
            "odom",
            "command",
            "--delay",
            "0.1",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        second_pass = len(sent["/odom"]) + 1
        assert spin_until(ros, lambda: len(got) >= second_pass, timeout=60), len(got)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        ros.destroy_subscription(sub)
    assert proc.returncode == 0, out
    n = int(out.split("replayed ")[1].split()[0])
    assert "(stopped)" in out and n > len(sent["/odom"]) + len(sent["/command"])


def test_replay_rejects_a_missing_bag_and_unknown_topic(tmp_path):
    """Bad bag path or a topic the bag lacks: one error line, exit 2."""
    bag = tmp_path / "bag"
    write_bag(bag)
    for args in ([str(tmp_path / "nope")], [str(bag), "--topics", "not/recorded"]):
        r = subprocess.run([DSGNAV, "replay", *args], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2, r.stderr
        assert r.stderr.strip().startswith("dsgnav: error:") and "Traceback" not in r.stderr


def test_replay_publishes_in_the_domain_it_is_given(ros, tmp_path):
    """`replay --domain-id N`: every message of the replayed topic reaches a subscriber in
    domain N, none reaches one in the environment's domain (issue 15, item 1)."""
    import os

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from dsgnav import topics as T

    bag = tmp_path / "bag"
    sent = write_bag(bag)
    t = max(PROFILE, key=lambda p: len(sent["/" + p.name]))  # a per-step topic
    other = 110 + int(os.environ["ROS_DOMAIN_ID"])  # conftest: 10..99; runs take 101 down
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=other)
    node = rclpy.create_node("test_replay_domain", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    got_other: list[bytes] = []
    got_env: list[bytes] = []
    cls, qos = message_class(t.type), T.qos(t.qos)
    node.create_subscription(cls, t.name, lambda d: got_other.append(bytes(d)), qos, raw=True)
    sub_env = ros.create_subscription(
        cls, t.name, lambda d: got_env.append(bytes(d)), qos, raw=True
    )
    proc = subprocess.Popen(
        [DSGNAV, "replay", str(bag), "--topics", "/" + t.name, "--delay", "15",
         "--domain-id", str(other)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        want = len(sent["/" + t.name])
        deadline = time.monotonic() + 30
        while len(got_other) < want and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            rclpy.spin_once(ros, timeout_sec=0)
        out, _ = proc.communicate(timeout=30)
        for _ in range(20):  # anything that did reach the environment's domain, now
            rclpy.spin_once(ros, timeout_sec=0.05)
    finally:
        if proc.poll() is None:
            proc.kill()
        ros.destroy_subscription(sub_env)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    assert proc.returncode == 0, out
    assert len(got_other) == want, (len(got_other), want)
    for a, b in zip(sent["/" + t.name], got_other, strict=True):
        assert b[: len(a)] == a and set(b[len(a) :]) <= {0}
    assert got_env == []
