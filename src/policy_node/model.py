"""The paper's policy network: 3 x GCN(64) + ReLU, an MLP readout, linear actor and critic.

The readout stacks the embeddings of the 8 action nodes (8 * 64 -> 512 -> 512, ReLU), so
the actor sees "what lies around the robot in each of 8 directions" in a fixed order. For
the paper's `No Action Layer` study (observations with `num_action_nodes == 0`) it
mean-pools over the DSG nodes instead (`ModelConfig.readout = "mean_pool"`).

The agent follows CleanRL's API (`get_value`, `get_action_and_value`) over a collated
`GraphBatch`, so `dsgnav_lab.ppo` trains it like any other agent.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical

from dsg_node.observation import F_CATEGORY, F_CLASS, F_POSITION
from dsgnav.labels import OBJECT_CLASSES, ROOM_CLASSES
from dsgnav.layers import ACTION, OBJECTS, PLACES, ROOMS
from policy_node.gcn import GCNLayer, GraphBatch, PackedGraphs, batch_graphs, pack_graphs

NUM_NODE_CLASSES = 1 + len(ROOM_CLASSES) + len(OBJECT_CLASSES)
"""Class ids a node feature can hold (0 unknown, rooms, objects: 0..23, dsgnav.labels)."""
NODE_CATEGORIES = (ACTION, OBJECTS, PLACES, ROOMS)
"""The values of the node-category feature, one input each under `feature_scaling: unit`."""
POSITION_SCALE_M = 5.0
"""`feature_scaling: unit` divides relative positions by this: a pruned 3-hop
observation spans about +-10 m, so positions land in about [-2, 2] like the flags."""


@dataclass
class ModelConfig:
    """Shape of the GNN policy (defaults: the paper's network)."""

    in_features: int = 10
    """Node feature width of the graph observation, `num_features(observation)`: 10, plus
    the optional columns (frontier, room memory), which enter unscaled after the rest."""
    gcn_channels: int = 64
    """Channels of each GCN layer (paper: 64)."""
    gcn_layers: int = 3
    """GCN iterations (paper: 3); observations pruned to this many hops stay exact."""
    readout: Literal["action_nodes", "mean_pool"] = "action_nodes"
    """`action_nodes`: stack the action-node embeddings; `mean_pool`: average all nodes
    (for `no_action_layer` observations, which carry no action nodes)."""
    num_action_nodes: int = 8
    """Action nodes per observation stacked by the `action_nodes` readout (paper: 8)."""
    mlp_hidden: tuple[int, ...] = (512, 512)
    """Readout MLP widths (paper: two layers of 512)."""
    num_actions: int = 3
    """Discrete actions: forward, turn left, turn right (dsgnav.actions)."""
    critic_privileged: int = 0
    """Asymmetric critic: how many privileged inputs the critic head (only) reads beside
    the backbone's output, its linear layer widened by as many columns; 0 (the paper's,
    the default) reads none. Training sets it to the training environment's vector
    (`dsgnav_lab.privileged.PRIVILEGED_SIZE`, 6: ground truth such as the uncovered target
    floor near the robot and the share of steps left). A width, not a flag, so that a
    checkpoint records its critic's shape, and the deployed policy needs no knowledge of
    the vector: the actor and its observation do not change, acting never reads the
    critic, and a value asked without the inputs (evaluation) reads zeros in their place."""
    class_encoding: Literal["raw", "onehot"] = "raw"
    """How the semantic class feature enters the first GCN layer: `raw`, the class id as
    one scalar (the paper's feature vector as it is), or `onehot`, one input per
    node-feature class (ids 0..23 of `dsgnav.labels`; NULL, as on places and action
    nodes, is all zeros), so a linear layer can tell an office from a hallway. The
    observation, its message and bags keep the paper's 10 features either way."""
    feature_scaling: Literal["none", "unit"] = "none"
    """`none`: the features as observed (the paper's; positions in metres); `unit`:
    positions / `POSITION_SCALE_M` and the node category (0, 2, 3, 4) as one input per
    category, so no input of the first layer is an order of magnitude larger than the
    0/1 flags or is a category read as a magnitude. In the model's input layer only, as
    the class encoding."""

    def __post_init__(self) -> None:
        if self.readout == "action_nodes" and self.num_action_nodes < 1:
            raise ValueError("readout action_nodes needs num_action_nodes >= 1")
        if self.gcn_layers < 1 or self.gcn_channels < 1:
            raise ValueError("gcn_layers and gcn_channels must be >= 1")
        if not 0 <= self.critic_privileged <= 1024:
            raise ValueError(f"critic_privileged: {self.critic_privileged} is not in [0, 1024]")
        if self.class_encoding not in ("raw", "onehot"):
            raise ValueError(f"class_encoding: {self.class_encoding!r} is not raw or onehot")
        if self.feature_scaling not in ("none", "unit"):
            raise ValueError(f"feature_scaling: {self.feature_scaling!r} is not none or unit")

    @property
    def input_width(self) -> int:
        """Width of the first GCN layer's input after the class encoding and the scaling."""
        width = self.in_features
        if self.class_encoding == "onehot":
            width += NUM_NODE_CLASSES - 1
        if self.feature_scaling == "unit":
            width += len(NODE_CATEGORIES) - 1
        return width


def layer_init(layer: nn.Linear, std: float = float(np.sqrt(2)), bias: float = 0.0) -> nn.Linear:
    """Orthogonal weights, constant bias (CleanRL's init; heads use small/unit gains)."""
    nn.init.orthogonal_(layer.weight, std)
    nn.init.constant_(layer.bias, bias)
    return layer


Sampler = Callable[[torch.Tensor], torch.Tensor]
"""logits [B, A] -> actions [B]: PPO's per-environment generators (`dsgnav_lab.ppo.
ActionSampler`), so a draw does not depend on the other rows of the batch."""


def sample_action(dist: Categorical, sample: Sampler | None) -> torch.Tensor:
    """An action per row: from `sample(logits)` when given, else torch's global RNG."""
    return dist.sample() if sample is None else sample(dist.logits)


def actor_critic_heads(
    actor: nn.Module,
    critic: nn.Module,
    hidden: torch.Tensor,
    action: torch.Tensor | None = None,
    sample: Sampler | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(action, log_prob, entropy, value) from the backbone output; argument checks off
    (hot path: one call per PPO minibatch)."""
    dist = Categorical(logits=actor(hidden), validate_args=False)
    if action is None:
        action = sample_action(dist, sample)
    return action, dist.log_prob(action), dist.entropy(), critic(hidden)


class GraphPolicy(nn.Module):
    """The paper's actor-critic over graph observations (shared GCN + MLP backbone)."""

    def __init__(self, config: ModelConfig | None = None) -> None:
        super().__init__()
        self.config = cfg = config or ModelConfig()
        self._input_layout(cfg)
        widths = [cfg.input_width] + [cfg.gcn_channels] * cfg.gcn_layers
        pairs = zip(widths[:-1], widths[1:], strict=True)
        self.gcn = nn.ModuleList(GCNLayer(a, b) for a, b in pairs)
        readout_in = cfg.gcn_channels * (
            cfg.num_action_nodes if cfg.readout == "action_nodes" else 1
        )
        mlp: list[nn.Module] = []
        for w in cfg.mlp_hidden:
            mlp += [layer_init(nn.Linear(readout_in, w)), nn.ReLU()]
            readout_in = w
        self.readout_mlp = nn.Sequential(*mlp)
        self.actor = layer_init(nn.Linear(readout_in, cfg.num_actions), std=0.01)
        # the asymmetric critic's privileged inputs enter as extra columns of the same
        # linear head (none by default: the paper's critic, parameter for parameter)
        self.critic = layer_init(nn.Linear(readout_in + cfg.critic_privileged, 1), std=1.0)

    # ---- backbone -----------------------------------------------------------------------

    def _input_layout(self, cfg: ModelConfig) -> None:
        """The constant tensors of `encode` (not weights: kept out of the state dict)."""
        drop = ([F_CLASS] if cfg.class_encoding == "onehot" else []) + (
            [F_CATEGORY] if cfg.feature_scaling == "unit" else []
        )
        keep = [k for k in range(cfg.in_features) if k not in drop]
        div = torch.ones(cfg.in_features)
        if cfg.feature_scaling == "unit":
            div[F_POSITION] = POSITION_SCALE_M
        self.register_buffer("_keep", torch.tensor(keep), persistent=False)
        self.register_buffer("_keep_div", div[keep].clone(), persistent=False)
        self.register_buffer("_class_ids", torch.arange(NUM_NODE_CLASSES).float(), persistent=False)
        self.register_buffer("_categories", torch.tensor(NODE_CATEGORIES).float(), persistent=False)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """Node features as the first GCN layer takes them (`ModelConfig.class_encoding`,
        `feature_scaling`): the kept columns in their order (positions / 5 m under
        `unit`), then the one-hot blocks (classes, then categories; a NULL or unknown
        value sets none). A handful of whole-tensor ops: it runs on every forward."""
        cfg = self.config
        if cfg.class_encoding == "raw" and cfg.feature_scaling == "none":
            return x
        parts = [x.index_select(1, self._keep) / self._keep_div]
        if cfg.class_encoding == "onehot":
            cls = x[:, F_CLASS : F_CLASS + 1].round()
            parts.append((cls == self._class_ids).to(x.dtype))
        if cfg.feature_scaling == "unit":
            cat = x[:, F_CATEGORY : F_CATEGORY + 1]
            parts.append((cat == self._categories).to(x.dtype))
        return torch.cat(parts, dim=1)

    def node_embeddings(self, batch: GraphBatch) -> torch.Tensor:
        """3 x (GCN + ReLU) over every node of the batch: float[sum N, C]."""
        h = self.encode(batch.x)
        for layer in self.gcn:
            h = torch.relu(layer(h, batch.full))
        return h

    def action_embeddings(self, batch: GraphBatch) -> torch.Tensor:
        """Final embeddings of the action nodes, float[B * A, C], graph by graph.

        Uses the batch's receptive-field plan when it has one (same values, fewer rows).
        """
        if batch.layers is None or len(batch.layers) != len(self.gcn):
            return self.node_embeddings(batch).index_select(0, batch.action_rows)
        h = self.encode(batch.x)
        for layer, plan in zip(self.gcn, batch.layers, strict=True):
            h = torch.relu_(layer(h, plan))  # in place: addmm keeps no output
        return h

    def readout(self, batch: GraphBatch) -> torch.Tensor:
        """Graph vectors float[B, C * A] (stacked action nodes) or float[B, C] (mean pool)."""
        cfg = self.config
        if cfg.readout == "action_nodes":
            if batch.num_action_nodes != cfg.num_action_nodes:
                raise ValueError(
                    f"model expects {cfg.num_action_nodes} action nodes per "
                    f"observation, got {batch.num_action_nodes}"
                )
            return self.action_embeddings(batch).reshape(batch.num_graphs, -1)
        h = self.node_embeddings(batch)
        sums = torch.zeros(batch.num_graphs, h.shape[1], dtype=h.dtype)
        sums.index_add_(0, batch.node_graph, h)
        return sums / batch.nodes_per_graph.clamp(min=1).unsqueeze(1).to(h.dtype)

    def hidden(self, batch: GraphBatch) -> torch.Tensor:
        """Shared backbone output float[B, 512] feeding actor and critic."""
        return self.readout_mlp(self.readout(batch))

    # ---- CleanRL agent API --------------------------------------------------------------

    def get_value(self, x: GraphBatch, privileged: torch.Tensor | None = None) -> torch.Tensor:
        return self.value_head(self.hidden(x), privileged)

    def get_action_and_value(
        self,
        x: GraphBatch,
        action: torch.Tensor | None = None,
        sample: Sampler | None = None,
        privileged: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Sample (or score) actions: (action, log_prob, entropy, value[B, 1]);
        `privileged` float[B, critic_privileged] reaches the value only."""
        return self.heads(self.hidden(x), action, sample, privileged)

    def heads(
        self,
        hidden: torch.Tensor,
        action: torch.Tensor | None = None,
        sample: Sampler | None = None,
        privileged: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        if not self.config.critic_privileged:
            return actor_critic_heads(self.actor, self.critic, hidden, action, sample)
        return actor_critic_heads(
            self.actor, lambda h: self.value_head(h, privileged), hidden, action, sample
        )

    @property
    def privileged_size(self) -> int:
        """Width of the privileged vector the critic reads (0: none; the collector asks
        the environment for it when > 0)."""
        return self.config.critic_privileged

    def value_head(
        self, hidden: torch.Tensor, privileged: torch.Tensor | None = None
    ) -> torch.Tensor:
        """V float[B, 1] from the backbone output and, for an asymmetric critic, the
        privileged inputs float[B, critic_privileged] (None: zeros, e.g. where no
        environment computes them: behaviour cloning, evaluation)."""
        k = self.config.critic_privileged
        if not k:
            return self.critic(hidden)
        if privileged is None:
            privileged = hidden.new_zeros(hidden.shape[0], k)
        elif privileged.shape != (hidden.shape[0], k):
            raise ValueError(
                f"value_head: privileged inputs of shape {tuple(privileged.shape)}, "
                f"expected ({hidden.shape[0]}, {k})"
            )
        return self.critic(torch.cat([hidden, privileged.to(hidden.dtype)], dim=1))

    def logits(self, x: GraphBatch) -> torch.Tensor:
        """Action logits float[B, num_actions] (greedy evaluation, inference node)."""
        return self.actor(self.hidden(x))

    @property
    def readout_layers(self) -> int | None:
        """The layers a receptive-field plan covers (None: mean pool reads every node)."""
        return self.config.gcn_layers if self.config.readout == "action_nodes" else None

    def collate(self, obs_list: list) -> GraphBatch:
        """PPO's collate function: batch graphs, with the receptive-field plan if it helps."""
        return batch_graphs(obs_list, readout_layers=self.readout_layers)

    def pack(self, obs_list: list) -> PackedGraphs:
        """A PPO batch's observations packed once: `.batch(indices)` is `collate` of those
        observations (the same arrays) without a Python pass over them per minibatch."""
        return pack_graphs(obs_list, readout_layers=self.readout_layers)
