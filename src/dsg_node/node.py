"""dsg_node as a ROS 2 node (`dsgnav-dsg`): the graph observation of every step.

A thin adapter around `dsg_node.observation.ObservationBuilder`:

- `source:=reveal` (default, the simulation): the ground-truth DSG (`dsg/ground_truth`,
  transient local) is revealed as the robot looks around. The node follows the lockstep
  protocol of docs/interfaces.md: it resets the builder on each new `episode/info` (graph
  = the ground truth stamped with the episode's start, free space = the latest
  `esdf/slice` not newer than it, seed = `EpisodeInfo.seed`), queues odometry until the
  EpisodeInfo it belongs to is known, drops odometry older than the current episode, and
  numbers steps `round((odom.stamp - info.stamp) / step_dt_s)` (`dsg_node.lockstep`).
- `source:=hydra`: Hydra's full snapshots on `/hydra/backend/dsg` (volatile, as Hydra
  publishes), taken as observed; `source:=file:PATH`: a spark_dsg file. With no
  EpisodeInfo, every odometry is one step (counted from the first), episode_id 0, and the
  `seed` parameter seeds the observation noise.

Free space (`free_space`): `esdf` (the `esdf/slice` topic), `occupancy` (a
`nav_msgs/OccupancyGrid` by distance transform) or `place_balls` (the union of the
graph's place balls); `auto` picks esdf for reveal and place_balls otherwise. Odometry
(in `odom`) is moved to `map` by the fixed offset `map_from_odom.{x,y,yaw}`.

Every `publish_period_s` the accumulated observed DSG goes out as a `hydra_msgs/DsgUpdate`
and as a `visualization_msgs/MarkerArray`. Every ObservationConfig field is a parameter
`observation.<field>`.
"""

from __future__ import annotations

import math
import sys

from rclpy.node import Node

from dsg_node.lockstep import Lockstep, Pose, Start, Step
from dsgnav import steptime
from dsgnav.ros_convert import episode_status, stamp_ns
from dsgnav.rosnode import ParameterError, refuse_parameter_changes, run_node
from dsgnav.steptime import counted_callback, counted_publisher, phase

PROG = "dsgnav-dsg"
FREE_SPACES = ("auto", "esdf", "occupancy", "place_balls")
DEFAULT_STEP_DT_S = 0.5  # SimConfig.step_dt_s (dsg_node must not import sim_node)
WAIT_LOG_S = 5.0  # how often a real source says what it still waits for


