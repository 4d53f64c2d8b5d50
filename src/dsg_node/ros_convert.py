"""dsg_node core types <-> ROS messages.

- `GraphObservation` (core) <-> `dsgnav_msgs/GraphObservation`;
- `SceneGraph` <-> `hydra_msgs/DsgUpdate` (spark_dsg binary in `layer_contents`);
- `dsgnav_msgs/EsdfSlice` -> `EsdfFreeSpace`, `nav_msgs/OccupancyGrid` -> `EsdfFreeSpace`;
- odometry -> (stamp, x, y, yaw); the observed DSG -> `visualization_msgs/MarkerArray`.

Every `*_from_msg` / `*_to_*` reader works on any object with the message's attribute
names (rclpy messages, rosbags dataclasses, mcap_ros2 namespaces): arrays may come as
array.array, numpy arrays, bytes or lists. Writers fill array fields from whole numpy
arrays. Message classes are imported where a message is built, so that readers also work
without the interface packages (offline bag tools). Stamps, the DsgUpdate and the
EsdfSlice writer are `dsgnav.ros_convert`'s, shared with sim_node.
"""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np

from dsg_node.dsg import SceneGraph
from dsg_node.free_space import EsdfFreeSpace
from dsg_node.labels import LabelMap
from dsg_node.observation import GraphObservation
from dsg_node.prune import gcn_coefficients
from dsgnav import topics
from dsgnav.cdr import ENCAPSULATION, CdrReader, CdrWriter
from dsgnav.layers import OBJECTS, PLACES, ROOMS
from dsgnav.ros_convert import dsg_update_msg, packed, stamp_ns, time_msg


def as_array(values: Any, dtype) -> np.ndarray:
    """A message array field (array.array, numpy, bytes, list) as a numpy array of `dtype`."""
    if isinstance(values, bytes | bytearray | memoryview):
        return np.frombuffer(values, dtype=np.uint8).astype(dtype, copy=False)
    return np.asarray(values).astype(dtype, copy=False)


def quaternion_yaw(q: Any) -> float:
    """Yaw (rad, in [-pi, pi]) of an orientation. A pure rotation about z decodes as
    2*atan2(z, w), which returns exactly the yaw `sim_node.ros_convert.yaw_quaternion`
    encoded; any other quaternion uses the general ZYX formula."""
    return _yaw(float(q.x), float(q.y), float(q.z), float(q.w))


def _yaw(x: float, y: float, z: float, w: float) -> float:
    if x == 0.0 and y == 0.0:
        if w < 0.0:
            z, w = -z, -w
        return 2.0 * math.atan2(z, w)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


_F64_7 = struct.Struct("<7d")


def odometry_pose(msg: Any) -> tuple[int, float, float, float]:
    """(stamp ns, x, y, yaw) of a nav_msgs/Odometry, in its own frame; also of its CDR
    bytes (a raw subscription's message), read without building the Python message."""
    if isinstance(msg, bytes) and msg[:4] != ENCAPSULATION:  # not plain little-endian CDR
        from nav_msgs.msg import Odometry
        from rclpy.serialization import deserialize_message

        msg = deserialize_message(msg, Odometry)
    if isinstance(msg, bytes):
        r = CdrReader(msg)
        stamp, _ = r.header()
        r.string()  # child_frame_id
        x, y, _, qx, qy, qz, qw = r.unpack(_F64_7, 8)  # pose.pose: position, orientation
        return stamp, x, y, _yaw(qx, qy, qz, qw)
    p = msg.pose.pose
    return (
        stamp_ns(msg.header.stamp),
        float(p.position.x),
        float(p.position.y),
        quaternion_yaw(p.orientation),
    )


# ---- graph observation --------------------------------------------------------------------


