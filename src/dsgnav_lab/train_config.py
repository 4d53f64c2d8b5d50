"""The configuration of one training run: what `dsgnav train CONFIG` reads.

`TrainConfig` is the YAML schema of `configs/*.yaml` (PPO, model, environment, behaviour
cloning); `train_config` resolves a preset name or a file to it. PPO (`dsgnav_lab.train`)
and behaviour cloning (`dsgnav_lab.offline`) both start from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from dsg_node.observation import extra_features, num_features
from dsgnav.config import (
    MAX_COUNT,
    MAX_STEPS,
    ConfigError,
    check_ranges,
    load_yaml,
    ranged,
    replace,
)
from dsgnav_lab.env import EnvConfig
from dsgnav_lab.ppo import PPO_CONFIGS, PPOConfig
from dsgnav_lab.privileged import PRIVILEGED_INPUTS, PRIVILEGED_SIZE
from policy_node.atarinet import VisuomotorConfig
from policy_node.model import ModelConfig


@dataclass
class BCConfig:
    """Behaviour cloning (`dsgnav train CONFIG --offline FILE`)."""

    epochs: int = ranged(5, ge=1, le=MAX_COUNT)
    """Passes over the dataset."""
    batch_size: int = ranged(64, ge=1, le=MAX_COUNT)
    """Observations per minibatch."""
    learning_rate: float = ranged(3.0e-4, gt=0)
    """Adam step size."""
    value_coef: float = ranged(0.5, ge=0)
    """Weight of the critic's regression on discounted returns (gamma = ppo.gamma), so
    PPO starts from a critic that fits the expert's returns; 0 trains the actor only."""
    entropy_coef: float = ranged(0.0, ge=0)
    """Entropy bonus (keeps the cloned policy stochastic for PPO to explore)."""
    max_grad_norm: float = ranged(0.5, gt=0)
    """Gradient-norm clip, as PPO's."""

    def __post_init__(self) -> None:
        check_ranges(self)


@dataclass
class DaggerConfig:
    """DAgger from the frontier planner before PPO (dsgnav_lab.dagger; `rounds: 0`, the
    default: none)."""

    rounds: int = ranged(0, ge=0, le=100)
    """imitation rounds before PPO (0: PPO from the initial weights, the paper's)"""
    episodes_per_round: int = ranged(8, ge=1, le=MAX_COUNT)
    """training episodes each round runs (each labelled at every step)"""
    expert_decay: float = ranged(0.5, ge=0, le=1)
    """the expert drives a step with probability expert_decay^round"""

    def __post_init__(self) -> None:
        check_ranges(self)


@dataclass
class TrainConfig:
    """Everything one training run needs (a YAML file of these fields, or a preset name)."""

    ppo: PPOConfig = field(default_factory=lambda: _preset("default"))
    """PPO hyperparameters (presets: `paper`, `default`)."""
    model: ModelConfig = field(default_factory=ModelConfig)
    """The GNN (defaults: the paper's network)."""
    visuomotor: VisuomotorConfig = field(default_factory=VisuomotorConfig)
    """The image baselines' network, trained instead of the GNN when `env.visual` names
    an input (`rgb`, `rgbd_sem`, `esdf`; `visuomotor.inputs` follows it)."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """Training scenes (default office-1..4), task and observation."""
    checkpoint_every_steps: int = ranged(100_000, ge=1, le=MAX_STEPS)
    """Write checkpoint.pt every this many environment steps (and at the end)."""
    torch_threads: int = ranged(2, ge=1, le=1024)
    """Threads torch may use (the machine has 2 cores)."""
    bc: BCConfig = field(default_factory=BCConfig)
    """Behaviour cloning for `dsgnav train CONFIG --offline FILE` (dsgnav_lab.offline), and
    the fit of each DAgger round."""
    dagger: DaggerConfig = field(default_factory=DaggerConfig)
    """A warm start by DAgger from the frontier planner before PPO (dsgnav_lab.dagger)."""

    def __post_init__(self) -> None:
        check_ranges(self)


def _preset(name: str) -> PPOConfig:
    """A copy of a PPO preset: each run owns its config, so changing one run's `ppo`
    changes neither another run's nor the preset itself."""
    return replace(PPO_CONFIGS[name])


def train_config(spec: str) -> TrainConfig:
    """A preset name (`paper`, `default`) or the path of a TrainConfig YAML file."""
    if spec in PPO_CONFIGS:
        return TrainConfig(ppo=_preset(spec))
    if not Path(spec).is_file():
        raise ConfigError(f"{spec}: neither a preset ({', '.join(PPO_CONFIGS)}) nor a config file")
    return load_yaml(TrainConfig, spec)


def visuomotor_config(cfg: TrainConfig) -> VisuomotorConfig | None:
    """The image network of a visuomotor run (inputs = `env.visual`), None for the GNN."""
    if not cfg.env.visual:
        return None
    if not cfg.ppo.seq_len:
        raise ConfigError("env.visual (a recurrent image policy) needs ppo.seq_len > 0")
    return replace(cfg.visuomotor, inputs=cfg.env.visual)


def build_model(cfg: TrainConfig):
    """The network a run trains: `AtariNetGRUPolicy` when `env.visual`, else `GraphPolicy`."""
    from policy_node.atarinet import AtariNetGRUPolicy
    from policy_node.model import GraphPolicy

    visual = visuomotor_config(cfg)
    return AtariNetGRUPolicy(visual) if visual is not None else GraphPolicy(model_config(cfg))


def model_config(cfg: TrainConfig) -> ModelConfig:
    """The model config of a run, checked against its observation (one line if they clash)."""
    obs = cfg.env.observation
    if obs.no_action_layer and cfg.model.readout != "mean_pool":
        raise ConfigError("env.observation.no_action_layer needs model.readout: mean_pool")
    if not obs.no_action_layer and cfg.model.num_action_nodes != obs.num_action_nodes:
        raise ConfigError("model.num_action_nodes must equal env.observation.num_action_nodes")
    if cfg.model.critic_privileged not in (0, PRIVILEGED_SIZE):
        raise ConfigError(
            f"model.critic_privileged must be 0 or {PRIVILEGED_SIZE} (the training "
            f"environment's privileged inputs: {', '.join(PRIVILEGED_INPUTS)})"
        )
    if obs.prune and obs.hops < cfg.model.gcn_layers:
        raise ConfigError("env.observation.hops must be >= model.gcn_layers when pruning")
    width = num_features(obs)
    if not cfg.env.visual and cfg.model.in_features != width:
        extra = ", ".join(extra_features(obs)) or "none"
        raise ConfigError(
            f"model.in_features ({cfg.model.in_features}) must equal the observation's "
            f"width {width} (10 + optional columns: {extra})"
        )
    return cfg.model
