"""Fits with intervals on synthetic data, and the cross-engine table."""
import math

import numpy as np
import pandas as pd
import pytest

from validation.drag.analysis import (analyse, cross_engine, kappa_fit, linear_fit, plateau_test, power_fit,
                                      sqrt_fit)


def test_linear_fit_recovers_slope_intercept_with_intervals():
    rng = np.random.default_rng(1)
    x = np.linspace(1, 4, 12)
    y = 30 + 12 * x + rng.normal(0, 0.5, len(x))
    fit = linear_fit(x, y)
    assert fit.contains_slope(12.0) and fit.contains_intercept(30.0)
    assert 0 < fit.slope_ci < 1.5 and fit.r2 > 0.99 and fit.n == 12


def test_linear_fit_with_two_points_has_no_interval_and_one_point_is_refused():
    fit = linear_fit([1, 2], [1, 3])
    assert fit.slope == pytest.approx(2) and math.isinf(fit.slope_ci)
    with pytest.raises(ValueError, match="at least 2 distinct"):
        linear_fit([1, 1], [1, 2])


def test_plateau_detected_for_a_flat_then_rising_curve_and_not_for_a_line():
    rng = np.random.default_rng(2)
    fr = np.array([0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2, 3, 4])
    flat_then_line = np.where(fr < 1, 50.0, 50 + 20 * (fr - 1)) + rng.normal(0, 0.5, len(fr))
    assert plateau_test(fr, flat_then_line)["plateau"] is True
    line = 40 + 20 * fr + rng.normal(0, 0.5, len(fr))
    out = plateau_test(fr, line)
    assert out["plateau"] is False and out["below"]["slope"] == pytest.approx(20, abs=5)


def test_plateau_needs_two_points_below():
    assert plateau_test([0.5, 2, 3], [1, 2, 3])["plateau"] is None


def test_sqrt_fit_prefers_the_sqrt_form_for_sqrt_data():
    fr = np.linspace(0.2, 4, 10)
    out = sqrt_fit(fr, 10 + 25 * np.sqrt(fr))
    assert out["sqrt"]["slope"] == pytest.approx(25) and out["sqrt"]["intercept"] == pytest.approx(10)
    assert out["sqrt_better"]
    assert not sqrt_fit(fr, 10 + 25 * fr)["sqrt_better"]


def test_kappa_fit_against_the_paper_line():
    rng = np.random.default_rng(4)
    fr = np.linspace(0.2, 4, 10)
    out = kappa_fit(fr, 1 + fr / 5 + rng.normal(0, 0.02, len(fr)))
    assert out["intercept_is_1"] and out["slope_is_0.2"] and out["rms_from_paper"] < 0.05
    off = kappa_fit(fr, 1.5 + fr / 2)
    assert not off["intercept_is_1"] and not off["slope_is_0.2"]


def test_power_fit_alpha_beta():
    v = np.linspace(0.1, 2, 8)
    fit = power_fit(v, 3.0 + 7.0 * v)
    assert fit.intercept == pytest.approx(3) and fit.slope == pytest.approx(7)


def _row(engine, force, ci, speed=1.0):
    return {"engine": engine, "bed_key": "b", "radius": 0.1, "speed": speed, "friction_angle": 15.0,
            "mean_force": force, "mean_force_ci": ci, "froude": 2.0, "contacts": 5.0, "wall_time": 1.0}


def test_cross_engine_ratio_interval_and_overlap():
    table = pd.DataFrame([_row("reference", 100, 10), _row("yade", 110, 5), _row("liggghts", 150, 10),
                          _row("yade", 100, 1, speed=2.0)])
    cross = cross_engine(table).set_index("engine")
    assert len(cross) == 2                              # the v = 2 point has no reference partner
    assert cross.loc["yade", "ratio"] == pytest.approx(1.1)
    assert cross.loc["yade", "ratio_ci"] == pytest.approx(1.1 * math.hypot(5 / 110, 10 / 100))
    assert bool(cross.loc["yade", "overlap"]) and not bool(cross.loc["liggghts", "overlap"])


def test_analyse_runs_every_fit_on_a_small_table():
    rows = []
    for th in (0.0, 15.0):
        for fr in (0.3, 0.6, 1.2, 2.0, 3.0):
            rows.append({"engine": "reference", "friction_angle": th, "radius": 0.1, "froude": fr, "speed": fr / 2,
                         "normalised_force": 40 + 10 * fr, "kappa": 1 + fr / 5, "power_per_contact": 2 + fr,
                         "bed_key": f"b{th}", "mean_force": 1.0, "mean_force_ci": 0.1, "contacts": 5.0,
                         "wall_time": 1.0})
    out = analyse(pd.DataFrame(rows))
    assert len(out["groups"]) == 2 and len(out["power"]) == 2 and len(out["kappa"]) == 2
    assert out["groups"][1]["linear_above"]["slope"] == pytest.approx(10)
    assert out["cross_engine"] == []
