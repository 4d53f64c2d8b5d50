"""The ceiling of `dsgnav bench loop`: the node graph's traffic with no work in it.

Three rclpy processes under the names, topics, QoS and lockstep protocol of `sim_node`,
`dsg_node` and `policy_node` (the launcher, the real recorder and its bag are
`dsgnav run`'s), each answering with a pre-built message: the loop's own recorded message
of each topic whose size is nearest that topic's mean (`pick_messages`). So a step costs
what rclpy and DDS cost for the same bytes (serialising, taking and deserialising the
same messages, the same subscriptions and wake-ups), and nothing of the simulator, the
scene graph or the policy; the loop's steps/s over this one's is how close the loop is to
what the middleware allows.

- sim: `reset_episode` publishes the latched ESDF slice (once), ground-truth DSG and
  EpisodeInfo, then step 0; each `command` of the current (episode, step) publishes the
  next step's odometry, IMU, images and status, stamped `start + step * step_dt`, `done`
  at `max_steps`; the same publishing order as `sim_node`.
- dsg: numbers odometry by `dsg_node.lockstep.Lockstep` and answers each with the
  observation; the accumulated DSG and its markers once a second, like `dsg_node`.
- policy: answers each observation once its step's status and its episode's info are
  here, like `policy_node`.

Run as `python -m dsgnav_lab.bench.relay ROLE --ros-args -p messages:=DIR ...`.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from dsgnav import steptime, topics
from dsgnav.ros_convert import stamp_ns, time_msg
from dsgnav.rosnode import run_node

PROG = "dsgnav-bench-relay"
ROLES = ("sim_node", "dsg_node", "policy_node")
BY_NAME = {t.name: t for t in topics.ALL_TOPICS if t.kind == "topic"}


def message_file(out_dir: Path, topic: str) -> Path:
    """Where the pre-built message of `topic` is kept (CDR bytes)."""
    return Path(out_dir) / (topic.strip("/").replace("/", "__") + ".cdr")


def pick_messages(raw: Iterable[Any], out_dir: Path) -> dict[str, int]:
    """From a bag's raw messages, keep per topic the one whose size is nearest the
    topic's mean in `out_dir`; their sizes (bytes) by topic."""
    by_topic: dict[str, list[bytes]] = {}
    for m in raw:
        by_topic.setdefault(m.topic.lstrip("/"), []).append(m.data)
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    sizes = {}
    for name, datas in by_topic.items():
        mean = sum(len(d) for d in datas) / len(datas)
        best = min(datas, key=lambda d: abs(len(d) - mean))
        message_file(out_dir, name).write_bytes(best)
        sizes[name] = len(best)
    return sizes


def _message_class(topic: topics.Topic) -> type:
    pkg, kind, name = topic.type.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _node_base():
    from rclpy.node import Node

    return Node


class _Relay:
    """What every relay role shares: its pre-built messages and publishers."""

    def __init__(self, node: Any) -> None:
        from rclpy.serialization import deserialize_message

        self.node = node
        self.dir = Path(node.declare_parameter("messages", "").value)
        self.max_steps = int(node.declare_parameter("max_steps", 400).value)
        self.dt_ns = round(float(node.declare_parameter("step_dt_s", 0.5).value) * 1e9)
        self.msgs: dict[str, Any] = {}
        self.pubs: dict[str, Any] = {}
        for name, t in BY_NAME.items():
            path = message_file(self.dir, name)
            if t.publisher == node.get_name() and path.is_file():
                cls = _message_class(t)
                self.msgs[name] = deserialize_message(path.read_bytes(), cls)
                self.pubs[name] = node.create_publisher(cls, name, topics.qos(t.qos))

    def publish(self, name: str, stamp: int) -> None:
        msg = self.msgs.get(name)
        if msg is None:
            return
        if hasattr(msg, "header"):  # a MarkerArray has none
            msg.header.stamp = time_msg(stamp)
        with steptime.phase("publish"):
            self.pubs[name].publish(msg)

    def subscribe(self, topic: topics.Topic, callback: Any) -> None:
        self.node.create_subscription(
            _message_class(topic), topic.name, callback, topics.qos(topic.qos)
        )


# sim_node's per-step order: odometry, IMU, the status, then the images
SIM_STEP_TOPICS = (
    topics.ODOM,
    topics.IMU,
    topics.EPISODE_STATUS,
    topics.RGB,
    topics.DEPTH,
    topics.SEMANTIC,
    topics.ESDF_CROP,
)


