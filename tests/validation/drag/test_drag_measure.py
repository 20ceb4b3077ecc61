"""Block averaging, normalisations, κ and the per-run measurement."""
import math

import numpy as np
import pandas as pd
import pytest

from validation.drag.measure import (block_average, block_levels, cumulative_average, froude, grain_weight, kappa,
                                     measure_run, normalised_force, power_per_contact, static_contacts)


def ar1(phi: float, n: int, rng) -> np.ndarray:
    """x_t = φ x_{t−1} + ε_t, ε ~ N(0, 1), started in the stationary distribution."""
    eps = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = eps[0] / math.sqrt(1 - phi ** 2)
    for t in range(1, n):
        x[t] = phi * x[t - 1] + eps[t]
    return x


def ar1_stderr(phi: float, n: int) -> float:
    """Exact standard error of the mean of n stationary AR(1) samples with unit innovations."""
    var_x = 1 / (1 - phi ** 2)
    k = np.arange(1, n)
    s = 1 + 2 * np.sum((1 - k / n) * phi ** k)
    return math.sqrt(var_x * s / n)


@pytest.mark.parametrize("phi", [0.0, 0.9, 0.98])
def test_block_average_recovers_the_known_stderr_of_ar1(phi):
    rng = np.random.default_rng(7)
    n = 2 ** 16
    exact = ar1_stderr(phi, n)
    est = block_average(ar1(phi, n, rng))
    assert est.converged
    assert est.stderr == pytest.approx(exact, rel=0.25)
    if phi >= 0.9:  # std/√N is wrong by the factor √((1+φ)/(1−φ)) for correlated data
        assert est.naive_stderr < 0.4 * exact
        assert est.inefficiency > 5


def test_block_average_interval_covers_the_true_mean_most_of_the_time():
    rng = np.random.default_rng(11)
    covered = 0
    trials = 40
    for _ in range(trials):
        x = ar1(0.95, 8192, rng) + 3.0
        est = block_average(x)
        covered += abs(est.mean - 3.0) <= est.ci95
    assert covered >= 0.8 * trials


def test_block_levels_halve_and_the_first_level_is_the_naive_error():
    x = np.arange(10.0)
    levels = block_levels(x)
    assert [lv[0] for lv in levels] == [1, 2, 4]      # stops while at least 2 blocks remain
    assert [lv[1] for lv in levels] == [10, 5, 2]
    assert levels[0][2] == pytest.approx(np.std(x) / math.sqrt(9))


def test_block_average_refuses_one_sample():
    with pytest.raises(ValueError, match="at least 2 samples"):
        block_average([1.0])


def test_cumulative_average_starts_after_the_transient():
    t = np.arange(1, 11) * 0.1
    f = np.where(t <= 0.5, 100.0, 2.0)
    tc, fc = cumulative_average(t, f, 0.5)
    assert tc[0] == pytest.approx(0.6)
    np.testing.assert_allclose(fc, 2.0)


def test_normalisation_is_by_the_mean_grain_weight():
    w = grain_weight(0.025, 2700.0, 9.8)
    assert w == pytest.approx(4 / 3 * math.pi * 0.025 ** 3 * 2700 * 9.8)
    assert normalised_force(10 * w, 0.025, 2700.0, 9.8) == pytest.approx(10.0)
    # the paper's printed F/(4πρr²) would give a different number (and has units m²/s²)
    assert normalised_force(w, 0.025, 2700.0, 9.8) != pytest.approx(w / (4 * math.pi * 2700 * 0.025 ** 2))


def test_froude_number():
    assert froude(1.0, 0.1, 9.8) == pytest.approx(2 / math.sqrt(0.98))


def test_kappa_is_one_in_the_papers_static_limit_and_rises_as_contacts_fall():
    z, big_r, r = 4.5, 0.1, 0.025
    n0 = static_contacts(z, big_r, r)
    assert n0 == pytest.approx(z * 0.125 ** 2 / (2 * math.sqrt(3) * 0.025 ** 2))
    assert kappa(n0, z, big_r, r) == pytest.approx(1.0)
    assert kappa(n0 / 2, z, big_r, r) == pytest.approx(2.0)
    assert kappa(0, z, big_r, r) == math.inf


def test_power_per_contact():
    assert power_per_contact(100.0, 4.0, 0.1, 9.8) == pytest.approx(100 * math.sqrt(0.98) / 4)


def test_measure_run_takes_drag_as_minus_fx_after_the_transient():
    rng = np.random.default_rng(3)
    t = np.arange(1, 4001) * 1e-3
    fx = np.where(t <= 1.0, 5000.0, -(200.0 + 20 * ar1(0.9, len(t), rng)))
    df = pd.DataFrame({"time": t, "fx_7": fx, "fy_7": 0.0, "fz_7": 0.0, "contacts_7": np.where(t > 1, 6, 0),
                       "coordination": 4.0})
    m = measure_run(df, 7, t_start=1.0, intruder_radius=0.1, speed=0.5, grain_radius=0.025, density=2700.0,
                    gravity=9.8)
    assert m.mean_force == pytest.approx(200.0, abs=3 * m.stderr + 1e-9)
    # the window's exact standard error (3.65 N), not a fixed bound the t quantile of few blocks can cross
    exact = 20 * ar1_stderr(0.9, 3000)
    assert 0.5 * exact < m.stderr < 2 * exact and 0 < m.mean_force_ci < 3.5 * m.stderr
    assert m.contacts == 6 and m.coordination == 4.0
    assert m.normalised_force == pytest.approx(m.mean_force / grain_weight(0.025, 2700, 9.8))
    assert m.kappa == pytest.approx(static_contacts(4.0, 0.1, 0.025) / 6)
    assert m.samples == 3000 and m.window == pytest.approx(3.0)


