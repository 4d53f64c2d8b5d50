"""The ceiling of `dsgnav bench loop`: the node graph's transport with no work in it.

Three rclpy processes under the names, topics, QoS, executor (`dsgnav.rosnode.run_node`)
and lockstep protocol of `sim_node`, `dsg_node` and `policy_node` (the launcher, the real
recorder and its bag are `dsgnav run`'s). Each role publishes and takes per step what its
node does, in the node's mode: CDR bytes (a raw publish, a raw subscription) or a message
(rclpy serialises it, or builds it on the take):

- sim: publishes odom, imu, episode/status, then the images as bytes, and at each
  `reset_episode` esdf/slice (once), dsg/ground_truth and episode/info as messages;
  takes command as bytes and steps on the one of the current (episode, step);
- dsg: takes episode/info, dsg/ground_truth and esdf/slice as messages, episode/status
  and odom as bytes; numbers odometry by `dsg_node.lockstep.Lockstep` and answers each
  with graph_observation as bytes; publishes dsg/accumulated and dsg/markers as messages;
- policy: takes graph_observation and episode/status as bytes, episode/info as a message;
  answers each observation with command as bytes once its step's status and its
  episode's info are here.

The bytes are the loop's own: every message the loop's recorder took, each published for
the same stamp as in the loop (the relay's step clock is the nodes', and its episodes run
the loop's lengths: `plan.json`), so the same bytes go through DDS and into the
recorder's chunks (the same compression work too). A message the loop's bag lacks (one it
dropped) is replaced by its topic's message nearest the mean size from below with this
step's stamp (and ids, `done`) written in (`_Stamped`; the status by the nodes' own
writer). What the nodes publish as messages goes out as the Python message of the
recorded bytes. Reading: the views the nodes read (`episode_status`, `discrete_command`),
of the odometry and the observation only their stamp and ids (the nodes read the pose and
the graph). The accumulated DSG and its markers go out after the observation whose stamp
the loop's carried (dsg_node publishes them from a 1 s timer): the same count at any rate.

So a step costs what the transport of this traffic costs (the same publishes and takes of
the same bytes: counted by `dsgnav.steptime` in both runs and compared by `dsgnav bench
loop`) and none of the simulator, the scene graph or the policy: a floor under the loop's
step time, and its steps/s a ceiling over the loop's.

Run as `python -m dsgnav_lab.bench.relay ROLE --ros-args -p messages:=DIR ...`.
"""

from __future__ import annotations

import importlib
import json
import struct
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from dsgnav import steptime, topics
from dsgnav.cdr import CdrReader
from dsgnav.ros_convert import (
    command_layout,
    discrete_command,
    discrete_command_cdr,
    episode_status,
    stamp_ns,
    status_layout,
    time_msg,
)
from dsgnav.rosnode import run_node

PROG = "dsgnav-bench-relay"
ROLES = ("sim_node", "dsg_node", "policy_node")
BY_NAME = {t.name: t for t in topics.ALL_TOPICS if t.kind == "topic"}
PLAN = "plan.json"
# what the nodes publish as CDR bytes (`*_cdr`); every other topic as a message
RAW_PUBLISHED = frozenset(
    t.name
    for t in (
        topics.ODOM,
        topics.IMU,
        topics.EPISODE_STATUS,
        topics.RGB,
        topics.DEPTH,
        topics.SEMANTIC,
        topics.ESDF_CROP,
        topics.GRAPH_OBSERVATION,
        topics.COMMAND,
    )
)
_NS = 1_000_000_000
_HEAD = struct.Struct("<4siI")  # encapsulation, header stamp sec, nanosec
_IDS = struct.Struct("<QI")  # GraphObservation.episode_id, step (after the header)
_LEN = struct.Struct("<I")  # a message's length in a `write_messages` file


def message_file(out_dir: Path, topic: str, suffix: str = ".cdr") -> Path:
    """Where the fallback message of `topic` is kept (CDR bytes); with `suffix` ".all",
    every recorded message of it (`write_messages`)."""
    return Path(out_dir) / (topic.strip("/").replace("/", "__") + suffix)


