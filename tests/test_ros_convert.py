"""Core types <-> ROS messages (dsgnav, sim_node and dsg_node ros_convert): round trips."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

SCENE, SEED = "office-1", 3


@pytest.fixture(scope="module")
def episode():
    """An in-process episode a few steps in: sim, scene, builder, observation, graph."""
    from dsg_node.dsg import SceneGraph
    from dsg_node.free_space import EsdfFreeSpace
    from dsg_node.observation import ObservationBuilder
    from sim_node.sim import OfficeSim

    sim = OfficeSim()
    sim.reset(SCENE, SEED)
    scene = sim.scene
    graph = SceneGraph.from_binary(scene.gt_dsg_binary())
    fs = EsdfFreeSpace(scene.esdf, scene.resolution, scene.origin)
    builder = ObservationBuilder()
    builder.reset(graph, fs, SEED)
    for a in (0, 1, 1, 0, 0):
        builder.observe(*sim.pose)
        sim.step(a)
    obs = builder.observe(*sim.pose)
    return SimpleNamespace(sim=sim, scene=scene, graph=graph, fs=fs, builder=builder, obs=obs)


def _plain(msg, as_list: bool = False):
    """A rosbags-style stand-in: same attribute names, numpy (or list) arrays, no rclpy."""
    if hasattr(msg, "get_fields_and_field_types"):
        out = {}
        for name, t in msg.get_fields_and_field_types().items():
            v = getattr(msg, name)
            if t.startswith("sequence<") and "/" not in t:
                v = np.asarray(v) if not isinstance(v, bytes) else np.frombuffer(v, np.uint8)
                out[name] = v.tolist() if as_list else v
            else:
                out[name] = _plain(v, as_list)
        return SimpleNamespace(**out)
    return msg


def _check_obs_equal(a, b) -> None:
    for name in ("features", "edge_index", "edge_weight", "node_layer", "node_ids"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and np.array_equal(x, y), name
    assert (a.num_action_nodes, a.step, a.pruned) == (b.num_action_nodes, b.step, b.pruned)


@pytest.mark.parametrize("as_list", [False, True])
def test_graph_observation_round_trip(episode, as_list):
    """Core observation -> msg -> core is exact, also read from a rosbags-like object."""
    from dsg_node.ros_convert import observation_from_msg, observation_to_msg

    obs = episode.obs
    msg = observation_to_msg(obs, episode_id=9, stamp=123_000_000_456, hops=3)
    assert (msg.episode_id, msg.step, msg.receptive_hops) == (9, obs.step, 3)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (123, 456)
    assert msg.num_nodes == obs.num_nodes and msg.num_edges == obs.edge_index.shape[1]
    _check_obs_equal(observation_from_msg(msg), obs)
    _check_obs_equal(observation_from_msg(_plain(msg, as_list)), obs)


def test_graph_observation_as_cdr_is_the_message(episode):
    """What dsg_node publishes (`observation_cdr`) reads back as `observation_to_msg`'s
    message: pruned and full, with and without the full-graph sizes, an empty array."""
    import dataclasses

    from dsgnav_msgs.msg import GraphObservation

    from dsg_node.observation import ObservationBuilder, ObservationConfig
    from dsg_node.ros_convert import observation_cdr, observation_to_msg

    b = ObservationBuilder(ObservationConfig(prune=False))
    b.reset(episode.graph, episode.fs, SEED)
    full = b.observe(*episode.sim.pose)
    empty = dataclasses.replace(full, edge_weight=np.zeros(0, np.float32))
    assert episode.obs.pruned and not full.pruned
    for obs, sizes in ((episode.obs, ()), (episode.obs, (900, 5000)), (full, ()), (empty, ())):
        args = (obs, 9, 123_000_000_456, 3, *sizes)
        _same_message(observation_cdr(*args), observation_to_msg(*args), GraphObservation)


def test_empty_edge_weight_gets_gcn_normalisation(episode):
    """A message without edge_weight is read with self loops and 1/sqrt(deg_i deg_j)."""
    from dsg_node.observation import ObservationBuilder, ObservationConfig
    from dsg_node.ros_convert import observation_from_msg, observation_to_msg

    b = ObservationBuilder(ObservationConfig(prune=False))
    b.reset(episode.graph, episode.fs, SEED)
    full = b.observe(*episode.sim.pose)
    msg = observation_to_msg(full, 1, 0, hops=3)
    loops = full.edge_index[0] == full.edge_index[1]
    msg.edge_index = full.edge_index[:, ~loops].astype(np.uint32).ravel()
    msg.num_edges = int((~loops).sum())
    msg.edge_weight = []
    got = observation_from_msg(msg)
    got.check()
    key = lambda ei: ei[0] * 100_000 + ei[1]  # noqa: E731
    order_got, order_want = np.argsort(key(got.edge_index)), np.argsort(key(full.edge_index))
    np.testing.assert_array_equal(got.edge_index[:, order_got], full.edge_index[:, order_want])
    np.testing.assert_allclose(got.edge_weight[order_got], full.edge_weight[order_want], rtol=1e-6)


def test_scene_graph_dsg_update_round_trip(episode):
    """SceneGraph -> DsgUpdate -> SceneGraph keeps every array; the observed subgraph too."""
    from dsg_node.ros_convert import scene_graph_from_msg, scene_graph_to_msg, subgraph

    g = episode.graph
    msg = scene_graph_to_msg(g, 5)
    assert msg.full_update and msg.header.frame_id == "map"
    for back in (scene_graph_from_msg(msg), scene_graph_from_msg(_plain(msg))):
        for name in ("ids", "layer", "position", "semantic", "edges"):
            np.testing.assert_array_equal(getattr(back, name), getattr(g, name), err_msg=name)
        np.testing.assert_array_equal(back.clearance, g.clearance)
    observed = episode.builder.source.observed
    sub = subgraph(g, observed)
    assert sub.num_nodes == observed.sum() > 0
    ids = set(sub.ids[sub.edges.ravel()].tolist())
    assert ids <= set(g.ids[observed].tolist())
    want = int((observed[g.edges[:, 0]] & observed[g.edges[:, 1]]).sum())
    back = scene_graph_from_msg(scene_graph_to_msg(sub, 0))
    assert back.num_edges == sub.num_edges == want


def test_stamps_and_dsg_update():
    """A stamp survives Time exactly (up to int32 seconds); a DsgUpdate is a full map snapshot."""
    from dsgnav.ros_convert import dsg_update_msg, stamp_ns, time_msg

    for ns in (0, 1, 999_999_999, 1_000_000_000, 123_000_000_456, (2**31 - 1) * 10**9 + 7):
        t = time_msg(ns)
        assert stamp_ns(t) == ns and 0 <= t.nanosec < 1_000_000_000
    msg = dsg_update_msg(b"\x01\x02", 5)
    assert (bytes(msg.layer_contents), msg.full_update, msg.header.frame_id) == (
        b"\x01\x02",
        True,
        "map",
    )
    assert stamp_ns(msg.header.stamp) == 5


def test_esdf_slice_round_trip(episode):
    """The sim's EsdfSlice gives dsg_node the very grid, resolution and origin of the scene."""
    from dsg_node.ros_convert import free_space_from_esdf_slice
    from dsgnav.ros_convert import esdf_slice_msg
    from sim_node.scene import PROFILE_Z

    s = episode.scene
    msg = esdf_slice_msg(s.esdf, s.resolution, s.origin, PROFILE_Z, 0)
    assert (msg.height, msg.width) == s.esdf.shape
    for m in (msg, _plain(msg)):
        fs = free_space_from_esdf_slice(m)
        assert np.array_equal(fs.esdf, s.esdf) and fs.esdf.dtype == np.float32
        assert fs.resolution == s.resolution and fs.origin == tuple(s.origin)
    again = free_space_from_esdf_slice(
        esdf_slice_msg(fs.esdf, fs.resolution, fs.origin, PROFILE_Z, 0)
    )
    assert np.array_equal(again.esdf, fs.esdf) and again.origin == fs.origin


