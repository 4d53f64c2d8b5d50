"""Trajectory figures of recorded episodes, as the paper's: the robot's top-down path over the
office, with the targets, those it found filled.

Everything comes from the bag: the scene from `EpisodeInfo.scene_name` and
`generator_version` (rebuilt with `sim_node.scene.load_scene`, which is deterministic; 0,
in a bag from before the field, means version 1), the targets and collection radius
from `EpisodeInfo`, the path from the odometry of the episode, and the found count from
the last `EpisodeStatus`, and so does the path length (the simulator's metric, the one
the metrics table shows: straight segments between the recorded odometry points come out
shorter). Which targets were found is the simulator's rule (a target within the
collection radius of a post-step position) applied to the recorded path.

An evaluation report (`dsgnav eval --json`, an experiment row's eval.json) holds every
episode's scene, seed and actions; `report_trajectories` replays chosen episodes through
`OfficeSim` (deterministic: the same path, targets and metrics as the evaluation) into
the same `EpisodeTrajectory`, so bags and reports are drawn by one function. The `paper`
style colours rooms as the paper's figures: target rooms green, distractor rooms orange,
targets red.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dsgnav import topics as T
from dsgnav.ros_convert import stamp_ns


@dataclass
class EpisodeTrajectory:
    """One recorded episode's path and targets (map frame, metres)."""

    episode_id: int
    scene: str
    seed: int
    path_xy: np.ndarray  # float64[S + 1, 2], step 0 first
    targets_xy: np.ndarray  # float32[T, 2]
    found: np.ndarray  # bool[T]
    collect_radius: float
    targets_found: int  # from the last EpisodeStatus (-1 if none)
    steps: int
    done: bool
    generator: int = 1  # office generator version the scene name was read under
    path_length_m: float = float("nan")  # EpisodeStatus.path_length of the last step
    label: str = ""  # what the panel's title starts with (the policy of a report)


def found_targets(path_xy: np.ndarray, targets_xy: np.ndarray, radius: float) -> np.ndarray:
    """bool[T]: targets within `radius` of any post-step position (steps 1.., as the sim)."""
    if len(path_xy) < 2 or len(targets_xy) == 0:
        return np.zeros(len(targets_xy), bool)
    d2 = ((path_xy[1:, None, :] - targets_xy[None, :, :].astype(np.float64)) ** 2).sum(-1)
    return (d2 <= radius * radius).any(axis=0)


def read_trajectories(bag: str | Path, max_episodes: int | None = None) -> list[EpisodeTrajectory]:
    """The bag's episodes that took at least one step, in order (the first `max_episodes`)."""
    from record_node.bag import BagError
    from record_node.episodes import read_episodes
    from record_node.reader import bag_topics, read_messages

    recorded = {t.type: t.name for t in bag_topics(bag)}
    need = (T.ODOM, T.EPISODE_INFO, T.EPISODE_STATUS)
    missing = [t.name for t in need if t.type not in recorded]
    if missing:
        raise BagError(
            f"{bag}: no {', '.join(missing)} topic(s) in the bag (needed for the trajectory)"
        )
    status_topic = recorded[T.EPISODE_STATUS.type]
    episodes = [ep for ep in read_episodes(bag, [status_topic]) if ep.info is not None]
    # odometry carries no episode id: an episode owns the stamps from its EpisodeInfo's to
    # the next one's (the simulated clock only moves forward), whatever the arrival order
    starts = np.array([stamp_ns(ep.info.header.stamp) for ep in episodes], np.int64)
    paths: list[list[tuple[int, float, float]]] = [[] for _ in episodes]
    for _, _, m in read_messages(bag, [recorded[T.ODOM.type]]):
        k = int(np.searchsorted(starts, stamp_ns(m.header.stamp), side="right")) - 1
        if k >= 0:
            p = m.pose.pose.position
            paths[k].append((stamp_ns(m.header.stamp), p.x, p.y))
    out: list[EpisodeTrajectory] = []
    for ep, path in zip(episodes, paths, strict=True):
        statuses = ep.topic(status_topic)
        if not statuses or max(int(s.step) for s in statuses) < 1:
            continue
        info = ep.info
        path.sort()
        xy = np.array([(x, y) for _, x, y in path], np.float64).reshape(-1, 2)
        targets = np.asarray(info.target_positions, np.float32).reshape(-1, 3)[:, :2]
        radius = float(info.collection_radius)
        last = max(statuses, key=lambda s: int(s.step))
        out.append(
            EpisodeTrajectory(
                ep.episode_id,
                str(info.scene_name),
                int(info.seed),
                xy,
                targets,
                found_targets(xy, targets, radius),
                radius,
                int(last.targets_found),
                int(last.step),
                bool(last.done),
                int(getattr(info, "generator_version", 0)) or 1,
                float(last.path_length),
            )
        )
        if max_episodes is not None and len(out) >= max_episodes:
            break
    return out


def panel_title(tr: EpisodeTrajectory) -> str:
    """A panel's title: scene, seed, targets, steps and the simulator's path length (the
    metrics table's number; the recorded segments only when a bag lacks it)."""
    path_m = tr.path_length_m
    if not np.isfinite(path_m):
        p = tr.path_xy
        path_m = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0
    return (
        (f"{tr.label}: " if tr.label else "")
        + f"{tr.scene}, seed {tr.seed} (episode {tr.episode_id}): "
        f"{tr.targets_found}/{len(tr.targets_xy)} targets found, {tr.steps} steps, "
        f"{path_m:.1f} m"
    )


