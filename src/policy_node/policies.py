"""Policies by name, the learned GNN policy, checkpoints and seeded action sampling.

Every driver (in-process evaluation, the ROS policy node) gets its policy from a
`policy_node.spec.PolicySpec` and its per-episode sampling RNG from `policy_rng(seed)`, and
a learned policy samples with `sample_action`. So the same episode seed gives the same
actions in both drivers.

Checkpoints are plain dicts of tensors and built-in types, loaded with
`torch.load(weights_only=True)` (no pickled code runs): the weights, the model config
and the observation config the policy was trained with, the office generator version it
was trained on (`generator_version`), and the training state for `--resume`. Their
`model_kind` is `gcn` (the paper's GNN, `GraphPolicy`; a checkpoint without the field is
one) or `visuomotor` (an image baseline, `policy_node.atarinet.AtariNetGRUPolicy`, whose
`model_config` is a `VisuomotorConfig`); weights may be stored in float16
(`save_checkpoint(..., half=True)`: committed image baselines, their zip entries
deflated as well) and load as float32.
`load_checkpoint` raises `CheckpointError` with one line for a corrupt file or a wrong
format.
"""

from __future__ import annotations

import math
import os
import tempfile
import warnings
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dsg_node.observation import GraphObservation, ObservationConfig
from dsgnav.config import ConfigError, from_dict, to_dict
from dsgnav.files import give_umask_mode
from policy_node.atarinet import AtariNetGRUPolicy, VisuomotorConfig, collate_visual
from policy_node.inference import GcnInference, softmax
from policy_node.model import GraphPolicy, ModelConfig

CHECKPOINT_FORMAT = "dsgnav-checkpoint-v1"
POLICY_RNG_SALT = 0x9E3779B9  # separates the policy's stream from the simulator's


class CheckpointError(ValueError):
    """A checkpoint that cannot be used (corrupt, wrong format, wrong observation)."""


def policy_rng(seed: int) -> np.random.Generator:
    """The policy's sampling RNG for the episode with this seed (same in every driver)."""
    return np.random.default_rng([int(seed) % (2**63), POLICY_RNG_SALT])


def sample_action(probs: np.ndarray, rng: np.random.Generator) -> int:
    """Draw an action from `probs` with one uniform from `rng` (inverse CDF)."""
    cdf = np.cumsum(np.asarray(probs, np.float64))
    return int(min(np.searchsorted(cdf, rng.random() * cdf[-1], side="right"), len(cdf) - 1))


# ---- checkpoints ----------------------------------------------------------------------------


MODEL_KINDS = ("gcn", "visuomotor")


def model_kind(model: torch.nn.Module) -> str:
    """`visuomotor` for an image baseline, `gcn` for the graph policy."""
    return "visuomotor" if isinstance(model, AtariNetGRUPolicy) else "gcn"


def save_checkpoint(
    path: str | Path,
    model: GraphPolicy | AtariNetGRUPolicy,
    observation: ObservationConfig,
    extra: dict[str, Any] | None = None,
    half: bool = False,
) -> None:
    """Write a checkpoint atomically (temp file + rename: never a half-written file);
    `half` stores floating-point weights in float16 (half the bytes; they load as float32)
    in deflated zip entries (another ~8% for trained image weights: the committed RGB
    baselines stay under the repository's 20 MB per file); `torch.load` reads either."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = model.state_dict()
    if half:
        state = {k: v.half() if v.is_floating_point() else v for k, v in state.items()}
    payload = {
        "format": CHECKPOINT_FORMAT,
        "model_kind": model_kind(model),
        "model_state": state,
        "model_config": to_dict(model.config),
        "observation_config": to_dict(observation),
        **(extra or {}),
    }
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        torch.save(payload, tmp)
        if half:
            _deflate(tmp)
        give_umask_mode(tmp)  # mkstemp made it 0600
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _deflate(path: str | Path) -> None:
    """Rewrite torch's zip file with deflated entries, in place (torch stores them
    uncompressed, aligned for `torch.load(mmap=True)`, which a deflated file cannot do)."""
    packed = f"{path}.deflate"
    try:
        with zipfile.ZipFile(path) as src, zipfile.ZipFile(packed, "w") as dst:
            for entry in src.infolist():  # its own time stamp: the same input, the same bytes
                info = zipfile.ZipInfo(entry.filename, entry.date_time)
                dst.writestr(info, src.read(entry), zipfile.ZIP_DEFLATED, 9)
        os.replace(packed, path)
    finally:
        if os.path.exists(packed):
            os.unlink(packed)


@dataclass
class Checkpoint:
    model: GraphPolicy | AtariNetGRUPolicy
    observation: ObservationConfig
    raw: dict[str, Any]
    generator: int = 1
    """office generator version the policy was trained on (`generator_version`; a
    checkpoint without it predates the versions: version 1)"""


def load_checkpoint(path: str | Path) -> Checkpoint:
    """Load a checkpoint safely; `CheckpointError` (one line) when it cannot be used."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        with warnings.catch_warnings():  # torch warns about odd pickles before it fails
            warnings.simplefilter("ignore")
            raw = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - any unpickling failure means a corrupt file
        raise CheckpointError(f"{path}: not a readable checkpoint ({e.__class__.__name__})") from e
    if not isinstance(raw, dict) or raw.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path}: not a dsgnav checkpoint (format {CHECKPOINT_FORMAT})")
    kind = raw.get("model_kind", "gcn")
    if kind not in MODEL_KINDS:
        raise CheckpointError(
            f"{path}: unknown model_kind {kind!r} (known: {', '.join(MODEL_KINDS)})"
        )
    try:
        if kind == "visuomotor":
            model = AtariNetGRUPolicy(from_dict(VisuomotorConfig, raw["model_config"]))
        else:
            model = GraphPolicy(from_dict(ModelConfig, raw["model_config"]))
        state = {
            k: v.float() if torch.is_tensor(v) and v.dtype == torch.float16 else v
            for k, v in raw["model_state"].items()
        }
        model.load_state_dict(state)
        obs = from_dict(ObservationConfig, raw["observation_config"])
        generator = int(raw.get("generator_version", 1))
    except (ConfigError, KeyError, RuntimeError, TypeError, ValueError) as e:
        raise CheckpointError(
            f"{path}: checkpoint content does not fit this dsgnav ({_one_line(e)})"
        ) from e
    model.eval()
    return Checkpoint(model, obs, raw, generator)


