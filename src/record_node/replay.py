"""dsgnav replay: publish a recorded bag on its topics with the original timing.

Like `ros2 bag play`: every message goes out as the CDR bytes that were recorded
(`publisher.publish(bytes)`, no re-serialisation), on the recorded (fully qualified) topic
name, `log_time` deltas divided by `rate`. QoS comes from `dsgnav.topics` for our topics
(latched ones transient local, so late subscribers still get them) and from the recorded
offered QoS for anything else. SIGINT / SIGTERM stop it cleanly.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Iterable
from pathlib import Path

from dsgnav import topics as T
from record_node.bag import BagError
from record_node.definitions import find_topic, spec_from_profiles
from record_node.reader import bag_topics, match_topics, read_raw


def replay_qos(name: str, recorded_qos: list | None) -> T.QosSpec:
    """QoS to publish a recorded topic with: topics.py first, then what was recorded."""
    t = find_topic(name)
    if t is not None:
        return t.qos
    return spec_from_profiles(recorded_qos) or T.STEP_QOS


def wait_for_subscribers(node, pubs: dict, timeout: float, stop: threading.Event) -> None:
    """Discovery: wait until every publisher has a subscriber and has matched every
    subscriber that discovery knows of on its topic (a node with several subscriptions, or
    several nodes, match one by one), at most `timeout` seconds (matching takes up to
    ~2.5 s on a busy machine), then a little more, because the subscriber's side of the
    match completes after the publisher's."""

    def matched(name: str, pub) -> bool:
        n = pub.get_subscription_count()
        return n > 0 and n >= node.count_subscribers(name)

    deadline = time.monotonic() + timeout
    while not all(matched(n, p) for n, p in pubs.items()) and not stop.is_set():
        if time.monotonic() >= deadline:
            return
        stop.wait(0.02)
    stop.wait(min(0.3, max(0.0, deadline - time.monotonic())))


def replay(
    path: str | Path,
    rate: float = 1.0,
    topics: Iterable[str] | None = None,
    loop: bool = False,
    delay: float = 3.0,
    stop: threading.Event | None = None,
    progress: bool = True,
) -> int:
    """Publish the bag; returns the number of messages published (stops early on `stop`)."""
    import importlib

    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from tqdm import tqdm

    if rate <= 0:
        raise BagError(f"--rate must be > 0, got {rate}")
    recorded = bag_topics(path)
    names = None if topics is None else list(topics)
    if names is not None:
        names = match_topics(path, names)
        recorded = [t for t in recorded if t.name in names]
    stop = stop or threading.Event()
    own_context = not rclpy.ok()
    if own_context:
        from dsgnav.dds import ensure_profile

        ensure_profile()
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("dsgnav_replay")
    pubs = {}
    for t in recorded:
        pkg, _, typ = t.type.split("/")
        cls = getattr(importlib.import_module(f"{pkg}.msg"), typ)
        pubs[t.name] = node.create_publisher(cls, t.name, T.qos(replay_qos(t.name, t.qos)))
    total = None if loop else sum(t.count for t in recorded)
    published = 0
    bar = tqdm(total=total, unit="msg", disable=not progress or not sys.stderr.isatty())
    try:
        wait_for_subscribers(node, pubs, delay, stop)
        while not stop.is_set():
            t0 = wall0 = None
            for m in read_raw(path, names):
                if t0 is None:
                    t0, wall0 = m.log_time, time.monotonic()
                wait = wall0 + (m.log_time - t0) / 1e9 / rate - time.monotonic()
                if wait > 0 and stop.wait(wait):
                    break
                pubs[m.topic].publish(m.data)
                published += 1
                bar.update()
            if not loop:
                break
        from rclpy.duration import Duration

        for p in pubs.values():  # reliable delivery of the tail before the publishers go
            p.wait_for_all_acked(Duration(seconds=2.0))
    finally:
        bar.close()
        node.destroy_node()
        if own_context:
            rclpy.try_shutdown()
    return published


def run_cli(path: str, rate: float, topics: list[str] | None, loop: bool, delay: float) -> int:
    """`dsgnav replay`: Ctrl-C and SIGTERM end it with status 0."""
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        n = replay(path, rate=rate, topics=topics, loop=loop, delay=delay, stop=stop)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    print(f"replayed {n} messages from {path}" + (" (stopped)" if stop.is_set() else ""))
    return 0