def write_messages(path: Path, datas: Iterable[bytes]) -> None:
    """Messages to one file, each its uint32 length then its bytes (`read_messages`)."""
    with open(path, "wb") as f:
        for d in datas:
            f.write(_LEN.pack(len(d)))
            f.write(d)


def read_messages(path: Path) -> list[bytes]:
    """The messages of a `write_messages` file, in order."""
    data, out, pos = Path(path).read_bytes(), [], 0
    while pos < len(data):
        (n,) = _LEN.unpack_from(data, pos)
        out.append(data[pos + 4 : pos + 4 + n])
        pos += 4 + n
    return out


def pick_messages(
    raw: Iterable[Any], out_dir: Path, episode_steps: Sequence[int] = ()
) -> dict[str, int]:
    """From a bag's raw messages, in `out_dir`: per topic every message (`NAME.all`, what
    the relay sends) and, as the fallback for one the bag lacks, the one whose size is
    nearest the topic's mean without being above it (`NAME.cdr`: no more bytes than the
    loop's); `plan.json`, the episodes' lengths. The fallbacks' sizes (bytes) by topic."""
    by_topic: dict[str, list[bytes]] = {}
    for m in raw:
        by_topic.setdefault(m.topic.lstrip("/"), []).append(m.data)
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    sizes = {}
    for name, datas in by_topic.items():
        mean = sum(len(d) for d in datas) / len(datas)
        best = min((d for d in datas if len(d) <= mean), key=lambda d: mean - len(d))
        message_file(out_dir, name).write_bytes(best)
        write_messages(message_file(out_dir, name, ".all"), datas)
        sizes[name] = len(best)
    plan = {"episode_steps": [int(s) for s in episode_steps]}
    (Path(out_dir) / PLAN).write_text(json.dumps(plan))
    return sizes


def _stamp_of(data: bytes) -> int:
    _, sec, nsec = _HEAD.unpack_from(data)
    return sec * _NS + nsec


def _message_class(topic: topics.Topic) -> type:
    pkg, kind, name = topic.type.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _node_base():
    from rclpy.node import Node

    return Node


class _Stamped:
    """A recorded message's CDR bytes with a new header stamp (and with `ids`, a new
    GraphObservation episode id and step): the parts around them cut once, each message
    one join (the one copy a node's writer makes too)."""

    __slots__ = ("enc", "mid", "rest", "ids")

    def __init__(self, data: bytes, ids: bool = False) -> None:
        self.enc, self.ids = data[:4], ids
        if ids:
            r = CdrReader(data)
            r.header()
            at = r.pos + (-(r.pos - 4) % 8)  # the uint64 episode_id's alignment
            self.mid, self.rest = data[_HEAD.size : at], data[at + _IDS.size :]
        else:
            self.mid, self.rest = b"", data[_HEAD.size :]

    def build(self, stamp: int, episode_id: int = 0, step: int = 0) -> bytes:
        head = _HEAD.pack(self.enc, *divmod(stamp, _NS))
        if self.ids:
            return b"".join((head, self.mid, _IDS.pack(episode_id, step), self.rest))
        return head + self.rest


