"""dsgnav-policy: the policy as a ROS 2 node (graph observation in, discrete command out).

A thin adapter over `policy_node.policies` (the same policy objects, RNG seeding and
sampling as `dsgnav eval`), following the lockstep protocol of docs/interfaces.md:

- `episode/info` (latched) gives each episode's seed: the policy and its sampling RNG are
  reset from it (`Policy.reset(seed)`, `policy_rng(seed)`), exactly as in-process;
- each `graph_observation` is answered once with a `command` carrying its
  (`episode_id`, `step`), once the `episode/status` of that step is here too: its
  collision flag is the policy's `collided` argument, as in-process;
- without a simulator (Hydra, file sources) there is no EpisodeInfo nor status: the
  `seed` parameter seeds episode 0 and `wait_for_status:=false`.

An image policy (a visuomotor baseline's checkpoint, `policies.ImagePolicy`) reads no
graph: it subscribes to `odom` and the camera or ESDF image topics its input needs
(`policy_node.atarinet.SENSORS`), matches them to the step named by `episode/status`
(`policy_node.frames.FrameSync`: same stamps), keeps its GRU state across the steps of an
episode and resets it on a new one; it needs the simulator's status (lockstep).

Parameters: `policy` (checkpoint path | random | bump | explorer), `greedy`, `seed`,
`strict_observation` and `observation.*` (the observation this node is configured to
receive; a checkpoint trained on another one is refused with one line and exit 2),
`cmd_vel` (also publish each command as a timed geometry_msgs/Twist motion primitive for
a real base: 0.5 m forward or 8 degree turns at `cmd_vel_linear` / `cmd_vel_angular`).
Like every dsgnav node it reads them once and refuses later changes with a reason.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from rclpy.node import Node

from dsg_node.observation import ObservationConfig
from dsgnav import steptime, topics
from dsgnav.config import to_dict
from dsgnav.rosnode import ParameterError, refuse_parameter_changes, run_node

PROG = "dsgnav-policy"
_NO_PROBS = np.zeros(0, np.float32)  # DiscreteCommand.action_probs of a scripted policy

# Observation fields that change what the network sees (a checkpoint must match them);
# the reveal range / field of view and the noise of the studies may differ at evaluation.
STRUCTURAL_FIELDS = (
    "num_action_nodes",
    "action_radius",
    "free_threshold",
    "action_edge_distance",
    "traversal_distance",
    "hops",
    "prune",
    "no_hierarchy",
    "no_memory",
    "no_occlusion_check",
    "no_action_layer",
    "reveal_neighbours",
    "frontier_feature",
    "room_memory",
    "room_links",
)


@dataclass
class PolicyNodeConfig:
    """Parameters of dsgnav-policy (ROS parameters of the same names)."""

    policy: str = "random"
    """Checkpoint path, or random | bump | explorer."""
    greedy: bool = False
    """argmax actions instead of the paper's sampled actions."""
    seed: int = 0
    """Seed of episode 0 when no EpisodeInfo arrives (Hydra / file sources)."""
    strict_observation: bool = True
    """Refuse a checkpoint whose observation config differs from `observation`."""
    wait_for_status: bool = True
    """Answer step t only once the simulator's `episode/status` of step t is here (its
    collision flag is the policy's `collided`, as in-process); off without a simulator."""
    cmd_vel: bool = False
    """Also publish each command as a timed Twist motion primitive on cmd_vel."""
    cmd_vel_linear: float = 0.25
    """Forward speed of the primitive, m/s (0.5 m take 2 s)."""
    cmd_vel_angular: float = 0.5
    """Turn rate of the primitive, rad/s."""
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    """The observation this node receives (the dsg_node's `observation.*`)."""


def observation_mismatch(trained: ObservationConfig, configured: ObservationConfig) -> list[str]:
    """Structural observation fields on which a checkpoint and the node disagree."""
    a, b = to_dict(trained), to_dict(configured)
    return [
        f"{k}: trained {a[k]!r}, configured {b[k]!r}" for k in STRUCTURAL_FIELDS if a[k] != b[k]
    ]


