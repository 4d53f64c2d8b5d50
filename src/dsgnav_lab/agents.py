"""The agents the in-process drivers run: a `policy_node.spec.PolicySpec` made into
policies (the privileged reference agents of `dsgnav_lab.reference` included, which
policy_node cannot build), and the graph observation they need.

`dsgnav eval`, `dsgnav run`, `dsgnav experiment` and the benchmarks resolve `--policy`
once (`resolve_policy`) and pass the spec here; the observation a policy runs on is its
checkpoint's, with the study's overrides (`dsg_node.observation.OBS_FLAGS`, `OBS_VALUES`)
on top, refused in one line where the policy cannot take them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from dsg_node.observation import ObservationConfig
from dsgnav.config import replace
from policy_node.baselines import Policy
from policy_node.spec import PolicySpec


class ObservationMismatch(ValueError):
    """Observation overrides the policy cannot run with: one line saying why."""


def observation_for(spec: PolicySpec, overrides: Mapping[str, Any]) -> ObservationConfig:
    """The graph observation `spec` runs on: its checkpoint's (any other policy: the
    default) with `overrides` applied. `ObservationMismatch` where the policy reads no
    graph (an image policy), or reads the action layer that `no_action_layer` removes."""
    if spec.visual and overrides:
        raise ObservationMismatch(
            f"observation options ({', '.join(overrides)}) change the graph observation; "
            f"{spec.text} is an image policy ({spec.visual})"
        )
    if overrides.get("no_action_layer") and spec.reads_action_layer:
        raise ObservationMismatch(
            f"--no-action-layer: {spec.text} was trained with the action layer (readout "
            f"{spec.checkpoint.model.config.readout!r} reads the action nodes); only a "
            "mean_pool checkpoint runs without it"
        )
    base = spec.observation or ObservationConfig()
    try:
        return replace(base, **overrides) if overrides else base
    except ValueError as e:
        raise ObservationMismatch(f"observation: {e}") from e


def agent_factory(spec: PolicySpec, greedy: bool = False) -> Callable[[], Policy]:
    """A maker of one policy per driver slot (learned ones share the loaded network); a
    privileged spec makes the reference agent of its name."""
    if spec.privileged:
        from dsgnav_lab.reference import make_reference

        return lambda: make_reference(spec.text)
    return lambda: spec.make(greedy)


def build_policy(
    spec: PolicySpec, greedy: bool, overrides: Mapping[str, Any]
) -> tuple[Callable[[], Policy], ObservationConfig]:
    """`agent_factory` and `observation_for` of one spec: what an in-process driver needs."""
    obs = observation_for(spec, overrides)
    return agent_factory(spec, greedy), obs
