"""OfficeSim: the paper's multi-object search task in a procedural office.

One episode = a scene, a seed, a start pose sampled in the reachable free space and 30
invisible targets sampled uniformly over the reachable free space of target rooms
(offices, conference rooms). A step applies one discrete action with the capsule
collider, collects targets within 2 m (+1 each, -0.01 per step) and ends after 400 steps
or when every target is found. The whole step runs in one numba function
(`sim_node.physics.sim_step`), the task-difficulty diagnostics of `sim_node.metrics`
included; everything is deterministic from (scene, seed).
"""

from __future__ import annotations

import math
import zlib
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from dsgnav.actions import FORWARD_M, NUM_ACTIONS, TURN_RAD
from dsgnav.config import MAX_COUNT, check_ranges, ranged
from sim_node import physics
from sim_node.layout import DRAW_MARGIN_M, GENERATOR_VERSION
from sim_node.metrics import EpisodeMetrics
from sim_node.physics import (
    S_CELLS,
    S_COLL,
    S_COLL_BLOCKED,
    S_COLL_SLIDE,
    S_COVERED,
    S_DONE,
    S_FOUND,
    S_PATH,
    S_ROOM_STEPS,
    S_STEP,
    S_TURNS,
    S_VX,
    S_VY,
    S_WZ,
    S_X,
    S_Y,
    S_YAW,
    cover_disc,
    esdf_at,
)
from sim_node.scene import CEILING_M, Scene, check_generator, load_scene

SCENES_KEPT = 8
"""Scenes one simulator keeps prepared (the rest are rebuilt from `load_scene`'s cache)."""

SENSORS = ("rgb", "depth", "semantic", "esdf_crop")
GRAVITY = 9.81


@dataclass
class SimConfig:
    """Task, robot and sensor parameters (defaults are the paper's)."""

    robot_radius_m: float = ranged(0.125, gt=0)
    """capsule collider radius"""
    forward_m: float = ranged(FORWARD_M, gt=0)
    """length of one forward move"""
    turn_deg: float = ranged(math.degrees(TURN_RAD), gt=0, le=180)
    """angle of one turn"""
    num_targets: int = ranged(30, ge=1, le=10_000)
    """invisible targets per episode, in target rooms only"""
    collect_radius_m: float = ranged(2.0, gt=0)
    """a target within this distance of the robot is collected"""
    target_reward: float = 1.0
    """reward per collected target"""
    step_reward: float = -0.01
    """reward added every step"""
    max_steps: int = ranged(400, ge=1, le=MAX_COUNT)
    """episode length"""
    image_height: int = ranged(120, ge=1, le=8192)
    image_width: int = ranged(160, ge=1, le=8192)
    hfov_deg: float = ranged(60.0, gt=0, lt=180)
    """camera horizontal field of view"""
    far_clip_m: float = ranged(50.0, gt=0)
    camera_height_m: float = ranged(0.7, gt=0)
    """camera height above the floor (robot: 0.25 m clearance + 0.5 m body)"""
    sensors: tuple[str, ...] = ("rgb", "depth", "semantic")
    """which sensors `render()` produces: rgb, depth, semantic, esdf_crop"""
    esdf_crop_cells: int = ranged(64, ge=1, le=8192)
    """side of the robot-centred ESDF crop, cells"""
    esdf_crop_resolution_m: float = ranged(0.1, gt=0)
    step_dt_s: float = ranged(0.5, gt=0)
    """time one step takes, for IMU and odometry rates"""
    generator: int = GENERATOR_VERSION
    """office generator version: 1 = the offices of results before the task calibration"""

    def __post_init__(self) -> None:
        bad = [s for s in self.sensors if s not in SENSORS]
        if bad:
            raise ValueError(f"sensors: unknown sensor {bad[0]!r} (known: {', '.join(SENSORS)})")
        check_ranges(self)  # the fields' ranges (`ranged`)
        if self.target_reward != 1.0:
            raise ValueError("target_reward: only 1.0 is supported (the step adds +1 per target)")
        check_generator(self.generator)  # one line: "generator version 9 is unknown (...)"


@dataclass(frozen=True)
class EpisodeStart:
    """What `reset` decided: the start pose and the hidden targets."""

    scene: str
    seed: int
    x: float
    y: float
    yaw: float
    target_positions: np.ndarray  # float[T, 3]
    target_ids: np.ndarray  # int64[T]
    generator: int  # office generator version the scene name was read under


@dataclass(frozen=True)
class StepResult:
    """The outcome of one action."""

    pose: tuple[float, float, float]
    reward: float
    collision: bool
    found_target_ids: np.ndarray  # int64[k], collected this step
    done: bool
    metrics: EpisodeMetrics


