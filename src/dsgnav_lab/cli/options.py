"""Arguments shared by several subcommands: numbers, scenes, observation switches, policies.

Each parser turns one argument into what the library takes (a `PolicySpec`, checked scene
names, observation overrides) and a bad one into a one-line `CliError` naming the flag.
Numbers are checked as argparse parses them (`type=seed_int`, `positive_int`, ...), with
the ranges and the words of the config system (`dsgnav.config.Range`), so `--seed -1`
and `seed: -1` in a config are refused alike."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dsg_node.observation import OBS_FLAGS, OBS_VALUES, check_override
from dsgnav.config import MAX_COUNT, MAX_ENVS, MAX_SEED, MAX_STEPS, Range
from dsgnav.files import OutputPathError, check_output_file, write_json_atomic
from dsgnav_lab.cli.errors import CliError

if TYPE_CHECKING:
    from policy_node.spec import PolicySpec

POLICY_HELP = (
    "checkpoint path, or random | bump | explorer, or the privileged reference agents "
    "oracle | sweeper (they read the simulator's ground truth)"
)


def number_arg(
    kind: type[int] | type[float], rng: Range, name: str
) -> Callable[[str], int | float]:
    """An argparse `type=` that parses a `kind` and refuses one outside `rng` at parse
    time (argparse names the flag: `argument --seed: must be in [0, ...], got -1`)."""

    def parse(text: str) -> int | float:
        try:
            value = kind(text)
        except ValueError:
            what = "an integer" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        problem = rng.problem(value)
        if problem:
            raise argparse.ArgumentTypeError(problem)
        return value

    parse.__name__ = name  # what argparse calls the type in its own messages
    return parse


seed_int = number_arg(int, Range(ge=0, le=MAX_SEED), "seed_int")
"""A seed (`--seed`): 0 .. MAX_SEED."""
positive_int = number_arg(int, Range(ge=1, le=MAX_COUNT), "positive_int")
"""A count of at least one (`--episodes`, `--repeats`, `--updates`, `--jobs`)."""
nonneg_int = number_arg(int, Range(ge=0, le=MAX_COUNT), "nonneg_int")
"""An index or a count that may be 0 (`--episode`)."""
steps_int = number_arg(int, Range(ge=1, le=MAX_STEPS), "steps_int")
"""A training's step count (`--steps` of `dsgnav train`): 1 .. 10^10."""
envs_int = number_arg(int, Range(ge=1, le=MAX_ENVS), "envs_int")
"""Environments stepped together (`--num-envs`, `--workers`)."""
positive_float = number_arg(float, Range(gt=0), "positive_float")
"""A rate, a duration (`--rate`, `--duration`): > 0."""
nonneg_float = number_arg(float, Range(ge=0), "nonneg_float")
"""A delay or a rate where 0 means "none" or "as fast as possible": >= 0."""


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
    """The observation flags given, each checked here (`dsg_node.observation.check_override`)."""
    keys = list(OBS_FLAGS) + list(OBS_VALUES)
    out = {k: getattr(args, k) for k in keys if getattr(args, k, None) is not None}
    for name, value in out.items():
        try:
            check_override(name, value)
        except ValueError as e:
            raise CliError(f"--{name.replace('_', '-')}: {e}") from e
    return out


def parse_policy(text: str) -> PolicySpec:
    """`--policy TEXT` resolved once (`policy_node.spec.resolve_policy`: a checkpoint is
    loaded here); a bad one is a CliError."""
    from policy_node.spec import PolicySpecError, resolve_policy

    try:
        return resolve_policy(text)
    except PolicySpecError as e:
        raise CliError(f"--policy: {e}") from e


def policy_observation(spec: PolicySpec, overrides: dict[str, Any]) -> Any:
    """The observation config `spec` runs on with `overrides` (`dsgnav_lab.agents`), a
    combination it cannot take being a CliError."""
    from dsgnav_lab.agents import ObservationMismatch, observation_for

    try:
        return observation_for(spec, overrides)
    except ObservationMismatch as e:
        raise CliError(str(e)) from e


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


def note_generator(spec: PolicySpec, generator: int) -> None:
    """One stderr note when a checkpoint meets offices of another generator version."""
    import sys

    from dsgnav_lab.evaluate import generator_note

    note = generator_note(spec.generator, generator)
    if note:
        print(note, file=sys.stderr)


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
        scenes = expand_scene_names([s.strip() for s in text.split(",") if s.strip()])
    except ValueError as e:
        raise CliError(f"--scenes: {e}") from e
    if not scenes:
        raise CliError("--scenes: give at least one scene name")
    seen: set[str] = set()
    for s in scenes:
        if s in seen:  # its episodes would count twice in every mean
            raise CliError(f"--scenes: {s} named twice (each scene once)")
        seen.add(s)
    for s in scenes:
        try:
            parse_scene(s)
        except CliError as e:
            raise CliError(f"--scenes: {e}") from e
    return scenes


def refuse_privileged(spec: PolicySpec) -> None:
    """The node graph runs what a robot could: a privileged agent is refused in one line."""
    if spec.privileged:
        raise CliError(
            f"--policy {spec.text}: a privileged reference agent (it reads the simulator's "
            f"ground truth) runs in-process only: dsgnav eval --policy {spec.text}"
        )


def write_report(report: dict[str, Any]) -> None:
    """Print a report's two tables on stdout: the paper's measures, then the "diagnostics"
    of the task's difficulty (`sim_node.metrics`)."""
    from dsgnav_lab.evaluate import report_markdown
    from dsgnav_lab.stats import DIAGNOSTICS

    print(report_markdown(report))
    print("diagnostics\n")
    print(report_markdown(report, DIAGNOSTICS))


def check_json(path: str | None, inputs: list[str]) -> Path | None:
    """--json: a file this command may write (or replace), none of its inputs; checked
    before any work so that a bad path never costs an evaluation."""
    if path is None:
        return None
    try:
        return check_output_file(path, inputs, what="--json")
    except OutputPathError as e:
        raise CliError(str(e)) from e


def save_json(report: dict[str, Any], path: Path | None) -> None:
    """Write the report atomically: a reader (or an interrupt) sees the old file or the new
    one, never half. After the tables, so that a failure here still leaves them on screen."""
    if path is None:
        return
    try:
        write_json_atomic(path, report)
    except OSError as e:
        raise CliError(f"--json: cannot write {path} ({e.strerror or e})") from e