def test_occupancy_grid_to_free_space():
    """An OccupancyGrid becomes the same free space as EsdfFreeSpace.from_occupancy."""
    from nav_msgs.msg import OccupancyGrid

    from dsg_node.free_space import EsdfFreeSpace
    from dsg_node.ros_convert import free_space_from_occupancy

    rng = np.random.default_rng(1)
    data = np.where(rng.random((30, 40)) < 0.1, 100, 0).astype(np.int8)
    data[0, :5] = -1
    msg = OccupancyGrid()
    msg.info.resolution, msg.info.height, msg.info.width = 0.05, 30, 40
    msg.info.origin.position.x, msg.info.origin.position.y = -1.0, 2.0
    msg.info.origin.orientation.w = 1.0
    msg.data = data.ravel()
    fs = free_space_from_occupancy(msg)
    want = EsdfFreeSpace.from_occupancy(data, 0.05, (-1.0, 2.0))
    assert np.array_equal(fs.esdf, want.esdf) and fs.origin == (-1.0, 2.0)
    msg.info.origin.orientation.z, msg.info.origin.orientation.w = 0.1, math.sqrt(0.99)
    with pytest.raises(ValueError, match="rotated"):
        free_space_from_occupancy(msg)


def test_yaw_survives_the_quaternion_exactly():
    """yaw -> quaternion -> yaw is bit-exact over the simulator's range; others decode too."""
    from dsg_node.ros_convert import quaternion_yaw
    from sim_node.ros_convert import quaternion_msg

    yaws = np.concatenate(
        [
            np.random.default_rng(0).uniform(-math.pi, math.pi, 20000),
            [math.pi, -math.pi, 0.0, 1e-300, -0.0],
        ]
    )
    assert all(quaternion_yaw(quaternion_msg(float(y))) == y for y in yaws)
    q = SimpleNamespace(x=0.0, y=0.0, z=-math.sin(0.6), w=-math.cos(0.6))  # -q, same rotation
    assert quaternion_yaw(q) == pytest.approx(1.2)
    r, p, y = 0.1, -0.2, 2.0  # a tilted orientation: the ZYX yaw
    cr, sr, cp, sp, cy, sy = (
        math.cos(r / 2),
        math.sin(r / 2),
        math.cos(p / 2),
        math.sin(p / 2),
        math.cos(y / 2),
        math.sin(y / 2),
    )
    q = SimpleNamespace(
        x=sr * cp * cy - cr * sp * sy,
        y=cr * sp * cy + sr * cp * sy,
        z=cr * cp * sy - sr * sp * cy,
        w=cr * cp * cy + sr * sp * sy,
    )
    assert quaternion_yaw(q) == pytest.approx(y)


