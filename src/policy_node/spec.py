"""What `--policy TEXT` names, resolved once: a `PolicySpec`.

Every command, experiment, benchmark and the launcher takes a policy as text: a scripted
policy's name (`random`, `bump`, `explorer`), a privileged reference agent's (`oracle`,
`sweeper`: they read the simulator's ground truth, so they run in-process only), or the
path of a checkpoint (the paper's GCN or an image baseline). `resolve_policy` reads that
text once, loading a checkpoint once, into a typed spec that says what kind of policy it
is and what it needs (its observation config, its image input, the office generator it
was trained on); `PolicySpec.make` builds the policies a driver runs from it, sharing the
loaded network. The names live only here, so adding a policy is one entry in `SCRIPTED`
or `PRIVILEGED` (a privileged agent's implementation is `dsgnav_lab.reference`'s, which
this layer may not import). policy_node, a separate process, resolves the same text again.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from dsg_node.observation import ObservationConfig
from policy_node.atarinet import AtariNetGRUPolicy
from policy_node.baselines import BumpPolicy, Policy, RandomPolicy
from policy_node.explorer import ExplorerPolicy
from policy_node.frontier import FrontierPolicy
from policy_node.policies import Checkpoint, GnnPolicy, ImagePolicy, load_checkpoint


class PolicyKind(StrEnum):
    """What kind of policy a spec names."""

    GCN = "gcn"
    """learned: the paper's GNN over the graph observation (a checkpoint)"""
    IMAGE = "image"
    """learned: a visuomotor baseline over rendered images (a checkpoint)"""
    SCRIPTED = "scripted"
    """a hand-written policy that a robot could run (no checkpoint)"""
    PRIVILEGED = "privileged"
    """a reference agent that reads the simulator's ground truth: in-process only"""


SCRIPTED: dict[str, type] = {
    "random": RandomPolicy,
    "bump": BumpPolicy,
    "explorer": ExplorerPolicy,
    "frontier": FrontierPolicy,
}
"""Scripted policies by name: a fresh one per episode slot (they keep per-episode state);
a class's `observation_config`, where it has one, is the graph observation it needs."""
PRIVILEGED = ("oracle", "sweeper")
"""Privileged reference agents by name (`dsgnav_lab.reference` implements them)."""
CLASSICAL = ("frontier",)
"""Scripted policies that are classical reference planners (a robot could run them): every
table names them so, beside the privileged agents."""


class PolicySpecError(ValueError):
    """`--policy` text that names no usable policy: one line saying why."""


def policy_names() -> tuple[str, ...]:
    """Every policy name `--policy` takes (besides a checkpoint path)."""
    return (*SCRIPTED, *PRIVILEGED)


def named_kind(text: str) -> PolicyKind | None:
    """The kind of a policy *name*, None for anything else (a checkpoint path): a check
    that reads no file (a report's policy may name a checkpoint that is not here)."""
    if text in SCRIPTED:
        return PolicyKind.SCRIPTED
    if text in PRIVILEGED:
        return PolicyKind.PRIVILEGED
    return None


def is_privileged(text: str) -> bool:
    """Whether `text` names a privileged reference agent (a row, a report: labelled so)."""
    return named_kind(text) is PolicyKind.PRIVILEGED


def policy_tag(text: str) -> str:
    """What a table says beside a policy's name: `privileged` (reads the simulator's ground
    truth), `classical, non-privileged` (a reference planner on what the robot observed),
    "" for the rest."""
    if is_privileged(text):
        return "privileged"
    return "classical, non-privileged" if text in CLASSICAL else ""


@dataclass(frozen=True)
class PolicySpec:
    """One policy, resolved: its kind and, for a learned one, its loaded checkpoint."""

    text: str
    """as given: the name, or the checkpoint path as the user wrote it"""
    kind: PolicyKind
    checkpoint: Checkpoint | None = None

    @property
    def learned(self) -> bool:
        return self.kind in (PolicyKind.GCN, PolicyKind.IMAGE)

    @property
    def privileged(self) -> bool:
        return self.kind is PolicyKind.PRIVILEGED

    @property
    def path(self) -> Path | None:
        """The checkpoint file of a learned policy."""
        return Path(self.text) if self.learned else None

    @property
    def visual(self) -> str:
        """The image input an image policy reads (`rgb`, `rgbd_sem`, `esdf`); "" for the rest."""
        if self.kind is PolicyKind.IMAGE:
            return str(self.checkpoint.model.config.inputs)
        return ""

    @property
    def graph_sensors(self) -> tuple[str, ...]:
        """The sensor images a scripted policy reads with its graph observation (the
        frontier planner's `esdf_crop`: it gets a `policy_node.frames.SensedGraph`)."""
        if self.kind is PolicyKind.SCRIPTED:
            return tuple(getattr(SCRIPTED[self.text], "sensors", ()))
        return ()

    @property
    def sensors(self) -> tuple[str, ...]:
        """Every sensor image the policy reads: an image policy's input or the above."""
        if self.kind is PolicyKind.IMAGE:
            from policy_node.atarinet import SENSORS

            return tuple(SENSORS[self.visual])
        return self.graph_sensors

    @property
    def generator(self) -> int | None:
        """The office generator version a learned policy was trained on (None otherwise)."""
        return self.checkpoint.generator if self.learned else None

    @property
    def observation(self) -> ObservationConfig | None:
        """The graph observation the policy needs: a GCN's was trained on, a scripted
        policy's own (the explorer reads the unpruned graph); None: it takes any."""
        if self.kind is PolicyKind.GCN:
            return self.checkpoint.observation
        if self.kind is PolicyKind.SCRIPTED:
            return getattr(SCRIPTED[self.text], "observation_config", None)
        return None

    @property
    def reads_action_layer(self) -> bool:
        """A GCN whose readout reads the action nodes (only a mean_pool one runs without)."""
        return self.kind is PolicyKind.GCN and self.checkpoint.model.config.readout != "mean_pool"

    def make(self, greedy: bool = False) -> Policy:
        """A new policy of this spec for one driver slot; learned ones share the network
        loaded once (sampled or, with `greedy`, argmax actions)."""
        if self.kind is PolicyKind.SCRIPTED:
            return SCRIPTED[self.text]()
        if self.kind is PolicyKind.GCN:
            return GnnPolicy.from_checkpoint(self.checkpoint, greedy=greedy)
        if self.kind is PolicyKind.IMAGE:
            return ImagePolicy(self.checkpoint.model, greedy=greedy)
        raise PolicySpecError(
            f"{self.text}: a privileged reference agent (it reads the simulator's ground "
            f"truth) runs in-process only: dsgnav eval --policy {self.text}"
        )


def resolve_policy(text: str) -> PolicySpec:
    """The spec `--policy TEXT` names; a checkpoint is loaded here, once.
    `PolicySpecError` (one line) for an unknown name, a missing, unreadable or foreign file."""
    kind = named_kind(text)
    if kind is not None:
        return PolicySpec(text, kind)
    path = Path(text)
    if path.is_dir():
        raise PolicySpecError(
            f"{text}: a directory, not a checkpoint file (a run's weights are {path / 'policy.pt'})"
        )
    if not path.exists():
        raise PolicySpecError(
            f"{text}: neither a policy name ({', '.join(policy_names())}) nor a checkpoint file"
        )
    try:
        ck = load_checkpoint(path)
    except ValueError as e:  # CheckpointError
        raise PolicySpecError(str(e)) from e
    kind = PolicyKind.IMAGE if isinstance(ck.model, AtariNetGRUPolicy) else PolicyKind.GCN
    return PolicySpec(text, kind, ck)
