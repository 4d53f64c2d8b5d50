"""Message conversion every node shares: stamps, the DSG snapshot, the ESDF slice, and
the lockstep's per-step EpisodeStatus and DiscreteCommand read from (and the command
written to) their CDR bytes.

The simulator writes the ground-truth DSG and the global ESDF slice, the scene-graph node
writes its accumulated DSG and reads both: one writer per message type, from plain values
(bytes, numpy arrays, floats), so the base needs no type of the packages above it.
Message classes are imported where a message is built, so that `stamp_ns` also works
without the interface packages (offline bag tools).
"""

from __future__ import annotations

import array
from functools import cache
from typing import TYPE_CHECKING, Any

import numpy as np

from dsgnav import topics
from dsgnav.msgdef import MessageLayout, message_layout

if TYPE_CHECKING:
    from builtin_interfaces.msg import Time
    from dsgnav_msgs.msg import EsdfSlice
    from hydra_msgs.msg import DsgUpdate


def packed(values: Any, typecode: str, dtype: Any) -> array.array:
    """A message array field (`array.array` of `typecode`) holding `values` as `dtype`,
    in one copy. Assigning a numpy array to a field converts it element by element
    (`array.array(code, ndarray)`), the larger part of building a graph observation."""
    a = np.ascontiguousarray(values, dtype=dtype)
    out = array.array(typecode)
    out.frombytes(memoryview(a.reshape(-1)).cast("B"))
    if out.itemsize != a.itemsize:
        raise ValueError(f"array typecode {typecode!r} does not hold {a.dtype}")
    return out