def test_measure_run_needs_samples_after_the_transient():
    df = pd.DataFrame({"time": [0.1, 0.2], "fx_0": [1, 2], "contacts_0": [1, 1], "coordination": [1, 1]})
    with pytest.raises(ValueError, match="samples after t_start"):
        measure_run(df, 0, t_start=0.15, intruder_radius=0.1, speed=1, grain_radius=0.025, density=2700,
                    gravity=9.8)


def test_measure_run_reports_both_halves_and_flags_a_drifting_window():
    rng = np.random.default_rng(5)
    t = np.arange(1, 4001) * 1e-3
    noise = 20 * ar1(0.9, len(t), rng)
    base = {"time": t, "fy_7": 0.0, "fz_7": 0.0, "contacts_7": 6, "coordination": 4.0}
    kw = dict(intruder_radius=0.1, speed=0.5, grain_radius=0.025, density=2700.0, gravity=9.8)
    calm = measure_run(pd.DataFrame({**base, "fx_7": -(200.0 + noise)}), 7, t_start=1.0, **kw)
    window = -(200.0 + noise)[t > 1.0]
    assert calm.first_half_force == pytest.approx(-np.mean(window[:1500]))
    assert calm.second_half_force == pytest.approx(-np.mean(window[1500:]))
    assert not calm.drifting and calm.converged and calm.tau > 5
    assert calm.transient == 1.0 and calm.transient_travel == pytest.approx(0.5)
    ramp = measure_run(pd.DataFrame({**base, "fx_7": -(200.0 + 20 * t + noise)}), 7, t_start=1.0, **kw)
    assert ramp.drifting and ramp.second_half_force - ramp.first_half_force > ramp.drift_ci


def test_the_drag_is_normalised_by_the_mean_weight_of_the_beds_grains():
    """⟨m⟩g = (4/3)πρg⟨r³⟩ over the grains, not the weight of the mean grain: for radii uniform in
    r̄(1 ± 0.1), ⟨r³⟩ = r̄³(1 + 0.01), so F/(m(r̄)g) reads 1 % high."""
    from validation.drag.measure import paper_normalised_force, renormalised

    rng = np.random.default_rng(2)
    radii = 0.025 * (1 + rng.uniform(-0.1, 0.1, 200_000))
    w = grain_weight(radii, 2700.0, 9.8)
    assert w == pytest.approx(4 / 3 * math.pi * np.mean(radii ** 3) * 2700 * 9.8)
    assert w / grain_weight(0.025, 2700.0, 9.8) == pytest.approx(1.01, abs=5e-4)
    assert normalised_force(1000.0, radii, 2700.0, 9.8) == pytest.approx(1000.0 / w)
    # two grains by hand: radii 1 and 2 → ⟨r³⟩ = 4.5
    assert grain_weight([1.0, 2.0], 1.0, 1.0) == pytest.approx(4 / 3 * math.pi * 4.5)
    assert paper_normalised_force(100.0, 0.025, 2700.0) == pytest.approx(100 / (4 * math.pi * 2700 * 0.025 ** 2))
    with pytest.raises(ValueError, match=r"grain radii: -0.1; allowed: one or more radii > 0 m"):
        grain_weight([0.02, -0.1], 2700.0, 9.8)
    with pytest.raises(ValueError, match="grain radii: none"):
        grain_weight([], 2700.0, 9.8)
    row = {"mean_force": 500.0, "mean_force_ci": 10.0, "stderr": 5.0, "normalised_force": 1.0}
    again = renormalised(row, radii, 0.025, 2700.0, 9.8)
    assert again["normalised_force"] == pytest.approx(500.0 / w) and again["normalised_stderr"] == pytest.approx(5.0 / w)
    assert again["weight_grains"] == len(radii) and again["grain_weight"] == w


def test_measure_run_normalises_by_the_radii_it_is_given():
    rng = np.random.default_rng(4)
    t = np.arange(1, 3001) * 1e-3
    df = pd.DataFrame({"time": t, "fx_7": -(200.0 + 20 * ar1(0.5, len(t), rng)), "contacts_7": 6, "coordination": 4.0})
    kw = dict(t_start=1.0, intruder_radius=0.1, speed=0.5, grain_radius=0.025, density=2700.0, gravity=9.8)
    radii = np.array([0.0225, 0.025, 0.0275])
    m = measure_run(df, 7, grain_radii=radii, **kw)
    assert m.grain_weight == pytest.approx(grain_weight(radii, 2700.0, 9.8)) and m.weight_grains == 3
    assert m.normalised_force == pytest.approx(m.mean_force / m.grain_weight)
    assert m.paper_normalised_force == pytest.approx(m.mean_force / (4 * math.pi * 2700 * 0.025 ** 2))
    old = measure_run(df, 7, **kw)
    assert old.weight_grains == 0 and old.normalised_force == pytest.approx(m.normalised_force * m.grain_weight
                                                                          / grain_weight(0.025, 2700.0, 9.8))
