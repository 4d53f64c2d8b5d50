"""The paper's visuomotor baselines: AtariNet CNN + pose + GRU, actor and critic (Table 1).

Inputs (`VisuomotorConfig.inputs`), what the simulator's camera and ESDF publish:

    rgb       3 x 120 x 160: the colour image
    rgbd_sem  5 x 120 x 160: colour, depth and the semantic image as channels
    esdf      1 x 64 x 64: the robot-centred, heading-aligned ESDF crop

An observation is `{"image": C x H x W, "pose": (x, y, heading)}` as `pack_observation`
makes it from the sensor images, stored compactly (uint8 for camera images: depth is
quantised to `DEPTH_MAX_M` / 255 = 4 cm; float32 for the ESDF crop); the network turns it
into floats in [0, 1] (camera) or ESDF metres / `ESDF_SCALE_M`. The semantic image
enters as one channel, its class id of `dsgnav.labels` / `NUM_SEMANTIC_IDS` (ids 0..23,
an ordinal code: the paper does not say how its semantic channel was encoded, and one
channel keeps the 5-channel cost the budget was measured with). The pose enters as
(x / 10 m, y / 10 m, heading / pi).

Network (paper-facts): conv 8x8/4 (32, padding 4), 4x4/2 (64, padding 1), 3x3/1 (64,
padding 1), ReLU each, linear 512 + ReLU; the pose concatenated; GRU 256; linear actor and
critic. The agent is recurrent for `dsgnav_lab.ppo`: `initial_state(n)`, and
`get_action_and_value(x, action, state=, episode_start=)` over a batch of B
environments at one step or of L x B steps (time-major, flattened), resetting the state
where an episode starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical

from dsgnav.labels import OBJECT_CLASSES, ROOM_CLASSES
from policy_node.model import Sampler, layer_init, sample_action

VisualInputs = Literal["rgb", "rgbd_sem", "esdf"]
CHANNELS: dict[str, int] = {"rgb": 3, "rgbd_sem": 5, "esdf": 1}
SENSORS: dict[str, tuple[str, ...]] = {
    "rgb": ("rgb",),
    "rgbd_sem": ("rgb", "depth", "semantic"),
    "esdf": ("esdf_crop",),
}
"""the simulator's sensors (`SimConfig.sensors`) each input needs"""
DEPTH_MAX_M = 10.0
"""depth is clipped here before quantising (indoor rooms: a farther wall is 'far')"""
ESDF_SCALE_M = 2.0
NUM_SEMANTIC_IDS = 1 + len(ROOM_CLASSES) + len(OBJECT_CLASSES)
POSE_SCALE = (10.0, 10.0, math.pi)


@dataclass
class VisuomotorConfig:
    """Shape of a visuomotor baseline (defaults: the paper's network)."""

    inputs: VisualInputs = "rgb"
    """rgb | rgbd_sem | esdf"""
    image_height: int = 120
    image_width: int = 160
    """camera image size (the ESDF crop's side is `esdf_cells`)"""
    esdf_cells: int = 64
    hidden: int = 512
    """width of the linear layer after the CNN (paper: 512)"""
    gru: int = 256
    """GRU state size (paper: 256)"""
    num_actions: int = 3
    cnn_dtype: Literal["float32", "bfloat16"] = "float32"
    """what the CNN and its linear layer compute in: `bfloat16` runs them under CPU
    autocast (weights, GRU, heads and the optimizer stay float32). On a CPU with
    AVX512-BF16 that is ~1.8x the speed of their forward + backward pass, the learner's
    cost (issue 13: RGB-D + Sem., 128 samples, one thread: 0.51 vs 0.93 s under load)."""

    def __post_init__(self) -> None:
        if self.inputs not in CHANNELS:
            raise ValueError(f"inputs: {self.inputs!r} is not one of {', '.join(CHANNELS)}")
        if min(self.image_height, self.image_width, self.esdf_cells, self.hidden, self.gru) < 1:
            raise ValueError("image sizes, hidden and gru must be >= 1")
        if self.cnn_dtype not in ("float32", "bfloat16"):
            raise ValueError(f"cnn_dtype: {self.cnn_dtype!r} is not float32 or bfloat16")

    @property
    def image_shape(self) -> tuple[int, int, int]:
        """C, H, W of the packed image."""
        if self.inputs == "esdf":
            return (1, self.esdf_cells, self.esdf_cells)
        return (CHANNELS[self.inputs], self.image_height, self.image_width)


