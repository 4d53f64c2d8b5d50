"""sim_node as a ROS 2 node (`dsgnav-sim`): the office simulator on the node graph.

A thin adapter around `sim_node.sim.OfficeSim` that follows the lockstep protocol of
docs/interfaces.md: every message of one step carries the same simulated stamp
`episode_start + step * step_dt_s`, and the clock only moves forward across resets.

- `reset_episode` (and the start-up reset from the `scene` / `seed` parameters) resets the
  simulator and publishes, in this order: `esdf/slice` when the scene changed,
  `dsg/ground_truth`, `episode/info`, then step 0: odometry, IMU, `episode/status`, and
  last the images (the recorder's alone, so their rendering overlaps the other nodes).
- lockstep mode: one step per `command` whose (episode_id, step) is the current one;
  stale or duplicate commands are ignored.
- realtime mode: a timer steps at `rate` Hz with the latest command; stamps still follow
  the step clock, started at the wall-clock time of the reset. With `auto_reset` a finished
  episode is followed by the next seed on the same scene.

Parameters: scene, seed, mode (lockstep | realtime), rate, auto_reset, reset_on_start
(false: no start-up episode; the first `reset_episode` starts episode 1), and every field of
`SimConfig` under its own name (`sensors`, `max_steps`, `step_dt_s`, `generator` = the
office generator version scene names are read under, ...).
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from dsgnav import steptime
from dsgnav.ros_convert import discrete_command, dsg_update_msg, esdf_slice_msg
from dsgnav.rosnode import ParameterError, refuse_parameter_changes, run_node
from dsgnav.steptime import counted_callback, counted_publisher, phase

PROG = "dsgnav-sim"
MODES = ("lockstep", "realtime")


class SimNode(Node):
    """Publishes the simulator's sensors and episode state; steps on commands."""

    def __init__(self, **node_kwargs) -> None:
        """`node_kwargs` go to `rclpy.node.Node` (e.g. `parameter_overrides` in-process)."""
        super().__init__("sim_node", **node_kwargs)
        from dsgnav_msgs.msg import DiscreteCommand, EpisodeInfo, EpisodeStatus, EsdfSlice
        from dsgnav_msgs.srv import ResetEpisode
        from hydra_msgs.msg import DsgUpdate
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import Image, Imu

        from dsgnav import topics
        from dsgnav.config import ConfigError, declare_ros_parameters
        from sim_node import ros_convert
        from sim_node.scene import parse_scene_name
        from sim_node.sim import OfficeSim, SimConfig

        self.conv = ros_convert
        self.scene_name = self.declare_parameter("scene", "office-1").value
        self.seed = int(self.declare_parameter("seed", 0).value)
        self.mode = self.declare_parameter("mode", "lockstep").value
        self.rate = float(self.declare_parameter("rate", 2.0).value)
        self.auto_reset = bool(self.declare_parameter("auto_reset", False).value)
        # a launcher that resets every episode itself turns the start-up episode off, so a
        # recording holds only the episodes it ran (no abandoned episode 1 of step 0 only)
        reset_on_start = bool(self.declare_parameter("reset_on_start", True).value)
        try:
            self.config = declare_ros_parameters(self, SimConfig())
        except ConfigError as e:
            raise ParameterError(str(e)) from e
        if self.mode not in MODES:
            raise ParameterError(f"mode: {self.mode!r} is not one of {list(MODES)}")
        if not self.rate > 0:
            raise ParameterError(f"rate: must be positive, got {self.rate}")
        if not self.config.step_dt_s > 0:
            raise ParameterError(f"step_dt_s: must be positive, got {self.config.step_dt_s}")
        try:
            parse_scene_name(self.scene_name, self.config.generator)
        except ValueError as e:
            raise ParameterError(f"scene: {e}") from e
        refuse_parameter_changes(self, PROG)

        self.sim = OfficeSim(self.config)
        self.dt_ns = round(self.config.step_dt_s * 1e9)
        self.episode_id = 0
        self.episode_start_ns = 0
        self.last_stamp_ns: int | None = None
        self.loaded_scene: str | None = None
        self.episode_return = 0.0
        self.latest_action: int | None = None

        step_q, latched_q = topics.qos(topics.STEP_QOS), topics.qos(topics.LATCHED_QOS)

        # every publisher and subscription counted for `dsgnav bench loop` (the relay's
        # transport is checked against these counts; the publisher itself when not timed)
        def pub(*args):
            return counted_publisher(self.create_publisher(*args))

        self.esdf_pub = pub(EsdfSlice, topics.ESDF_SLICE.name, latched_q)
        self.gt_pub = pub(DsgUpdate, topics.GT_DSG.name, latched_q)
        self.info_pub = pub(EpisodeInfo, topics.EPISODE_INFO.name, latched_q)
        self.odom_pub = pub(Odometry, topics.ODOM.name, step_q)
        self.imu_pub = pub(Imu, topics.IMU.name, step_q)
        self.image_pubs = {
            s: pub(Image, ros_convert.IMAGE_TOPICS[s][0].name, step_q) for s in self.config.sensors
        }
        self.image_sensors = tuple(self.image_pubs)
        self.status_pub = pub(EpisodeStatus, topics.EPISODE_STATUS.name, step_q)
        # raw: the command's ids and action are read from its bytes (`discrete_command`)
        self.command_sub = self.create_subscription(
            DiscreteCommand,
            topics.COMMAND.name,
            counted_callback(topics.COMMAND.name, self.on_command),
            step_q,
            raw=True,
        )
        self.reset_srv = self.create_service(
            ResetEpisode, topics.RESET_EPISODE.name, self.on_reset_episode
        )
        self.timer = (
            self.create_timer(1.0 / self.rate, self.on_timer) if self.mode == "realtime" else None
        )
        if reset_on_start:
            try:
                self.reset(self.scene_name, self.seed)
            except ValueError as e:
                raise ParameterError(f"scene: {e}") from e
        self.get_logger().info(
            f"{self.mode} on {self.scene_name} (generator {self.config.generator}) seed "
            f"{self.seed}, sensors {','.join(self.config.sensors) or 'none'}"
        )

    # ---- episode ------------------------------------------------------------------------

    def stamp_ns(self, step: int) -> int:
        """The simulated stamp of step `step` of the current episode."""
        return self.episode_start_ns + step * self.dt_ns

    def reset(self, scene_name: str, seed: int):
        """Reset the simulator and publish the episode's latched state and step 0.

        Raises ValueError (one line) for an unknown scene, before anything changes."""
        start = self.sim.reset(scene_name, seed)
        scene = self.sim.scene
        if self.last_stamp_ns is None:
            start_ns = 0
        else:
            start_ns = self.last_stamp_ns + self.dt_ns
        if self.mode == "realtime":
            start_ns = max(start_ns, self.get_clock().now().nanoseconds)
        self.episode_start_ns = start_ns
        self.episode_id += 1
        self.scene_name, self.seed = scene_name, int(seed)
        self.episode_return = 0.0
        self.latest_action = None
        conv = self.conv
        if scene_name != self.loaded_scene:
            from sim_node.scene import PROFILE_Z

            self.esdf_pub.publish(
                esdf_slice_msg(scene.esdf, scene.resolution, scene.origin, PROFILE_Z, start_ns)
            )
            self.loaded_scene = scene_name
        self.gt_pub.publish(dsg_update_msg(scene.gt_dsg_binary(), start_ns))
        info = conv.episode_info_msg(
            start, self.episode_id, self.config, scene.floor_area_m2, start_ns
        )
        self.info_pub.publish(info)
        self.publish_step(conv.NO_ACTION, 0.0, False, False)
        return info

    def publish_step(self, action: int, reward: float, collision: bool, done: bool) -> None:
        """Odometry, IMU and the status first (what dsg_node and policy_node wait on), then
        the images, all with the step's stamp: rendering and publishing the images, which
        only the recorder reads, overlap the other nodes' work on this step. Each message
        is serialised by `sim_node.ros_convert`'s `*_cdr` and published as its bytes (the
        same bytes rclpy would send, for less CPU); the images are serialised straight from
        the renderer's buffers (`render(copy=False)`), all before the first is published."""
        conv = self.conv
        sim = self.sim
        metrics = sim.metrics
        stamp = self.stamp_ns(metrics.steps)
        self.last_stamp_ns = stamp
        with phase("convert"):  # serialised here (`conv.*_cdr`), published as bytes
            odom = conv.odometry_cdr(sim.odometry(), stamp)
            imu = conv.imu_cdr(sim.imu(), sim.pose[2], stamp)
            status = conv.episode_status_cdr(
                self.episode_id,
                action,
                reward,
                self.episode_return,
                collision,
                done,
                metrics,
                stamp,
            )
        with phase("publish"):
            self.odom_pub.publish(odom)
            self.imu_pub.publish(imu)
            self.status_pub.publish(status)
        if self.image_pubs:
            with phase("render"):
                images = sim.render(self.image_sensors, copy=False)
            with phase("convert"):
                msgs = [(s, conv.image_cdr(s, image, stamp)) for s, image in images.items()]
            with phase("publish"):
                pubs = self.image_pubs
                for sensor, msg in msgs:  # in render's order, as before
                    pubs[sensor].publish(msg)

    def step(self, action: int) -> None:
        with phase("sim"):
            result = self.sim.step(action)
        self.episode_return += result.reward
        self.publish_step(action, result.reward, result.collision, result.done)
        steptime.step()

    # ---- callbacks ----------------------------------------------------------------------

    def on_reset_episode(self, request, response):
        """ResetEpisode: scene (empty keeps the current one), seed -> EpisodeInfo."""
        scene = request.scene_name or self.scene_name
        try:
            response.info = self.reset(scene, int(request.seed))
        except ValueError as e:
            response.success = False
            response.message = str(e)
            self.get_logger().warning(f"reset_episode refused: {e}")
            return response
        response.success = True
        response.message = ""
        return response

    def on_command(self, msg) -> None:
        """Lockstep: step on the command of the current (episode, step); realtime: keep it.
        `msg`: a DiscreteCommand or its CDR bytes (what the raw subscription hands over)."""
        msg = discrete_command(msg)
        action = int(msg.action)
        if action >= 3:
            self.get_logger().warning(f"command with unknown action {action} ignored")
            return
        if self.mode == "realtime":
            self.latest_action = action
            return
        if self.episode_id == 0:
            return  # no episode yet (reset_on_start:=false): nothing to step
        if msg.episode_id != self.episode_id or msg.step != self.sim.metrics.steps or self.sim.done:
            return  # stale, duplicate or after the end: the protocol ignores it
        self.step(action)

    def on_timer(self) -> None:
        """Realtime: one step with the latest command; after the end, optionally reset."""
        if self.episode_id == 0:
            return  # no episode yet (reset_on_start:=false)
        if self.sim.done:
            if self.auto_reset:
                self.reset(self.scene_name, self.seed + 1)
            return
        if self.latest_action is not None:
            self.step(self.latest_action)


def main(args=None) -> int:
    """Entry point of `dsgnav-sim` (ROS arguments: `--ros-args -p scene:=office-5 ...`)."""
    return run_node(PROG, __doc__, SimNode, args)


if __name__ == "__main__":
    sys.exit(main())
