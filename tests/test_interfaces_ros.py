"""Our interfaces cross real OS processes over Fast DDS and arrive intact."""

from __future__ import annotations

import numpy as np
import pytest
from rosutil import assert_same, fill_random, peer, spin_until

pytestmark = pytest.mark.ros

MESSAGE_TYPES = (
    "GraphObservation",
    "DiscreteCommand",
    "EpisodeStatus",
    "EpisodeInfo",
    "EsdfSlice",
    "DsgUpdate",
)


@pytest.fixture(scope="module")
def ros():
    import rclpy

    rclpy.init()
    node = rclpy.create_node("test_interfaces")
    yield node
    node.destroy_node()
    rclpy.shutdown()


def _cls(name: str):
    if name == "DsgUpdate":
        from hydra_msgs.msg import DsgUpdate

        return DsgUpdate
    import dsgnav_msgs.msg

    return getattr(dsgnav_msgs.msg, name)


def test_every_message_round_trips_between_processes(ros):
    """Every custom message goes to another process and back, field for field, arrays included."""
    from dsgnav import topics

    q = topics.qos(topics.STEP_QOS)
    rng = np.random.default_rng(0)
    sent = {n: fill_random(_cls(n)(), rng) for n in MESSAGE_TYPES}
    got: dict[str, object] = {}
    pubs = {n: ros.create_publisher(_cls(n), f"peer_in/{n}", q) for n in MESSAGE_TYPES}
    subs = [
        ros.create_subscription(_cls(n), f"peer_out/{n}", lambda m, n=n: got.setdefault(n, m), q)
        for n in MESSAGE_TYPES
    ]
    with peer("echo"):

        def tick():
            for n, p in pubs.items():
                if n not in got:
                    p.publish(sent[n])

        assert spin_until(ros, lambda: len(got) == len(MESSAGE_TYPES), timeout=30, tick=tick), (
            f"no echo for {set(MESSAGE_TYPES) - set(got)}"
        )
    for n in MESSAGE_TYPES:
        assert_same(sent[n], got[n], n)
    # the constants are part of the interface
    from dsgnav_msgs.msg import DiscreteCommand

    assert (DiscreteCommand.FORWARD, DiscreteCommand.TURN_LEFT, DiscreteCommand.TURN_RIGHT) == (
        0,
        1,
        2,
    )
    for s in subs:
        ros.destroy_subscription(s)


def test_reset_service_between_processes(ros):
    """The ResetEpisode service answers from another process with the request's scene and seed."""
    from dsgnav_msgs.srv import ResetEpisode

    client = ros.create_client(ResetEpisode, "peer/reset_episode")
    with peer("echo"):
        assert spin_until(ros, client.service_is_ready, timeout=20)
        fut = client.call_async(ResetEpisode.Request(scene_name="office-5", seed=-12345))
        assert spin_until(ros, fut.done, timeout=20)
        resp = fut.result()
        assert resp.success and resp.message == ""
        assert resp.info.scene_name == "office-5" and resp.info.seed == -12345
        np.testing.assert_array_equal(resp.info.target_ids, [1, 2, 3])
        np.testing.assert_array_equal(resp.info.target_positions, np.arange(9, dtype=np.float32))
        fut = client.call_async(ResetEpisode.Request(scene_name="", seed=1))
        assert spin_until(ros, fut.done, timeout=20)
        assert not fut.result().success and fut.result().message
    ros.destroy_client(client)


def test_hydra_dsg_update_between_processes(ros, hydra_apartment):
    """A DsgUpdate of the real apartment graph crosses processes: 296 nodes, 742 edges."""
    import spark_dsg
    from hydra_msgs.msg import DsgUpdate

    from dsgnav import topics

    got = []
    sub = ros.create_subscription(
        DsgUpdate, topics.HYDRA_DSG.name, got.append, topics.qos(topics.HYDRA_QOS)
    )
    with peer("hydra", str(hydra_apartment)):
        assert spin_until(ros, lambda: bool(got), timeout=30)
    msg = got[0]
    assert msg.full_update and msg.header.frame_id == topics.MAP_FRAME
    graph = spark_dsg.DynamicSceneGraph.from_binary(bytes(msg.layer_contents))
    assert graph.num_nodes() == 296
    assert graph.num_edges() == 742
    ros.destroy_subscription(sub)