class _Relay:
    """What every relay role shares: the loop's messages of its topics by stamp, their
    fallbacks, its publishers and the plan."""

    def __init__(self, node: Any) -> None:
        from rclpy.serialization import deserialize_message

        self.node = node
        self.dir = Path(node.declare_parameter("messages", "").value)
        self.max_steps = int(node.declare_parameter("max_steps", 400).value)
        self.dt_ns = round(float(node.declare_parameter("step_dt_s", 0.5).value) * 1e9)
        plan_file = self.dir / PLAN
        plan = json.loads(plan_file.read_text()) if plan_file.is_file() else {}
        self.episode_steps: list[int] = plan.get("episode_steps", [])
        self.data: dict[str, bytes] = {}  # the fallback's bytes
        self.msgs: dict[str, Any] = {}  # the fallback message (topics published as messages)
        self.by_stamp: dict[str, dict[int, Any]] = {}  # the loop's bytes / messages
        self.in_order: dict[str, list[Any]] = {}  # the loop's messages of a topic, in order
        self.pubs: dict[str, Any] = {}
        for name, t in BY_NAME.items():
            path = message_file(self.dir, name)
            if t.publisher != node.get_name() or not path.is_file():
                continue
            cls = _message_class(t)
            self.data[name] = path.read_bytes()
            every = message_file(self.dir, name, ".all")
            recorded = read_messages(every) if every.is_file() else []
            if name not in RAW_PUBLISHED:
                self.msgs[name] = deserialize_message(self.data[name], cls)
                recorded = [deserialize_message(d, cls) for d in recorded]
                if hasattr(self.msgs[name], "header"):  # a MarkerArray has none
                    self.by_stamp[name] = {stamp_ns(m.header.stamp): m for m in recorded}
            else:
                self.by_stamp[name] = {_stamp_of(d): d for d in recorded}
            self.in_order[name] = recorded
            self.pubs[name] = steptime.counted_publisher(
                node.create_publisher(cls, name, topics.qos(t.qos))
            )
        self.stamped = {
            name: _Stamped(self.data[name], ids=name == topics.GRAPH_OBSERVATION.name)
            for name in self.pubs
            if name in RAW_PUBLISHED
        }

    def steps_of(self, episode: int) -> int:
        """The length of episode `episode` (1, 2, ...): the loop's, else `max_steps`."""
        if 0 < episode <= len(self.episode_steps):
            return self.episode_steps[episode - 1]
        return self.max_steps

    def raw(self, name: str, stamp: int, episode_id: int = 0, step: int = 0) -> bytes:
        """The loop's bytes of `name` for `stamp`, else the fallback's with this stamp (and
        the observation's ids) written in."""
        got = self.by_stamp[name].get(stamp)
        return got if got is not None else self.stamped[name].build(stamp, episode_id, step)

    def publish_message(self, name: str, stamp: int, msg: Any = None) -> Any:
        """Publish `msg`, else the loop's message of `name` for `stamp`, else the fallback
        stamped (rclpy serialises it); the message (None: the loop had none)."""
        if msg is None:
            msg = self.by_stamp.get(name, {}).get(stamp)
        if msg is None:
            msg = self.msgs.get(name)
            if msg is None:
                return None
            if hasattr(msg, "header"):  # a MarkerArray has none
                msg.header.stamp = time_msg(stamp)
        with steptime.phase("publish"):
            self.pubs[name].publish(msg)
        return msg

    def subscribe(self, topic: topics.Topic, callback: Any, raw: bool = False) -> None:
        """A subscription of `topic` as its node has it (`raw`: its callback gets bytes)."""
        self.node.create_subscription(
            _message_class(topic),
            topic.name,
            steptime.counted_callback(topic.name, callback),
            topics.qos(topic.qos),
            raw=raw,
        )


# sim_node's per-step order: odometry, IMU, the status, then the images
SIM_STEP_TOPICS = (topics.ODOM.name, topics.IMU.name)
SIM_IMAGE_TOPICS = (topics.RGB.name, topics.DEPTH.name, topics.SEMANTIC.name, topics.ESDF_CROP.name)


