"""Figures of results: learning curves from `train_log.csv`, measures against observation
noise from evaluation rows (the command that made each is in its title)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dsgnav_lab.train_log import read_train_log


def _read(run: Path) -> dict[str, np.ndarray]:
    rows = read_train_log(run / "train_log.csv")  # a resume's superseded rows dropped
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


def _seed_band(cols: list[dict[str, np.ndarray]], key: str) -> tuple[np.ndarray, ...]:
    """(steps, mean, min, max) of a smoothed column over seeds, on the shortest run's steps
    (seeds of one config log at the same steps)."""
    import warnings

    n = min(len(c["global_step"]) for c in cols)
    ys = np.stack([_smooth(c[key])[:n] for c in cols])
    with warnings.catch_warnings():  # an update with no finished episode in any seed: NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        return cols[0]["global_step"][:n], np.nanmean(ys, 0), np.nanmin(ys, 0), np.nanmax(ys, 0)


def plot_learning_curves(
    runs: list[Path],
    labels: list[str],
    out: Path,
    groups: list[str] | None = None,
    command: str = "",
) -> None:
    """Targets found %, episode return and steps/s vs environment steps, one line per run;
    with `groups` (one name per run), one line per group: the mean over its runs (the
    training seeds of one setting) with the band from their min to their max."""
    import textwrap

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    keys = ("targets_found_pct", "episodic_return", "sps")
    series: dict[str, list[dict[str, np.ndarray]]] = {}
    for i, (run, label) in enumerate(zip(runs, labels, strict=True)):
        c = _read(run)
        if c:
            series.setdefault(groups[i] if groups else label, []).append(c)
    for name, cols in series.items():
        wall = np.mean([c["wall_s"][-1] / 60 for c in cols if len(c["wall_s"])])
        for ax, key in zip(axes, keys, strict=True):
            label = f"{name} ({wall:.0f} min)" if key == keys[0] else name
            if groups is None:
                c = cols[0]
                y = c[key] if key == "sps" else _smooth(c[key])
                ax.plot(c["global_step"], y, label=label)
                continue
            x, mean, lo, hi = _seed_band(cols, key)
            (line,) = ax.plot(x, mean, label=f"{label}, {len(cols)} seeds")
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.2, linewidth=0)
    titles = (
        "targets found % (train episodes, smoothed)",
        "episode return (smoothed)",
        "steps / s",
    )
    for ax, title in zip(axes, titles, strict=True):
        ax.set_xlabel("environment steps")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    cmd = command or "dsgnav plot curve " + " ".join(str(r) for r in runs)
    lines = textwrap.wrap(cmd, 180)
    if groups:
        lines.append("lines: mean over training seeds; bands: their min to max")
    fig.suptitle("\n".join(lines), fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_noise(
    rows: list[dict],
    x: str,
    columns: list[str],
    paper: dict[str, list[float]],
    out: Path,
    command: str = "",
) -> None:
    """One panel per measure: each row's mean over training seeds (bars: the 95% CI over
    episodes of a one-seed row, the min..max of the per-seed means otherwise) against the
    noise level `x` of its observation overrides, the paper's values beside."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dsgnav_lab.stats import HEADERS

    level = np.array([float(r["observation"].get(x, 0.0)) for r in rows])
    fig, axes = plt.subplots(1, len(columns), figsize=(5 * len(columns), 4), squeeze=False)
    for ax, key in zip(axes[0], columns, strict=True):
        mean = np.array([r["mean"][key] for r in rows])
        if all("min" in r for r in rows):
            lo = np.array([r["min"][key] for r in rows])
            hi = np.array([r["max"][key] for r in rows])
            what = "min..max over training seeds"
        else:
            ci = [next(iter(r["per_seed"].values()))["overall"][key]["ci95"] for r in rows]
            lo, hi = np.array([c[0] for c in ci]), np.array([c[1] for c in ci])
            what = "95% CI"
        ax.errorbar(
            level,
            mean,
            yerr=[mean - lo, hi - mean],
            marker="o",
            capsize=3,
            label=f"dsgnav ({what})",
        )
        if key in paper:
            ax.plot(
                level, paper[key], marker="s", ls="--", color="0.4", label="paper (its offices)"
            )
        ax.set_xlabel(x)
        ax.set_title(HEADERS[key])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(command or "measures against observation noise", fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
