"""Evaluation statistics: bootstrap confidence intervals and the markdown table."""

from __future__ import annotations

import numpy as np
import pytest

from dsgnav_lab.stats import METRICS, bootstrap_ci, markdown_table, summarize


def _loop_bootstrap(x: np.ndarray, resamples: int, seed: int) -> tuple[float, float]:
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, x.size, size=(resamples, x.size))
    means = [x[row].mean() for row in idx]
    lo, hi = np.quantile(means, [0.025, 0.975])
    return float(lo), float(hi)


def test_bootstrap_is_deterministic_and_matches_a_loop() -> None:
    """Fixed seed gives the same CI; the vectorized version equals a per-resample loop."""
    x = np.random.default_rng(3).normal(10.0, 2.0, 60)
    assert bootstrap_ci(x) == bootstrap_ci(x)
    assert bootstrap_ci(x, resamples=500, seed=4) == pytest.approx(_loop_bootstrap(x, 500, 4))


def test_bootstrap_ci_brackets_the_mean_and_shrinks_with_n() -> None:
    """The interval contains the sample mean and is about sd/sqrt(n) * 3.92 wide."""
    rng = np.random.default_rng(0)
    small, large = rng.normal(0, 1, 30), rng.normal(0, 1, 1000)
    for x in (small, large):
        lo, hi = bootstrap_ci(x)
        assert lo < x.mean() < hi
        assert hi - lo == pytest.approx(3.92 * x.std() / np.sqrt(x.size), rel=0.15)
    assert np.diff(bootstrap_ci(large)) < np.diff(bootstrap_ci(small))


def test_summarize_keys_from_columns_or_episode_dicts() -> None:
    """Both input shapes give {metric: {mean, ci95: [lo, hi]}} and the episode count."""
    eps = [
        {
            "targets_found_pct": 10.0 * i,
            "collisions": i,
            "area_explored": 2.0 * i,
            "path_length": 0.5 * i,
        }
        for i in range(10)
    ]
    a = summarize(eps)
    b = summarize({k: [e[k] for e in eps] for k in METRICS})
    assert a == b and a["episodes"] == 10
    assert a["targets_found_pct"]["mean"] == pytest.approx(45.0)
    lo, hi = a["collisions"]["ci95"]
    assert lo < 4.5 < hi
    with pytest.raises(ValueError, match="different episode counts"):
        summarize(
            {
                "targets_found_pct": [1, 2],
                "collisions": [1],
                "area_explored": [1],
                "path_length": [1],
            }
        )


def test_markdown_table_has_one_row_per_method() -> None:
    """Rows read `mean (lo, hi)` under the paper's column names."""
    s = summarize({k: [1.0, 2.0, 3.0] for k in METRICS})
    table = markdown_table({"random": s, "bump": s})
    lines = table.strip().splitlines()
    assert lines[0].startswith("| Method | Targets found %")
    assert len(lines) == 4 and lines[2].startswith("| random | 2.0 (")
