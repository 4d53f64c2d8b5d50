"""Learning curves: a run whose updates log episodes only now and then still draws a line."""

from __future__ import annotations

import numpy as np
import pytest

from dsgnav_lab.figures.curves import _seed_band, smoothed


def test_the_curve_averages_logged_values_when_few_updates_finish_episodes() -> None:
    # an image baseline: 8 environments, 400-step episodes, 512-step batches -> every
    # sixth update logs its episodes' targets found; the others log nothing (NaN)
    steps = np.arange(60) * 512.0
    y = np.full(60, np.nan)
    y[5::6] = np.arange(10.0)
    x, s = smoothed(steps, y, k=5)
    assert np.array_equal(x, steps[5::6]) and np.isfinite(s).all()
    assert s[4] == pytest.approx(4.0) and s[0] == pytest.approx(1.0)  # means of 2..6, 0..2


def test_the_seed_band_covers_seeds_that_log_at_different_updates() -> None:
    steps = np.arange(60) * 512.0
    seeds = []
    for first in (2, 5):
        y = np.full(60, np.nan)
        y[first::6] = 1.0 + first
        seeds.append({"global_step": steps, "targets_found_pct": y})
    grid, mean, lo, hi = _seed_band(seeds, "targets_found_pct")
    inside = (grid >= steps[5]) & (grid <= steps[56])  # where both seeds logged around
    assert np.isfinite(mean[inside]).all() and inside.sum() > 45
    np.testing.assert_allclose(mean[inside], 4.5)
    np.testing.assert_allclose(lo[inside], 3.0)
    np.testing.assert_allclose(hi[inside], 6.0)
