"""`dsgnav run`: episodes through the ROS 2 node graph, measured with the eval code.

The second driver of docs/interfaces.md. It launches `sim_node`, `dsg_node`,
`policy_node` (and the recorder) as separate processes from their entry points, waits
until every endpoint is matched, and for each episode seed (`episode_seed(S, i)`, as
`dsgnav eval`) calls `reset_episode`, then follows `episode/status` in lockstep until
`done`. The per-episode records (actions from the statuses, metrics from the last one)
and the report are `dsgnav_lab.evaluate`'s, so `dsgnav run` and
`dsgnav eval --num-envs 1` print the same table for the same policy, scene and seeds.

A simulator-driven run takes a ROS domain of its own (`dsgnav_lab.domains`: a lock held
for the run's life), so two runs on one machine never see each other; a run on a real DSG
source stays on the environment's domain, where Hydra and the robot's nodes are.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from dsg_node.observation import ObservationConfig
from dsgnav import topics
from dsgnav.config import ros_parameters
from dsgnav.ros_convert import StatusView, episode_status
from dsgnav.rosnode import DOMAIN_ENV
from dsgnav.spin import TakeLoop
from dsgnav_lab.domains import DomainBusy, acquire_domain
from dsgnav_lab.evaluate import EpisodeRecord, episode_seed
from dsgnav_lab.launch import Launch, NodeDied, NodeSpec
from policy_node.spec import PolicySpec
from sim_node.layout import GENERATOR_VERSION

READY_TIMEOUT_S = 90.0
STALL_TIMEOUT_S = 60.0
MATCH_SETTLE_S = 1.5
STEP0_TIMEOUT_S = 15.0
STEP0_RETRIES = 3
ALL_SENSORS = ("rgb", "depth", "semantic", "esdf_crop")
# The launcher's queue of statuses: lockstep never waits for the launcher, so on a busy
# machine its Python thread may fall behind the nodes by more than the step topics' depth
# of 100 (DDS then overwrites statuses not taken yet), as the recorder may (its depth 1000).
STATUS_DEPTH = 1000
# the launcher takes its messages at most this often (dsgnav.spin.TakeLoop): a few statuses
# per wake-up, not one (its status queue, STATUS_DEPTH, holds far more)
TAKE_PERIOD_S = 0.005
WAIT_NOTE_S = 5.0  # how often a real-source run says what it still waits for


class NodeGraphError(RuntimeError):
    """The node graph could not run (not ready, stalled, a reset refused)."""


def policy_node_spec(
    policy: PolicySpec,
    greedy: bool,
    seed: int,
    strict_observation: bool,
    cmd_vel: bool,
    observation_params: dict[str, Any],
    extra: dict[str, Any] | None = None,
) -> NodeSpec:
    """policy_node of a launch: the policy by its text (the node, a process of its own,
    resolves it again) and the observation it must be trained on."""
    params = {
        "policy": policy.text,
        "greedy": greedy,
        "seed": seed,
        "strict_observation": strict_observation,
        "cmd_vel": cmd_vel,
        **observation_params,
        **(extra or {}),
    }
    return NodeSpec("policy_node", "policy_node.node", params)


@dataclass
class RunSpec:
    """What `dsgnav run` launches."""

    policy: PolicySpec
    """resolved once by the caller (an image policy: its sensors are rendered and no
    dsg_node runs)"""
    scene: str = "office-5"
    generator: int = GENERATOR_VERSION
    """office generator version sim_node reads the scene name under"""
    episodes: int = 1
    seed: int = 0
    greedy: bool = False
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    strict_observation: bool = True
    record: Path | None = None
    record_profile: str = "default"
    sensors: tuple[str, ...] | None = None
    dsg_source: str = "reveal"
    log_dir: Path | None = None
    cmd_vel: bool = False
    extra_params: dict[str, dict[str, Any]] = field(default_factory=dict)
    domain_id: int | None = None
    """ROS domain of the run; None takes a free one (`dsgnav_lab.domains`)"""
    env: dict[str, str] = field(default_factory=dict)
    """environment variables set for every node (`dsgnav bench loop`'s step timing)"""

    @property
    def visual(self) -> str:
        """The image input of an image policy (`rgb`, `rgbd_sem`, `esdf`), "" for the rest."""
        return self.policy.visual

    def policy_sensors(self) -> tuple[str, ...]:
        """Sensors the policy reads (an image policy's input, the frontier planner's local
        ESDF), none for a graph policy."""
        return self.policy.sensors

    def sim_sensors(self) -> tuple[str, ...]:
        """Sensors sim_node renders: `sensors`, else those the record profile holds (images
        cost most of a step, so none without --record), and always the policy's."""
        need = self.policy_sensors()
        if self.sensors is not None:
            chosen = tuple(self.sensors)
        elif self.record is None:
            chosen = ()
        else:
            from sim_node.ros_convert import IMAGE_TOPICS

            wanted = topics.RECORD_PROFILES.get(self.record_profile, ())
            chosen = tuple(s for s in ALL_SENSORS if IMAGE_TOPICS[s][0] in wanted)
        return tuple(s for s in ALL_SENSORS if s in chosen or s in need)

    def node_specs(self) -> list[NodeSpec]:
        obs = ros_parameters(self.observation, "observation.")
        specs = []
        if self.dsg_source == "reveal":
            # no start-up episode: the launcher resets each one once every subscriber is
            # matched, so a bag holds exactly the episodes that ran
            specs.append(
                NodeSpec(
                    "sim_node",
                    "sim_node.node",
                    {
                        "scene": self.scene,
                        "generator": int(self.generator),
                        "seed": episode_seed(self.seed, 0),
                        "mode": "lockstep",
                        "reset_on_start": False,
                        "sensors": list(self.sim_sensors()),
                        **self.extra_params.get("sim_node", {}),
                    },
                )
            )
        if not self.visual:  # an image policy reads the simulator's images, no graph
            specs.append(
                NodeSpec(
                    "dsg_node",
                    "dsg_node.node",
                    {"source": self.dsg_source, **obs, **self.extra_params.get("dsg_node", {})},
                )
            )
        specs.append(
            policy_node_spec(
                self.policy,
                self.greedy,
                episode_seed(self.seed, 0),
                self.strict_observation,
                self.cmd_vel,
                obs,
                self.extra_params.get("policy_node"),
            )
        )
        if self.record is not None:
            specs.append(
                NodeSpec(
                    "recorder",
                    "record_node.node",
                    {
                        "profile": self.record_profile,
                        "output": str(self.record),
                        **self.extra_params.get("recorder", {}),
                    },
                )
            )
        return specs


class _Driver:
    """The launcher's own rclpy node: resets episodes and follows their status."""

    def __init__(
        self, launch: Launch, spec: RunSpec, on_step: Callable[[Any], None] | None = None
    ) -> None:
        import rclpy
        from dsgnav_msgs.msg import EpisodeStatus
        from dsgnav_msgs.srv import ResetEpisode

        from dsgnav.steptime import ENV, StepTimes

        self.rclpy = rclpy
        self.launch, self.spec = launch, spec
        self.times = StepTimes(spec.env.get(ENV))  # `dsgnav bench loop`'s breakdown
        self.node = rclpy.create_node("dsgnav_run")
        self.reset = self.node.create_client(ResetEpisode, topics.RESET_EPISODE.name)
        self.statuses: dict[int, list[StatusView]] = {}
        self.on_step = on_step
        self.last_progress = time.monotonic()
        # raw: each status is read from its bytes (`episode_status`), not built by rclpy
        self.node.create_subscription(
            EpisodeStatus,
            topics.EPISODE_STATUS.name,
            self._on_status,
            topics.qos(replace(topics.EPISODE_STATUS.qos, depth=STATUS_DEPTH)),
            raw=True,
        )
        self.ResetEpisode = ResetEpisode
        # off the lockstep's critical path: take the statuses a few at a time
        self.spin = TakeLoop(self.node, take_period_s=TAKE_PERIOD_S)

    def _on_status(self, data: bytes) -> None:
        msg = episode_status(data)
        self.statuses.setdefault(msg.episode_id, []).append(msg)
        self.last_progress = time.monotonic()
        self.times.step()
        if self.on_step is not None:
            self.on_step(msg)

    def spin_until(self, done, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            self.launch.check()
            if time.monotonic() > deadline:
                raise NodeGraphError(f"timed out after {timeout:.0f} s waiting for {what}")
            self.spin.spin_once(0.02)

    def wait_ready(self) -> None:
        n = self.node
        # Step 0's messages are volatile: every subscriber must be matched before a reset.
        graph = not self.spec.visual
        subs = {  # topic -> subscribers expected besides the recorder
            # dsg_node (an image policy: policy_node; a policy reading images with its
            # graph, such as the frontier planner: both)
            topics.ODOM: 1 + int(graph and bool(self.spec.policy.graph_sensors)),
            topics.EPISODE_INFO: 1 + graph,  # dsg_node, policy_node
            topics.EPISODE_STATUS: 2,  # policy_node, this launcher
            topics.GRAPH_OBSERVATION: int(graph),  # policy_node
            topics.COMMAND: 1,  # sim_node
            topics.IMU: 0,
        }
        for sensor in self.spec.sim_sensors():
            subs[topics.SENSOR_TOPICS[sensor]] = int(sensor in self.spec.policy_sensors())
        if self.spec.record is not None:  # the recorder takes its profile's topics
            profile = topics.RECORD_PROFILES.get(self.spec.record_profile, ())
            subs = {t: k + (t in profile) for t, k in subs.items()}
        subs = {t: k for t, k in subs.items() if k > 0}
        ready = {
            "sim_node's reset_episode service": self.reset.service_is_ready,
            "dsg_node's graph_observation publisher": lambda: (
                n.count_publishers(topics.GRAPH_OBSERVATION.name) >= 1
            ),
            "policy_node's command publisher": lambda: n.count_publishers(topics.COMMAND.name) >= 1,
        }
        if not graph:
            del ready["dsg_node's graph_observation publisher"]
        for t, k in subs.items():
            ready[f"{k} subscriber(s) of {t.name}"] = lambda t=t, k=k: (
                n.count_subscribers(t.name) >= k
            )
        for what, ok in ready.items():
            self.spin_until(ok, READY_TIMEOUT_S, what)
        # discovery says who exists; give the reliable writers a moment to match readers
        settle = time.monotonic() + MATCH_SETTLE_S
        self.spin_until(lambda: time.monotonic() > settle, MATCH_SETTLE_S + 5, "settling")

    def _reset(self, seed: int) -> int:
        req = self.ResetEpisode.Request(scene_name=self.spec.scene, seed=int(seed))
        fut = self.reset.call_async(req)
        self.spin_until(fut.done, READY_TIMEOUT_S, "the reset_episode answer")
        resp = fut.result()
        if not resp.success:
            raise NodeGraphError(f"reset refused: {resp.message}")
        self.last_progress = time.monotonic()
        return int(resp.info.episode_id)

    def run_episode(self, seed: int) -> EpisodeRecord:
        ep = self._reset(seed)
        for _ in range(STEP0_RETRIES):
            # Discovery shows endpoints, not which pairs have matched: if a volatile step-0
            # message was lost, the lockstep never starts. The episode is a function of its
            # seed, so resetting again with the same seed replays the same episode.
            started = time.monotonic()
            self.spin_until(
                lambda ep=ep, started=started: (
                    len(self.statuses.get(ep, ())) > 1
                    or time.monotonic() - started > STEP0_TIMEOUT_S
                ),
                STEP0_TIMEOUT_S + 5,
                f"episode {ep} step 1",
            )
            if len(self.statuses.get(ep, ())) > 1:
                break
            self.node.get_logger().warning(
                f"episode {ep} did not start within {STEP0_TIMEOUT_S:.0f} s; resetting again"
            )
            self.statuses.pop(ep, None)
            ep = self._reset(seed)

        def finished() -> bool:
            if time.monotonic() - self.last_progress > STALL_TIMEOUT_S:
                raise NodeGraphError(f"episode {ep}: no status for {STALL_TIMEOUT_S:.0f} s")
            return any(s.done for s in self.statuses.get(ep, ()))

        self.spin_until(finished, 24 * 3600.0, f"episode {ep}")
        from sim_node.ros_convert import metrics_from_status

        by_step = {int(s.step): s for s in self.statuses.pop(ep)}
        last = by_step[max(by_step)]
        actions = [int(by_step[k].action) for k in sorted(by_step) if k > 0]
        return EpisodeRecord(
            self.spec.scene, int(seed), actions, EpisodeRecord.measures(metrics_from_status(last))
        )

    def close(self) -> None:
        self.times.dump("launcher")
        self.node.destroy_node()


def run_node_graph(
    spec: RunSpec,
    on_episode: Callable[[EpisodeRecord], None] | None = None,
    on_step: Callable[[Any], None] | None = None,
) -> list[EpisodeRecord]:
    """Launch the node graph, run `spec.episodes` episodes, stop it; NodeDied if one dies,
    DomainBusy if its ROS domain is taken. `on_step(status)` sees every EpisodeStatus (as a
    `dsgnav.ros_convert.StatusView`: the message's fields)."""
    import rclpy

    lock = acquire_domain(spec.domain_id)
    env = {**spec.env, DOMAIN_ENV: str(lock.domain_id)}
    launch = Launch(spec.node_specs(), spec.log_dir, env=env)
    records: list[EpisodeRecord] = []
    from dsgnav.dds import ensure_profile

    ensure_profile()
    rclpy.init(domain_id=lock.domain_id)
    driver = None
    try:
        launch.start()
        driver = _Driver(launch, spec, on_step)
        driver.wait_ready()
        for i in range(spec.episodes):
            rec = driver.run_episode(episode_seed(spec.seed, i))
            records.append(rec)
            if on_episode is not None:
                on_episode(rec)
        if spec.record is not None:
            time.sleep(0.5)  # let the recorder take the last messages in flight
    finally:
        if driver is not None:
            driver.close()
        launch.stop(order=["policy_node", "dsg_node", "sim_node", "recorder"])
        rclpy.try_shutdown()
        lock.release()
    return records


@dataclass
class ExternalSpec:
    """`dsgnav run --dsg-source hydra|file:PATH`: a real DSG source, no simulator."""

    policy: PolicySpec
    dsg_source: str = "hydra"
    free_space: str = "auto"
    odom_topic: str = ""
    map_from_odom: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seed: int = 0
    greedy: bool = False
    cmd_vel: bool = False
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    strict_observation: bool = True
    log_dir: Path | None = None
    domain_id: int | None = None
    """ROS domain of the run; None: the environment's (where Hydra and the robot are)"""

    def node_specs(self) -> list[NodeSpec]:
        obs = ros_parameters(self.observation, "observation.")
        ox, oy, oyaw = self.map_from_odom
        return [
            NodeSpec(
                "dsg_node",
                "dsg_node.node",
                {
                    "source": self.dsg_source,
                    "free_space": self.free_space,
                    "odom_topic": self.odom_topic,
                    "seed": self.seed,
                    "map_from_odom.x": ox,
                    "map_from_odom.y": oy,
                    "map_from_odom.yaw": oyaw,
                    **obs,
                },
            ),
            policy_node_spec(
                self.policy,
                self.greedy,
                self.seed,
                self.strict_observation,
                self.cmd_vel,
                obs,
                {"wait_for_status": False},
            ),
        ]


def waiting_note(spec: ExternalSpec, counts: dict[str, int]) -> str:
    """What a real-source run without graph observations (or commands) still waits for."""
    odom = spec.odom_topic or topics.ODOM.name
    if counts["odometry"] == 0:
        return f"no graph observation yet: dsg_node waits for odometry on {odom} (none received)"
    if counts["graph_observations"] == 0:
        graph = topics.HYDRA_DSG.name if spec.dsg_source == "hydra" else "its file's graph"
        return (
            f"{counts['odometry']} odometry messages on {odom}, no graph observation yet: "
            f"dsg_node waits for {graph} and free space ({spec.free_space})"
        )
    return (
        f"{counts['graph_observations']} graph observations, no command yet: "
        "policy_node has answered none"
    )


def run_external(
    spec: ExternalSpec,
    duration_s: float | None = None,
    counts: dict[str, int] | None = None,
    on_note: Callable[[str], None] | None = None,
) -> dict[str, int]:
    """dsg_node + policy_node on a real DSG source until Ctrl-C or `duration_s`.

    Returns (and keeps in `counts`, so they survive an interrupt) the odometry messages,
    observations and commands seen; NodeDied if a node dies. While there are no commands,
    `on_note` hears every WAIT_NOTE_S what the run waits for (`waiting_note`).
    """
    import rclpy
    from dsgnav_msgs.msg import DiscreteCommand, GraphObservation
    from nav_msgs.msg import Odometry

    env = {} if spec.domain_id is None else {DOMAIN_ENV: str(spec.domain_id)}
    launch = Launch(spec.node_specs(), spec.log_dir, env=env)
    if counts is None:
        counts = {}
    counts.update(odometry=0, graph_observations=0, commands=0)
    from dsgnav.dds import ensure_profile

    ensure_profile()
    rclpy.init(domain_id=spec.domain_id)
    node = None
    try:
        launch.start()
        node = rclpy.create_node("dsgnav_run_external")
        node.create_subscription(
            Odometry,
            spec.odom_topic or topics.ODOM.name,
            lambda m: counts.__setitem__("odometry", counts["odometry"] + 1),
            topics.qos(topics.ODOM.qos),
        )
        node.create_subscription(
            GraphObservation,
            topics.GRAPH_OBSERVATION.name,
            lambda m: counts.__setitem__("graph_observations", counts["graph_observations"] + 1),
            topics.qos(topics.GRAPH_OBSERVATION.qos),
        )
        node.create_subscription(
            DiscreteCommand,
            topics.COMMAND.name,
            lambda m: counts.__setitem__("commands", counts["commands"] + 1),
            topics.qos(topics.COMMAND.qos),
        )
        end = None if duration_s is None else time.monotonic() + duration_s
        next_note = time.monotonic() + WAIT_NOTE_S
        while end is None or time.monotonic() < end:
            launch.check()
            rclpy.spin_once(node, timeout_sec=0.05)
            if on_note is not None and counts["commands"] == 0 and time.monotonic() > next_note:
                on_note(waiting_note(spec, counts))
                next_note = time.monotonic() + WAIT_NOTE_S
    finally:
        if node is not None:
            node.destroy_node()
        launch.stop(order=["policy_node", "dsg_node"])
        rclpy.try_shutdown()
    return counts


__all__ = [
    "DomainBusy",
    "ExternalSpec",
    "NodeDied",
    "NodeGraphError",
    "RunSpec",
    "run_external",
    "run_node_graph",
]
