"""Intervals that cover: the Sokal-window / blocking estimator on stationary AR(1) series with a known mean."""
import math

import numpy as np
import pytest
from scipy.signal import lfilter

from validation.drag.statistics import (CONVERGENCE_MULTIPLE, drift_check, estimate_mean, integrated_time,
                                        t_halfwidth)


def ar1_batch(phi: float, n: int, reps: int, seed: int) -> np.ndarray:
    """``reps`` stationary AR(1) series x_t = φ x_{t−1} + ε_t (ε ~ N(0, 1)), one per row, true mean 0."""
    eps = np.random.default_rng(seed).standard_normal((reps, n))
    eps[:, 0] /= math.sqrt(1 - phi ** 2)          # start in the stationary distribution
    return lfilter([1.0], [1.0, -phi], eps, axis=1)


def ar1_tau(phi: float) -> float:
    """Autocorrelation time (samples per independent sample) of AR(1): τ = (1 + φ)/(1 − φ)."""
    return (1 + phi) / (1 - phi)


@pytest.mark.parametrize("phi", [0.9, 0.98])
@pytest.mark.parametrize("lengths", [50, 100])
def test_interval_covers_the_true_mean_where_the_series_is_long(phi, lengths):
    n = int(lengths * ar1_tau(phi))
    ests = [estimate_mean(x) for x in ar1_batch(phi, n, 300, seed=lengths + int(phi * 100))]
    coverage = np.mean([abs(e.mean) <= e.ci95 for e in ests])
    assert coverage >= 0.93
    assert np.mean([e.unconverged for e in ests]) < 0.2     # long series are mostly accepted


@pytest.mark.parametrize("phi", [0.9, 0.98])
@pytest.mark.parametrize("lengths", [3, 5, 8])
def test_short_series_are_flagged_not_silently_undercovered(phi, lengths):
    n = int(lengths * ar1_tau(phi))
    ests = [estimate_mean(x) for x in ar1_batch(phi, n, 300, seed=7 * lengths + int(phi * 100))]
    flagged = np.array([e.unconverged for e in ests])
    covered = np.array([abs(e.mean) <= e.ci95 for e in ests])
    assert flagged.mean() >= 0.9
    assert np.mean(covered | flagged) >= 0.97


def test_the_issue_example_inefficiency_100_is_flagged_or_covered():
    # statistical inefficiency 100 (φ = 99/101) at N = 300, 1000, 2000: blocking alone covered 66–90 %
    phi = 99 / 101
    for n in (300, 1000, 2000):
        ests = [estimate_mean(x) for x in ar1_batch(phi, n, 200, seed=n)]
        ok = [e.unconverged or abs(e.mean) <= e.ci95 for e in ests]
        assert np.mean(ok) >= 0.95, n
        if n < 10 * 100:
            assert np.mean([e.unconverged for e in ests]) >= 0.9, n


def test_integrated_time_recovers_the_ar1_value():
    phi = 0.9
    taus = [integrated_time(x)[0] for x in ar1_batch(phi, 20000, 20, seed=3)]
    assert np.mean(taus) == pytest.approx(ar1_tau(phi), rel=0.1)
    tau, window = integrated_time(np.random.default_rng(0).standard_normal(5000))
    assert tau == pytest.approx(1.0, abs=0.15) and window >= 5 * tau


def test_interval_carries_its_own_dof_and_is_a_t_interval():
    e = estimate_mean(ar1_batch(0.5, 400, 1, seed=4)[0])
    assert e.ci95 == pytest.approx(t_halfwidth(e.stderr, e.dof))
    assert e.ci95 > 1.96 * e.stderr                     # t with finite dof is wider than the normal value
    assert e.method in ("blocking", "autocorrelation")
    assert e.stderr >= min(e.blocking_stderr, e.autocorrelation_stderr)


def test_constant_series_is_exact_and_converged():
    e = estimate_mean(np.full(100, 3.0))
    assert e.mean == 3.0 and e.ci95 == 0.0 and not e.unconverged


def test_refuses_one_sample():
    with pytest.raises(ValueError, match="samples = 1"):
        estimate_mean([1.0])


def test_threshold_is_the_stated_multiple():
    x = ar1_batch(0.9, 4000, 1, seed=5)[0]
    e = estimate_mean(x)
    assert e.unconverged == (e.samples < CONVERGENCE_MULTIPLE * e.tau)
    assert estimate_mean(x, multiple=e.samples / e.tau * 1.01).unconverged
    assert not estimate_mean(x, multiple=e.samples / e.tau * 0.99).unconverged