class PolicyNode(Node):
    """Answers every graph observation with one discrete command."""

    def __init__(self, **node_kwargs) -> None:
        """`node_kwargs` go to `rclpy.node.Node` (e.g. `parameter_overrides` in-process)."""
        super().__init__("policy_node", **node_kwargs)
        from dsgnav_msgs.msg import DiscreteCommand, EpisodeInfo, EpisodeStatus, GraphObservation
        from geometry_msgs.msg import Twist

        from dsg_node import ros_convert
        from dsgnav.config import declare_ros_parameters
        from dsgnav.ros_convert import discrete_command_cdr, episode_status
        from policy_node.policies import policy_rng
        from policy_node.spec import resolve_policy

        self.conv = ros_convert
        self.command_cdr, self.episode_status = discrete_command_cdr, episode_status
        self.cfg = declare_ros_parameters(self, PolicyNodeConfig())
        spec = resolve_policy(self.cfg.policy)  # PolicySpecError: one line, as any bad value
        self.policy = spec.make(greedy=self.cfg.greedy)
        trained = spec.observation
        if trained is not None and self.cfg.strict_observation:
            bad = observation_mismatch(trained, self.cfg.observation)
            if bad:
                raise ParameterError(
                    f"policy {self.cfg.policy} was trained on another "
                    f"observation ({'; '.join(bad)})"
                )
        refuse_parameter_changes(self, PROG)
        self.needs_status = self.cfg.wait_for_status
        self.seeds: dict[int, int] = {}
        self.collided: dict[tuple[int, int], bool] = {}
        self.pending: list[tuple[int, int, int, Any]] = []  # (episode, step, stamp, obs)
        self.episode = -1
        self.rng = policy_rng(self.cfg.seed)
        self.answered: set[tuple[int, int]] = set()
        self.visual = spec.visual
        self.graph_sensors = spec.graph_sensors  # images read with the graph (frontier)
        self.by_frames = bool(self.visual or self.graph_sensors)  # matched by stamp
        q = topics.qos
        # publishers and subscriptions counted for `dsgnav bench loop` (the relay's
        # transport is checked against these counts; the publisher itself when not timed)
        counted = steptime.counted_callback
        self.pub = steptime.counted_publisher(
            self.create_publisher(DiscreteCommand, topics.COMMAND.name, q(topics.COMMAND.qos))
        )
        self.twist_pub = (
            steptime.counted_publisher(
                self.create_publisher(Twist, topics.CMD_VEL.name, q(topics.CMD_VEL.qos))
            )
            if self.cfg.cmd_vel
            else None
        )
        self._twist_timer = None
        # raw: the per-step observation and status are read from their CDR bytes
        # (`graph_observation`, `episode_status`), never built as Python messages
        if self.by_frames:
            self._subscribe_images(q)
        if not self.visual:
            self.create_subscription(
                GraphObservation,
                topics.GRAPH_OBSERVATION.name,
                counted(topics.GRAPH_OBSERVATION.name, self.on_observation),
                q(topics.GRAPH_OBSERVATION.qos),
                raw=True,
            )
        self.create_subscription(
            EpisodeInfo,
            topics.EPISODE_INFO.name,
            counted(topics.EPISODE_INFO.name, self.on_info),
            q(topics.EPISODE_INFO.qos),
        )
        self.create_subscription(
            EpisodeStatus,
            topics.EPISODE_STATUS.name,
            counted(topics.EPISODE_STATUS.name, self.on_status),
            q(topics.EPISODE_STATUS.qos),
            raw=True,
        )
        self.get_logger().info(f"policy {self.cfg.policy} ready")

    def _subscribe_images(self, q) -> None:
        """Odometry and the sensor images a policy reads (an image policy's input, or the
        images read with the graph observation: then the graph too), matched by stamp."""
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import Image

        from dsgnav.ros_convert import image_array, stamp_ns
        from policy_node.atarinet import SENSORS
        from policy_node.frames import FrameSync

        if not self.cfg.wait_for_status:
            raise ParameterError(
                f"policy {self.cfg.policy} reads the simulator's images: it steps with the "
                "simulator's episode/status (wait_for_status:=true)"
            )
        sensors = SENSORS[self.visual] if self.visual else self.graph_sensors
        self.frames = FrameSync(tuple(sensors) if self.visual else ("graph", *sensors))

        def on_odom(msg: Any) -> None:
            stamp, x, y, yaw = self.conv.odometry_pose(msg)
            self.frames.add_frame(stamp, "pose", (x, y, yaw))
            self.drain_frames()

        counted = steptime.counted_callback
        self.create_subscription(
            Odometry, topics.ODOM.name, counted(topics.ODOM.name, on_odom), q(topics.ODOM.qos)
        )
        for sensor in sensors:
            topic = topics.SENSOR_TOPICS[sensor]

            def on_image(msg: Any, sensor: str = sensor) -> None:
                self.frames.add_frame(stamp_ns(msg.header.stamp), sensor, image_array(msg))
                self.drain_frames()

            self.create_subscription(Image, topic.name, counted(topic.name, on_image), q(topic.qos))

    def drain_frames(self) -> None:
        from policy_node.atarinet import pack_observation
        from policy_node.frames import SensedGraph

        for f in self.frames.drain(lambda ep: ep in self.seeds):
            images = {k: v for k, v in f.frames.items() if k not in ("pose", "graph")}
            if self.visual:
                obs = pack_observation(self.visual, images, f.frames["pose"])
            else:
                obs = SensedGraph(f.frames["graph"], images, f.frames["pose"])
            self.decide_step(f.episode_id, f.step, f.collided, f.stamp_ns, obs)

    # ---- inputs -------------------------------------------------------------------------

    def on_info(self, msg: Any) -> None:
        self.seeds[int(msg.episode_id)] = int(msg.seed)
        if self.by_frames:
            self.drain_frames()
        else:
            self.drain()

    def on_status(self, msg: Any) -> None:
        """An EpisodeStatus, or its CDR bytes (what the raw subscription hands over)."""
        s = self.episode_status(msg)
        if self.by_frames:
            self.frames.add_status(s.stamp_ns, s.episode_id, s.step, s.collision, s.done)
            self.drain_frames()
            return
        self.collided[(s.episode_id, s.step)] = s.collision
        self.drain()

    def on_observation(self, msg: Any) -> None:
        """A GraphObservation, or its CDR bytes (what the raw subscription hands over)."""
        with steptime.phase("convert"):
            stamp, ep, obs = self.conv.graph_observation(msg)
        if self.by_frames:  # the graph is one of the step's frames
            self.frames.add_frame(stamp, "graph", obs)
            self.drain_frames()
            return
        self.pending.append((ep, obs.step, stamp, obs))
        self.drain()

    # ---- decisions ----------------------------------------------------------------------

    def ready(self, ep: int, step: int) -> bool:
        if ep not in self.seeds and not (ep == 0 and not self.seeds):
            return False  # wait for this episode's seed
        return not self.needs_status or step == 0 or (ep, step) in self.collided

    def drain(self) -> None:
        keep = []
        for item in self.pending:
            ep, step, stamp, obs = item
            if self.ready(ep, step):
                collided = bool(self.collided.get((ep, step), False)) if step > 0 else False
                self.decide_step(ep, step, collided, stamp, obs)
            else:
                keep.append(item)
        self.pending = keep

    def decide_step(self, ep: int, step: int, collided: bool, stamp: int, obs: Any) -> None:
        """Answer step `step` of episode `ep` (stamped `stamp`, ns) with one command, from
        its observation `obs` (a graph observation, or an image policy's input)."""
        if (ep, step) in self.answered:
            return
        if ep != self.episode:
            from policy_node.policies import policy_rng

            seed = self.seeds.get(ep, self.cfg.seed)
            self.policy.reset(seed)
            self.rng = policy_rng(seed)
            self.episode = ep
            self.answered = {k for k in self.answered if k[0] == ep}
            self.collided = {k: v for k, v in self.collided.items() if k[0] >= ep}
        with steptime.phase("policy"):
            action = int(self.policy.act(obs, self.rng, collided))
        self.answered.add((ep, step))
        probs = getattr(self.policy, "last_probs", None)
        value = float(getattr(self.policy, "last_value", math.nan))
        with steptime.phase("publish"):  # serialised here, published as its bytes
            self.pub.publish(
                self.command_cdr(
                    stamp, ep, step, action, _NO_PROBS if probs is None else probs, value
                )
            )
        steptime.step()
        if self.twist_pub is not None:
            self.start_primitive(action)

    # ---- optional cmd_vel motion primitive ----------------------------------------------

    def start_primitive(self, action: int) -> None:
        """Publish a Twist for as long as the primitive takes, then a zero Twist."""
        from geometry_msgs.msg import Twist

        from dsgnav.actions import FORWARD_M, TURN_RAD, Action

        tw = Twist()
        if action == Action.FORWARD:
            tw.linear.x = self.cfg.cmd_vel_linear
            duration = FORWARD_M / self.cfg.cmd_vel_linear
        else:
            sign = 1.0 if action == Action.TURN_LEFT else -1.0
            tw.angular.z = sign * self.cfg.cmd_vel_angular
            duration = TURN_RAD / self.cfg.cmd_vel_angular
        if self._twist_timer is not None:
            self._twist_timer.cancel()
        end = self.get_clock().now().nanoseconds + int(duration * 1e9)

        def tick() -> None:
            if self.get_clock().now().nanoseconds >= end:
                self.twist_pub.publish(Twist())
                self._twist_timer.cancel()
            else:
                self.twist_pub.publish(tw)

        self.twist_pub.publish(tw)
        self._twist_timer = self.create_timer(0.05, tick)


def main(args: list[str] | None = None) -> int:
    """Entry point of `dsgnav-policy` (`--ros-args -p policy:=PATH|random|bump|explorer`)."""
    return run_node(PROG, __doc__, PolicyNode, args)


if __name__ == "__main__":
    sys.exit(main())