def make_sim() -> Any:
    """The sim role: resets on the service, steps on commands."""
    from dsgnav_msgs.srv import ResetEpisode

    node = _node_base()("sim_node")
    r = _Relay(node)
    state = {"episode": 0, "step": 0, "start": 0, "last": None, "slice": False}
    pack_status = status_layout().pack
    status_name = topics.EPISODE_STATUS.name
    status_pub = r.pubs.get(status_name)
    status_fields = {}
    if status_pub is not None:
        view = status_layout().read(r.data[status_name])
        status_fields = dict(zip(view._fields[1:], view[1:], strict=True))
    small = [(r.pubs[n], r.by_stamp[n].get, n) for n in SIM_STEP_TOPICS if n in r.stamped]
    images = [(r.pubs[n], r.by_stamp[n].get, n) for n in SIM_IMAGE_TOPICS if n in r.stamped]

    def status_of(stamp: int) -> bytes:
        """The loop's status of this stamp, else the fallback's with this step in it."""
        got = r.by_stamp[status_name].get(stamp)
        if got is None:
            episode, step = state["episode"], state["step"]
            done = step >= r.steps_of(episode)
            status_fields.update(episode_id=episode, step=step, done=done)
            got = pack_status(stamp, **status_fields)
        return got

    def publish_step() -> None:
        stamp = state["start"] + state["step"] * r.dt_ns
        state["last"] = stamp
        with steptime.phase("convert"):  # looked up (built only for a message not in the bag)
            out = [(pub, get(stamp) or r.raw(n, stamp)) for pub, get, n in small]
            if status_pub is not None:
                out.append((status_pub, status_of(stamp)))
        with steptime.phase("publish"):
            for pub, msg in out:
                pub.publish(msg)
        with steptime.phase("convert"):
            out = [(pub, get(stamp) or r.raw(n, stamp)) for pub, get, n in images]
        with steptime.phase("publish"):
            for pub, msg in out:
                pub.publish(msg)

    def on_reset(request: Any, response: Any) -> Any:
        state["episode"] += 1
        state["step"] = 0
        state["start"] = 0 if state["last"] is None else state["last"] + r.dt_ns
        start = state["start"]
        if not state["slice"]:
            r.publish_message(topics.ESDF_SLICE.name, start)
            state["slice"] = True
        r.publish_message(topics.GT_DSG.name, start)
        name = topics.EPISODE_INFO.name
        info = r.by_stamp.get(name, {}).get(start)
        if info is None and name in r.msgs:  # not in the loop's bag: the fallback, this one's
            info = r.msgs[name]
            info.header.stamp = time_msg(start)
            info.episode_id, info.seed = state["episode"], int(request.seed)
        r.publish_message(name, start, info)
        publish_step()
        response.info, response.success, response.message = info, True, ""
        return response

    def on_command(msg: bytes) -> None:
        cmd = discrete_command(msg)
        if cmd.episode_id != state["episode"] or cmd.step != state["step"]:
            return
        if state["step"] >= r.steps_of(state["episode"]):
            return
        state["step"] += 1
        publish_step()
        steptime.step()

    r.subscribe(topics.COMMAND, on_command, raw=True)
    node.create_service(ResetEpisode, topics.RESET_EPISODE.name, on_reset)
    node._relay = r  # keep it alive with the node
    return node


