"""Fits with intervals on synthetic data, and the cross-engine table."""
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from validation.drag.analysis import (analyse, cross_engine, intervals_overlap, kappa_fit, linear_fit, plateau_test,
                                      power_fit, sqrt_fit, unpaired_ratio)
from validation.drag.statistics import t_halfwidth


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
    assert out["plateau"] is False and out["below"]["estimate"] == pytest.approx(20, abs=5)


def test_plateau_needs_two_points_up_to_the_hinge():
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
    assert out["verdict"] == "reproduced"
    off = kappa_fit(fr, 1.5 + fr / 2 + rng.normal(0, 0.02, len(fr)))
    assert off["intercept_is_1"] is False and off["slope_is_0.2"] is False and off["verdict"].startswith("not reproduced (")


def test_power_fit_alpha_beta():
    v = np.linspace(0.1, 2, 8)
    fit = power_fit(v, 3.0 + 7.0 * v)
    assert fit.intercept == pytest.approx(3) and fit.slope == pytest.approx(7)


def _row(engine, force, se, speed=1.0, dof=1e6, converged=True):
    return {"engine": engine, "key": f"{engine}-{speed}", "bed_key": "b", "radius": 0.1, "speed": speed,
            "friction_angle": 15.0, "mean_force": force, "stderr": se, "dof": dof,
            "mean_force_ci": t_halfwidth(se, dof), "converged": converged, "froude": 2.0, "contacts": 5.0,
            "wall_time": 1.0}


def test_cross_engine_every_pair_with_the_delta_method_ratio():
    table = pd.DataFrame([_row("reference", 100, 5), _row("yade", 110, 2.5), _row("liggghts", 150, 5),
                          _row("yade", 100, 1, speed=2.0)])
    cross = cross_engine(table).set_index(["engine", "reference"])
    assert len(cross) == 3                              # the v = 2 point has no partner
    assert ("yade", "liggghts") in cross.index          # pairs without the reference engine too
    yade = cross.loc[("yade", "reference")]
    assert yade["ratio"] == pytest.approx(1.1)
    assert yade["ratio_ci"] == pytest.approx(1.96 * 1.1 * math.hypot(2.5 / 110, 5 / 100), rel=1e-4)
    assert bool(yade["overlap"]) and not bool(cross.loc[("liggghts", "reference"), "overlap"])


def test_unpaired_ratio_uses_welch_dof():
    r, ci = unpaired_ratio(110, 2.5, 3, 100, 5, 3)
    ua, ub = (2.5 / 110) ** 2, (5 / 100) ** 2
    nu = (ua + ub) ** 2 / (ua ** 2 / 3 + ub ** 2 / 3)
    assert ci == pytest.approx(stats.t.ppf(0.975, nu) * 1.1 * math.sqrt(ua + ub))


@pytest.mark.parametrize("factor, expected", [(0.98, True), (1.02, False)])
def test_overlap_verdict_just_inside_and_just_outside_the_combined_interval(factor, expected):
    # |F_e − F_r| at 98 % / 102 % of ci_e + ci_r: a verdict that accepted twice the combined interval
    # (or only one of them) would get one of these wrong
    ci_r, ci_e = 4.0, 6.0
    gap = factor * (ci_r + ci_e)
    assert intervals_overlap(100 + gap, ci_e, 100, ci_r) is expected
    assert intervals_overlap(100 - gap, ci_e, 100, ci_r) is expected
    se_r, se_e = ci_r / t_halfwidth(1.0, 1e6), ci_e / t_halfwidth(1.0, 1e6)
    table = pd.DataFrame([_row("reference", 100, se_r), _row("yade", 100 + gap, se_e)])
    assert bool(cross_engine(table)["overlap"].iloc[0]) is expected


def test_cross_engine_merges_paired_records_by_job_keys():
    table = pd.DataFrame([_row("reference", 100, 5), _row("yade", 101, 5)])
    paired = [{"key": "yade-1.0", "reference_key": "reference-1.0", "paired_ratio": 1.01, "paired_ratio_ci": 0.002,
               "paired_difference": 1.0, "paired_difference_ci": 0.2, "paired_difference_converged": True,
               "trace_correlation": 0.999, "rms_difference": 0.5, "decorrelation_time": 0.05,
               "decorrelated": False, "run_length": 0.05, "samples": 100}]
    row = cross_engine(table, paired=paired).iloc[0]
    assert row["paired_ratio"] == 1.01 and row["decorrelated"] == False  # noqa: E712
    assert row["interval_gain"] == pytest.approx(row["ratio_ci"] / 0.002)