class ReportError(ValueError):
    """An evaluation report that cannot be replayed (one line)."""


def replay_trajectory(
    scene: str, seed: int, actions: list[int], generator: int, episode_id: int = 0, label: str = ""
) -> EpisodeTrajectory:
    """An episode replayed from its scene, seed and actions (as `dsgnav eval` ran it)."""
    from sim_node.sim import OfficeSim, SimConfig

    sim = OfficeSim(SimConfig(sensors=(), generator=generator))
    start = sim.reset(scene, seed)
    path = [(start.x, start.y)]
    done = False
    for a in actions:
        r = sim.step(int(a))
        path.append(r.pose[:2])
        if r.done:
            done = True
            break
    m = sim.metrics
    xy = np.asarray(path, np.float64)
    targets = np.asarray(start.target_positions, np.float32)[:, :2]
    radius = sim.config.collect_radius_m
    return EpisodeTrajectory(
        episode_id,
        scene,
        int(seed),
        xy,
        targets,
        found_targets(xy, targets, radius),
        radius,
        int(m.targets_found),
        int(m.steps),
        done,
        generator,
        float(m.path_length_m),
        label,
    )


def report_trajectories(
    path: str | Path, episodes: list[int], label: str = ""
) -> list[EpisodeTrajectory]:
    """Episodes (indices into the report's episode list) of an evaluation report,
    replayed; ReportError for a file that is not one or an index it lacks."""
    import json

    try:
        report = json.loads(Path(path).read_text())
        runs = report["episodes"]
        generator = int(report["settings"]["generator"])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ReportError(f"{path}: not a dsgnav eval report ({type(e).__name__}: {e})") from e
    label = label or str(report.get("policy", ""))
    out = []
    for k in episodes:
        if not 0 <= k < len(runs):
            raise ReportError(f"{path}: no episode {k} (it holds {len(runs)})")
        ep = runs[k]
        out.append(replay_trajectory(ep["scene"], ep["seed"], ep["actions"], generator, k, label))
    return out


PAPER_ROOM_COLORS = {True: "#8fd18f", False: "#f5b971"}
"""the paper's trajectory figures: target rooms green, distractor rooms orange"""


def plot_trajectories(
    trajectories: list[EpisodeTrajectory],
    out: str | Path,
    title: str = "",
    style: str = "dsgnav",
) -> Path:
    """One panel per episode: floor plan, path coloured by time, start/end, targets;
    `style="paper"`: rooms green (target) / orange (distractor), targets red."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    from dsgnav_lab.figures.floor_plan import draw_scene
    from sim_node.scene import load_scene

    n = len(trajectories)
    cols = 1 if n == 1 else 2
    rows = (n + cols - 1) // cols
    scenes = {(t.scene, t.generator): load_scene(t.scene, t.generator) for t in trajectories}
    h, w = next(iter(scenes.values())).occupancy.shape
    panel_w = 12.0 if cols == 1 else 8.0
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(panel_w * cols, panel_w * h / w * rows + 1.5),
        squeeze=False,
        layout="constrained",
    )
    for ax in axes.ravel()[n:]:
        ax.set_axis_off()
    for ax, tr in zip(axes.ravel(), trajectories, strict=False):
        room_colors = PAPER_ROOM_COLORS if style == "paper" else None
        draw_scene(
            ax,
            scenes[tr.scene, tr.generator],
            show_places=False,
            legend=False,
            room_colors=room_colors,
        )
        p = tr.path_xy
        if len(p) >= 2:
            segs = np.stack([p[:-1], p[1:]], axis=1)
            lc = LineCollection(segs, cmap="viridis", linewidths=1.8, zorder=6)
            lc.set_array(np.arange(len(segs), dtype=float))
            ax.add_collection(lc)
        if len(p):
            ax.plot(
                *p[0], marker="o", ms=8, mfc="white", mec="k", zorder=8, ls="none", label="start"
            )
            ax.plot(*p[-1], marker="s", ms=7, mfc="k", mec="k", zorder=8, ls="none", label="end")
        t = tr.targets_xy
        ax.scatter(
            t[~tr.found, 0],
            t[~tr.found, 1],
            marker="*",
            s=70,
            facecolors="none",
            edgecolors="#c0392b",
            linewidths=0.9,
            zorder=7,
            label="target (missed)",
        )
        ax.scatter(
            t[tr.found, 0],
            t[tr.found, 1],
            marker="*",
            s=110,
            c="#c0392b" if style == "paper" else "#f1c40f",
            edgecolors="k",
            linewidths=0.6,
            zorder=7,
            label="target (found)",
        )
        ax.set_title(panel_title(tr), fontsize=9)
    handles, labels = axes.ravel()[0].get_legend_handles_labels()
    fig.legend(
        handles,
        labels,
        loc="outside lower center",
        ncols=len(labels),
        fontsize=8,
        frameon=False,
        title="path colour: step (dark = early)",
        title_fontsize=8,
    )
    if title:
        fig.suptitle(title, fontsize=10)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out
