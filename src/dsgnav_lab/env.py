"""The in-process environment: `OfficeSim` + `ObservationBuilder`, gymnasium API, vectorized.

This is the first of the two drivers of docs/interfaces.md (the node graph is the
other). Per episode it does exactly what the nodes do across processes:
`OfficeSim.reset(scene, seed)`, the ground-truth DSG and free space read back from what
the simulator publishes (`dsgnav_lab.scenes.observation_inputs`),
`ObservationBuilder.reset(..., seed)`, and `observe(pose)` after every step. So the same
(scene, seed, actions) give the same observations and metrics in both drivers.

Observations are `dsg_node.observation.GraphObservation` objects of varying size, which
no fixed gymnasium space describes; the declared `observation_space` is a
`gymnasium.spaces.Graph` of `num_features(config)`-d nodes (10 by default) for
documentation, and the vector env returns a list of observations (PPO collates them
with `policy_node.gcn.batch_graphs`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from dsg_node.observation import (
    GraphObservation,
    ObservationBuilder,
    ObservationConfig,
    num_features,
)
from dsgnav.actions import NUM_ACTIONS
from dsgnav.config import MAX_COUNT, check_ranges, ranged
from dsgnav_lab.privileged import PRIVILEGED_SIZE, privileged_inputs, room_type
from dsgnav_lab.scenes import observation_inputs
from sim_node.metrics import EpisodeMetrics
from sim_node.scene import TRAIN_SCENES, expand_scene_names, parse_scene_name
from sim_node.sim import OfficeSim, SimConfig

ENV_ID = "dsgnav/ObjectSearch-v0"


@dataclass
class EnvConfig:
    """What an environment simulates and observes."""

    scenes: tuple[str, ...] = TRAIN_SCENES
    """Scenes an episode is drawn from (uniformly, from the env's RNG); `gen-A..gen-B`
    names a range of generated offices (`sim_node.scene.expand_scene_names`)."""
    sim: SimConfig = field(default_factory=lambda: SimConfig(sensors=()))
    """Task, robot and sensors (no rendering: the GNN reads the graph only)."""
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    """The graph observation; checkpoints store it so a policy meets what it learned on."""
    scene_repeat: int = ranged(1, ge=1, le=MAX_COUNT)
    """Episodes in a row each environment of the vector env plays on the scene it drew
    (new episode seed each time) before it draws another, as Habitat-Lab's
    `max_scene_repeat_episodes`: building a generated office costs about 0.3 s (about
    a third of its 400 steps), so a pool of 1,000 of them is affordable at 4."""
    collision_reward: float = ranged(0.0, le=0, note="a penalty")
    """Reward added on a step whose move collided: a training variant only (the paper's
    reward, and the default, is 0; the simulator's reward and metrics ignore it)."""
    coverage_reward: float = ranged(0.0, ge=0)
    """Reward added per m^2 of target-room floor newly covered in a step (come within the
    2 m collection radius of the robot for the first time in the episode: the simulator's
    `target_floor_covered_m2`, whose start disc earns nothing): a training variant that
    rewards searching where targets can be before any is found (the paper's reward, and
    the default, is 0; the simulator's reward and metrics ignore it)."""
    graph_sensors: tuple[str, ...] = ()
    """Sensor images handed with each graph observation (a `policy_node.frames.SensedGraph`
    of the graph, these images and the odometry pose): for a policy that reads both, the
    frontier planner's local `esdf_crop`. Empty: the graph observation alone."""
    visual: str = ""
    """Empty: graph observations (the GNN). `rgb`, `rgbd_sem` or `esdf`: the visuomotor
    baselines' observation instead, `policy_node.atarinet.pack_observation` of the
    sensor images rendered in the step (no scene graph is built)."""

    def __post_init__(self) -> None:
        check_ranges(self)  # the fields' ranges (`ranged`)
        self.scene_names = expand_scene_names(self.scenes)  # what episodes are drawn from
        if not self.scene_names:
            raise ValueError("scenes: need at least one scene")
        for name in dict.fromkeys(self.scene_names):
            parse_scene_name(name, self.sim.generator)
        if self.visual:
            from policy_node.atarinet import CHANNELS

            if self.visual not in CHANNELS:
                raise ValueError(f"visual: {self.visual!r} is not one of {', '.join(CHANNELS)}")


class ObjectSearchEnv(gym.Env):
    """One robot searching one office for 30 targets (paper Sec. 4), graph observations.

    `reset(seed=S, options={"scene": NAME})` starts the episode (scene, S); without a seed
    the episode seed is drawn from the env's RNG, without a scene one of
    `config.scenes`. Episodes end with `terminated` when every target is found and with
    `truncated` at the step limit. `info` holds `collision` (this step's move was
    blocked), `found` (targets collected this step), `scene`, `seed`, `room_type` (of
    the robot's position, an index into `dsgnav_lab.privileged.ROOM_TYPES`: ground
    truth, for the learner's diagnostics only) and, on the last step, `episode_metrics`
    (`sim_node.metrics.EpisodeMetrics`).
    """

    metadata = {"render_modes": []}

    def __init__(self, config: EnvConfig | None = None) -> None:
        self.config = config or EnvConfig()
        self.sim = OfficeSim(self.config.sim)
        self.builder = ObservationBuilder(self.config.observation)
        self.action_space = gym.spaces.Discrete(NUM_ACTIONS)
        width = num_features(self.config.observation)
        self.observation_space = gym.spaces.Graph(
            node_space=gym.spaces.Box(-np.inf, np.inf, (width,), np.float32), edge_space=None
        )
        self.episode_seed = 0
        self.scene_name = self.config.scene_names[0]
        self._covered_m2 = 0.0  # target floor covered so far (`coverage_reward`)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[GraphObservation, dict[str, Any]]:
        options = options or {}
        if seed is not None and not hasattr(self, "_seeded"):
            super().reset(seed=seed)  # seeds self.np_random once, for drawn episodes
            self._seeded = True
        rng = self.np_random
        names = self.config.scene_names
        self.scene_name = options.get("scene") or names[int(rng.integers(len(names)))]
        self.episode_seed = int(seed) if seed is not None else int(rng.integers(2**31))
        self.sim.reset(self.scene_name, self.episode_seed)
        if not self.config.visual:
            graph, free = observation_inputs(self.scene_name, self.config.sim.generator)
            self.builder.reset(graph, free, self.episode_seed)
        self._covered_m2 = self.sim.metrics.target_floor_covered_m2
        obs = self._observe()
        info = {"scene": self.scene_name, "seed": self.episode_seed, "collision": False}
        return obs, {**info, "room_type": room_type(self.sim)}

    def _observe(self) -> Any:
        x, y, yaw = self.sim.pose
        if self.config.visual:
            from policy_node.atarinet import SENSORS, pack_observation

            images = self.sim.render(SENSORS[self.config.visual])
            return pack_observation(self.config.visual, images, (x, y, yaw))
        graph = self.builder.observe(x, y, yaw)
        if self.config.graph_sensors:
            from policy_node.frames import SensedGraph

            images = self.sim.render(self.config.graph_sensors)
            return SensedGraph(graph, images, (float(x), float(y), float(yaw)))
        return graph

    def step(self, action: int) -> tuple[GraphObservation, float, bool, bool, dict[str, Any]]:
        result = self.sim.step(int(action))
        obs = self._observe()
        m = result.metrics
        reward = result.reward + (self.config.collision_reward if result.collision else 0.0)
        if self.config.coverage_reward:
            newly = m.target_floor_covered_m2 - self._covered_m2
            reward += self.config.coverage_reward * newly
        self._covered_m2 = m.target_floor_covered_m2
        terminated = m.targets_found >= m.num_targets
        truncated = result.done and not terminated
        info: dict[str, Any] = {
            "collision": result.collision,
            "found": result.found_target_ids,
            "scene": self.scene_name,
            "seed": self.episode_seed,
            "room_type": room_type(self.sim),
        }
        if result.done:
            info["episode_metrics"] = m
        return obs, float(reward), terminated, truncated, info


class ObjectSearchVectorEnv(gym.vector.VectorEnv):
    """N `ObjectSearchEnv`s stepped in one process, same-step autoreset (PPO's collector).

    Observations come back as a list (graphs differ in size). After a finished episode
    the returned observation is the next episode's first; `infos["final_obs"][i]` holds
    the last one and `infos["episode_metrics"][i]` its metrics (None elsewhere).
    Episode seeds and scenes are drawn from per-env RNGs seeded from `reset(seed=S)`:
    environment i's from (S, first_env + i), so a Ray worker that steps environments
    4..7 of 8 (`first_env=4`) plays exactly their episodes. `infos["episode_seed"]`
    (reset and step) holds the seed of each returned observation's episode, and
    `infos["room_type"]` its robot's room type (int8[N], `dsgnav_lab.privileged`).

    With `privileged` (set by the PPO collector for an asymmetric critic) reset and step
    also report `infos["privileged"]`, float32[N, PRIVILEGED_SIZE] of the returned
    observations' states, and step `infos["final_privileged"]` of the final ones (rows of
    unfinished episodes zero): ground truth for the critic, never an observation.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int,
        config: EnvConfig | None = None,
        first_env: int = 0,
        privileged: bool = False,
    ) -> None:
        self.config = config or EnvConfig()
        self.num_envs = int(num_envs)
        self.first_env = int(first_env)
        self.privileged = privileged
        self.envs = [ObjectSearchEnv(self.config) for _ in range(self.num_envs)]
        self.single_action_space = self.envs[0].action_space
        self.single_observation_space = self.envs[0].observation_space
        self.action_space = gym.spaces.MultiDiscrete([NUM_ACTIONS] * self.num_envs)
        self.observation_space = self.single_observation_space
        self._rngs = [np.random.default_rng(self.first_env + i) for i in range(self.num_envs)]
        self._scene = [""] * self.num_envs
        self._played = [0] * self.num_envs

    def _next_episode(self, i: int) -> tuple[GraphObservation, dict[str, Any]]:
        rng = self._rngs[i]
        scenes = self.config.scene_names
        if self._played[i] % self.config.scene_repeat == 0:
            self._scene[i] = scenes[int(rng.integers(len(scenes)))]
        self._played[i] += 1
        options = {"scene": self._scene[i]}
        return self.envs[i].reset(seed=int(rng.integers(2**31)), options=options)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[list[GraphObservation], dict[str, Any]]:
        if seed is not None:
            ids = range(self.first_env, self.first_env + self.num_envs)
            self._rngs = [np.random.default_rng([int(seed), i]) for i in ids]
        self._played = [0] * self.num_envs
        starts = [self._next_episode(i) for i in range(self.num_envs)]
        infos: dict[str, Any] = {
            "episode_seed": self._episode_seeds(),
            "room_type": np.array([info["room_type"] for _, info in starts], np.int8),
        }
        if self.privileged:
            infos["privileged"] = np.stack(
                [
                    privileged_inputs(env.sim, int(r))
                    for env, r in zip(self.envs, infos["room_type"], strict=True)
                ]
            )
        return [o for o, _ in starts], infos

    def _episode_seeds(self) -> np.ndarray:
        return np.array([env.episode_seed for env in self.envs], np.int64)

    def step(
        self, actions: np.ndarray
    ) -> tuple[list[GraphObservation], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        n = self.num_envs
        obs: list[GraphObservation] = [None] * n  # type: ignore[list-item]
        rewards = np.zeros(n, np.float32)
        terminated = np.zeros(n, bool)
        truncated = np.zeros(n, bool)
        collision = np.zeros(n, bool)
        room = np.zeros(n, np.int8)
        final_obs: list[GraphObservation | None] = [None] * n
        metrics: list[EpisodeMetrics | None] = [None] * n
        priv = final_priv = None
        if self.privileged:
            priv, final_priv = np.zeros((2, n, PRIVILEGED_SIZE), np.float32)
        for i, env in enumerate(self.envs):
            o, r, term, trunc, info = env.step(int(actions[i]))
            rewards[i], terminated[i], truncated[i] = r, term, trunc
            collision[i], room[i] = info["collision"], info["room_type"]
            if term or trunc:
                final_obs[i], metrics[i] = o, info["episode_metrics"]
                if final_priv is not None:
                    final_priv[i] = privileged_inputs(env.sim, int(room[i]))
                o, info = self._next_episode(i)
                room[i] = info["room_type"]
            if priv is not None:
                priv[i] = privileged_inputs(env.sim, int(room[i]))
            obs[i] = o
        infos = {
            "collision": collision,
            "final_obs": final_obs,
            "episode_metrics": metrics,
            "episode_seed": self._episode_seeds(),
            "room_type": room,
        }
        if priv is not None:
            infos["privileged"], infos["final_privileged"] = priv, final_priv
        return obs, rewards, terminated, truncated, infos


def _make_env(**kwargs: Any) -> ObjectSearchEnv:
    return ObjectSearchEnv(kwargs.get("config"))


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point=_make_env, max_episode_steps=None)