def test_odometry_imu_and_images(episode):
    """Odometry carries the exact pose; images have their encodings, steps and pixels."""
    from dsg_node.ros_convert import odometry_pose
    from sim_node import ros_convert as conv

    sim = episode.sim
    odom = conv.odometry_msg(sim.odometry(), 2_500_000_000)
    assert odometry_pose(odom) == (2_500_000_000, *sim.pose)
    from rclpy.serialization import serialize_message

    # what dsg_node's raw subscription hands over: read from the bytes, the same floats
    assert odometry_pose(serialize_message(odom)) == (2_500_000_000, *sim.pose)
    assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
    for frame in ("", "o", "odom_x", "a_longer_frame"):  # every alignment of the pose
        other = conv.odometry_msg(sim.odometry(), 2_500_000_000)
        other.header.frame_id = other.child_frame_id = frame
        assert odometry_pose(serialize_message(other)) == (2_500_000_000, *sim.pose)
    o = sim.odometry()
    assert (odom.twist.twist.linear.x, odom.twist.twist.angular.z) == (o.vx, o.wz)
    imu = conv.imu_msg(sim.imu(), sim.pose[2], 0)
    assert imu.linear_acceleration.z == pytest.approx(9.81)
    images = sim.render(("rgb", "depth", "semantic", "esdf_crop"))
    for sensor, enc, dtype, ch in (
        ("rgb", "rgb8", np.uint8, 3),
        ("depth", "32FC1", np.float32, 1),
        ("semantic", "mono8", np.uint8, 1),
        ("esdf_crop", "32FC1", np.float32, 1),
    ):
        img = images[sensor]
        msg = conv.image_msg(sensor, img, 0)
        assert msg.encoding == enc and (msg.height, msg.width) == img.shape[:2]
        assert msg.step == img.shape[1] * ch * np.dtype(dtype).itemsize
        back = np.frombuffer(bytes(msg.data), dtype).reshape(img.shape)
        assert np.array_equal(back, img), sensor