def pack_observation(
    inputs: VisualInputs, images: dict[str, np.ndarray], pose: tuple[float, float, float]
) -> dict[str, np.ndarray]:
    """A stored observation from the sensor images (`OfficeSim.render()` / the camera
    topics): `image` C x H x W (uint8 camera channels, float32 ESDF), `pose` float32[3]."""
    if inputs == "rgb":
        image = np.ascontiguousarray(images["rgb"].transpose(2, 0, 1))
    elif inputs == "rgbd_sem":
        h, w = images["depth"].shape
        image = np.empty((5, h, w), np.uint8)
        image[:3] = images["rgb"].transpose(2, 0, 1)
        depth = np.nan_to_num(images["depth"], nan=DEPTH_MAX_M, posinf=DEPTH_MAX_M)
        image[3] = np.rint(np.clip(depth, 0.0, DEPTH_MAX_M) * (255.0 / DEPTH_MAX_M))
        image[4] = images["semantic"]
    elif inputs == "esdf":
        image = np.asarray(images["esdf_crop"], np.float32)[None].copy()
    else:
        raise ValueError(f"inputs: {inputs!r} is not one of {', '.join(CHANNELS)}")
    return {"image": image, "pose": np.asarray(pose, np.float32)}


@dataclass
class VisualBatch:
    """Observations collated for the network: images float [B, C, H, W], pose [B, 3]."""

    image: torch.Tensor
    pose: torch.Tensor

    def __len__(self) -> int:
        return int(self.image.shape[0])


def collate_visual(obs: list[dict[str, np.ndarray]]) -> VisualBatch:
    """Stack stored observations (their dtypes kept; the network scales them)."""
    image = torch.from_numpy(np.stack([o["image"] for o in obs]))
    pose = torch.from_numpy(np.stack([o["pose"] for o in obs]))
    return VisualBatch(image, pose)


def _channel_scale(inputs: str) -> torch.Tensor:
    if inputs == "esdf":
        return torch.tensor([1.0 / ESDF_SCALE_M])
    scale = [1.0 / 255.0] * 3
    if inputs == "rgbd_sem":
        scale += [1.0 / 255.0, 1.0 / NUM_SEMANTIC_IDS]
    return torch.tensor(scale)


