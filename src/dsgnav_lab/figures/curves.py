"""Figures of training: learning curves from `train_log.csv` (the command is in the title)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np


def _read(run: Path) -> dict[str, np.ndarray]:
    with (run / "train_log.csv").open() as f:
        rows = list(csv.DictReader(f))
    cols: dict[str, np.ndarray] = {}
    for k in rows[0] if rows else []:
        cols[k] = np.array([float(r[k]) if r[k] not in ("", "None") else np.nan for r in rows])
    return cols


def _smooth(y: np.ndarray, k: int = 5) -> np.ndarray:
    ok = np.isfinite(y)
    if ok.sum() < k:
        return y
    x = np.where(ok, y, 0.0)
    w = np.convolve(ok.astype(float), np.ones(k), "same")
    return np.where(w > 0, np.convolve(x, np.ones(k), "same") / np.maximum(w, 1), np.nan)


def plot_learning_curves(runs: list[Path], labels: list[str], out: Path) -> None:
    """Targets found %, episode return and steps/s vs environment steps, one line per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for run, label in zip(runs, labels, strict=True):
        c = _read(run)
        if not c:
            continue
        x = c["global_step"]
        wall = c["wall_s"][-1] / 60 if len(c["wall_s"]) else float("nan")
        axes[0].plot(x, _smooth(c["targets_found_pct"]), label=f"{label} ({wall:.0f} min)")
        axes[1].plot(x, _smooth(c["episodic_return"]), label=label)
        axes[2].plot(x, c["sps"], label=label)
    for ax, title in zip(
        axes,
        ("targets found % (train episodes, smoothed)", "episode return (smoothed)", "steps / s"),
        strict=True,
    ):
        ax.set_xlabel("environment steps")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    import textwrap

    cmd = "dsgnav plot curve " + " ".join(str(r) for r in runs)
    fig.suptitle("\n".join(textwrap.wrap(cmd, 180)), fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