def test_episode_info_and_status(episode):
    """EpisodeInfo carries the reset; EpisodeStatus the metrics, read back by the launcher."""
    from sim_node import ros_convert as conv
    from sim_node.sim import OfficeSim

    sim = OfficeSim()
    start = sim.reset(SCENE, SEED)
    info = conv.episode_info_msg(start, 4, sim.config, sim.scene.floor_area_m2, 10)
    assert (info.episode_id, info.scene_name, info.seed, info.max_steps) == (4, SCENE, SEED, 400)
    np.testing.assert_array_equal(info.target_ids, start.target_ids)
    np.testing.assert_array_equal(
        np.asarray(info.target_positions).reshape(-1, 3), start.target_positions.astype(np.float32)
    )
    r = sim.step(0)
    st = conv.episode_status_msg(4, 0, r.reward, r.reward, r.collision, r.done, r.metrics, 20)
    assert (st.step, st.action, st.targets_total) == (1, 0, 30)
    assert conv.metrics_from_status(_plain(st)) == r.metrics


def _same_message(cdr: bytes, msg, cls) -> None:
    """`cdr` is `msg` as rclpy serialises it: same length, and the same message read back
    (rclpy leaves its alignment padding uninitialised, so the bytes may differ there)."""
    from rclpy.serialization import deserialize_message, serialize_message

    ref = serialize_message(msg)
    assert len(cdr) == len(ref) and cdr[:4] == ref[:4] == b"\x00\x01\x00\x00"
    assert deserialize_message(cdr, cls) == deserialize_message(ref, cls)


def test_cdr_writer_aligns_like_rclpy():
    """Headers of every frame-id length, then fields of each size class, as rclpy lays
    them out (an Image: uint32 after a string, a uint8, a uint32 and the pixel bytes)."""
    import struct

    from sensor_msgs.msg import Image

    from dsgnav.cdr import CdrWriter
    from dsgnav.ros_convert import time_msg

    for n in range(9):
        frame, enc = "f" * n, "e" * (8 - n)
        pixels = np.arange(6 + n, dtype=np.uint8)
        w = CdrWriter()
        w.header(1_500_000_007 + n, frame)
        w.pack(struct.Struct("<II"), 4, 1, 6 + n)
        w.string(enc)
        w.pack(struct.Struct("<B"), 1, 1)
        w.pack(struct.Struct("<I"), 4, 6 + n)
        msg = Image(height=1, width=6 + n, encoding=enc, is_bigendian=1, step=6 + n)
        msg.header.stamp, msg.header.frame_id = time_msg(1_500_000_007 + n), frame
        msg.data = pixels.tobytes()
        _same_message(w.finish(pixels), msg, Image)


def test_sim_messages_as_cdr_are_the_messages(episode):
    """What sim_node publishes (`*_cdr`) reads back as the `*_msg` messages, step by step."""
    from dsgnav_msgs.msg import EpisodeStatus
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Image, Imu

    from sim_node import ros_convert as conv
    from sim_node.sim import OfficeSim

    sim = OfficeSim()
    sim.reset(SCENE, SEED)
    ret = 0.0
    for k, a in enumerate((0, 1, 0, 2, 0, 0, 1, 0)):
        r = sim.step(a)
        ret += r.reward
        stamp = 7 * 10**9 + k * 250_000_000
        o = sim.odometry()
        _same_message(conv.odometry_cdr(o, stamp), conv.odometry_msg(o, stamp), Odometry)
        imu, yaw = sim.imu(), sim.pose[2]
        _same_message(conv.imu_cdr(imu, yaw, stamp), conv.imu_msg(imu, yaw, stamp), Imu)
        args = (3, a, r.reward, ret, r.collision, k == 7, r.metrics, stamp)
        _same_message(conv.episode_status_cdr(*args), conv.episode_status_msg(*args), EpisodeStatus)
        for sensor, img in sim.render(("rgb", "depth", "semantic", "esdf_crop")).items():
            _same_message(
                conv.image_cdr(sensor, img, stamp), conv.image_msg(sensor, img, stamp), Image
            )