def _one_line(e: Exception) -> str:
    """torch's load_state_dict lists every mismatched tensor over many lines: the first
    mismatch and how many there are, in one line."""
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
    if not lines:
        return type(e).__name__
    details = [ln for ln in lines[1:] if ln.startswith(("size mismatch", "Missing", "Unexpected"))]
    if not details:
        return lines[0][:300]
    head = details[0].rstrip(".")
    more = f" (and {len(details) - 1} more)" if len(details) > 1 else ""
    return f"{head[:240]}{more}"


# ---- the learned policy ----------------------------------------------------------------------


class GnnPolicy:
    """The paper's GCN policy from a checkpoint: stochastic (paper) or greedy actions.

    `act_batch` decides for several environments at once (faster evaluation); `act` is
    `act_batch` of one, so a single-environment run is bit-identical in every driver.
    """

    name = "gnn"

    def __init__(
        self, model: GraphPolicy, observation: ObservationConfig | None = None, greedy: bool = False
    ) -> None:
        self.model = model.eval()
        self.fast = GcnInference(self.model)  # the numpy forward, for acting
        self.observation_config = observation
        self.greedy = greedy
        self.last_probs = np.full(3, np.nan, np.float32)
        self.last_value = math.nan

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint, greedy: bool = False) -> GnnPolicy:
        return cls(checkpoint.model, checkpoint.observation, greedy)

    def reset(self, seed: int) -> None:
        pass

    def decide(self, obs_list: list[GraphObservation]) -> tuple[np.ndarray, np.ndarray]:
        """Action probabilities float32[B, 3] and values float32[B] (`GcnInference`: the
        model's numbers to float rounding, without torch's per-operator cost)."""
        logits, values = self.fast.decide(obs_list)
        return softmax(logits), values

    def act_batch(
        self,
        obs_list: list[GraphObservation],
        rngs: list[np.random.Generator],
        collided: list[bool] | None = None,
    ) -> list[int]:
        probs, values = self.decide(obs_list)
        self.last_probs, self.last_value = probs[-1], float(values[-1])
        if self.greedy:
            return [int(np.argmax(p)) for p in probs]
        return [sample_action(p, r) for p, r in zip(probs, rngs, strict=True)]

    def act(self, obs: GraphObservation, rng: np.random.Generator, collided: bool = False) -> int:
        return self.act_batch([obs], [rng])[0]


class ImagePolicy:
    """A visuomotor baseline from a checkpoint (AtariNet + GRU): one per episode slot, as
    it keeps the GRU state across the steps of its episode (zeroed by `reset`).

    Its observations are `policy_node.atarinet.pack_observation` of the sensor images and
    pose; `visual` names the input (`rgb`, `rgbd_sem`, `esdf`), so a driver knows what to
    render or subscribe to. `sibling` gives another slot over the same network, and
    `act_group` decides for several slots in one forward pass (the evaluation's batch);
    `act` is `act_group` of one, so a single-environment run is the same in every driver.
    """

    name = "visuomotor"

    def __init__(self, model: AtariNetGRUPolicy, greedy: bool = False) -> None:
        self.model = model.eval()
        self.visual = model.config.inputs
        self.greedy = greedy
        self.state = model.initial_state(1)
        self.last_probs = np.full(3, np.nan, np.float32)
        self.last_value = math.nan

    def sibling(self) -> ImagePolicy:
        """Another episode slot sharing this network (its own GRU state)."""
        return ImagePolicy(self.model, self.greedy)

    def reset(self, seed: int) -> None:
        self.state = self.model.initial_state(1)

    @staticmethod
    @torch.inference_mode()
    def act_group(
        group: Sequence[ImagePolicy],
        obs_list: Sequence[dict[str, np.ndarray]],
        rngs: Sequence[np.random.Generator],
    ) -> list[int]:
        """One forward pass for the slots of `group` (one network), each slot's GRU state
        carried in its own policy."""
        model = group[0].model
        if any(p.model is not model for p in group):
            raise ValueError("act_group: the policies do not share one network")
        x = collate_visual(list(obs_list))
        state = torch.cat([p.state for p in group], dim=1)
        hidden, state = model.memory(x, state, torch.zeros(len(group), dtype=torch.bool))
        probs = torch.softmax(model.actor(hidden), dim=-1).numpy()
        values = model.critic(hidden).reshape(-1).numpy()
        actions = []
        for i, (p, rng) in enumerate(zip(group, rngs, strict=True)):
            p.state = state[:, i : i + 1].clone()
            p.last_probs, p.last_value = probs[i], float(values[i])
            actions.append(int(np.argmax(probs[i])) if p.greedy else sample_action(probs[i], rng))
        return actions

    def act(
        self, obs: dict[str, np.ndarray], rng: np.random.Generator, collided: bool = False
    ) -> int:
        return self.act_group([self], [obs], [rng])[0]
