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


def smoothed(steps: np.ndarray, y: np.ndarray, k: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """(steps, moving average over `k` logged values) at the updates that logged a value.

    An update in which no episode finished logs no targets found or return: with 8
    environments and 400-step episodes an image baseline's updates log one in six. A
    window over updates would then average one value and leave gaps (the line falls
    apart into dashes), so the window runs over the logged values only."""
    ok = np.isfinite(y)
    x, v = steps[ok], y[ok]
    if len(v) < k:
        return x, v
    c = np.concatenate([[0.0], np.cumsum(v)])
    lo = np.clip(np.arange(len(v)) - k // 2, 0, None)
    hi = np.clip(np.arange(len(v)) + k - k // 2, None, len(v))
    return x, (c[hi] - c[lo]) / (hi - lo)


def _curve(c: dict[str, np.ndarray], key: str) -> tuple[np.ndarray, np.ndarray]:
    """A column as drawn: steps/s as logged, an episode measure `smoothed`."""
    return (c["global_step"], c[key]) if key == "sps" else smoothed(c["global_step"], c[key])


def _seed_band(cols: list[dict[str, np.ndarray]], key: str) -> tuple[np.ndarray, ...]:
    """(steps, mean, min, max) over seeds of a smoothed column, each seed's curve read
    at the shortest run's logged steps (NaN outside the steps a seed logged)."""
    import warnings

    n = min(len(c["global_step"]) for c in cols)
    grid = cols[0]["global_step"][:n]
    ys = np.full((len(cols), n), np.nan)
    for row, c in zip(ys, cols, strict=True):
        x, y = _curve(c, key)
        if len(x):
            inside = (grid >= x[0]) & (grid <= x[-1])
            row[inside] = np.interp(grid[inside], x, y)
    with warnings.catch_warnings():  # a step outside every seed's logged range: NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        return grid, np.nanmean(ys, 0), np.nanmin(ys, 0), np.nanmax(ys, 0)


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
                ax.plot(*_curve(cols[0], key), label=label)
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