@dataclass(frozen=True)
class Odometry:
    """Pose (map frame) and twist (body frame) of the last step."""

    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    wz: float


@dataclass(frozen=True)
class ImuSample:
    """Body-frame linear acceleration (gravity included) and angular velocity."""

    linear_acceleration: tuple[float, float, float]
    angular_velocity: tuple[float, float, float]


def _free_cells(scene: Scene, robot_radius_m: float) -> np.ndarray:
    """bool[H * W]: reachable cells with the reset's margin over the robot radius (the
    jitter of a drawn point moves it <= 0.036 m: 0.04 m keeps it free)."""
    return scene.reachable.ravel() & (scene.esdf.ravel() > robot_radius_m + DRAW_MARGIN_M)


def target_floor_cells(scene: Scene, robot_radius_m: float) -> np.ndarray:
    """Flat cell indices (row * W + col) of the free target-room floor: the cells a
    reset draws targets from (reachable free space with the margin, in target rooms)."""
    in_target = np.isin(scene.room_map.ravel(), scene.target_room_ids)
    return np.flatnonzero(_free_cells(scene, robot_radius_m) & in_target)


@dataclass
class _SceneCache:
    scene: Scene
    start_cells: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    target_cells: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    block_class: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    # for the step's diagnostics (filled in __post_init__): uint8 grid of the scene's
    # shape flagging the floor targets are drawn from and the cells of target rooms
    # (physics.CELL_*; each episode marks CELL_COVERED on a copy), and that floor's area
    task_cells: np.ndarray = field(init=False)
    target_floor_m2: float = field(init=False)

    def __post_init__(self) -> None:
        s = self.scene
        cells = np.where(np.isin(s.room_map, s.target_room_ids), physics.CELL_TARGET_ROOM, 0)
        cells = cells.astype(np.uint8).ravel()
        cells[self.target_cells] |= physics.CELL_TARGET_FLOOR
        self.task_cells = cells.reshape(s.room_map.shape)
        self.target_floor_m2 = len(self.target_cells) * (s.resolution * s.resolution)


