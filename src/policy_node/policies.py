"""Policies by name, the learned GNN policy, checkpoints and seeded action sampling.

Every driver (in-process evaluation, the ROS policy node) gets its policy from
`make_policy(spec)` and its per-episode sampling RNG from `policy_rng(seed)`, and a
learned policy samples with `sample_action`. So the same episode seed gives the same
actions in both drivers.

Checkpoints are plain dicts of tensors and built-in types, loaded with
`torch.load(weights_only=True)` (no pickled code runs): the weights, the model config
and the observation config the policy was trained with, the office generator version it
was trained on (`generator_version`), and the training state for `--resume`.
`load_checkpoint` raises `CheckpointError` with one line for a corrupt file or a wrong
format.
"""

from __future__ import annotations

import math
import os
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dsg_node.observation import GraphObservation, ObservationConfig
from dsgnav.config import ConfigError, from_dict, to_dict
from dsgnav.files import give_umask_mode
from policy_node.baselines import BASELINES, Policy, make_baseline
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


def save_checkpoint(
    path: str | Path,
    model: GraphPolicy,
    observation: ObservationConfig,
    extra: dict[str, Any] | None = None,
) -> None:
    """Write a checkpoint atomically (temp file + rename: never a half-written file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "model_state": model.state_dict(),
        "model_config": to_dict(model.config),
        "observation_config": to_dict(observation),
        **(extra or {}),
    }
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        torch.save(payload, tmp)
        give_umask_mode(tmp)  # mkstemp made it 0600
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@dataclass
class Checkpoint:
    model: GraphPolicy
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
    try:
        model = GraphPolicy(from_dict(ModelConfig, raw["model_config"]))
        model.load_state_dict(raw["model_state"])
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
        self.observation_config = observation
        self.greedy = greedy
        self.last_probs = np.full(3, np.nan, np.float32)
        self.last_value = math.nan

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint, greedy: bool = False) -> GnnPolicy:
        return cls(checkpoint.model, checkpoint.observation, greedy)

    def reset(self, seed: int) -> None:
        pass

    @torch.inference_mode()
    def decide(self, obs_list: list[GraphObservation]) -> tuple[np.ndarray, np.ndarray]:
        """Action probabilities float32[B, 3] and values float32[B]."""
        batch = self.model.collate(obs_list)
        hidden = self.model.hidden(batch)
        probs = torch.softmax(self.model.actor(hidden), dim=-1).numpy()
        values = self.model.critic(hidden).reshape(-1).numpy()
        return probs, values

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


POLICY_NAMES = (*BASELINES, "explorer")
PRIVILEGED = ("oracle", "sweeper")
"""Reference agents that read the simulator's ground truth (`dsgnav_lab.reference`): in-process
evaluation only, never on a robot, so `make_policy` refuses them."""


def make_policy(spec: str, greedy: bool = False) -> Policy:
    """`random`, `bump`, `explorer` or the path of a checkpoint."""
    if spec in BASELINES:
        return make_baseline(spec)
    if spec in PRIVILEGED:
        raise ValueError(
            f"{spec}: a privileged reference agent (reads the simulator's ground truth); "
            "in-process evaluation only (dsgnav eval)"
        )
    if spec == "explorer":
        from policy_node.explorer import ExplorerPolicy

        return ExplorerPolicy()
    if not Path(spec).exists():
        raise CheckpointError(
            f"{spec}: neither a policy name ({', '.join(POLICY_NAMES)}) nor a checkpoint file"
        )
    return GnnPolicy.from_checkpoint(load_checkpoint(spec), greedy=greedy)


def required_observation(policy: Policy) -> ObservationConfig | None:
    """The observation config a policy needs (a checkpoint's), or None for any."""
    return getattr(policy, "observation_config", None)
