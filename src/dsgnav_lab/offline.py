"""Offline training: datasets of recorded episodes and behaviour cloning of the GNN policy.

`dsgnav dataset BAG... --out FILE` turns recordings of the node graph into one file of
(graph observation, action, reward, done) sequences, episode by episode; `dsgnav train
CONFIG --offline FILE --out DIR` fits the policy to the recorded actions (cross-entropy;
the critic to the discounted returns) and writes a normal checkpoint, so that
`dsgnav train CONFIG --init DIR/checkpoint.pt` starts PPO from it.

The file is a `.npz` of plain arrays, struct-of-arrays with offsets (observation `i` owns
nodes `node_offsets[i]:node_offsets[i+1]` and edges `edge_offsets[i]:edge_offsets[i+1]`,
episode `k` owns observations `episode_offsets[k]:episode_offsets[k+1]`); it loads with
`allow_pickle=False`, so no recorded file can run code.

Observation config: the GNN reads only the action nodes after K GCN layers, and a K-hop
pruned observation gives exactly the full observation's action-node outputs (dsg_node.prune,
tested in tests/test_dsg_prune.py). So the explorer's unpruned observations (its config is
the default one with `prune=False`) teach the policy exactly what the pruned observations it
runs on will show it; they are stored as recorded. What cannot be checked from a bag (the
study switches) must match the CONFIG's `env.observation`, which the checkpoint stores.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dsg_node.observation import GraphObservation
from dsgnav import topics as T
from dsgnav.actions import NUM_ACTIONS
from dsgnav.files import DirClaim, claim_dir, replacing
from dsgnav_lab.ppo import make_optimizer
from dsgnav_lab.train_config import BCConfig, TrainConfig, model_config

DATASET_FORMAT = "dsgnav-offline-v1"
NEEDED_TOPICS = (T.GRAPH_OBSERVATION, T.COMMAND, T.EPISODE_STATUS)


class DatasetError(ValueError):
    """A bag or dataset file that cannot be used (one line naming the file and the problem)."""


# ---- the dataset ---------------------------------------------------------------------------


@dataclass
class OfflineDataset:
    """Recorded episodes as flat arrays (see module doc); `observation(i)` is a view."""

    arrays: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.arrays["action"].shape[0])

    @property
    def num_episodes(self) -> int:
        return int(self.arrays["episode_offsets"].shape[0] - 1)

    def observation(self, i: int) -> GraphObservation:
        a = self.arrays
        n0, n1 = a["node_offsets"][i], a["node_offsets"][i + 1]
        e0, e1 = a["edge_offsets"][i], a["edge_offsets"][i + 1]
        return GraphObservation(
            features=a["features"][n0:n1],
            edge_index=a["edge_index"][:, e0:e1],
            edge_weight=a["edge_weight"][e0:e1],
            num_action_nodes=int(a["num_action_nodes"][i]),
            node_layer=a["node_layer"][n0:n1],
            node_ids=a["node_ids"][n0:n1],
            step=int(a["step"][i]),
            pruned=bool(a["pruned"][i]),
        )

    def observations(self) -> list[GraphObservation]:
        return [self.observation(i) for i in range(len(self))]

    def discounted_returns(self, gamma: float) -> np.ndarray:
        """float32[S]: sum_k gamma^k r_{t+k} to the end of each episode (an episode's
        `done` can only be its last step; a cut recording ends the sum there)."""
        from scipy.signal import lfilter

        off = self.arrays["episode_offsets"]
        r = self.arrays["reward"].astype(np.float64)
        out = np.zeros(len(self), np.float64)
        for k in range(self.num_episodes):  # G_t = r_t + gamma G_{t+1}: an IIR filter, reversed
            seg = r[off[k] : off[k + 1]]
            out[off[k] : off[k + 1]] = lfilter([1.0], [1.0, -gamma], seg[::-1])[::-1]
        return out.astype(np.float32)


def _concat(parts: list[np.ndarray], dtype, shape_tail: tuple[int, ...] = ()) -> np.ndarray:
    if not parts:
        return np.zeros((0, *shape_tail), dtype)
    return np.concatenate(parts).astype(dtype, copy=False)


def _offsets(sizes: Sequence[int]) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(np.asarray(sizes, np.int64))]).astype(np.int64)


def extract_dataset(bags: Iterable[str | Path], progress: bool = False) -> OfflineDataset:
    """Every complete step of every episode of the bags: the policy's graph observation,
    the command that answered it, and the reward / done of the status that followed."""
    from tqdm import tqdm

    from dsg_node.ros_convert import observation_from_msg
    from record_node.bag import BagError
    from record_node.episodes import read_episodes, transitions
    from record_node.reader import bag_topics

    cols: dict[str, list] = {
        k: []
        for k in (
            "features",
            "node_layer",
            "node_ids",
            "edge_index",
            "edge_weight",
            "n",
            "e",
            "num_action_nodes",
            "pruned",
            "hops",
            "step",
            "action",
            "reward",
            "done",
            "collision",
        )
    }
    episodes: dict[str, list] = {k: [] for k in ("len", "scene", "seed", "id", "source")}
    bags = [Path(b) for b in bags]
    missing = [b for b in bags if not b.exists()]
    if missing:  # before the progress bar: the error is the one line printed
        raise DatasetError(f"{missing[0]}: no such bag")
    bar = tqdm(total=len(bags), unit="bag", desc="dataset", disable=not progress, leave=False)
    try:  # a bag that fails clears the bar first: its error is the one line shown
        for bag in bags:
            try:
                recorded = {t.type: t.name for t in bag_topics(bag)}
            except BagError as e:
                raise DatasetError(str(e)) from e
            missing = [t.name for t in NEEDED_TOPICS if t.type not in recorded]
            if missing:
                raise DatasetError(
                    f"{bag}: no {', '.join(missing)} topic(s) in the bag (record "
                    "with the `default` or `training` profile)"
                )
            names = [recorded[t.type] for t in NEEDED_TOPICS]
            for ep in read_episodes(bag, [n for n in names if n]):
                steps = transitions(ep, *names)
                if not steps:
                    continue  # the launcher's start-up episode, or cut before its first step
                for tr in steps:
                    o = observation_from_msg(tr.observation)
                    cols["features"].append(o.features)
                    cols["node_layer"].append(o.node_layer)
                    cols["node_ids"].append(o.node_ids)
                    cols["edge_index"].append(o.edge_index.T)
                    cols["edge_weight"].append(o.edge_weight)
                    cols["n"].append(o.num_nodes)
                    cols["e"].append(o.edge_index.shape[1])
                    cols["num_action_nodes"].append(o.num_action_nodes)
                    cols["pruned"].append(o.pruned)
                    cols["hops"].append(int(tr.observation.receptive_hops))
                    cols["step"].append(tr.step)
                    cols["action"].append(int(tr.command.action))
                    cols["reward"].append(float(tr.status.reward))
                    cols["done"].append(bool(tr.status.done))
                    cols["collision"].append(bool(tr.status.collision))
                info = ep.info
                episodes["len"].append(len(steps))
                episodes["scene"].append(str(info.scene_name) if info is not None else "")
                episodes["seed"].append(int(info.seed) if info is not None else -1)
                episodes["id"].append(ep.episode_id)
                episodes["source"].append(str(bag))
            bar.update(1)
    finally:
        bar.close()
    if not cols["action"]:
        raise DatasetError(
            f"{', '.join(map(str, bags))}: no complete step (observation, "
            "command and the status after it) in any episode"
        )
    return assemble_dataset(cols, episodes)


def assemble_dataset(cols: dict[str, list], episodes: dict[str, list]) -> OfflineDataset:
    """The flat arrays of steps gathered per column (`extract_dataset`'s, DAgger's)."""
    width = cols["features"][0].shape[1] if cols["features"] else 10
    arrays = {
        "format": np.array(DATASET_FORMAT),
        "features": _concat(cols["features"], np.float32, (width,)),
        "node_layer": _concat(cols["node_layer"], np.uint8),
        "node_ids": _concat(cols["node_ids"], np.uint64),
        "node_offsets": _offsets(cols["n"]),
        "edge_index": _concat(cols["edge_index"], np.int64, (2,)).T.copy(),
        "edge_weight": _concat(cols["edge_weight"], np.float32),
        "edge_offsets": _offsets(cols["e"]),
        "num_action_nodes": np.asarray(cols["num_action_nodes"], np.int32),
        "pruned": np.asarray(cols["pruned"], bool),
        "receptive_hops": np.asarray(cols["hops"], np.uint8),
        "step": np.asarray(cols["step"], np.int32),
        "action": np.asarray(cols["action"], np.int64),
        "reward": np.asarray(cols["reward"], np.float32),
        "done": np.asarray(cols["done"], bool),
        "collision": np.asarray(cols["collision"], bool),
        "episode_offsets": _offsets(episodes["len"]),
        "episode_scene": np.asarray(episodes["scene"], dtype=str),
        "episode_seed": np.asarray(episodes["seed"], np.int64),
        "episode_id": np.asarray(episodes["id"], np.int64),
        "episode_source": np.asarray(episodes["source"], dtype=str),
    }
    return OfflineDataset(arrays)


def save_dataset(ds: OfflineDataset, path: str | Path) -> Path:
    """Write the dataset atomically as a compressed .npz of plain arrays (the usual mode)."""
    path = Path(path)
    with replacing(path) as tmp, tmp.open("wb") as f:
        np.savez_compressed(f, **ds.arrays)
    return path


def load_dataset(path: str | Path) -> OfflineDataset:
    """Load a dataset file safely (no pickles); DatasetError (one line) when unusable."""
    import zipfile

    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: no such dataset file")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise DatasetError(f"{path}: not a readable dataset ({e.__class__.__name__})") from e
    if "format" not in arrays or str(arrays["format"]) != DATASET_FORMAT:
        raise DatasetError(f"{path}: not a dsgnav dataset (format {DATASET_FORMAT})")
    return OfflineDataset(arrays)


# ---- behaviour cloning ---------------------------------------------------------------------

BC_LOG_FIELDS = (
    "epoch",
    "samples",
    "wall_s",
    "loss",
    "policy_loss",
    "value_loss",
    "entropy",
    "accuracy",
)


def _check_fits(ds: OfflineDataset, cfg: TrainConfig, source: str) -> None:
    model, obs = cfg.model, cfg.env.observation
    a = ds.arrays
    if a["features"].shape[1] != model.in_features:
        raise DatasetError(
            f"{source}: features have {a['features'].shape[1]} columns, the "
            f"model reads {model.in_features}"
        )
    want = 0 if obs.no_action_layer else obs.num_action_nodes
    bad = a["num_action_nodes"] != want
    if bad.any():
        raise DatasetError(
            f"{source}: observations with {int(a['num_action_nodes'][bad][0])} "
            f"action nodes; env.observation has {want}"
        )
    short = a["pruned"] & (a["receptive_hops"] < model.gcn_layers)
    if short.any() and model.readout == "action_nodes":
        raise DatasetError(
            f"{source}: observations pruned to {int(a['receptive_hops'][short][0])}"
            f" hops, fewer than the model's {model.gcn_layers} GCN layers"
        )
    if model.readout == "mean_pool" and a["pruned"].any():
        raise DatasetError(f"{source}: pruned observations cannot train a mean_pool model")


def behaviour_cloning(
    model,
    ds: OfflineDataset,
    bc: BCConfig,
    gamma: float,
    seed: int = 0,
    on_epoch=None,
    quiet: bool = True,
) -> list[dict[str, float]]:
    """Fit `model` (a GraphPolicy) to the dataset's actions (and returns): one row per epoch.

    Minibatches are drawn from a seeded permutation; the loss is cross-entropy on the
    recorded actions + `value_coef` * 0.5 (V - G)^2 - `entropy_coef` * entropy.
    """
    import torch
    from tqdm import tqdm

    obs = ds.observations()
    actions = torch.as_tensor(ds.arrays["action"])
    returns = torch.as_tensor(ds.discounted_returns(gamma))
    n = len(obs)
    rng = np.random.default_rng(seed)
    opt = make_optimizer(model, bc.learning_rate)
    per_epoch = (n + bc.batch_size - 1) // bc.batch_size
    bar = tqdm(total=bc.epochs * per_epoch, unit="batch", desc="bc", disable=quiet)
    rows = []
    t0 = time.perf_counter()
    model.train()
    for epoch in range(bc.epochs):
        perm = rng.permutation(n)
        sums = np.zeros(5)
        for b in range(per_epoch):
            idx = perm[b * bc.batch_size : (b + 1) * bc.batch_size]
            batch = model.collate([obs[i] for i in idx])
            hidden = model.hidden(batch)
            logits = model.actor(hidden)
            act = actions[idx]
            logp = torch.log_softmax(logits, dim=-1)
            policy_loss = torch.nn.functional.nll_loss(logp, act)
            entropy = -(logp.exp() * logp).sum(-1).mean()
            # an asymmetric critic reads zeros for its privileged inputs: none are recorded
            value = model.value_head(hidden).reshape(-1)
            value_loss = 0.5 * ((value - returns[idx]) ** 2).mean()
            loss = policy_loss + bc.value_coef * value_loss - bc.entropy_coef * entropy
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), bc.max_grad_norm)
            opt.step()
            acc = (logits.argmax(-1) == act).float().mean()
            k = len(idx)
            sums += k * np.array(
                [loss.item(), policy_loss.item(), value_loss.item(), entropy.item(), acc.item()]
            )
            bar.update(1)
        m = sums / n
        row = {
            "epoch": epoch,
            "samples": (epoch + 1) * n,
            "wall_s": round(time.perf_counter() - t0, 2),
            "loss": m[0],
            "policy_loss": m[1],
            "value_loss": m[2],
            "entropy": m[3],
            "accuracy": m[4],
        }
        rows.append(row)
        bar.set_postfix(loss=f"{m[0]:.3f}", acc=f"{m[4]:.2f}")
        if on_epoch is not None:
            on_epoch(row)
    bar.close()
    model.eval()
    return rows


def action_agreement(model, ds: OfflineDataset, batch_size: int = 256) -> float:
    """Fraction of the dataset's steps where the policy's most likely action is the recorded
    one (greedy imitation accuracy)."""
    import torch

    obs = ds.observations()
    hits = 0
    with torch.inference_mode():
        for s in range(0, len(obs), batch_size):
            logits = model.logits(model.collate(obs[s : s + batch_size]))
            hits += int(
                (logits.argmax(-1).numpy() == ds.arrays["action"][s : s + batch_size]).sum()
            )
    return hits / max(1, len(obs))


def run_behaviour_cloning(
    cfg: TrainConfig,
    dataset: str | Path,
    out: str | Path,
    init_checkpoint: str | Path | None = None,
    quiet: bool = False,
    claim: DirClaim | None = None,
) -> dict[str, Any]:
    """`dsgnav train CONFIG --offline FILE`: BC into run directory `out` (config.yaml,
    bc_log.csv, checkpoint.pt in the format PPO's `--init` reads). `out` is claimed as
    PPO claims its run (`dsgnav_lab.train.run_training`; `claim` when the caller holds
    it); a run that fails before its checkpoint takes back what it wrote."""
    held = claim if claim is not None else claim_dir(out)
    try:
        return _behaviour_cloning_run(cfg, dataset, Path(out), init_checkpoint, quiet, held)
    except BaseException:
        held.rollback()  # no checkpoint: nothing of this run stays
        raise
    finally:
        if claim is None:
            held.release()


def _behaviour_cloning_run(
    cfg: TrainConfig,
    dataset: str | Path,
    out: Path,
    init_checkpoint: str | Path | None,
    quiet: bool,
    claim: DirClaim,
) -> dict[str, Any]:
    """`run_behaviour_cloning` under its claim of `out`."""
    import torch

    from dsgnav.config import save_yaml, to_dict
    from policy_node.model import GraphPolicy
    from policy_node.policies import load_checkpoint, save_checkpoint

    ds = load_dataset(dataset)
    _check_fits(ds, cfg, str(dataset))
    torch.set_num_threads(max(1, cfg.torch_threads))
    torch.manual_seed(cfg.ppo.seed)
    model = GraphPolicy(model_config(cfg))
    if init_checkpoint is not None:
        model.load_state_dict(load_checkpoint(init_checkpoint).model.state_dict())
    claim.track("config.yaml", "bc_log.csv")  # the first write into `out` comes next
    save_yaml(cfg, out / "config.yaml")
    acts = ds.arrays["action"]
    majority = float(np.bincount(acts, minlength=NUM_ACTIONS).max() / len(acts))
    before = action_agreement(model, ds)
    with (out / "bc_log.csv").open("w", newline="") as f:
        log = csv.DictWriter(f, fieldnames=BC_LOG_FIELDS)
        log.writeheader()

        def on_epoch(row: dict[str, float]) -> None:
            log.writerow(row)
            f.flush()

        t0 = time.perf_counter()
        rows = behaviour_cloning(
            model, ds, cfg.bc, cfg.ppo.gamma, cfg.ppo.seed, on_epoch, quiet=quiet
        )
    after = action_agreement(model, ds)
    ckpt = out / "checkpoint.pt"
    save_checkpoint(
        ckpt,
        model,
        cfg.env.observation,
        {
            "train_config": to_dict(cfg),
            "generator_version": cfg.env.sim.generator,
            "bc": {
                "dataset": str(dataset),
                "samples": len(ds),
                "episodes": ds.num_episodes,
                "epochs": cfg.bc.epochs,
            },
        },
    )
    claim.commit()
    return {
        "out": str(out),
        "checkpoint": str(ckpt),
        "samples": len(ds),
        "episodes": ds.num_episodes,
        "wall_s": round(time.perf_counter() - t0, 2),
        "first_loss": rows[0]["loss"],
        "last_loss": rows[-1]["loss"],
        "accuracy_before": before,
        "accuracy_after": after,
        "majority_action_fraction": majority,
    }
