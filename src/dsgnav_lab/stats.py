"""Evaluation statistics: per-metric mean and 95% bootstrap confidence interval.

The paper reports each measure as mean (95% CI by bootstrap). One implementation here,
used by in-process evaluation and by the ROS node graph alike: percentile bootstrap of
the mean, 10,000 resamples drawn at once from a fixed-seed generator (so the same
episodes always give the same interval), plus a markdown table renderer. Reports
summarize the paper's measures (METRICS) and the task-difficulty diagnostics of
`sim_node.metrics` (DIAGNOSTICS), each in its own table.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

# The paper's measures, in table order, with the headers the paper uses.
METRICS: dict[str, str] = {
    "targets_found_pct": "Targets found %",
    "collisions": "Collisions",
    "area_explored": "Area explored m^2",
    "path_length": "Path length m",
}
# Diagnostics of the task's difficulty (sim_node.metrics.EpisodeMetrics), in table order:
# why an episode found what it found, not measures the paper reports.
DIAGNOSTICS: dict[str, str] = {
    "target_floor_covered_pct": "Target floor covered %",
    "target_room_steps_pct": "Steps in target rooms %",
    "turn_steps_pct": "Turn steps %",
    "targets_per_cell": "Targets per m^2 explored",
    "collisions_slide": "Collisions slid",
    "collisions_blocked": "Collisions blocked",
}
HEADERS: dict[str, str] = {**METRICS, **DIAGNOSTICS}
DIGITS: dict[str, int] = {"targets_per_cell": 3}  # a few tenths: one digit says nothing
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0


def bootstrap_ci(
    values: Sequence[float] | np.ndarray,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    level: float = 0.95,
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean (vectorized over all resamples)."""
    x = np.asarray(values, np.float64).reshape(-1)
    if x.size == 0:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, x.size, size=(resamples, x.size))
    means = x[idx].mean(axis=1)
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [alpha, 1.0 - alpha])
    return (float(lo), float(hi))


def difference_ci(
    a: Sequence[Sequence[float]],
    b: Sequence[Sequence[float]],
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    level: float = 0.95,
) -> tuple[float, float, float]:
    """mean(a) - mean(b) and its percentile bootstrap interval, where `a` and `b` are
    per-training-seed lists of per-episode values.

    Two levels, so that a row of 3 training seeds is not read as 450 independent
    episodes: each resample draws the training seeds with replacement, then each drawn
    seed's episodes; a row's value is the mean over its seeds of their episode means
    (the number the tables print). One seed: the plain episode bootstrap.
    """
    rng = np.random.default_rng(seed)

    def draws(groups: Sequence[Sequence[float]]) -> tuple[float, np.ndarray]:
        x = [np.asarray(g, np.float64).reshape(-1) for g in groups]
        if not x or any(g.size == 0 for g in x) or len({g.size for g in x}) > 1:
            raise ValueError("difference_ci: give seeds of equally many episodes, none empty")
        x = np.stack(x)  # [seeds, episodes]
        s, e = x.shape
        pick = rng.integers(0, s, size=(resamples, s))
        eps = rng.integers(0, e, size=(resamples, s, e))
        return float(x.mean()), x[pick[..., None], eps].mean(axis=(1, 2))

    mean_a, ra = draws(a)
    mean_b, rb = draws(b)
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(ra - rb, [alpha, 1.0 - alpha])
    return (mean_a - mean_b, float(lo), float(hi))


def ordering_verdict(lo: float, hi: float) -> str:
    """An ordering 'a > b' against the interval of a - b: holds (all above 0), reversed
    (all below) or within noise (it contains 0)."""
    if lo > 0:
        return "holds"
    if hi < 0:
        return "reversed"
    return "within noise"


def summarize(
    episodes: Mapping[str, Sequence[float]] | Sequence[Mapping[str, float]],
    metrics: Sequence[str] = tuple(METRICS),
) -> dict[str, Any]:
    """`{metric: {mean, ci95: [lo, hi]}, ..., "episodes": n}` over per-episode values.

    Accepts either a mapping metric -> per-episode values or a list of per-episode dicts.
    """
    if isinstance(episodes, Mapping):
        columns = {k: np.asarray(episodes[k], np.float64) for k in metrics}
    else:
        columns = {k: np.asarray([ep[k] for ep in episodes], np.float64) for k in metrics}
    sizes = {len(v) for v in columns.values()}
    if len(sizes) > 1:
        raise ValueError(f"summarize: metrics have different episode counts {sorted(sizes)}")
    out: dict[str, Any] = {}
    for k, v in columns.items():
        lo, hi = bootstrap_ci(v)
        out[k] = {"mean": float(v.mean()) if v.size else float("nan"), "ci95": [lo, hi]}
    out["episodes"] = sizes.pop() if sizes else 0
    return out


def markdown_table(
    summaries: Mapping[str, Mapping[str, Any]],
    metrics: Sequence[str] = tuple(METRICS),
    digits: int = 1,
) -> str:
    """A markdown table, one row per method: `mean (lo, hi)` per metric, like the paper's
    (headers from HEADERS; `digits` decimals, or those of DIGITS for its metrics)."""
    header = "| Method | " + " | ".join(HEADERS.get(m, m) for m in metrics) + " |"
    rule = "|---|" + "---|" * len(metrics)
    rows = [header, rule]
    for name, summary in summaries.items():
        cells = []
        for m in metrics:
            s = summary[m]
            lo, hi = s["ci95"]
            d = DIGITS.get(m, digits)
            cells.append(f"{s['mean']:.{d}f} ({lo:.{d}f}, {hi:.{d}f})")
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"
