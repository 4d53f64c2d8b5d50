"""Simulator core types -> ROS messages (the sim_node adapter's own message code).

Every converter takes numpy / core values and a stamp in nanoseconds and fills the message
from whole arrays (struct-of-arrays, never element by element); the writers of the
ground-truth DSG and the ESDF slice are `dsgnav.ros_convert`'s, shared with dsg_node. The
yaw of a pose travels as a quaternion; `yaw_quaternion` picks the (z, w) pair, within one
ulp of (sin(yaw/2), cos(yaw/2)), that `dsg_node.ros_convert.quaternion_yaw` decodes back
to the very same float, so the node graph sees exactly the poses the in-process driver sees.

The per-step messages also come as their serialised bytes (`odometry_cdr`, `imu_cdr`,
`episode_status_cdr`, `image_cdr`: what the node publishes), byte for byte those of the
`*_msg` message serialised by rclpy (tests/test_ros_convert.py), at a fraction of the
CPU (`dsgnav.cdr`).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any

import numpy as np
from dsgnav_msgs.msg import EpisodeInfo, EpisodeStatus
from geometry_msgs.msg import Quaternion
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Image, Imu

from dsgnav import topics
from dsgnav.cdr import CdrWriter, FixedLayout
from dsgnav.ros_convert import packed, status_layout, time_msg
from sim_node.metrics import EpisodeMetrics
from sim_node.sim import EpisodeStart, ImuSample, SimConfig
from sim_node.sim import Odometry as SimOdometry

NO_ACTION = 255  # EpisodeStatus.action of the status published right after a reset

# sensor name (SimConfig.sensors) -> (topic, encoding, bytes per pixel, frame)
IMAGE_TOPICS = {
    "rgb": (topics.RGB, "rgb8", 3, topics.CAMERA_FRAME),
    "depth": (topics.DEPTH, "32FC1", 4, topics.CAMERA_FRAME),
    "semantic": (topics.SEMANTIC, "mono8", 1, topics.CAMERA_FRAME),
    "esdf_crop": (topics.ESDF_CROP, "32FC1", 4, topics.BASE_FRAME),
}


def yaw_quaternion(yaw: float) -> tuple[float, float]:
    """(z, w) of the rotation by `yaw` about +z such that 2*atan2(z, w) == yaw exactly
    (for yaw in [-pi, pi]; nudges z by one ulp where the plain formula rounds off)."""
    yaw = float(yaw)
    z, w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    for zz in (z, math.nextafter(z, math.inf), math.nextafter(z, -math.inf)):
        if 2.0 * math.atan2(zz, w) == yaw:
            return zz, w
    return z, w


def quaternion_msg(yaw: float) -> Quaternion:
    z, w = yaw_quaternion(yaw)
    return Quaternion(x=0.0, y=0.0, z=z, w=w)


def odometry_msg(odom: SimOdometry, stamp_ns: int) -> Odometry:
    """nav_msgs/Odometry: pose in `odom` (= map in simulation), twist in `base_link`."""
    msg = Odometry()
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = topics.ODOM_FRAME
    msg.child_frame_id = topics.BASE_FRAME
    p = msg.pose.pose
    p.position.x, p.position.y, p.position.z = float(odom.x), float(odom.y), 0.0
    p.orientation = quaternion_msg(odom.yaw)
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.angular.z = float(odom.vx), float(odom.vy), float(odom.wz)
    return msg


def imu_msg(sample: ImuSample, yaw: float, stamp_ns: int) -> Imu:
    """sensor_msgs/Imu in base_link; orientation is the true heading (no noise model)."""
    msg = Imu()
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = topics.BASE_FRAME
    msg.orientation = quaternion_msg(yaw)
    a, w = sample.linear_acceleration, sample.angular_velocity
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = map(float, a)
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = map(float, w)
    return msg


def image_msg(sensor: str, image: np.ndarray, stamp_ns: int) -> Image:
    """sensor_msgs/Image of one rendered sensor (rgb8, 32FC1 depth, mono8 semantic, 32FC1
    ESDF crop), row-major from the top-left pixel, little endian."""
    _, encoding, bpp, frame = IMAGE_TOPICS[sensor]
    dtype = np.float32 if encoding == "32FC1" else np.uint8
    msg = Image()
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = frame
    msg.height, msg.width = int(image.shape[0]), int(image.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = msg.width * bpp
    msg.data = packed(np.ascontiguousarray(image, dtype=dtype).view(np.uint8), "B", np.uint8)
    return msg


def episode_info_msg(
    start: EpisodeStart, episode_id: int, config: SimConfig, floor_area_m2: float, stamp_ns: int
) -> EpisodeInfo:
    """dsgnav_msgs/EpisodeInfo of a reset (stamp = the episode's step-0 stamp)."""
    msg = EpisodeInfo()
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = topics.MAP_FRAME
    msg.episode_id = int(episode_id)
    msg.scene_name = start.scene
    msg.generator_version = int(start.generator)
    msg.seed = int(start.seed)
    msg.start_pose.position.x, msg.start_pose.position.y = float(start.x), float(start.y)
    msg.start_pose.orientation = quaternion_msg(start.yaw)
    msg.max_steps = int(config.max_steps)
    msg.collection_radius = float(config.collect_radius_m)
    msg.target_ids = np.asarray(start.target_ids, dtype=np.uint32)
    msg.target_positions = np.asarray(start.target_positions, dtype=np.float32).ravel()
    msg.floor_area = float(floor_area_m2)
    return msg


def fill_episode_status(
    build: Callable[..., Any],
    episode_id: int,
    action: int,
    reward: float,
    episode_return: float,
    collision: bool,
    done: bool,
    metrics: EpisodeMetrics,
    stamp_ns: int,
) -> Any:
    """EpisodeStatus after a step, by field name, made by `build` (the layout's `pack` for
    the bytes, `_status_message` for the rclpy message): the one place that says which
    value travels in which field. A field of EpisodeStatus.msg that is not named here (or
    one named here that the .msg lost) is a TypeError of `pack` naming it."""
    return build(
        stamp_ns,  # positional: cheaper to bind than a keyword (timeit: ~1 us per call)
        episode_id=int(episode_id),
        step=int(metrics.steps),
        action=int(action),
        reward=float(reward),
        episode_return=float(episode_return),
        targets_found=int(metrics.targets_found),
        targets_total=int(metrics.num_targets),
        collision=bool(collision),
        done=bool(done),
        collisions=int(metrics.collisions),
        area_explored=float(metrics.area_explored_m2),
        path_length=float(metrics.path_length_m),
        turns=int(metrics.turns),
        target_room_steps=int(metrics.target_room_steps),
        collisions_slide=int(metrics.collisions_slide),
        collisions_blocked=int(metrics.collisions_blocked),
        target_floor=float(metrics.target_floor_m2),
        target_floor_covered=float(metrics.target_floor_covered_m2),
    )


def _status_message(stamp_ns: int, **fields: Any) -> EpisodeStatus:
    msg = EpisodeStatus(**fields)
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = status_layout().frame_id
    return msg


def episode_status_msg(*step: Any) -> EpisodeStatus:
    """dsgnav_msgs/EpisodeStatus after a step (the arguments of `fill_episode_status`
    after `build`; action NO_ACTION for the reset's status)."""
    return fill_episode_status(_status_message, *step)


# ---- the same messages as CDR bytes (dsgnav.cdr) ------------------------------------------
# Their frame ids and field offsets never change: each is one `FixedLayout.pack` (one struct
# call, CdrWriter's bytes), about a third of the CPU of writing them field by field.

_ODOMETRY = FixedLayout(
    topics.ODOM_FRAME,
    (topics.BASE_FRAME,),  # child_frame_id
    ("3d4d", 8),  # pose: position, orientation
    ("288x", 8),  # float64[36] covariance, all zero (unknown), as *_msg leave it
    ("3d3d", 8),  # twist: linear, angular
    ("288x", 8),
)
_IMU = FixedLayout(
    topics.BASE_FRAME,
    (),
    ("4d72x", 8),  # orientation, float64[9] covariance (zero)
    ("3d72x", 8),  # angular_velocity, covariance
    ("3d72x", 8),  # linear_acceleration, covariance
)
_IMAGE_HEAD = struct.Struct("<II")  # height, width
_U8 = struct.Struct("<B")
_U32 = struct.Struct("<I")
_IMAGE_HEADS: dict[tuple[str, int, int], tuple[FixedLayout, bytes]] = {}


def odometry_cdr(odom: SimOdometry, stamp_ns: int) -> bytes:
    """`odometry_msg(odom, stamp_ns)` serialised."""
    z, qw = yaw_quaternion(odom.yaw)
    return _ODOMETRY.pack(
        stamp_ns,
        float(odom.x),
        float(odom.y),
        0.0,
        0.0,
        0.0,
        z,
        qw,
        float(odom.vx),
        float(odom.vy),
        0.0,
        0.0,
        0.0,
        float(odom.wz),
    )


def imu_cdr(sample: ImuSample, yaw: float, stamp_ns: int) -> bytes:
    """`imu_msg(sample, yaw, stamp_ns)` serialised."""
    z, qw = yaw_quaternion(yaw)
    return _IMU.pack(
        stamp_ns,
        0.0,
        0.0,
        z,
        qw,
        *map(float, sample.angular_velocity),
        *map(float, sample.linear_acceleration),
    )


def _image_head(sensor: str, height: int, width: int) -> tuple[FixedLayout, bytes]:
    """The layout of an image message up to its stamp, and its constant bytes from the
    height to the pixel count (a sensor's images all have one size: built once)."""
    key = (sensor, height, width)
    got = _IMAGE_HEADS.get(key)
    if got is None:
        _, encoding, bpp, frame = IMAGE_TOPICS[sensor]
        w = CdrWriter()
        w.header(0, frame)
        n = len(w.buf)
        w.pack(_IMAGE_HEAD, 4, height, width)
        w.string(encoding)
        w.pack(_U8, 1, 0)  # is_bigendian
        w.pack(_U32, 4, width * bpp)  # step
        w.align(4)
        w.buf += _U32.pack(height * width * bpp)  # the data sequence's length
        got = _IMAGE_HEADS[key] = (FixedLayout(frame, ()), bytes(w.buf[n:]))
    return got


def image_cdr(sensor: str, image: np.ndarray, stamp_ns: int) -> bytes:
    """`image_msg(sensor, image, stamp_ns)` serialised (the pixels copied once)."""
    _, encoding, _, _ = IMAGE_TOPICS[sensor]
    dtype = np.float32 if encoding == "32FC1" else np.uint8
    head, rest = _image_head(sensor, int(image.shape[0]), int(image.shape[1]))
    pixels = memoryview(np.ascontiguousarray(image, dtype=dtype)).cast("B")
    return b"".join((head.pack(stamp_ns), rest, pixels))


def episode_status_cdr(*step: Any) -> bytes:
    """`episode_status_msg(...)` of the same arguments serialised (one struct call)."""
    return fill_episode_status(status_layout().pack, *step)


def metrics_from_status(msg: Any) -> EpisodeMetrics:
    """The EpisodeMetrics an EpisodeStatus carries (any object with the message's fields);
    exactly those of `OfficeSim.metrics` (areas and path length travel as float64)."""
    return EpisodeMetrics(
        int(msg.step),
        int(msg.targets_found),
        int(msg.targets_total),
        int(msg.collisions),
        float(msg.area_explored),
        float(msg.path_length),
        int(msg.turns),
        int(msg.target_room_steps),
        int(msg.collisions_slide),
        int(msg.collisions_blocked),
        float(msg.target_floor),
        float(msg.target_floor_covered),
    )