def make_sim() -> Any:
    """The sim role: resets on the service, steps on commands."""
    from dsgnav_msgs.srv import ResetEpisode

    node = _node_base()("sim_node")
    r = _Relay(node)
    state = {"episode": 0, "step": 0, "start": 0, "last": None, "slice": False}

    def publish_step() -> None:
        stamp = state["start"] + state["step"] * r.dt_ns
        state["last"] = stamp
        status = r.msgs[topics.EPISODE_STATUS.name]
        status.episode_id, status.step = state["episode"], state["step"]
        status.done = state["step"] >= r.max_steps
        for t in SIM_STEP_TOPICS:
            r.publish(t.name, stamp)

    def on_reset(request: Any, response: Any) -> Any:
        state["episode"] += 1
        state["step"] = 0
        state["start"] = 0 if state["last"] is None else state["last"] + r.dt_ns
        start = state["start"]
        if not state["slice"]:
            r.publish(topics.ESDF_SLICE.name, start)
            state["slice"] = True
        r.publish(topics.GT_DSG.name, start)
        info = r.msgs[topics.EPISODE_INFO.name]
        info.episode_id, info.seed = state["episode"], int(request.seed)
        r.publish(topics.EPISODE_INFO.name, start)
        publish_step()
        response.info, response.success, response.message = info, True, ""
        return response

    def on_command(msg: Any) -> None:
        if msg.episode_id != state["episode"] or msg.step != state["step"]:
            return
        if state["step"] >= r.max_steps:
            return
        state["step"] += 1
        publish_step()
        steptime.step()

    r.subscribe(topics.COMMAND, on_command)
    node.create_service(ResetEpisode, topics.RESET_EPISODE.name, on_reset)
    node._relay = r  # keep it alive with the node
    return node


def make_dsg() -> Any:
    """The dsg role: one observation per odometry, in lockstep."""
    from dsg_node.lockstep import Lockstep, Step

    node = _node_base()("dsg_node")
    r = _Relay(node)
    lock = Lockstep(r.dt_ns)

    def drain() -> None:
        for todo in lock.drain():
            if isinstance(todo, Step):
                obs = r.msgs[topics.GRAPH_OBSERVATION.name]
                obs.episode_id, obs.step = todo.episode_id, todo.step
                r.publish(topics.GRAPH_OBSERVATION.name, todo.pose[0])
                steptime.step()

    def on_info(msg: Any) -> None:
        lock.add_episode(msg.episode_id, stamp_ns(msg.header.stamp), msg.seed)
        drain()

    def on_ground_truth(msg: Any) -> None:
        lock.add_ground_truth(stamp_ns(msg.header.stamp), b"")
        drain()

    def on_status(msg: Any) -> None:
        if msg.done:
            lock.end_episode(msg.episode_id, stamp_ns(msg.header.stamp))

    def on_slice(msg: Any) -> None:
        lock.add_free_space(stamp_ns(msg.header.stamp), None)
        drain()

    def on_odometry(msg: Any) -> None:
        lock.add_odometry((stamp_ns(msg.header.stamp), 0.0, 0.0, 0.0))
        drain()

    last = {"stamp": 0}

    def on_timer() -> None:
        r.publish(topics.ACCUMULATED_DSG.name, last["stamp"])
        r.publish(topics.DSG_MARKERS.name, last["stamp"])

    # the same subscriptions as dsg_node, in its order
    r.subscribe(topics.EPISODE_INFO, on_info)
    r.subscribe(topics.GT_DSG, on_ground_truth)
    r.subscribe(topics.EPISODE_STATUS, on_status)
    r.subscribe(topics.ESDF_SLICE, on_slice)
    r.subscribe(topics.ODOM, on_odometry)
    node.create_timer(1.0, on_timer)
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

    def drain() -> None:
        keep = []
        for ep, step, stamp in pending:
            if ep not in seen or (step > 0 and (ep, step) not in statuses):
                keep.append((ep, step, stamp))
                continue
            if (ep, step) in answered:
                continue
            answered.add((ep, step))
            cmd = r.msgs[topics.COMMAND.name]
            cmd.episode_id, cmd.step = ep, step
            r.publish(topics.COMMAND.name, stamp)
            steptime.step()
        pending[:] = keep

    def on_observation(msg: Any) -> None:
        pending.append((int(msg.episode_id), int(msg.step), stamp_ns(msg.header.stamp)))
        drain()

    def on_info(msg: Any) -> None:
        seen.add(int(msg.episode_id))
        drain()

    def on_status(msg: Any) -> None:
        statuses.add((int(msg.episode_id), int(msg.step)))
        drain()

    r.subscribe(topics.GRAPH_OBSERVATION, on_observation)
    r.subscribe(topics.EPISODE_INFO, on_info)
    r.subscribe(topics.EPISODE_STATUS, on_status)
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
