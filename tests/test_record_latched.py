"""The recorder subscribes latched topics transient local, so it gets them late."""

from __future__ import annotations

import signal
import time

import pytest
from test_record_bag import recorder, stop

pytestmark = pytest.mark.ros


def test_recorder_started_late_still_gets_latched_episode_info(tmp_path):
    """EpisodeInfo and the GT DSG published before the recorder starts are in the bag."""
    import rclpy
    from dsgnav_msgs.msg import EpisodeInfo
    from hydra_msgs.msg import DsgUpdate

    from dsgnav import topics as T
    from record_node.reader import read_messages

    rclpy.init()
    node = rclpy.create_node("latched_publisher")
    try:
        info_pub = node.create_publisher(EpisodeInfo, T.EPISODE_INFO.name, T.qos(T.LATCHED_QOS))
        gt_pub = node.create_publisher(DsgUpdate, T.GT_DSG.name, T.qos(T.LATCHED_QOS))
        info_pub.publish(EpisodeInfo(episode_id=41, scene_name="office-5", seed=9))
        info_pub.publish(EpisodeInfo(episode_id=42, scene_name="office-6", seed=10))
        gt_pub.publish(DsgUpdate(layer_contents=b"graph", full_update=True))
        out = tmp_path / "bag"
        with recorder(out, f"topics:=[{T.EPISODE_INFO.name}, {T.GT_DSG.name}]") as rec:
            deadline = time.monotonic() + 20
            while info_pub.get_subscription_count() == 0 and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            time.sleep(1.0)  # the historical samples follow the match
            stop(rec, signal.SIGINT)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    got = [(t, m) for t, _, m in read_messages(out)]
    infos = [m for t, m in got if t == "/" + T.EPISODE_INFO.name]
    assert [(m.episode_id, m.scene_name) for m in infos] == [(42, "office-6")]  # depth 1
    assert [bytes(m.layer_contents) for t, m in got if t == "/" + T.GT_DSG.name] == [b"graph"]