def gru_unroll(
    gru: nn.GRU, feats: torch.Tensor, state: torch.Tensor, episode_start: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Run `gru` over time-major inputs [L, B, F] from `state` [1, B, H], zeroing the
    state of environment b before step t where `episode_start[t, b]`: one GRU call per
    stretch of steps in which no episode starts (a long episode is one call, not L)."""
    starts = episode_start.to(torch.bool)
    cuts = torch.nonzero(starts[1:].any(dim=1)).flatten().add(1).tolist()
    bounds = [0, *cuts, feats.shape[0]]
    outs = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        state = state * (~starts[a]).to(state.dtype).view(1, -1, 1)
        out, state = gru(feats[a:b], state)
        outs.append(out)
    return torch.cat(outs), state


class AtariNetGRUPolicy(nn.Module):
    """The paper's baseline actor-critic: AtariNet CNN, pose, GRU, linear heads."""

    recurrent = True

    def __init__(self, config: VisuomotorConfig | None = None) -> None:
        super().__init__()
        self.config = cfg = config or VisuomotorConfig()
        c, h, w = cfg.image_shape
        self.register_buffer("scale", _channel_scale(cfg.inputs).view(1, c, 1, 1))
        self.register_buffer("pose_scale", torch.tensor(POSE_SCALE, dtype=torch.float32))
        self.cnn = nn.Sequential(
            layer_init(nn.Conv2d(c, 32, 8, stride=4, padding=4)),
            nn.ReLU(),
            layer_init(nn.Conv2d(32, 64, 4, stride=2, padding=1)),
            nn.ReLU(),
            layer_init(nn.Conv2d(64, 64, 3, stride=1, padding=1)),
            nn.ReLU(),
            nn.Flatten(),
        )
        # channels-last convolutions: oneDNN's direct kernels; the 5-channel RGB-D + Sem
        # network trains 13% faster (fwd + bwd of 128 samples, one thread: 0.68 s vs 0.78
        # s on the quiet 2-core machine), RGB and ESDF the same within noise
        self.cnn.to(memory_format=torch.channels_last)
        with torch.no_grad():
            flat = self.cnn(torch.zeros(1, c, h, w)).shape[1]
        self.linear = nn.Sequential(layer_init(nn.Linear(flat, cfg.hidden)), nn.ReLU())
        self.gru = nn.GRU(cfg.hidden + 3, cfg.gru)
        for name, p in self.gru.named_parameters():
            if "weight" in name:
                nn.init.orthogonal_(p, 1.0)
            else:
                nn.init.constant_(p, 0.0)
        self.actor = layer_init(nn.Linear(cfg.gru, cfg.num_actions), std=0.01)
        self.critic = layer_init(nn.Linear(cfg.gru, 1), std=1.0)

    @staticmethod
    def collate(obs: list[dict[str, np.ndarray]]) -> VisualBatch:
        """PPO's collate function (`collate_visual`)."""
        return collate_visual(obs)

    def initial_state(self, num_envs: int) -> torch.Tensor:
        """The GRU state of new episodes: zeros [1, num_envs, gru]."""
        return torch.zeros(1, num_envs, self.config.gru)

    def features(self, x: VisualBatch) -> torch.Tensor:
        """CNN + linear + pose: float [B, hidden + 3]."""
        image = (x.image.to(torch.float32) * self.scale).contiguous(
            memory_format=torch.channels_last
        )
        pose = x.pose / self.pose_scale
        bf16 = self.config.cnn_dtype == "bfloat16"
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            seen = self.linear(self.cnn(image))
        return torch.cat([seen.to(torch.float32), pose], dim=1)

    def memory(
        self, x: VisualBatch, state: torch.Tensor, episode_start: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """GRU outputs [L * B, gru] and the final state, for L x B time-major steps of B
        environments (L = len(x) / B); the state is zeroed where an episode starts."""
        b = state.shape[1]
        feats = self.features(x).view(-1, b, self.gru.input_size)
        out, state = gru_unroll(self.gru, feats, state, episode_start.view(-1, b))
        return out.reshape(-1, self.config.gru), state

    def get_value(
        self, x: VisualBatch, state: torch.Tensor, episode_start: torch.Tensor
    ) -> torch.Tensor:
        hidden, _ = self.memory(x, state, episode_start)
        return self.critic(hidden)

    def get_action_and_value(
        self,
        x: VisualBatch,
        action: torch.Tensor | None = None,
        state: torch.Tensor | None = None,
        episode_start: torch.Tensor | None = None,
        sample: Sampler | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """(action, log_prob, entropy, value, next state); without a state, every row
        starts an episode (one step of len(x) new episodes). `sample`: see
        `policy_node.model.sample_action`."""
        if state is None:
            state = self.initial_state(len(x))
        if episode_start is None:
            episode_start = torch.zeros(len(x), dtype=torch.bool)
        hidden, state = self.memory(x, state, episode_start)
        dist = Categorical(logits=self.actor(hidden), validate_args=False)
        if action is None:
            action = sample_action(dist, sample)
        return action, dist.log_prob(action), dist.entropy(), self.critic(hidden), state

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())
