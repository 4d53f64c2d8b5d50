"""Every topic name, QoS profile and frame id of the dsgnav node graph, in one place.

Nodes, the recorder, the launcher and the tests import these names; nothing else spells
a topic. Names are relative (ROS convention), so a launcher can put a whole robot in a
namespace; the Hydra topic is absolute because Hydra publishes it that way.

QoS profiles are described as plain data (`QosSpec`) so that this module imports without
rclpy; `qos(spec)` builds the rclpy profile.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

# ---- frames ---------------------------------------------------------------------------
MAP_FRAME = "map"  # scene / world frame: x east, y north, z up, metres
ODOM_FRAME = "odom"  # equal to map in simulation; a fixed offset on a real robot
BASE_FRAME = "base_link"  # robot body: x forward, y left, z up (REP 103)
CAMERA_FRAME = "camera_link"  # optical frame of the simulated camera (REP 103 optical: z fwd)


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile as data: which history depth, reliability and durability."""

    name: str
    depth: int
    reliable: bool = True
    transient_local: bool = False


# Per-step streams in lockstep must not drop: reliable, deep enough for the recorder.
STEP_QOS = QosSpec("step", depth=100)
# Latched state (global ESDF, episode info, ground-truth DSG): late joiners get the last.
LATCHED_QOS = QosSpec("latched", depth=1, transient_local=True)
# Hydra's publisher: depth 1, reliable, volatile. TRANSIENT_LOCAL would not match it.
HYDRA_QOS = QosSpec("hydra", depth=1)
# Real-robot sensors and cmd_vel.
SENSOR_QOS = QosSpec("sensor", depth=5, reliable=False)
CMD_VEL_QOS = QosSpec("cmd_vel", depth=10)


@dataclass(frozen=True)
class Topic:
    """A topic of the node graph: its name, ROS type, QoS and who publishes it."""

    name: str
    type: str
    qos: QosSpec
    publisher: str
    doc: str
    kind: Literal["topic", "service"] = "topic"


ODOM = Topic(
    "odom",
    "nav_msgs/msg/Odometry",
    STEP_QOS,
    "sim_node",
    "robot pose and twist; frame odom, child base_link",
)
IMU = Topic(
    "imu",
    "sensor_msgs/msg/Imu",
    STEP_QOS,
    "sim_node",
    "linear acceleration and angular velocity of the last motion",
)
RGB = Topic(
    "camera/color/image_raw",
    "sensor_msgs/msg/Image",
    STEP_QOS,
    "sim_node",
    "rgb8, 120 x 160, 60 deg horizontal field of view",
)
DEPTH = Topic(
    "camera/depth/image_raw",
    "sensor_msgs/msg/Image",
    STEP_QOS,
    "sim_node",
    "32FC1 depth in metres along the optical axis",
)
SEMANTIC = Topic(
    "camera/semantic/image_raw",
    "sensor_msgs/msg/Image",
    STEP_QOS,
    "sim_node",
    "mono8 semantic class ids of the one label table, `dsgnav.labels`",
)
ESDF_CROP = Topic(
    "esdf/crop",
    "sensor_msgs/msg/Image",
    STEP_QOS,
    "sim_node",
    "32FC1 robot-centred, heading-aligned ESDF crop (the ESDF baseline input)",
)
ESDF_SLICE = Topic(
    "esdf/slice",
    "dsgnav_msgs/msg/EsdfSlice",
    LATCHED_QOS,
    "sim_node",
    "global 2D ESDF slice of the robot's vertical profile",
)
EPISODE_INFO = Topic(
    "episode/info",
    "dsgnav_msgs/msg/EpisodeInfo",
    LATCHED_QOS,
    "sim_node",
    "scene, seed, start pose and targets; published at every reset",
)
EPISODE_STATUS = Topic(
    "episode/status",
    "dsgnav_msgs/msg/EpisodeStatus",
    STEP_QOS,
    "sim_node",
    "reward, targets found, collision and running metrics",
)
GT_DSG = Topic(
    "dsg/ground_truth",
    "hydra_msgs/msg/DsgUpdate",
    LATCHED_QOS,
    "sim_node",
    "the scene's offline ground-truth DSG (spark_dsg binary)",
)
ACCUMULATED_DSG = Topic(
    "dsg/accumulated",
    "hydra_msgs/msg/DsgUpdate",
    LATCHED_QOS,
    "dsg_node",
    "the DSG observed so far, at a throttled rate",
)
DSG_MARKERS = Topic(
    "dsg/markers",
    "visualization_msgs/msg/MarkerArray",
    LATCHED_QOS,
    "dsg_node",
    "nodes coloured by layer, edges and the action layer",
)
GRAPH_OBSERVATION = Topic(
    "graph_observation",
    "dsgnav_msgs/msg/GraphObservation",
    STEP_QOS,
    "dsg_node",
    "the policy's input: action layer + DSG nodes",
)
COMMAND = Topic(
    "command",
    "dsgnav_msgs/msg/DiscreteCommand",
    STEP_QOS,
    "policy_node",
    "FORWARD 0.5 m, TURN_LEFT / TURN_RIGHT 8 deg",
)
CMD_VEL = Topic(
    "cmd_vel",
    "geometry_msgs/msg/Twist",
    CMD_VEL_QOS,
    "policy_node",
    "optional: timed motion primitive per command, for a real base",
)
RESET_EPISODE = Topic(
    "reset_episode",
    "dsgnav_msgs/srv/ResetEpisode",
    STEP_QOS,
    "sim_node",
    "start an episode: scene name, seed -> episode info",
    kind="service",
)
HYDRA_DSG = Topic(
    "/hydra/backend/dsg",
    "hydra_msgs/msg/DsgUpdate",
    HYDRA_QOS,
    "hydra",
    "Hydra's backend scene graph (full snapshots, map frame)",
)
OCCUPANCY = Topic(
    "occupancy",
    "nav_msgs/msg/OccupancyGrid",
    LATCHED_QOS,
    "external",
    "optional free-space source for a real robot (100 occupied, 0 free)",
)