class OfficeSim:
    """The object-search task in one office; call `reset` before `step`."""

    def __init__(self, config: SimConfig | None = None) -> None:
        self.config = config or SimConfig()
        self._scenes: OrderedDict[str, _SceneCache] = OrderedDict()  # recently used last
        self._state = np.zeros(physics.STATE_SIZE, dtype=np.float64)
        self._prev_v = np.zeros(3, dtype=np.float64)
        self._found_now = np.zeros(self.config.num_targets, dtype=np.int64)
        self._cells = np.zeros((0, 0), dtype=np.uint8)  # the episode's task-cell grid
        self._scene: _SceneCache | None = None
        self.episode: EpisodeStart | None = None
        c = self.config
        self._images = {
            "rgb": np.zeros((c.image_height, c.image_width, 3), np.uint8),
            "depth": np.zeros((c.image_height, c.image_width), np.float32),
            "semantic": np.zeros((c.image_height, c.image_width), np.uint8),
            "esdf_crop": np.zeros((c.esdf_crop_cells, c.esdf_crop_cells), np.float32),
        }

    # ---- episode ------------------------------------------------------------------------

    def _cache(self, name: str) -> _SceneCache:
        if name in self._scenes:
            self._scenes.move_to_end(name)
        else:
            from sim_node.render import block_classes

            s = load_scene(name, self.config.generator)  # one sim, one generator version
            free = _free_cells(s, self.config.robot_radius_m)
            self._scenes[name] = _SceneCache(
                s,
                np.flatnonzero(free & (s.room_map.ravel() >= 0)),
                target_floor_cells(s, self.config.robot_radius_m),
                block_classes(s),
            )
            while len(self._scenes) > SCENES_KEPT:  # a pool of 1,000 offices must not pile up
                self._scenes.popitem(last=False)
        return self._scenes[name]

    def reset(self, scene_name: str, seed: int) -> EpisodeStart:
        """Start an episode: start pose and targets drawn from (scene, seed) only."""
        sc = self._cache(scene_name)
        s = sc.scene
        c = self.config
        rng = np.random.default_rng([int(seed) % (2**32), zlib.crc32(scene_name.encode())])
        w = s.occupancy.shape[1]

        def cell_points(idx: np.ndarray) -> np.ndarray:
            rc = np.stack([idx // w, idx % w], axis=1)
            jitter = rng.uniform(-0.25, 0.25, size=(len(idx), 2)) * s.resolution
            return s.cell_centers(rc) + jitter

        start = cell_points(rng.choice(sc.start_cells, size=1))[0]
        yaw = float(rng.uniform(-math.pi, math.pi))
        txy = cell_points(rng.choice(sc.target_cells, size=c.num_targets))
        self._targets = np.ascontiguousarray(txy)
        self._found = np.zeros(c.num_targets, dtype=np.bool_)
        h1 = int(math.ceil(s.occupancy.shape[0] * s.resolution))
        w1 = int(math.ceil(s.occupancy.shape[1] * s.resolution))
        self._visited = np.zeros((h1, w1), dtype=np.bool_)
        st = self._state
        st[:] = 0.0
        st[S_X], st[S_Y], st[S_YAW] = start[0], start[1], yaw
        ci = int(math.floor(start[0] - s.origin[0]))
        ri = int(math.floor(start[1] - s.origin[1]))
        self._visited[ri, ci] = True
        st[S_CELLS] = 1.0
        self._prev_v[:] = 0.0
        self._scene = sc
        self._esdf = s.esdf
        self._cover_start()
        tz = np.full((c.num_targets, 1), 0.5)
        self.episode = EpisodeStart(
            scene_name,
            int(seed),
            float(start[0]),
            float(start[1]),
            yaw,
            np.concatenate([txy, tz], axis=1),
            np.arange(c.num_targets, dtype=np.int64),
            generator=s.generator,
        )
        return self.episode

    def place_targets(self, xy: np.ndarray) -> None:
        """Replace this episode's targets (scripted episodes and tests); none found yet."""
        xy = np.ascontiguousarray(np.asarray(xy, dtype=np.float64)[:, :2])
        if self.episode is None or len(xy) != self.config.num_targets:
            raise ValueError(f"expected {self.config.num_targets} targets after reset")
        self._targets = xy
        self._found[:] = False
        self._state[S_FOUND] = 0.0
        self._state[S_DONE] = 0.0

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        """Start this episode from another free pose (scripted episodes, tests); before step 1."""
        s = self.scene
        if self._state[S_STEP] > 0:
            raise RuntimeError("set_pose is only allowed before the first step")
        clearance = esdf_at(s.esdf, s.origin[0], s.origin[1], s.resolution, x, y)
        if clearance < self.config.robot_radius_m:
            raise ValueError(f"pose ({x:.2f}, {y:.2f}) is not free for the robot")
        self._state[S_X], self._state[S_Y], self._state[S_YAW] = x, y, yaw
        self._visited[:] = False
        self._visited[int(math.floor(y - s.origin[1])), int(math.floor(x - s.origin[0]))] = True
        self._state[S_CELLS] = 1.0
        self._cover_start()

    def _cover_start(self) -> None:
        """Coverage of the target floor from the start pose alone (reset, set_pose)."""
        s, st, template = self.scene, self._state, self._scene.task_cells
        if self._cells.shape == template.shape:
            np.copyto(self._cells, template)
        else:
            self._cells = template.copy()
        st[S_COVERED] = cover_disc(
            self._cells,
            s.origin[0],
            s.origin[1],
            s.resolution,
            st[S_X],
            st[S_Y],
            self.config.collect_radius_m,
            math.nan,  # no disc marked before
            math.nan,
        )

    def step(self, action: int) -> StepResult:
        """Apply one action (`dsgnav.actions.Action`) and return its outcome."""
        if self._scene is None:
            raise RuntimeError("OfficeSim.step called before reset")
        a = int(action)
        if not 0 <= a < NUM_ACTIONS:
            raise ValueError(f"action {action!r} is not one of 0..{NUM_ACTIONS - 1}")
        if self._state[S_DONE]:
            raise RuntimeError("episode is done; call reset")
        c = self.config
        s = self._scene.scene
        st = self._state
        self._prev_v[0], self._prev_v[1], self._prev_v[2] = st[S_VX], st[S_VY], st[S_WZ]
        reward, collided, n_now = physics.sim_step(
            self._esdf,
            s.origin[0],
            s.origin[1],
            s.resolution,
            st,
            a,
            self._targets,
            self._found,
            self._visited,
            s.origin[0],
            s.origin[1],
            c.robot_radius_m,
            c.forward_m,
            math.radians(c.turn_deg),
            c.collect_radius_m,
            c.step_reward,
            c.max_steps,
            self._found_now,
            self._cells,
        )
        x, y, yaw = st[:3].tolist()
        return StepResult(
            (x, y, yaw),
            reward,
            collided,
            self._found_now[:n_now].copy(),
            bool(st[S_DONE]),
            self.metrics,
        )

    # ---- state --------------------------------------------------------------------------

    @property
    def scene(self) -> Scene:
        if self._scene is None:
            raise RuntimeError("no scene loaded; call reset")
        return self._scene.scene

    @property
    def pose(self) -> tuple[float, float, float]:
        st = self._state
        return (float(st[S_X]), float(st[S_Y]), float(st[S_YAW]))

    @property
    def done(self) -> bool:
        return bool(self._state[S_DONE])

    @property
    def found(self) -> np.ndarray:
        """bool[T]: which targets have been collected."""
        return self._found.copy()

    @property
    def target_xy(self) -> np.ndarray:
        """float64[T, 2]: where this episode's targets are (ground truth: privileged
        agents and tests only, never an observation)."""
        return self._targets.copy()

    @property
    def covered(self) -> np.ndarray:
        """bool[H, W] (scene grid): target-floor cells that came within the collection
        radius of the robot so far (`EpisodeMetrics.target_floor_covered_m2`)."""
        return (self._cells & physics.CELL_COVERED) != 0

    def uncovered_target_floor_m2(self, radius_m: float) -> float:
        """Target floor within `radius_m` of the robot not yet covered, m^2 (ground truth:
        a training critic's privileged input, `dsgnav_lab.privileged`, never an observation)."""
        s, st = self.scene, self._state
        n = physics.count_uncovered(
            self._cells, s.origin[0], s.origin[1], s.resolution, st[S_X], st[S_Y], radius_m
        )
        return n * s.resolution * s.resolution

    @property
    def metrics(self) -> EpisodeMetrics:
        st, sc = self._state.tolist(), self._scene  # one conversion, not one per field
        cell_m2 = sc.scene.resolution * sc.scene.resolution if sc else 0.0
        return EpisodeMetrics(
            int(st[S_STEP]),
            int(st[S_FOUND]),
            self.config.num_targets,
            int(st[S_COLL]),
            st[S_CELLS],
            st[S_PATH],
            int(st[S_TURNS]),
            int(st[S_ROOM_STEPS]),
            int(st[S_COLL_SLIDE]),
            int(st[S_COLL_BLOCKED]),
            sc.target_floor_m2 if sc else 0.0,
            st[S_COVERED] * cell_m2,
        )

    def odometry(self) -> Odometry:
        """Pose and body-frame twist over the last step."""
        st = self._state
        dt = self.config.step_dt_s
        c, s = math.cos(st[S_YAW]), math.sin(st[S_YAW])
        vx, vy = st[S_VX] / dt, st[S_VY] / dt
        return Odometry(
            float(st[S_X]),
            float(st[S_Y]),
            float(st[S_YAW]),
            c * vx + s * vy,
            -s * vx + c * vy,
            st[S_WZ] / dt,
        )

    def imu(self) -> ImuSample:
        """Linear acceleration (finite difference of the step velocities) + gravity; yaw rate."""
        st = self._state
        dt = self.config.step_dt_s
        c, s = math.cos(st[S_YAW]), math.sin(st[S_YAW])
        ax = (st[S_VX] - self._prev_v[0]) / dt / dt
        ay = (st[S_VY] - self._prev_v[1]) / dt / dt
        return ImuSample((c * ax + s * ay, -s * ax + c * ay, GRAVITY), (0.0, 0.0, st[S_WZ] / dt))

    # ---- sensors ------------------------------------------------------------------------

    def render(
        self, sensors: tuple[str, ...] | None = None, copy: bool = True
    ) -> dict[str, np.ndarray]:
        """Images of the current pose: rgb uint8[H, W, 3], depth float32[H, W] (m),
        semantic uint8[H, W] (class ids of `dsgnav.labels`), esdf_crop float32[N, N].
        `copy=False` returns the simulator's own buffers, which the next render overwrites:
        for a caller that serialises them at once (sim_node), one copy of every image less."""
        from sim_node.render import esdf_crop, raycast_images

        want = self.config.sensors if sensors is None else tuple(sensors)
        c = self.config
        s = self.scene
        x, y, yaw = self.pose
        out: dict[str, np.ndarray] = {}
        im = self._images
        if {"rgb", "depth", "semantic"} & set(want):
            from sim_node.semantics import CLASS_COLORS

            raycast_images(
                s.blocks,
                s.block_z,
                self._scene.block_class,
                CLASS_COLORS,
                s.origin[0],
                s.origin[1],
                s.resolution,
                x,
                y,
                yaw,
                c.camera_height_m,
                CEILING_M,
                math.radians(c.hfov_deg),
                c.far_clip_m,
                im["rgb"],
                im["depth"],
                im["semantic"],
                "rgb" in want,
            )
            for k in ("rgb", "depth", "semantic"):
                if k in want:
                    out[k] = im[k].copy() if copy else im[k]
        if "esdf_crop" in want:
            esdf_crop(
                s.esdf,
                s.origin[0],
                s.origin[1],
                s.resolution,
                x,
                y,
                yaw,
                c.esdf_crop_resolution_m,
                im["esdf_crop"],
            )
            out["esdf_crop"] = im["esdf_crop"].copy() if copy else im["esdf_crop"]
        return out
