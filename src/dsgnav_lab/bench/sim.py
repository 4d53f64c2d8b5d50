"""Simulator speed: steps per second of one OfficeSim on one core, with and without images."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

GOAL_STEPS_PER_S = 20_000
GOAL_STEPS_PER_S_RENDER = 2_000


def _time_steps(sim, scene: str, actions: list[int], render: bool) -> float:
    """Steps per second over `actions`, resetting whenever an episode ends."""
    sim.reset(scene, 0)
    episode = 0
    t0 = time.perf_counter()
    for a in actions:
        if sim.step(a).done:
            episode += 1
            sim.reset(scene, episode)
        if render:
            sim.render()
    return len(actions) / (time.perf_counter() - t0)


def run_sim_bench(
    scene: str = "office-6",
    steps: int = 20_000,
    render_steps: int = 2_000,
    repeats: int = 5,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Median steps/s of `repeats` runs; random actions (60% forward), episode resets included."""
    from sim_node.scene import load_scene
    from sim_node.sim import OfficeSim, SimConfig

    say = progress or (lambda m: None)
    sim = OfficeSim(SimConfig(sensors=("rgb", "depth", "semantic")))
    t0 = time.perf_counter()
    load_scene(scene, sim.config.generator)
    load_s = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    actions = rng.choice(3, size=max(steps, render_steps), p=[0.6, 0.2, 0.2]).tolist()
    _time_steps(sim, scene, actions[:500], render=True)  # JIT warm-up / cache load
    plain, rendered = [], []
    for i in range(repeats):
        plain.append(_time_steps(sim, scene, actions[:steps], render=False))
        rendered.append(_time_steps(sim, scene, actions[:render_steps], render=True))
        say(f"repeat {i + 1}/{repeats}: {plain[-1]:.0f} steps/s, {rendered[-1]:.0f} with render")
    sps, spsr = float(np.median(plain)), float(np.median(rendered))
    return {
        "scene": scene,
        "steps": steps,
        "render_steps": render_steps,
        "repeats": repeats,
        "scene_load_s": round(load_s, 4),
        "steps_per_s": round(sps, 1),
        "steps_per_s_render": round(spsr, 1),
        "us_per_step": round(1e6 / sps, 2),
        "us_per_step_render": round(1e6 / spsr, 2),
        "goal_steps_per_s": GOAL_STEPS_PER_S,
        "goal_steps_per_s_render": GOAL_STEPS_PER_S_RENDER,
        "meets_goals": bool(sps >= GOAL_STEPS_PER_S and spsr >= GOAL_STEPS_PER_S_RENDER),
    }