SENSOR_TOPICS: dict[str, Topic] = {
    "rgb": RGB,
    "depth": DEPTH,
    "semantic": SEMANTIC,
    "esdf_crop": ESDF_CROP,
}
"""the image topic of each simulator sensor (`SimConfig.sensors`)"""

ALL_TOPICS: tuple[Topic, ...] = (
    ODOM,
    IMU,
    RGB,
    DEPTH,
    SEMANTIC,
    ESDF_CROP,
    ESDF_SLICE,
    EPISODE_INFO,
    EPISODE_STATUS,
    GT_DSG,
    ACCUMULATED_DSG,
    DSG_MARKERS,
    GRAPH_OBSERVATION,
    COMMAND,
    CMD_VEL,
    RESET_EPISODE,
    HYDRA_DSG,
    OCCUPANCY,
)


def qos(spec: QosSpec):
    """The rclpy `QoSProfile` for a `QosSpec` (imports rclpy lazily)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=ReliabilityPolicy.RELIABLE if spec.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local else DurabilityPolicy.VOLATILE
        ),
    )


def markdown_table() -> str:
    """The topic table of the README, generated from this module."""
    rows = ["| topic | type | QoS | publisher | what |", "|---|---|---|---|---|"]
    for t in ALL_TOPICS:
        latched = ", transient local" if t.qos.transient_local else ""
        q = f"{t.qos.name} (depth {t.qos.depth}{latched}"
        q += ", best effort)" if not t.qos.reliable else ")"
        rows.append(f"| `{t.name}` | `{t.type}` | {q} | {t.publisher} | {t.doc} |")
    return "\n".join(rows)


# ---- record profiles (dsgnav-record) --------------------------------------------------
# Which topics a recording holds. "default": every per-step stream at full rate, the
# latched episode state and both scene graphs (what replay, plots and offline training
# need); "training": just what behaviour cloning reads; "all": every topic above.
RECORD_PROFILES: dict[str, tuple[Topic, ...]] = {
    "default": (
        ODOM,
        IMU,
        RGB,
        DEPTH,
        SEMANTIC,
        ESDF_CROP,
        GRAPH_OBSERVATION,
        COMMAND,
        EPISODE_STATUS,
        EPISODE_INFO,
        ESDF_SLICE,
        GT_DSG,
        ACCUMULATED_DSG,
        DSG_MARKERS,
    ),
    "training": (ODOM, GRAPH_OBSERVATION, COMMAND, EPISODE_STATUS, EPISODE_INFO),
    "all": tuple(t for t in ALL_TOPICS if t.kind == "topic"),
}