# ---------------------------------------------------------------- drift: just inside and just outside
def _white(n, seed=0):
    x = np.random.default_rng(seed).standard_normal(n)
    return x - x.mean()


def test_drift_reports_both_halves_and_flags_a_step_just_outside_the_combined_error():
    base = _white(4000)
    half = len(base) // 2
    calm = drift_check(base)
    assert calm.first == pytest.approx(np.mean(base[:half]))
    assert calm.second == pytest.approx(np.mean(base[half:]))
    # shift the second half so |m₂ − m₁| sits 5 % outside, then 5 % inside, the combined half-width;
    # a constant shift leaves each half's spread (and so the combined error) unchanged
    gap = calm.second - calm.first
    for factor, drifting in ((1.05, True), (0.95, False)):
        shift = factor * calm.combined_ci - gap
        x = base.copy()
        x[half:] += shift
        d = drift_check(x)
        assert d.combined_ci == pytest.approx(calm.combined_ci, rel=1e-9)
        assert d.second - d.first == pytest.approx(factor * calm.combined_ci)
        assert d.drifting is drifting, factor


def test_series_far_shorter_than_their_correlation_are_flagged():
    # φ = 0.999 (τ ≈ 2000) over 60 samples, and slow trends: τ̂ is an underestimate there, the flag must hold
    for x in ar1_batch(0.999, 60, 50, seed=9):
        assert estimate_mean(x).unconverged
    for n in (60, 2000):
        for x in (np.arange(n, dtype=float), np.sin(np.arange(n) / n * 3.0)):
            assert estimate_mean(x).unconverged


# ------------------------------------------------- the interval rule itself: dof, t half-width, the wider wins
def test_blocking_dof_is_blocks_minus_one_and_its_half_width_is_that_t():
    from scipy import stats

    from validation.drag.statistics import block_average
    for seed in range(5):
        x = ar1_batch(0.8, 3000 + 217 * seed, 1, seed=seed)[0]
        b = block_average(x)
        assert b.dof == b.blocks - 1 and b.blocks >= 8
        assert b.ci95 == pytest.approx(stats.t.ppf(0.975, b.blocks - 1) * b.stderr, rel=1e-12)
        e = estimate_mean(x)
        if e.method == "blocking":
            assert e.dof == b.blocks - 1 and e.ci95 == pytest.approx(b.ci95, rel=1e-12)


def test_blocking_takes_the_largest_error_over_the_plateau_levels():
    # the error is the maximum over the eligible levels at or above the first one passing Lee et al.'s rule
    from validation.drag.statistics import block_average, block_levels
    for seed in range(10):
        x = ar1_batch(0.9, 4096, 1, seed=20 + seed)[0]
        b = block_average(x)
        levels = [lv for lv in block_levels(x) if lv[1] >= 8]
        n, s1 = len(x), levels[0][2]
        first = next(i for i, lv in enumerate(levels) if lv[0] ** 3 > 2 * n * (lv[2] / s1) ** 4)
        assert b.converged and b.stderr == max(lv[2] for lv in levels[first:])
        assert b.stderr >= levels[first][2]


def test_the_reported_interval_is_the_wider_of_blocking_and_sokal_and_each_wins_somewhere():
    from validation.drag.statistics import block_average
    winners = set()
    for seed in range(60):
        x = ar1_batch(0.7, 1500, 1, seed=100 + seed)[0]
        e = estimate_mean(x)
        blk = block_average(x).ci95
        tau, window = integrated_time(x)
        sokal = t_halfwidth(math.sqrt(tau * np.var(x, ddof=1) / len(x)), max(len(x) / (2 * window + 1), 1))
        assert e.ci95 == pytest.approx(max(blk, sokal), rel=1e-12)
        assert e.method == ("blocking" if blk >= sokal else "autocorrelation")
        winners.add(e.method)
    assert winners == {"blocking", "autocorrelation"}


def test_integrated_time_undoes_the_mean_subtraction_bias():
    phi = 0.9
    batch = ar1_batch(phi, 600, 300, seed=11)               # 32 τ: the bias (2M + 1)/N is ≈ 20 %
    raw = np.array([integrated_time(x, bias_corrected=False) for x in batch])
    fixed = np.array([integrated_time(x)[0] for x in batch])
    assert fixed == pytest.approx(raw[:, 0] / (1 - (2 * raw[:, 1] + 1) / 600), rel=1e-12)
    true = ar1_tau(phi)                                     # τ̂ is right-skewed: compare medians
    assert np.median(raw[:, 0]) < 0.75 * true                # without the correction: ≈ 30 % low
    assert np.median(fixed) == pytest.approx(true, rel=0.1)
