"""Arguments shared by several subcommands: scenes, observation switches, policies."""

from __future__ import annotations

import argparse
from typing import Any

from dsgnav_lab.cli.errors import CliError

OBS_FLAGS = {
    "no_hierarchy": "places only: no objects or rooms (No Hierarchy)",
    "no_memory": "only what is visible now, no visited flag (No Memory)",
    "no_occlusion_check": "action-layer edges without free-space checks (No Occ. Check)",
    "no_action_layer": "no action nodes (No Action Layer; needs a mean_pool policy)",
}


OBS_VALUES = {
    "position_noise_sd": "per-node position noise SD, m (noise study: 0.5 .. 2)",
    "label_corruption": "fraction of object/room labels corrupted (0 .. 1)",
    "delayed_rooms": "a room appears once this fraction of its places was seen (paper: 0.5)",
    "reveal_fov_deg": "reveal field of view, deg (default 90)",
    "max_range": "reveal range limit, m (0 = none)",
}


def add_observation_args(p: argparse.ArgumentParser) -> None:
    """The observation switches and noise of the paper's studies, as flags."""
    g = p.add_argument_group("observation (overrides the policy's own observation config)")
    for name, help_ in OBS_FLAGS.items():
        g.add_argument(f"--{name.replace('_', '-')}", action="store_true", default=None, help=help_)
    for name, help_ in OBS_VALUES.items():
        g.add_argument(
            f"--{name.replace('_', '-')}", type=float, default=None, metavar="X", help=help_
        )


def observation_overrides(args: argparse.Namespace) -> dict[str, Any]:
    keys = list(OBS_FLAGS) + list(OBS_VALUES)
    return {k: getattr(args, k) for k in keys if getattr(args, k, None) is not None}


def parse_scene(name: str, flag: str = "") -> str:
    """A scene name checked by the simulator's one parser (a bad one is a CliError,
    prefixed with the flag that gave it)."""
    from sim_node.scene import parse_scene_name

    try:
        parse_scene_name(name)
    except ValueError as e:
        raise CliError(f"{flag}: {e}" if flag else str(e)) from e
    return name


def parse_scenes(text: str) -> tuple[str, ...]:
    """A comma-separated `--scenes` list, each name checked."""
    scenes = tuple(s.strip() for s in text.split(",") if s.strip())
    if not scenes:
        raise CliError("--scenes: give at least one scene name")
    for s in scenes:
        try:
            parse_scene(s)
        except CliError as e:
            raise CliError(f"--scenes: {e}") from e
    return scenes


def build_policy(spec: str, greedy: bool, overrides: dict[str, Any]):
    """A policy factory and the observation config the environment must use for it."""
    from dsg_node.observation import ObservationConfig
    from dsgnav.config import replace
    from policy_node.policies import CheckpointError, make_policy, required_observation

    try:
        policy = make_policy(spec, greedy=greedy)
    except (CheckpointError, ValueError) as e:
        raise CliError(str(e)) from e
    base = required_observation(policy) or ObservationConfig()
    try:
        obs = replace(base, **overrides) if overrides else base
    except ValueError as e:
        raise CliError(f"observation: {e}") from e
    state = {"first": policy}

    def make():
        if state.pop("first", None) is not None:
            return policy
        return make_policy(spec, greedy=greedy)

    return make, obs


def print_report(
    policy: str, records: list, settings: dict[str, Any], json_out: str | None
) -> None:
    """The evaluation report of `dsgnav eval` and `dsgnav run` (one format for both
    drivers): the markdown table on stdout and, with --json, every episode in a file."""
    import json
    from pathlib import Path

    from dsgnav_lab.evaluate import actions_digest, evaluation_report, report_markdown

    report = evaluation_report(
        policy, records, {**settings, "actions_digest": actions_digest(records)}
    )
    if json_out:
        Path(json_out).parent.mkdir(parents=True, exist_ok=True)
        Path(json_out).write_text(json.dumps(report, indent=1))
    print(report_markdown(report))
