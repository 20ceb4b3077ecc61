"""The adaptive stop condition on synthetic drag rows with a known mean and correlation."""
import math

import numpy as np
import pytest
from scipy.signal import lfilter

from validation.drag.adaptive import TargetInterval


def rows_from(drag, dt=1e-3, intruder=3):
    return [{"time": (k + 1) * dt, f"fx_{intruder}": -f} for k, f in enumerate(drag)]


def ar1(phi, n, seed):
    e = np.random.default_rng(seed).standard_normal(n)
    e[0] /= math.sqrt(1 - phi ** 2)
    return lfilter([1.0], [1.0, -phi], e)


def run_until_stopped(cond, rows):
    for k in range(1, len(rows) + 1):
        reason = cond(rows[:k])
        if reason:
            return k, reason
    return None, ""


def test_stops_once_the_half_width_is_below_the_target_and_not_before():
    drag = 200 + 20 * ar1(0.9, 20000, seed=1)
    rows = rows_from(drag)
    cond = TargetInterval(3, t_start=0.5, target=0.03, cadence=200)
    k, reason = run_until_stopped(cond, rows)
    assert k is not None and "target interval reached" in reason and k % 200 == 0
    est = cond.last
    assert est.converged and est.ci95 < 0.03 * est.mean
    assert abs(est.mean - 200) < 3 * est.ci95
    # one check earlier the target was not met
    earlier = TargetInterval(3, t_start=0.5, target=0.03, cadence=200)
    assert earlier(rows[:k - 200]) == "" and not (earlier.last.converged and earlier.last.ci95 < 0.03 * earlier.last.mean)


def test_a_tighter_target_runs_longer_and_transient_samples_are_ignored():
    drag = np.concatenate([np.full(500, 5000.0), 200 + 20 * ar1(0.9, 30000, seed=2)])
    rows = rows_from(drag)
    loose, _ = run_until_stopped(TargetInterval(3, 0.5, 0.04, cadence=250), rows)
    tight, _ = run_until_stopped(TargetInterval(3, 0.5, 0.02, cadence=250), rows)
    assert loose is not None and tight is not None and tight > 2 * loose


def test_checks_only_at_the_cadence_and_refuses_bad_targets():
    cond = TargetInterval(3, 0.0, 0.5, cadence=100, min_samples=8)
    rows = rows_from(np.full(99, 10.0))
    assert cond(rows) == "" and cond.last is None          # 99 samples: no check yet
    assert cond(rows_from(np.full(100, 10.0))).startswith("target interval reached")
    with pytest.raises(ValueError, match="target = 0"):
        TargetInterval(3, 0.0, 0.0)
