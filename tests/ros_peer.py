"""A second OS process for cross-process ROS tests (run as `python tests/ros_peer.py MODE`).

Modes:
  echo            subscribe to `peer_in/<Type>` for every dsgnav message type and publish
                  each message unchanged on `peer_out/<Type>`; serve `peer/reset_episode`
                  (ResetEpisode) answering with an EpisodeInfo built from the request.
  hydra PATH      publish the spark_dsg binary of the graph at PATH as a hydra_msgs
                  DsgUpdate on the Hydra topic, with Hydra's QoS, until killed.
It prints "READY" once its endpoints exist.
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from dsgnav import topics

ECHO_TYPES = ("GraphObservation", "DiscreteCommand", "EpisodeStatus", "EpisodeInfo", "EsdfSlice")


def echo_node() -> Node:
    import dsgnav_msgs.msg as m
    from dsgnav_msgs.srv import ResetEpisode

    node = Node("ros_peer_echo")
    q = topics.qos(topics.STEP_QOS)
    node._keep = []
    for name in ECHO_TYPES + ("DsgUpdate",):
        if name == "DsgUpdate":
            from hydra_msgs.msg import DsgUpdate as cls
        else:
            cls = getattr(m, name)
        pub = node.create_publisher(cls, f"peer_out/{name}", q)
        node._keep.append(node.create_subscription(cls, f"peer_in/{name}", pub.publish, q))

    def reset(req, resp):
        resp.success = bool(req.scene_name)
        resp.message = "" if req.scene_name else "empty scene name"
        resp.info.scene_name = req.scene_name
        resp.info.seed = req.seed
        resp.info.episode_id = 7
        resp.info.target_ids = [1, 2, 3]
        resp.info.target_positions = [float(i) for i in range(9)]
        return resp

    node._keep.append(node.create_service(ResetEpisode, "peer/reset_episode", reset))
    return node


def hydra_node(path: str) -> Node:
    import spark_dsg
    from hydra_msgs.msg import DsgUpdate

    node = Node("ros_peer_hydra")
    graph = spark_dsg.DynamicSceneGraph.load(path)
    msg = DsgUpdate()
    msg.header.frame_id = topics.MAP_FRAME
    msg.layer_contents = graph.to_binary(include_mesh=False)
    msg.full_update = True
    pub = node.create_publisher(DsgUpdate, topics.HYDRA_DSG.name, topics.qos(topics.HYDRA_QOS))

    def tick():
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)

    node._timer = node.create_timer(0.2, tick)
    return node


def main() -> None:
    rclpy.init()
    mode = sys.argv[1]
    node = echo_node() if mode == "echo" else hydra_node(sys.argv[2])
    print("READY", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