def test_weighted_fit_scales_errors_by_the_birge_ratio():
    x = np.arange(6.0)
    scatter = np.array([0.3, -0.3, 0.3, -0.3, 0.3, -0.3])
    sigma = np.full(6, 0.01)                            # claims 30× smaller errors than the scatter
    fit = linear_fit(x, 1 + 2 * x + scatter, sigma)
    ols = linear_fit(x, 1 + 2 * x + scatter)
    assert fit.chi2_red > 100
    # equal weights: the scaled WLS standard error is OLS's; the dof is the Satterthwaite sum of the exact σ
    # part and the Birge excess on n − 2 = 4 dof, ν = 4 (S²/(S² − 1))², a little above OLS's 4
    s2 = fit.chi2_red
    assert fit.slope_dof == pytest.approx(4 * (s2 / (s2 - 1)) ** 2)
    se = ols.slope_ci / stats.t.ppf(0.975, 4)
    assert fit.slope_ci == pytest.approx(stats.t.ppf(0.975, fit.slope_dof) * se, rel=1e-9)
    assert 0.99 * ols.slope_ci < fit.slope_ci < ols.slope_ci
    honest = linear_fit(x, 1 + 2 * x + scatter, np.full(6, 1.0))   # errors larger than the scatter: kept
    assert honest.chi2_red < 1 and honest.birge == 1.0
    # exact σ (no dof given): z; the points' own dof ν_i = 4 each: Satterthwaite ν = 4 for equal weights
    assert honest.slope_ci == pytest.approx(stats.norm.ppf(0.975) * 1.0 / math.sqrt(np.sum((x - x.mean()) ** 2)))
    four = linear_fit(x, 1 + 2 * x + scatter, np.full(6, 1.0), np.full(6, 4.0))
    g = (x - x.mean()) / np.sum((x - x.mean()) ** 2)                # the slope's data weights
    assert four.slope_dof == pytest.approx(np.sum(g ** 2) ** 2 / np.sum(g ** 4 / 4.0))
    assert four.slope_ci == pytest.approx(stats.t.ppf(0.975, four.slope_dof) / math.sqrt(np.sum((x - x.mean()) ** 2)))


def test_analyse_runs_every_fit_on_a_small_table():
    rows = []
    for th in (0.0, 15.0):
        for fr in (0.3, 0.6, 1.2, 2.0, 3.0):
            rows.append({"engine": "reference", "friction_angle": th, "radius": 0.1, "froude": fr, "speed": fr / 2,
                         "normalised_force": 40 + 10 * fr, "kappa": 1 + fr / 5, "power_per_contact": 2 + fr,
                         "bed_key": f"b{th}", "mean_force": 1.0, "mean_force_ci": 0.1, "contacts": 5.0,
                         "wall_time": 1.0, "converged": fr > 0.5, "drifting": False})
    out = analyse(pd.DataFrame(rows))
    assert len(out["groups"]) == 2 and len(out["power"]) == 2 and len(out["kappa"]) == 2
    assert out["groups"][1]["linear_above"]["slope"] == pytest.approx(10)
    assert out["cross_engine"] == []
    assert out["groups"][0]["unconverged"] == 1 and out["groups"][0]["drifting"] == 0


@pytest.mark.parametrize("ratio, ci, dof, expected", [
    (1.001, 0.0046, 1e6, "equivalent within ±2 %"),       # 90 %: ± 0.0039, inside; 95 % contains 1
    (1.009, 0.007, 1e6, "different but within 2 %"),      # 95 % excludes 1; 90 % up to 1.0149 < 1.02
    (0.99859, 0.00034, 7, "different but within 2 %"),    # the stored LIGGGHTS/reference branch ratio
    (1.009, 0.07, 1e6, "undecided"),                      # too wide for anything
    (1.0, 0.0201, 1e6, "equivalent within ±2 %"),          # 95 % wider than ± 2 %, but the 90 % (± 0.0169) inside
    (1.015, 0.0065, 1e6, "undecided"),                    # excludes 1, 90 % reaches 1.0205 > 1.02
    (1.0201, 0.02, 1e6, "undecided"),                     # straddles the margin
    (1.03, 0.005, 1e6, "different beyond 2 %"),           # whole 95 % interval above 1.02
    (0.95, 0.02, 3, "different beyond 2 %"),
    (1.0, math.nan, 5, "undecided"),
    (1.0, 0.0, math.nan, "equivalent within ±2 %"),       # identical traces: exact, no dof needed
    (1.01, 0.0, math.nan, "different but within 2 %"),
    (1.0, 0.001, math.nan, "undecided")])                 # an interval without its dof cannot be read
def test_pair_verdict_two_one_sided_tests_at_two_percent(ratio, ci, dof, expected):
    from validation.drag.analysis import pair_verdict

    assert pair_verdict(ratio, ci, dof) == expected


def test_pair_verdict_uses_the_t_quantiles_of_its_dof():
    from validation.drag.analysis import pair_verdict

    # 95 % half-width 0.015 on 3 dof: se = 0.015 / 3.182, 90 % half-width 2.353 se = 0.0111 → inside ± 2 %
    assert pair_verdict(1.008, 0.015, 3) == "equivalent within ±2 %"
    # the same 95 % half-width read as z (ν = ∞): 90 % = 0.0126, 1.008 + 0.0126 = 1.0206 > 1.02
    assert pair_verdict(1.008, 0.015, math.inf) == "undecided"
    assert pair_verdict(1.0, 0.001, 5, margin=0.001 / 2) == "undecided"