def test_lockstep_messages_read_from_their_bytes(episode):
    """What the raw subscriptions read (`episode_status`, `discrete_command`,
    `graph_observation`) is the message rclpy would build, from its bytes or itself; the
    command policy_node publishes (`discrete_command_cdr`) is the message rclpy would send."""
    from dsgnav_msgs.msg import DiscreteCommand, EpisodeStatus
    from rclpy.serialization import deserialize_message, serialize_message

    from dsg_node.observation import ObservationBuilder, ObservationConfig
    from dsg_node.ros_convert import graph_observation, observation_cdr, observation_to_msg
    from dsgnav.ros_convert import (
        StatusView,
        discrete_command,
        discrete_command_cdr,
        episode_status,
        time_msg,
    )
    from sim_node import ros_convert as conv
    from sim_node.sim import OfficeSim

    fields = [f for f in EpisodeStatus.get_fields_and_field_types() if f != "header"]
    assert StatusView._fields == ("stamp_ns", *fields)  # the view's fields are the .msg's
    sim = OfficeSim()
    sim.reset(SCENE, SEED)
    ret = 0.0
    for k, a in enumerate((0, 1, 0, 2, 0, 0, 1, 0)):
        r = sim.step(a)
        ret += r.reward
        stamp = 7 * 10**9 + k * 250_000_000
        args = (3, a, r.reward, ret, r.collision, k == 7, r.metrics, stamp)
        msg = conv.episode_status_msg(*args)
        sent = deserialize_message(serialize_message(msg), EpisodeStatus)  # float32 rounded
        for given in (conv.episode_status_cdr(*args), serialize_message(msg), sent):
            s = episode_status(given)
            assert type(s) is StatusView
            assert s.stamp_ns == stamp and conv.metrics_from_status(s) == r.metrics
            assert s[1:] == tuple(getattr(sent, f) for f in fields), fields
    for probs, value in (((0.25, 0.5, 0.25), -1.5), ((), math.nan)):
        data = discrete_command_cdr(5_000_000_001, 7, 12, 2, np.asarray(probs, np.float32), value)
        ref = DiscreteCommand(episode_id=7, step=12, action=2, action_probs=list(probs))
        ref.value, ref.header.frame_id = value, "base_link"
        ref.header.stamp = time_msg(5_000_000_001)
        back = deserialize_message(data, DiscreteCommand)
        assert len(data) == len(serialize_message(ref)) and back.header == ref.header
        assert (back.episode_id, back.step, back.action) == (7, 12, 2)
        assert list(back.action_probs) == list(np.float32(probs))
        assert back.value == value or (math.isnan(value) and math.isnan(back.value))
        for given in (data, serialize_message(ref), ref):
            c = discrete_command(given)
            assert (c.stamp_ns, c.episode_id, c.step, c.action) == (5_000_000_001, 7, 12, 2)
            assert c.action_probs == tuple(np.float32(probs).tolist())
            assert c.value == value or (math.isnan(value) and math.isnan(c.value))
    b = ObservationBuilder(ObservationConfig(prune=False))
    b.reset(episode.graph, episode.fs, SEED)
    full = b.observe(*episode.sim.pose)
    for obs in (episode.obs, full):
        msg = observation_to_msg(obs, 9, 123_000_000_456, 3)
        for given in (observation_cdr(obs, 9, 123_000_000_456, 3), serialize_message(msg), msg):
            stamp, ep, back = graph_observation(given)
            assert (stamp, ep) == (123_000_000_456, 9)
            _check_obs_equal(back, obs)
            assert back.features.flags.writeable and back.edge_index.dtype == np.int64


def test_markers_are_few_and_cover_the_observed_graph(episode):
    """One SPHERE_LIST per layer, one LINE_LIST of edges and the Action layer's two markers."""
    from visualization_msgs.msg import Marker

    from dsg_node.ros_convert import dsg_markers
    from dsgnav.layers import OBJECTS, PLACES, ROOMS

    g, observed, obs = episode.graph, episode.builder.source.observed, episode.obs
    arr = dsg_markers(g, observed, 0, obs, episode.sim.pose)
    assert len(arr.markers) == 7 and arr.markers[0].action == Marker.DELETEALL
    by_ns = {m.ns: m for m in arr.markers[1:]}
    for layer, ns in ((OBJECTS, "objects"), (PLACES, "places"), (ROOMS, "rooms")):
        assert len(by_ns[ns].points) == int((observed & (g.layer == layer)).sum())
    a = obs.num_action_nodes
    assert len(by_ns["action_layer"].points) == a
    src, dst = obs.edge_index
    assert len(by_ns["action_edges"].points) == 2 * int(((src < a) & (dst >= a)).sum())
    x, y, _ = episode.sim.pose
    p0 = by_ns["action_layer"].points[0]  # action node 0 is 1 m ahead
    assert math.hypot(p0.x - x, p0.y - y) == pytest.approx(1.0, abs=1e-6)


