"""Publisher process for the recorder tests (`python tests/record_peer.py EPISODES STEPS RATE`).

Publishes every topic of the default record profile (all dsgnav message types plus
Odometry, Image, Imu, MarkerArray) with the QoS of dsgnav.topics: per episode the latched
topics once (EpisodeInfo, ESDF slice, ground-truth DSG), each per-step topic once per
step, and the accumulated DSG and markers every THROTTLE steps. The content is random
but a pure function of (topic, episode, step) (`expected_messages`), and carries the step
index (`step` fields, header stamps), so a test can rebuild exactly what was sent.

It waits until every publisher has a subscriber, prints READY, publishes, prints
`DONE <count>` and then stays alive until terminated.
"""

from __future__ import annotations

import sys
import time
import zlib
from collections.abc import Iterator

import numpy as np

from dsgnav import topics as T

THROTTLE = 10
PROFILE = T.RECORD_PROFILES["default"]
PER_EPISODE = (T.EPISODE_INFO, T.ESDF_SLICE, T.GT_DSG)
THROTTLED = (T.ACCUMULATED_DSG, T.DSG_MARKERS)


def message_class(type_name: str):
    import importlib

    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def make_message(topic: T.Topic, episode: int, step: int):
    """The message `topic` carries at (episode, step): random fields, step index stamped."""
    from rosutil import fill_random

    seed = zlib.crc32(f"{topic.name}/{episode}/{step}".encode())
    msg = fill_random(message_class(topic.type)(), np.random.default_rng(seed), n=9)
    if hasattr(msg, "header"):
        msg.header.stamp.sec = episode * 100_000 + step
        msg.header.stamp.nanosec = 0
    if hasattr(msg, "step"):
        msg.step = step
    if hasattr(msg, "episode_id"):
        msg.episode_id = episode
    return msg


def schedule(episodes: int, steps: int) -> Iterator[tuple[int, int, list[T.Topic]]]:
    """(episode, step, topics published at that step) in publish order; step -1 = reset."""
    per_step = [t for t in PROFILE if t.qos == T.STEP_QOS]
    for e in range(1, episodes + 1):
        yield e, -1, list(PER_EPISODE)
        for s in range(steps):
            yield e, s, per_step + (list(THROTTLED) if s % THROTTLE == 0 else [])


def expected_messages(episodes: int, steps: int) -> dict[str, list]:
    """Per relative topic name, the messages in the order they are published."""
    out: dict[str, list] = {t.name: [] for t in PROFILE}
    for e, s, tops in schedule(episodes, steps):
        for t in tops:
            out[t.name].append(make_message(t, e, max(s, 0)))
    return out


def main() -> None:
    import rclpy

    episodes, steps, rate = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    plan = [
        [(t, make_message(t, e, max(s, 0))) for t in tops]
        for e, s, tops in schedule(episodes, steps)
    ]
    from dsgnav.dds import ensure_profile

    ensure_profile()  # as every process of the node graph should (see dsgnav.dds)
    rclpy.init()
    node = rclpy.create_node("record_peer")
    pubs = {
        t.name: node.create_publisher(message_class(t.type), t.name, T.qos(t.qos)) for t in PROFILE
    }
    deadline = time.monotonic() + 30
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > deadline:
            print("no subscriber", flush=True)
            sys.exit(1)
        time.sleep(0.05)
    time.sleep(0.2)  # let the reliable handshakes finish
    print("READY", flush=True)
    count = 0
    period = 1.0 / rate
    next_t = time.monotonic()
    for tops in plan:
        for t, msg in tops:
            pubs[t.name].publish(msg)
            count += 1
            if len(sys.argv) > 4 and count == int(sys.argv[4]):
                print(f"AT {count}", flush=True)  # a test may stop the recorder now
        next_t += period
        time.sleep(max(0.0, next_t - time.monotonic()))
    from rclpy.duration import Duration

    # stay until the subscribers acknowledged everything (lost samples are repaired late)
    acked = all([p.wait_for_all_acked(Duration(seconds=10)) for p in pubs.values()])
    print(f"DONE {count} {'acked' if acked else 'not-acked'}", flush=True)
    try:
        while True:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
    main()