def observation_to_msg(
    obs: GraphObservation,
    episode_id: int,
    stamp: int,
    hops: int,
    full_num_nodes: int | None = None,
    full_num_edges: int | None = None,
):
    """dsgnav_msgs/GraphObservation of a core observation (frame base_link, stamp in ns).

    The full-graph sizes default to the observation's own when it is not pruned, and to 0
    (unknown) when it is and none are given."""
    from dsgnav_msgs.msg import GraphObservation as GraphObservationMsg

    msg = GraphObservationMsg()
    msg.header.stamp = time_msg(stamp)
    msg.header.frame_id = topics.BASE_FRAME
    msg.episode_id = int(episode_id)
    msg.step = int(obs.step)
    n, e = obs.num_nodes, int(obs.edge_index.shape[1])
    msg.num_nodes = n
    msg.num_features = int(obs.features.shape[1])
    msg.num_action_nodes = int(obs.num_action_nodes)
    msg.features = packed(obs.features, "f", np.float32)
    msg.node_layer = packed(obs.node_layer, "B", np.uint8)
    msg.node_ids = packed(obs.node_ids, "Q", np.uint64)
    msg.num_edges = e
    msg.edge_index = packed(obs.edge_index, "I", np.uint32)
    msg.edge_weight = packed(obs.edge_weight, "f", np.float32)
    msg.pruned = bool(obs.pruned)
    msg.receptive_hops = int(hops) if obs.pruned else 0
    if full_num_nodes is None:
        full_num_nodes, full_num_edges = (
            (obs.full_num_nodes, obs.full_num_edges) if obs.pruned else (n, e)
        )
    msg.full_num_nodes = int(full_num_nodes)
    msg.full_num_edges = int(full_num_edges or 0)
    return msg


_OBS_IDS = struct.Struct("<QIIII")  # episode_id, step, num_nodes, num_features, num_actions
_U32 = struct.Struct("<I")
_OBS_TAIL_A = struct.Struct("<?B")  # pruned, receptive_hops
_OBS_TAIL_B = struct.Struct("<II")  # full_num_nodes, full_num_edges


def observation_cdr(
    obs: GraphObservation,
    episode_id: int,
    stamp: int,
    hops: int,
    full_num_nodes: int | None = None,
    full_num_edges: int | None = None,
) -> bytes:
    """`observation_to_msg(...)` of the same arguments, serialised (what dsg_node
    publishes: `dsgnav.cdr`, the arrays copied once)."""
    n, e = obs.num_nodes, int(obs.edge_index.shape[1])
    if full_num_nodes is None:
        full_num_nodes, full_num_edges = (
            (obs.full_num_nodes, obs.full_num_edges) if obs.pruned else (n, e)
        )
    w = CdrWriter()
    w.header(stamp, topics.BASE_FRAME)
    w.pack(
        _OBS_IDS,
        8,
        int(episode_id),
        int(obs.step),
        n,
        int(obs.features.shape[1]),
        int(obs.num_action_nodes),
    )
    w.sequence(obs.features, np.float32)
    w.sequence(obs.node_layer, np.uint8)
    w.sequence(obs.node_ids, np.uint64)
    w.pack(_U32, 4, e)
    w.sequence(obs.edge_index, np.uint32)
    w.sequence(obs.edge_weight, np.float32)
    w.pack(_OBS_TAIL_A, 1, bool(obs.pruned), int(hops) if obs.pruned else 0)
    w.pack(_OBS_TAIL_B, 4, int(full_num_nodes), int(full_num_edges or 0))
    return w.finish()