def test_fixed_layouts_are_the_cdr_writers_bytes(episode):
    """`FixedLayout` (sim_node's odometry, IMU, status and image heads in one struct call)
    writes `CdrWriter`'s bytes field for field, and reads them back; a status of another
    frame id is still read, field by field."""
    import struct

    from dsgnav_msgs.msg import EpisodeStatus
    from rclpy.serialization import serialize_message

    from dsgnav.cdr import CdrWriter, FixedLayout
    from dsgnav.ros_convert import episode_status
    from sim_node import ros_convert as conv

    for frame in ("", "a", "map", "base_link", "odom"):
        layout = FixedLayout(frame, ("child",), ("QIB", 8), ("ffHH??xxI", 4), ("2d", 8))
        values = (2**40 + 3, 17, 2, 0.5, -1.25, 3, 30, True, False, 9, 1.5, 2.5)
        w = CdrWriter()
        w.header(12_000_000_345, frame)
        w.string("child")
        w.pack(struct.Struct("<QIB"), 8, *values[:3])
        w.pack(struct.Struct("<ffHH??xxI"), 4, *values[3:10])
        w.pack(struct.Struct("<2d"), 8, *values[10:])
        data = layout.pack(12_000_000_345, *values)
        assert data == w.finish()
        assert layout.unpack(data)[4:] == values
        assert layout.unpack(data[:-1]) is None
    sim = episode.sim
    metrics = sim.metrics
    args = (3, 1, 0.25, 1.5, True, False, metrics, 9_000_000_001)
    msg = conv.episode_status_msg(*args)
    msg.header.frame_id = "elsewhere"
    assert (
        episode_status(serialize_message(msg))
        == episode_status(conv.episode_status_cdr(*args))
        == episode_status(conv.episode_status_msg(*args))
    )
    assert isinstance(msg, EpisodeStatus)


# a value per primitive type that fills its range (float32: exact in float32)
_SAMPLES = {
    "bool": (True, False),
    "uint8": (255, 7),
    "uint16": (65535, 300),
    "uint32": (2**32 - 1, 70_000),
    "uint64": (2**64 - 1, 2**40 + 3),
    "float32": (-1.5, 2.0**100),
    "float64": (1.0 / 3.0, -(2.0**-40)),
}


def test_generated_lockstep_layouts_are_rclpys_serialisation():
    """The layouts generated from the installed EpisodeStatus and DiscreteCommand .msg:
    their fields are the generated class's, in order; `pack` of sample values of every
    field (each type's extremes) is the message rclpy serialises, for several frame ids
    and sequence lengths, and `read` of rclpy's bytes is `view_of` the message."""
    import dsgnav_msgs.msg
    from rclpy.serialization import serialize_message

    from dsgnav.ros_convert import command_layout, status_layout, time_msg

    for layout in (status_layout(), command_layout()):
        cls = getattr(dsgnav_msgs.msg, layout.type_name.rsplit("/", 1)[-1])
        fields = [f for f in cls.get_fields_and_field_types() if f != "header"]
        assert layout.names == tuple(fields) and layout.view._fields == ("stamp_ns", *fields)
        for k, (frame, n) in enumerate((("map", 3), ("", 0), ("a", 1), ("base_link", 5))):
            values = {  # a sequence's n elements as a tuple, as the view holds them
                f.name: (_SAMPLES[f.type][k % 2],) * n if f.array == "" else _SAMPLES[f.type][k % 2]
                for f in layout.fields[1:]
            }
            stamp = 2**31 * 1_000_000_000 - 1 - k  # the largest int32 second, nanosec 999...
            msg = cls(**values)
            msg.header.stamp, msg.header.frame_id = time_msg(stamp), frame
            ours = (
                layout
                if frame == layout.frame_id
                else type(layout)(layout.type_name, layout.fields, frame)
            )
            _same_message(ours.pack(stamp, **values), msg, cls)
            got = layout.read(serialize_message(msg))  # another frame id read too
            assert got == layout.view_of(msg) == (stamp, *(values[f] for f in fields))
            assert type(got) is layout.view


def test_render_without_copy_is_the_same_images(episode):
    """sim_node serialises the renderer's own buffers (`render(copy=False)`): the pixels
    of `render()`, and the same buffers again at the next render."""
    sim = episode.sim
    sensors = ("rgb", "depth", "semantic", "esdf_crop")
    copied = sim.render(sensors)
    own = sim.render(sensors, copy=False)
    assert list(own) == list(copied)
    for k in sensors:
        assert own[k].dtype == copied[k].dtype and np.array_equal(own[k], copied[k])
        assert own[k] is not copied[k]
    sim.step(1)
    again = sim.render(sensors, copy=False)
    assert all(again[k] is own[k] for k in sensors)