def stamp_ns(stamp: Any) -> int:
    """Nanoseconds of a builtin_interfaces/Time (any object with sec and nanosec)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def time_msg(ns: int) -> Time:
    """builtin_interfaces/Time of a stamp in nanoseconds."""
    from builtin_interfaces.msg import Time

    sec, nsec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nsec)


IMAGE_DTYPES = {"rgb8": (np.uint8, 3), "mono8": (np.uint8, 1), "32FC1": (np.float32, 1)}
"""sensor_msgs/Image encodings the node graph publishes: numpy dtype, channels"""


def image_array(msg: Any) -> np.ndarray:
    """The pixels of a sensor_msgs/Image (rgb8 [H, W, 3] uint8, mono8 [H, W] uint8,
    32FC1 [H, W] float32), honouring its row stride and byte order; ValueError for
    another encoding or a short buffer."""
    if msg.encoding not in IMAGE_DTYPES:
        raise ValueError(f"image encoding {msg.encoding!r} is not one of {', '.join(IMAGE_DTYPES)}")
    dtype, channels = IMAGE_DTYPES[msg.encoding]
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    h, w, row = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(msg.data, np.uint8)  # bytes, array.array('B') or numpy: no copy
    if row < w * channels * dt.itemsize or data.size < h * row:
        raise ValueError(f"image {h} x {w} {msg.encoding}: {data.size} bytes, step {row}")
    rows = data[: h * row].reshape(h, row)[:, : w * channels * dt.itemsize]
    pixels = np.ascontiguousarray(rows).view(dt).astype(dtype, copy=False)
    return pixels.reshape(h, w, channels) if channels > 1 else pixels.reshape(h, w)


def dsg_update_msg(payload: bytes, stamp: int) -> DsgUpdate:
    """hydra_msgs/DsgUpdate carrying a spark_dsg binary as a full snapshot, map frame."""
    from hydra_msgs.msg import DsgUpdate

    msg = DsgUpdate()
    msg.header.stamp = time_msg(stamp)
    msg.header.frame_id = topics.MAP_FRAME
    msg.layer_contents = bytes(payload)
    msg.full_update = True
    return msg


def esdf_slice_msg(
    esdf: np.ndarray,
    resolution: float,
    origin: tuple[float, float],
    z_range: tuple[float, float],
    stamp: int,
) -> EsdfSlice:
    """dsgnav_msgs/EsdfSlice of a global ESDF grid (float32[H, W], map frame; `origin` is
    the map position of cell (0, 0), `z_range` the heights the slice was taken over)."""
    from dsgnav_msgs.msg import EsdfSlice

    esdf = np.ascontiguousarray(esdf, dtype=np.float32)
    msg = EsdfSlice()
    msg.header.stamp = time_msg(stamp)
    msg.header.frame_id = topics.MAP_FRAME
    msg.resolution = float(resolution)
    msg.origin_x, msg.origin_y = float(origin[0]), float(origin[1])
    msg.z_min, msg.z_max = float(z_range[0]), float(z_range[1])
    msg.height, msg.width = int(esdf.shape[0]), int(esdf.shape[1])
    msg.data = esdf.ravel()
    return msg


# ---- the lockstep's small per-step messages as CDR bytes (dsgnav.msgdef) ----------------
# EpisodeStatus goes from sim_node to dsg_node, policy_node and the launcher, and
# DiscreteCommand from policy_node to sim_node, every step: each reader takes the bytes
# (a raw subscription) and reads the fields it needs here, rather than having rclpy build
# the Python message (its generated setters check every field: about as much CPU as a
# node's own work on a step, `dsgnav bench loop`). Their layouts, and the views read from
# them (`StatusView`, `CommandView`: the .msg's field names), are generated from the
# installed .msg files at first use: a field edited there is a field edited here.


@cache
def status_layout() -> MessageLayout:
    """dsgnav_msgs/EpisodeStatus in the map frame, as sim_node stamps it (writing:
    `sim_node.ros_convert.episode_status_cdr`; reading: `episode_status`)."""
    return message_layout("dsgnav_msgs/msg/EpisodeStatus", topics.MAP_FRAME)


@cache
def command_layout() -> MessageLayout:
    """dsgnav_msgs/DiscreteCommand in base_link, as policy_node stamps it (writing:
    `discrete_command_cdr`; reading: `discrete_command`)."""
    return message_layout("dsgnav_msgs/msg/DiscreteCommand", topics.BASE_FRAME)


if TYPE_CHECKING:
    StatusView = Any  # status_layout().view: stamp_ns, then EpisodeStatus's fields
    CommandView = Any  # command_layout().view: stamp_ns, then DiscreteCommand's fields


def __getattr__(name: str) -> Any:
    """`StatusView` and `CommandView`, generated from the installed .msg at first use (so
    that this module imports without the interface packages)."""
    if name == "StatusView":
        return status_layout().view
    if name == "CommandView":
        return command_layout().view
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _view(layout: MessageLayout, msg: Any) -> Any:
    """The view of a message of `layout`: its CDR bytes (a raw subscription's message,
    read without building the Python message, in one struct call for the layout's frame
    id) or the message itself (rclpy reads bytes in another encapsulation)."""
    if isinstance(msg, bytes | bytearray | memoryview):
        view = layout.read(msg)
        if view is not None:
            return view
        msg = _deserialize(bytes(msg), layout.type_name.rsplit("/", 1)[-1])
    return layout.view_of(msg)


def episode_status(msg: Any) -> StatusView:
    """The StatusView of an EpisodeStatus (`_view`: its bytes or the message)."""
    return _view(status_layout(), msg)


def discrete_command(msg: Any) -> CommandView:
    """The CommandView of a DiscreteCommand (`_view`: its bytes or the message)."""
    return _view(command_layout(), msg)


def discrete_command_cdr(
    stamp: int, episode_id: int, step: int, action: int, probs: Any, value: float
) -> bytes:
    """dsgnav_msgs/DiscreteCommand (frame base_link, stamp in ns) serialised, as rclpy
    would serialise the message of these fields (`probs`: float32 values, may be empty)."""
    return command_layout().pack(
        stamp,
        episode_id=int(episode_id),
        step=int(step),
        action=int(action),
        action_probs=probs,
        value=float(value),
    )


def _deserialize(data: bytes, type_name: str) -> Any:
    """A dsgnav_msgs message of bytes in another CDR encapsulation (rclpy reads them)."""
    import dsgnav_msgs.msg
    from rclpy.serialization import deserialize_message

    return deserialize_message(data, getattr(dsgnav_msgs.msg, type_name))
