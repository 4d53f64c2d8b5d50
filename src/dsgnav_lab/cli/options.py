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
    """The observation flags given, each number checked here (ObservationConfig takes a
    negative noise SD or range as a silent no-op)."""
    keys = list(OBS_FLAGS) + list(OBS_VALUES)
    out = {k: getattr(args, k) for k in keys if getattr(args, k, None) is not None}
    for name in ("position_noise_sd", "max_range"):
        if name in out and not out[name] >= 0:
            raise CliError(f"--{name.replace('_', '-')}: must be >= 0, got {out[name]}")
    fov = out.get("reveal_fov_deg")
    if fov is not None and not 0 < fov <= 360:
        raise CliError(f"--reveal-fov-deg: must be in (0, 360], got {fov}")
    return out


def refuse_missing_action_layer(spec: str, overrides: dict[str, Any]) -> None:
    """`--no-action-layer` with a checkpoint whose readout reads the action nodes: one line
    saying so (it would fail at the first observation, deep inside the model)."""
    from policy_node.policies import POLICY_NAMES, PRIVILEGED, CheckpointError, load_checkpoint

    if not overrides.get("no_action_layer") or spec in POLICY_NAMES or spec in PRIVILEGED:
        return
    try:
        ck = load_checkpoint(spec)
    except CheckpointError as e:
        raise CliError(str(e)) from e
    if ck.model.config.readout != "mean_pool":
        raise CliError(
            f"--no-action-layer: {spec} was trained with the action layer (readout "
            f"{ck.model.config.readout!r} reads the action nodes); only a mean_pool "
            "checkpoint runs without it"
        )


def add_generator_arg(p: argparse.ArgumentParser) -> None:
    """`--generator N`: the office generator version scene names are read under."""
    from sim_node.layout import GENERATOR_VERSION

    p.add_argument(
        "--generator",
        type=int,
        default=GENERATOR_VERSION,
        metavar="N",
        help=f"office generator version ({GENERATOR_VERSION}; 1 = before the task calibration)",
    )


def parse_generator(version: int) -> int:
    """A known `--generator` version (an unknown one is a CliError)."""
    from sim_node.scene import check_generator

    try:
        return check_generator(version)
    except ValueError as e:
        raise CliError(f"--generator: {e}") from e


def checkpoint_generator(spec: str) -> int | None:
    """The generator version a checkpoint policy was trained on (None for a named one)."""
    from policy_node.policies import POLICY_NAMES, PRIVILEGED, CheckpointError, load_checkpoint

    if spec in POLICY_NAMES or spec in PRIVILEGED:
        return None
    try:
        return load_checkpoint(spec).generator
    except CheckpointError as e:
        raise CliError(str(e)) from e


def checkpoint_visual(spec: str) -> str:
    """The image input a checkpoint policy reads (`rgb`, `rgbd_sem`, `esdf`), "" for a
    graph policy or a named one."""
    from policy_node.policies import POLICY_NAMES, PRIVILEGED, CheckpointError, load_checkpoint

    if spec in POLICY_NAMES or spec in PRIVILEGED:
        return ""
    try:
        return getattr(load_checkpoint(spec).model.config, "inputs", "")
    except CheckpointError as e:
        raise CliError(str(e)) from e


def note_generator(trained_on: int | None, generator: int) -> None:
    """One stderr note when a checkpoint meets offices of another generator version."""
    import sys

    if trained_on is not None and trained_on != generator:
        print(
            f"note: the policy was trained on generator version {trained_on}, "
            f"evaluated on version {generator}",
            file=sys.stderr,
        )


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
    """A comma-separated `--scenes` list (`gen-A..gen-B` ranges spelled out), each name checked."""
    from sim_node.scene import expand_scene_names

    try:
        scenes = expand_scene_names([s for s in text.split(",") if s.strip()])
    except ValueError as e:
        raise CliError(f"--scenes: {e}") from e
    if not scenes:
        raise CliError("--scenes: give at least one scene name")
    for s in scenes:
        try:
            parse_scene(s)
        except CliError as e:
            raise CliError(f"--scenes: {e}") from e
    return scenes


def build_policy(spec: str, greedy: bool, overrides: dict[str, Any]):
    """A policy factory and the observation config the environment must use for it.

    Besides `policy_node.policies.make_policy`'s names and checkpoints: the privileged
    reference agents of `dsgnav_lab.reference` (in-process drivers only)."""
    from dsg_node.observation import ObservationConfig
    from dsgnav.config import replace
    from dsgnav_lab.reference import make_reference
    from policy_node.policies import PRIVILEGED, CheckpointError, make_policy, required_observation

    def make_one():
        return make_reference(spec) if spec in PRIVILEGED else make_policy(spec, greedy=greedy)

    try:
        policy = make_one()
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
        return make_one()

    return make, obs


def refuse_privileged(spec: str) -> None:
    """The node graph runs what a robot could: a privileged agent is refused in one line."""
    from policy_node.policies import PRIVILEGED

    if spec in PRIVILEGED:
        raise CliError(
            f"--policy {spec}: a privileged reference agent (it reads the simulator's ground "
            f"truth) runs in-process only: dsgnav eval --policy {spec}"
        )


def eval_report(policy: str, records: list, settings: dict[str, Any]) -> dict[str, Any]:
    """The report of an evaluation (what `--json` writes): `evaluation_report` of the
    records, with the digest of every episode's actions among the settings."""
    from dsgnav_lab.evaluate import actions_digest, evaluation_report

    return evaluation_report(
        policy, records, {**settings, "actions_digest": actions_digest(records)}
    )


def write_report(report: dict[str, Any], json_out: str | None) -> None:
    """Print a report's two tables (the paper's measures, then the "diagnostics" of the
    task's difficulty, `sim_node.metrics`) on stdout and, with --json, write it to a file."""
    import json
    from pathlib import Path

    from dsgnav_lab.evaluate import report_markdown
    from dsgnav_lab.stats import DIAGNOSTICS

    if json_out:
        Path(json_out).parent.mkdir(parents=True, exist_ok=True)
        Path(json_out).write_text(json.dumps(report, indent=1))
    print(report_markdown(report))
    print("diagnostics\n")
    print(report_markdown(report, DIAGNOSTICS))


def print_report(
    policy: str, records: list, settings: dict[str, Any], json_out: str | None
) -> None:
    """The evaluation report of `dsgnav eval` and `dsgnav run` (one format for both
    drivers): the paper's table, then the "diagnostics" table on stdout and, with --json,
    every episode in a file."""
    write_report(eval_report(policy, records, settings), json_out)
