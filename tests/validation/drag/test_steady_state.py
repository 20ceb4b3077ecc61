"""Steady state by travel: a slope with its interval, travel bins, pooling and the start of the plateau."""
import math

import numpy as np
import pytest
from scipy.signal import lfilter

from validation.drag.statistics import (TravelBins, linear_trend, pool_bins, satterthwaite, steady_start,
                                        steady_start_interval, travel_bins)


def ar1(phi, n, seed):
    e = np.random.default_rng(seed).standard_normal(n)
    e[0] /= math.sqrt(1 - phi ** 2)
    return lfilter([1.0], [1.0, -phi], e)


# ------------------------------------------------------------------------------ the drift test: slope and power
def test_slope_interval_covers_zero_on_stationary_correlated_series():
    x = np.arange(4000) * 1e-3                       # 4 m of travel at 1 mm per sample
    hits = [linear_trend(x, 100 + 5 * ar1(0.9, 4000, seed=s)).drifting for s in range(200)]
    assert np.mean(hits) <= 0.08                     # false alarms near the nominal 5 %


def test_slope_with_its_interval_detects_a_planted_rise_that_the_test_claims_it_can():
    x = np.arange(4000) * 1e-3
    calm = linear_trend(x, 100 + 5 * ar1(0.9, 4000, seed=1))
    rise = 1.5 * calm.detectable                     # a rise 1.5 × the power-0.8 threshold over the span
    found = [linear_trend(x, 100 * (1 + rise * x / x[-1]) + 5 * ar1(0.9, 4000, seed=s)).drifting
             for s in range(100)]
    assert np.mean(found) >= 0.9
    t = linear_trend(x, 100 * (1 + 0.04 * x / x[-1]) + 5 * ar1(0.9, 4000, seed=3))
    assert t.rise == pytest.approx(0.04, abs=t.rise_ci) and t.ci95 > 0 and t.window >= 1


def test_trend_refuses_too_few_samples_and_constant_travel():
    with pytest.raises(ValueError, match="samples = 2"):
        linear_trend([0, 1], [1, 2])
    with pytest.raises(ValueError, match="x: constant"):
        linear_trend([1, 1, 1], [1, 2, 3])


# ------------------------------------------------------------------------ bins, pooling, Satterthwaite's dof
def test_travel_bins_hold_the_bin_means_and_refuse_bad_widths():
    travel = np.arange(1000) * 1e-3
    y = np.where(travel < 0.5, 1.0, 2.0) + 0.01 * np.random.default_rng(0).standard_normal(1000)
    b = travel_bins(travel, y, 0.25)
    assert len(b.means) == 3 and b.counts.tolist() == [250, 250, 250]     # the last, partial bin is dropped
    assert b.means == pytest.approx([1.0, 1.0, 2.0], abs=0.01)
    assert np.all(b.dof == b.dof[0]) and np.all(b.stderr > 0)
    with pytest.raises(ValueError, match="width = 0"):
        travel_bins(travel, y, 0.0)


def test_satterthwaite_dof_of_a_sum_and_of_a_pooled_bin():
    se, nu = satterthwaite([1.0, 1.0], [1.0, 1.0], [10.0, 10.0])
    assert se == pytest.approx(math.sqrt(2)) and nu == pytest.approx(20.0)
    se, nu = satterthwaite([1.0, 1.0], [1.0, 3.0], [10.0, 5.0])     # the noisier term dominates ν
    assert nu == pytest.approx(100 / (1 / 10 + 81 / 5))
    edges = np.arange(4) * 0.5
    a = TravelBins(edges, np.array([2.0, 2.0, 2.0]), np.array([0.1, 0.1, 0.1]), np.full(3, 100), np.full(3, 10.0))
    b = TravelBins(edges, np.array([4.0, 4.0, 4.0]), np.array([0.2, 0.2, 0.2]), np.full(3, 100), np.full(3, 10.0))
    p = pool_bins([a, b])                           # each divided by its tail mean: both at 1 ± 0.05
    assert p.means == pytest.approx([1.0, 1.0, 1.0])
    assert p.stderr == pytest.approx([0.05 / math.sqrt(2)] * 3) and p.dof == pytest.approx([20.0] * 3)
    with pytest.raises(ValueError, match="widths"):
        pool_bins([a, TravelBins(np.arange(4) * 0.25, a.means, a.stderr, a.counts, a.dof)])