def gcn_weights(edge_index: np.ndarray, num_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Explicit self loops (added where missing) and GCN coefficients 1/sqrt(deg_i deg_j)
    of the graph as given: for messages that leave `edge_weight` empty."""
    src, dst = edge_index
    loops = np.setdiff1d(np.arange(num_nodes), src[src == dst])
    edge_index = np.stack([np.concatenate([src, loops]), np.concatenate([dst, loops])]).astype(
        np.int64
    )
    return edge_index, gcn_coefficients(edge_index, num_nodes)


def graph_observation(msg: Any) -> tuple[int, int, GraphObservation]:
    """(stamp ns, episode_id, core observation) of a GraphObservation message, or of its
    CDR bytes (a raw subscription's message: read with numpy, never built as a Python
    message, whose array fields rclpy would convert element by element)."""
    if isinstance(msg, bytes) and msg[:4] != ENCAPSULATION:  # not plain little-endian CDR
        from dsgnav_msgs.msg import GraphObservation as GraphObservationMsg
        from rclpy.serialization import deserialize_message

        msg = deserialize_message(msg, GraphObservationMsg)
    if not isinstance(msg, bytes):
        return stamp_ns(msg.header.stamp), int(msg.episode_id), observation_from_msg(msg)
    r = CdrReader(msg)
    stamp, _ = r.header()
    episode_id, step, n, f, a = r.unpack(_OBS_IDS, 8)
    features = r.sequence(np.float32)
    node_layer = r.sequence(np.uint8)
    node_ids = r.sequence(np.uint64)
    (e,) = r.unpack(_U32, 4)
    edge_index = r.sequence(np.uint32)
    weight = r.sequence(np.float32)
    pruned, _ = r.unpack(_OBS_TAIL_A, 1)
    full_n, full_e = r.unpack(_OBS_TAIL_B, 4)
    # observation_from_msg's reading of these fields, straight from the arrays just read
    edge_index = edge_index.astype(np.int64).reshape(2, e)
    if weight.size == 0 and e + n > 0:
        edge_index, weight = gcn_weights(edge_index, n)
    obs = GraphObservation(
        features=features.reshape(n, f),
        edge_index=edge_index,
        edge_weight=weight,
        num_action_nodes=a,
        node_layer=node_layer,
        node_ids=node_ids,
        step=step,
        pruned=pruned,
        full_num_nodes=full_n,
        full_num_edges=full_e,
    )
    return stamp, episode_id, obs


def observation_from_msg(msg: Any) -> GraphObservation:
    """The core observation of a GraphObservation message (episode_id stays on the msg)."""
    n, f, e = int(msg.num_nodes), int(msg.num_features), int(msg.num_edges)
    features = as_array(msg.features, np.float32).reshape(n, f)
    edge_index = as_array(msg.edge_index, np.int64).reshape(2, e)
    weight = as_array(msg.edge_weight, np.float32)
    if weight.size == 0 and e + n > 0:
        edge_index, weight = gcn_weights(edge_index, n)
    return GraphObservation(
        features=features,
        edge_index=edge_index,
        edge_weight=weight,
        num_action_nodes=int(msg.num_action_nodes),
        node_layer=as_array(msg.node_layer, np.uint8),
        node_ids=as_array(msg.node_ids, np.uint64),
        step=int(msg.step),
        pruned=bool(msg.pruned),
        full_num_nodes=int(msg.full_num_nodes),
        full_num_edges=int(msg.full_num_edges),
    )


# ---- scene graph --------------------------------------------------------------------------


def scene_graph_to_msg(graph: SceneGraph, stamp: int):
    """hydra_msgs/DsgUpdate (full snapshot, map frame) of a SceneGraph."""
    return dsg_update_msg(graph.to_binary(), stamp)


def dsg_payload(msg: Any) -> bytes:
    """The spark_dsg binary a DsgUpdate carries."""
    c = msg.layer_contents
    return c if isinstance(c, bytes) else as_array(c, np.uint8).tobytes()


def scene_graph_from_msg(msg: Any, label_map: LabelMap | None = None) -> SceneGraph:
    """The SceneGraph of a hydra_msgs/DsgUpdate (a full snapshot)."""
    return SceneGraph.from_binary(dsg_payload(msg), label_map)


def subgraph(graph: SceneGraph, mask: np.ndarray) -> SceneGraph:
    """The nodes of `graph` where `mask` holds and the edges among them (the observed DSG)."""
    rows = np.flatnonzero(mask)
    new = np.full(graph.num_nodes, -1, dtype=np.int64)
    new[rows] = np.arange(rows.size)
    e = graph.edges
    both = (new[e[:, 0]] >= 0) & (new[e[:, 1]] >= 0) if e.size else np.zeros(0, bool)
    return SceneGraph(
        ids=graph.ids[rows],
        layer=graph.layer[rows],
        position=graph.position[rows],
        bbox=graph.bbox[rows],
        semantic=graph.semantic[rows],
        clearance=graph.clearance[rows],
        edges=new[e[both]].reshape(-1, 2),
    )


# ---- free space ---------------------------------------------------------------------------


def free_space_from_esdf_slice(msg: Any) -> EsdfFreeSpace:
    """EsdfFreeSpace of a dsgnav_msgs/EsdfSlice (cells exactly as the sender's grid)."""
    h, w = int(msg.height), int(msg.width)
    esdf = as_array(msg.data, np.float32).reshape(h, w)
    return EsdfFreeSpace(esdf, float(msg.resolution), (float(msg.origin_x), float(msg.origin_y)))


def free_space_from_occupancy(msg: Any) -> EsdfFreeSpace:
    """EsdfFreeSpace of a nav_msgs/OccupancyGrid (100 occupied, 0 free, -1 unknown) by a
    distance transform. The grid's origin must not be rotated (ValueError otherwise)."""
    info = msg.info
    o = info.origin
    if abs(quaternion_yaw(o.orientation)) > 1e-9:
        raise ValueError("occupancy grid: a rotated origin is not supported")
    data = as_array(msg.data, np.int8).reshape(int(info.height), int(info.width))
    return EsdfFreeSpace.from_occupancy(
        data, float(info.resolution), (float(o.position.x), float(o.position.y))
    )


# ---- markers ------------------------------------------------------------------------------

LAYER_COLORS = {  # RGBA per DSG layer, and the action layer
    OBJECTS: (0.95, 0.55, 0.1, 1.0),
    PLACES: (0.2, 0.45, 0.95, 1.0),
    ROOMS: (0.6, 0.2, 0.8, 1.0),
    0: (0.1, 0.8, 0.2, 1.0),
}
LAYER_NAMES = {OBJECTS: "objects", PLACES: "places", ROOMS: "rooms", 0: "action_layer"}
ROOM_LIFT_M = 2.0  # rooms drawn above the places, as Hydra's visualiser does


def _points(xyz: np.ndarray) -> list:
    from geometry_msgs.msg import Point

    return [Point(x=x, y=y, z=z) for x, y, z in np.asarray(xyz, dtype=np.float64).tolist()]


def _marker(ns: str, mid: int, kind: int, xyz: np.ndarray, rgba, scale: float, stamp: int):
    from visualization_msgs.msg import Marker

    m = Marker()
    m.header.stamp = time_msg(stamp)
    m.header.frame_id = topics.MAP_FRAME
    m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = scale
    m.color.r, m.color.g, m.color.b, m.color.a = rgba
    m.points = _points(xyz)
    return m


def dsg_markers(
    graph: SceneGraph,
    observed: np.ndarray,
    stamp: int,
    obs: GraphObservation | None = None,
    pose: tuple[float, float, float] | None = None,
):
    """MarkerArray of the observed DSG: one SPHERE_LIST per layer, one LINE_LIST of its
    edges, and, from the latest observation at map pose (x, y, yaw), the Action layer and
    its edges. A handful of markers whatever the graph size; map frame."""
    from visualization_msgs.msg import Marker, MarkerArray

    out = MarkerArray()
    clear = Marker()
    clear.action = Marker.DELETEALL
    out.markers.append(clear)
    pos = graph.position.copy()
    pos[graph.layer == ROOMS, 2] += ROOM_LIFT_M
    for mid, layer in enumerate((OBJECTS, PLACES, ROOMS)):
        rows = np.flatnonzero(observed & (graph.layer == layer))
        out.markers.append(
            _marker(
                LAYER_NAMES[layer],
                mid,
                Marker.SPHERE_LIST,
                pos[rows],
                LAYER_COLORS[layer],
                0.25 if layer != ROOMS else 0.6,
                stamp,
            )
        )
    e = graph.edges
    keep = observed[e[:, 0]] & observed[e[:, 1]] if e.size else np.zeros(0, bool)
    ends = pos[e[keep]].reshape(-1, 3)
    out.markers.append(
        _marker("edges", 0, Marker.LINE_LIST, ends, (0.5, 0.5, 0.5, 0.6), 0.03, stamp)
    )
    a = obs.num_action_nodes if obs is not None else 0
    if a and pose is not None:
        x, y, yaw = pose
        c, s = math.cos(yaw), math.sin(yaw)
        rel = obs.features[:, 0:3].astype(np.float64)
        world = np.stack(
            [x + c * rel[:, 0] - s * rel[:, 1], y + s * rel[:, 0] + c * rel[:, 1], rel[:, 2]],
            axis=1,
        )
        out.markers.append(
            _marker(LAYER_NAMES[0], 0, Marker.SPHERE_LIST, world[:a], LAYER_COLORS[0], 0.2, stamp)
        )
        src, dst = obs.edge_index
        act = (src < a) & (dst >= a)
        ends = np.stack([world[src[act]], world[dst[act]]], axis=1).reshape(-1, 3)
        out.markers.append(
            _marker("action_edges", 0, Marker.LINE_LIST, ends, LAYER_COLORS[0], 0.02, stamp)
        )
    return out