def make_dsg() -> Any:
    """The dsg role: one observation per odometry, in lockstep."""
    from dsg_node.lockstep import Lockstep, Step

    node = _node_base()("dsg_node")
    r = _Relay(node)
    lock = Lockstep(r.dt_ns)
    obs_name = topics.GRAPH_OBSERVATION.name
    obs_pub = r.pubs.get(obs_name)
    # the markers go out with the accumulated DSG, the i-th with the i-th, as dsg_node's timer
    timed = list(r.by_stamp.get(topics.ACCUMULATED_DSG.name, {}))
    markers = dict(zip(timed, r.in_order.get(topics.DSG_MARKERS.name, ()), strict=False))
    timed_stamps = set(timed)

    def drain() -> None:
        for todo in lock.drain():
            if isinstance(todo, Step):
                stamp = todo.pose[0]
                if obs_pub is not None:
                    with steptime.phase("convert"):
                        msg = r.raw(obs_name, stamp, todo.episode_id, todo.step)
                    with steptime.phase("publish"):
                        obs_pub.publish(msg)
                steptime.step()
                if stamp in timed_stamps:  # where the loop's timer published them
                    r.publish_message(topics.ACCUMULATED_DSG.name, stamp)
                    if stamp in markers:
                        r.publish_message(topics.DSG_MARKERS.name, stamp, markers[stamp])

    def on_info(msg: Any) -> None:
        lock.add_episode(msg.episode_id, stamp_ns(msg.header.stamp), msg.seed)
        drain()

    def on_ground_truth(msg: Any) -> None:
        lock.add_ground_truth(stamp_ns(msg.header.stamp), b"")
        drain()

    def on_status(msg: bytes) -> None:
        status = episode_status(msg)
        if status.done:
            lock.end_episode(status.episode_id, status.stamp_ns)

    def on_slice(msg: Any) -> None:
        lock.add_free_space(stamp_ns(msg.header.stamp), None)
        drain()

    def on_odometry(msg: bytes) -> None:
        lock.add_odometry((_stamp_of(msg), 0.0, 0.0, 0.0))
        drain()

    # the same subscriptions as dsg_node (reveal, esdf), in its order and modes
    r.subscribe(topics.EPISODE_INFO, on_info)
    r.subscribe(topics.GT_DSG, on_ground_truth)
    r.subscribe(topics.EPISODE_STATUS, on_status, raw=True)
    r.subscribe(topics.ESDF_SLICE, on_slice)
    r.subscribe(topics.ODOM, on_odometry, raw=True)
    node._relay = r
    return node


def make_policy() -> Any:
    """The policy role: one command per observation, once its status is here."""
    node = _node_base()("policy_node")
    r = _Relay(node)
    seen: set[int] = set()
    statuses: set[tuple[int, int]] = set()
    answered: set[tuple[int, int]] = set()
    pending: list[tuple[int, int, int]] = []  # (episode, step, stamp)
    pub = r.pubs.get(topics.COMMAND.name)
    command = None if pub is None else command_layout().read(r.data[topics.COMMAND.name])
    recorded = r.by_stamp.get(topics.COMMAND.name, {})

    def drain() -> None:
        keep = []
        for ep, step, stamp in pending:
            if ep not in seen or (step > 0 and (ep, step) not in statuses):
                keep.append((ep, step, stamp))
                continue
            if (ep, step) in answered:
                continue
            answered.add((ep, step))
            if command is not None:
                with steptime.phase("publish"):  # the loop's, else built as policy_node does
                    msg = recorded.get(stamp)
                    if msg is None:
                        c = command
                        msg = discrete_command_cdr(
                            stamp, ep, step, c.action, c.action_probs, c.value
                        )
                    pub.publish(msg)
            steptime.step()
        pending[:] = keep

    def on_observation(msg: bytes) -> None:
        cdr = CdrReader(msg)
        stamp, _ = cdr.header()
        ep, step = cdr.unpack(_IDS, 8)
        pending.append((ep, step, stamp))
        drain()

    def on_info(msg: Any) -> None:
        seen.add(int(msg.episode_id))
        drain()

    def on_status(msg: bytes) -> None:
        s = episode_status(msg)
        statuses.add((s.episode_id, s.step))
        drain()

    # the same subscriptions as policy_node (a graph policy), in its order and modes
    r.subscribe(topics.GRAPH_OBSERVATION, on_observation, raw=True)
    r.subscribe(topics.EPISODE_INFO, on_info)
    r.subscribe(topics.EPISODE_STATUS, on_status, raw=True)
    node._relay = r
    return node


MAKERS = {"sim_node": make_sim, "dsg_node": make_dsg, "policy_node": make_policy}


def main(argv: list[str] | None = None) -> int:
    """`python -m dsgnav_lab.bench.relay ROLE --ros-args ...`."""
    argv = list(sys.argv if argv is None else argv)
    if len(argv) < 2 or argv[1] not in MAKERS:
        print(f"{PROG}: error: the first argument is one of {', '.join(ROLES)}", file=sys.stderr)
        return 2
    role = argv.pop(1)
    return run_node(PROG, __doc__ or "", MAKERS[role], argv)


if __name__ == "__main__":
    sys.exit(main())