# ------------------------------------------------------------------------------ where the running drag stops rising
def rising_runs(reps, seed, rise=0.12, length=0.3, travel=4.0, samples=4000):
    """Drag records F = 1000 (1 − rise · exp(−s/length)) + AR(1) noise, s the travel: known transient."""
    s = np.linspace(0, travel, samples, endpoint=False)
    return s, [1000 * (1 - rise * np.exp(-s / length)) + 40 * ar1(0.8, samples, seed + k) for k in range(reps)]


def test_a_travel_transient_is_found_on_a_synthetic_rising_series():
    s, runs = rising_runs(6, seed=10)
    pooled = pool_bins([travel_bins(s, y, 0.25) for y in runs])
    st = steady_start(pooled)
    # the rise left at the start must be within the pooled bins' errors, and the record rises before it
    assert st.found and 0.5 <= st.start <= 2.0
    left = 0.12 * math.exp(-st.start / 0.3)
    assert left <= 3 * pooled.stderr[st.start_bin]
    assert abs(st.slope) <= st.slope_ci and abs(st.step) <= st.step_ci
    lo, hi = steady_start_interval(pooled, draws=100)
    assert lo <= st.start <= hi


def test_a_stationary_record_is_steady_from_its_start_and_a_flat_tail_never_hides_a_rise():
    s, flat = rising_runs(6, seed=30, rise=0.0)
    starts = [steady_start(pool_bins([travel_bins(s, y, 0.25) for y in flat[k:k + 2]])).start
              for k in range(0, 6, 2)]
    assert starts.count(0.0) >= 2
    s, steep = rising_runs(6, seed=40, rise=0.3, length=0.5)
    st = steady_start(pool_bins([travel_bins(s, y, 0.25) for y in steep]))
    assert st.start >= 1.0                          # 0.3 · exp(−2) = 4 % is still there at 1 m


def test_steady_start_needs_enough_bins():
    b = TravelBins(np.arange(4) * 0.25, np.ones(3), np.full(3, 0.01), np.full(3, 10), np.full(3, 10.0))
    assert not steady_start(b).found                # 3 bins < min_bins = 4
    with pytest.raises(ValueError, match="min_bins = 2"):
        steady_start(b, min_bins=2)


def test_a_run_is_drifting_by_its_slope_with_the_rise_and_power_beside_it():
    import pandas as pd

    from validation.drag.measure import measure_run
    t = np.arange(1, 6001) * 1e-3
    noise = 20 * ar1(0.9, len(t), seed=8)
    base = {"time": t, "contacts_7": 6, "coordination": 4.0}
    kw = dict(t_start=1.0, intruder_radius=0.1, speed=0.5, grain_radius=0.025, density=2700.0, gravity=9.8)
    calm = measure_run(pd.DataFrame({**base, "fx_7": -(200.0 + noise)}), 7, **kw)
    keep = t > 1.0
    trend = linear_trend(t[keep], (200.0 + noise)[keep])
    assert calm.drift_rise == pytest.approx(trend.rise) and calm.drift_detectable == pytest.approx(trend.detectable)
    assert calm.drifting is trend.drifting is False
    rise = 1.5 * calm.drift_detectable                     # a rise over the window the test has power for
    ramp = -(200.0 * (1 + rise * (t - 1.0) / 5.0) + noise)
    up = measure_run(pd.DataFrame({**base, "fx_7": ramp}), 7, **kw)
    assert up.drifting and up.drift_rise == pytest.approx(rise + calm.drift_rise, abs=0.2 * rise)


def test_the_paper_presets_transient_is_where_the_stored_paper_runs_stop_changing():
    from pathlib import Path

    from validation.drag.presets import preset
    from validation.drag.report import steady_state_lines, steady_state_runs
    store = Path(__file__).resolve().parents[3] / "results" / "campaign"
    if not (store / "jobs").is_dir():
        pytest.skip("no results/campaign store")
    groups = steady_state_runs(store)
    starts = {theta: steady_start(pool_bins([r["bins"] for r in runs])).start
              for (name, theta, radius), runs in groups.items() if name == "paper" and radius == 0.1}
    assert set(starts) == {0.0, 15.0}
    assert max(starts.values()) == pytest.approx(preset("paper").transient_travel)   # the presets docstring's table
    lines = "\n".join(steady_state_lines(store))
    assert "| paper | 0 | 0.1 | 14 | 1.25 (" in lines and "detectable rise" in lines