class DsgNode(Node):
    """Builds and publishes the GraphObservation of every odometry message."""

    def __init__(self, **node_kwargs) -> None:
        """`node_kwargs` go to `rclpy.node.Node` (e.g. `parameter_overrides` in-process)."""
        super().__init__("dsg_node", **node_kwargs)
        from dsgnav_msgs.msg import EpisodeInfo, EpisodeStatus, EsdfSlice
        from dsgnav_msgs.msg import GraphObservation as GraphObservationMsg
        from hydra_msgs.msg import DsgUpdate
        from nav_msgs.msg import OccupancyGrid, Odometry
        from visualization_msgs.msg import MarkerArray

        from dsg_node import ros_convert
        from dsg_node.labels import LabelMap
        from dsg_node.observation import ObservationBuilder, ObservationConfig
        from dsgnav import topics
        from dsgnav.config import ConfigError, declare_ros_parameters

        self.conv = ros_convert
        source = self.declare_parameter("source", "reveal").value
        free_space = self.declare_parameter("free_space", "auto").value
        odom_topic = self.declare_parameter("odom_topic", "").value or topics.ODOM.name
        self.offset = tuple(
            float(self.declare_parameter(f"map_from_odom.{k}", 0.0).value)
            for k in ("x", "y", "yaw")
        )
        period = float(self.declare_parameter("publish_period_s", 1.0).value)
        self.seed = int(self.declare_parameter("seed", 0).value)
        self.step_dt_ns = round(
            float(self.declare_parameter("step_dt_s", DEFAULT_STEP_DT_S).value) * 1e9
        )
        label_map_path = self.declare_parameter("label_map", "").value
        try:
            self.config = declare_ros_parameters(self, ObservationConfig(), "observation.")
        except ConfigError as e:
            raise ParameterError(str(e)) from e
        try:
            self.label_map = LabelMap.load(label_map_path) if label_map_path else None
        except (OSError, ValueError) as e:
            raise ParameterError(f"label_map: {e}") from e
        if source not in ("reveal", "hydra") and not source.startswith("file:"):
            raise ParameterError(f"source: {source!r} is not reveal, hydra or file:PATH")
        if free_space not in FREE_SPACES:
            raise ParameterError(f"free_space: {free_space!r} is not one of {list(FREE_SPACES)}")
        if self.step_dt_ns <= 0:
            raise ParameterError("step_dt_s: must be positive")
        if free_space == "auto":
            free_space = "esdf" if source == "reveal" else "place_balls"
        self.source_kind = source.split(":", 1)[0]
        self.free_space_kind = free_space
        refuse_parameter_changes(self, PROG)

        self.builder = ObservationBuilder(self.config)
        self.ready = False  # builder reset for the current graph / episode
        self.graph = None  # SceneGraph being observed
        self.free_space = None  # latest free space (hydra / file sources)
        self.gt_cache: tuple[bytes, object] | None = None  # last parsed (payload, SceneGraph)
        # reveal: the lockstep protocol's bookkeeping (free space: EsdfSlice message or
        # EsdfFreeSpace); hydra / file: only the latest odometry waits for graph and space
        self.lockstep = (
            Lockstep(self.step_dt_ns, needs_free_space=free_space != "place_balls")
            if self.source_kind == "reveal"
            else None
        )
        self.waiting: Pose | None = None
        self.dirty = False
        self.last_obs = None  # the latest observation, its map pose and stamp (markers)
        self.last_pose = None
        self.last_stamp = 0

        step_q, latched_q = topics.qos(topics.STEP_QOS), topics.qos(topics.LATCHED_QOS)

        # every publisher and subscription counted for `dsgnav bench loop` (the relay's
        # transport is checked against these counts; the publisher itself when not timed)
        def pub(*args):
            return counted_publisher(self.create_publisher(*args))

        self.obs_pub = pub(GraphObservationMsg, topics.GRAPH_OBSERVATION.name, step_q)
        self.dsg_pub = pub(DsgUpdate, topics.ACCUMULATED_DSG.name, latched_q)
        self.marker_pub = pub(MarkerArray, topics.DSG_MARKERS.name, latched_q)

        def sub(msg_type, name, callback, qos, raw=False):
            return self.create_subscription(
                msg_type, name, counted_callback(name, callback), qos, raw=raw
            )

        # Episode state first: when an EpisodeInfo and the odometry of its step 0 are ready
        # in the same wait, the executor serves subscriptions in creation order.
        self.subs = []
        if self.source_kind == "reveal":
            self.subs += [
                sub(EpisodeInfo, topics.EPISODE_INFO.name, self.on_episode_info, latched_q),
                sub(DsgUpdate, topics.GT_DSG.name, self.on_ground_truth, latched_q),
                sub(  # raw: only `done` is read (`episode_status`)
                    EpisodeStatus,
                    topics.EPISODE_STATUS.name,
                    self.on_episode_status,
                    step_q,
                    raw=True,
                ),
            ]
        elif self.source_kind == "hydra":
            self.subs.append(
                sub(
                    DsgUpdate,
                    topics.HYDRA_DSG.name,
                    self.on_hydra_dsg,
                    topics.qos(topics.HYDRA_QOS),
                )
            )
        if free_space == "esdf":
            self.subs.append(sub(EsdfSlice, topics.ESDF_SLICE.name, self.on_esdf_slice, latched_q))
        elif free_space == "occupancy":
            self.subs.append(
                sub(OccupancyGrid, topics.OCCUPANCY.name, self.on_occupancy, latched_q)
            )
        # raw: the pose is read from the bytes (conv.odometry_pose), not from a Python message
        self.subs.append(sub(Odometry, odom_topic, self.on_odometry, step_q, raw=True))
        self.timer = self.create_timer(period, self.on_publish_timer) if period > 0 else None
        self.odom_topic = self.resolve_topic_name(odom_topic)
        self.odom_count = 0
        self.graph_topic = self.resolve_topic_name(topics.HYDRA_DSG.name)
        if self.source_kind != "reveal":  # a robot's topics may be misnamed: say so
            self.wait_timer = self.create_timer(WAIT_LOG_S, self.on_wait_timer)
        if self.source_kind == "file":
            path = source.split(":", 1)[1]
            from dsg_node.check import GraphFileError, load_graph_file

            try:
                graph = load_graph_file(path, self.label_map)
            except GraphFileError as e:  # unreadable or unobservable: one clear line
                raise ParameterError(f"source: {e}") from e
            self.set_graph(graph)
        self.get_logger().info(f"source {source}, free space {free_space}, odometry {odom_topic}")

    # ---- inputs -------------------------------------------------------------------------

    def on_esdf_slice(self, msg) -> None:
        if self.lockstep is not None:
            self.lockstep.add_free_space(stamp_ns(msg.header.stamp), msg)  # converted at start
        else:
            self.set_free_space(self.conv.free_space_from_esdf_slice(msg))
        self.drain()

    def on_occupancy(self, msg) -> None:
        try:
            fs = self.conv.free_space_from_occupancy(msg)
        except ValueError as e:
            self.get_logger().error(str(e))
            return
        if self.lockstep is not None:
            self.lockstep.add_free_space(stamp_ns(msg.header.stamp), fs)
        else:
            self.set_free_space(fs)
        self.drain()

    def on_ground_truth(self, msg) -> None:
        self.lockstep.add_ground_truth(stamp_ns(msg.header.stamp), self.conv.dsg_payload(msg))
        self.drain()

    def on_episode_info(self, msg) -> None:
        self.lockstep.add_episode(msg.episode_id, stamp_ns(msg.header.stamp), msg.seed)
        self.drain()

    def on_episode_status(self, msg) -> None:
        """Remember the end of the current episode: later odometry waits for a new info.
        `msg`: an EpisodeStatus or its CDR bytes (what the raw subscription hands over)."""
        status = episode_status(msg)
        if status.done:
            self.lockstep.end_episode(status.episode_id, status.stamp_ns)

    def on_hydra_dsg(self, msg) -> None:
        try:
            graph = self.conv.scene_graph_from_msg(msg, self.label_map)
        except Exception as e:  # noqa: BLE001 - a bad snapshot must not stop the node
            self.get_logger().error(f"unreadable DsgUpdate: {e}")
            return
        self.set_graph(graph)

    def on_wait_timer(self) -> None:
        """Every few seconds until the first observation: what the node still waits for."""
        if self.ready:
            self.wait_timer.cancel()
            return
        if self.odom_count == 0:
            self.get_logger().warning(f"waiting for odometry on {self.odom_topic} (none yet)")
        elif self.graph is None:
            self.get_logger().warning(f"waiting for a scene graph on {self.graph_topic}")
        elif self.free_space is None:
            self.get_logger().warning(f"waiting for free space ({self.free_space_kind})")

    def on_odometry(self, msg) -> None:
        """A nav_msgs/Odometry, or its CDR bytes (what the subscription hands over)."""
        self.odom_count += 1
        stamp, x, y, yaw = self.conv.odometry_pose(msg)
        ox, oy, oyaw = self.offset
        if ox or oy or oyaw:
            c, s = math.cos(oyaw), math.sin(oyaw)
            x, y = ox + c * x - s * y, oy + s * x + c * y
            yaw = math.atan2(math.sin(yaw + oyaw), math.cos(yaw + oyaw))
        if self.lockstep is not None:
            self.lockstep.add_odometry((stamp, x, y, yaw))
        elif self.waiting is None or stamp >= self.waiting[0]:
            self.waiting = (stamp, x, y, yaw)  # the latest pose, until graph and space are here
        self.drain()

    # ---- graph and free space for the hydra / file sources ------------------------------

    def set_graph(self, graph) -> None:
        """A new full snapshot, taken as observed (the step count goes on)."""
        from dsg_node.free_space import PlaceBallFreeSpace

        self.graph = graph
        if self.free_space_kind == "place_balls":
            rows = graph.layer == 3
            try:
                self.free_space = PlaceBallFreeSpace(graph.position[rows], graph.clearance[rows])
            except ValueError as e:
                self.get_logger().error(f"no free space from this graph: {e}")
                return
        if self.ready:
            self.builder.source.replace(graph)
            self.builder.free_space = self.free_space
        self.drain()

    def set_free_space(self, fs) -> None:
        self.free_space = fs
        if self.ready:
            self.builder.free_space = fs

    # ---- the step -----------------------------------------------------------------------

    def drain(self) -> None:
        """Observe every queued odometry whose episode (and its inputs) is known."""
        if self.lockstep is None:
            self.drain_observed()
            return
        for todo in self.lockstep.drain():
            if isinstance(todo, Step):
                self.observe(todo.episode_id, todo.step, *todo.pose)
            else:
                self.start_episode(todo)

    def drain_observed(self) -> None:
        """Hydra / file: each odometry is the next step of episode 0, once the builder has a
        graph and free space."""
        if self.waiting is None:
            return
        if not self.ready:
            if self.graph is None or self.free_space is None:
                return  # keep only the latest pose until both are known
            from dsg_node.sources import ObservedSource

            self.builder.reset(ObservedSource(self.graph), self.free_space, self.seed)
            self.ready = True
        pose, self.waiting = self.waiting, None
        self.observe(0, self.builder.step, *pose)

    def start_episode(self, start: Start) -> None:
        """Reset the builder for a new episode of the reveal source."""
        payload, fs = start.payload, start.free_space
        if fs is not None and not hasattr(fs, "esdf"):  # an EsdfSlice message
            fs = self.conv.free_space_from_esdf_slice(fs)
        if self.gt_cache is not None and self.gt_cache[0] == payload:
            graph = self.gt_cache[1]
        else:
            from dsg_node.dsg import SceneGraph

            graph = SceneGraph.from_binary(payload, self.label_map)
            self.gt_cache = (payload, graph)
        if fs is None:
            from dsg_node.free_space import PlaceBallFreeSpace

            rows = graph.layer == 3
            fs = PlaceBallFreeSpace(graph.position[rows], graph.clearance[rows])
        self.graph = graph
        self.builder.reset(graph, fs, start.episode.seed)
        self.ready = True

    def observe(
        self, episode_id: int, step: int, stamp: int, x: float, y: float, yaw: float
    ) -> None:
        with phase("observe"):
            obs = self.builder.observe(x, y, yaw)
        obs.step = int(step)
        with phase("convert"):  # serialised here, published as its bytes
            msg = self.conv.observation_cdr(obs, episode_id, stamp, self.config.hops)
        with phase("publish"):
            self.obs_pub.publish(msg)
        self.last_obs, self.last_pose, self.last_stamp = obs, (x, y, yaw), stamp
        self.dirty = True
        steptime.step()

    # ---- throttled outputs --------------------------------------------------------------

    def on_publish_timer(self) -> None:
        """The accumulated DSG and its markers, when something changed."""
        if not self.dirty or not self.ready:
            return
        self.dirty = False
        src = self.builder.source
        observed = src.observed.copy()
        conv = self.conv
        self.dsg_pub.publish(
            conv.scene_graph_to_msg(conv.subgraph(src.graph, observed), self.last_stamp)
        )
        self.marker_pub.publish(
            conv.dsg_markers(src.graph, observed, self.last_stamp, self.last_obs, self.last_pose)
        )


def main(args=None) -> int:
    """Entry point of `dsgnav-dsg` (ROS arguments: `--ros-args -p source:=hydra ...`)."""
    return run_node(PROG, __doc__, DsgNode, args)


if __name__ == "__main__":
    sys.exit(main())
