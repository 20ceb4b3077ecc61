"""The one interval rule (validation/drag/analysis.py): continuous in χ², Satterthwaite dof, joint models for the
claims (hinge, lack of fit, κ tolerance), the parametric bootstrap, and the paired verdict words."""
import math

import numpy as np
import pytest
from scipy import stats

from validation.drag.analysis import (MIN_BIRGE_DOF, bootstrap_check, fit_model, hinge_design, kappa_fit,
                                      linear_fit, plateau_test)


def planted(n, chi2_red, seed=0):
    """A line with σ = 1 whose residuals are scaled so that the weighted χ²_red is exactly ``chi2_red``."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 3.0, n)
    r = rng.normal(size=n)
    fit = fit_model(np.column_stack([np.ones(n), x]), r, np.ones(n))
    resid = r - fit.x @ fit.params                               # orthogonal to the line: χ² = Σ resid²
    resid *= math.sqrt(chi2_red * (n - 2) / np.sum(resid ** 2))
    return x, 2.0 + 5.0 * x + resid


def old_rule_halfwidth(x, y, sigma):
    """The former linear_fit: z below χ²_red = 1, t(n − 2)·√χ²_red above (the switch this rule replaced)."""
    fit = fit_model(np.column_stack([np.ones_like(x), x]), y, sigma)
    se = math.sqrt(np.linalg.inv(fit.x.T @ (fit.x / sigma[:, None] ** 2))[1, 1])
    c = fit.chi2_red
    return (stats.t.ppf(0.975, len(x) - 2) * math.sqrt(c) if c > 1 else stats.norm.ppf(0.975)) * se


@pytest.mark.parametrize("n", [3, 5, 8])
def test_the_half_width_is_continuous_across_chi2_red_one(n):
    sigma = np.ones(n)
    dof = np.full(n, 12.0)
    widths = {}
    for c in (0.999, 1.001):
        x, y = planted(n, c)
        assert linear_fit(x, y, sigma, dof).chi2_red == pytest.approx(c)
        widths[c] = linear_fit(x, y, sigma, dof).slope_ci
    assert abs(widths[1.001] / widths[0.999] - 1) < 0.01
    # the sweep through 1 is smooth: no step anywhere on a fine grid
    grid = np.linspace(0.5, 2.0, 151)
    w = np.array([linear_fit(*planted(n, c), sigma, dof).slope_ci for c in grid])
    assert np.max(np.abs(np.diff(w) / w[:-1])) < 0.02
    if n == 3:
        # 1 residual dof: no Birge factor at all; the old rule jumped by t(1)/z = 6.5 at χ²_red = 1
        assert np.ptp(w) / w[0] < 1e-9
        jump = old_rule_halfwidth(*planted(3, 1.001), sigma) / old_rule_halfwidth(*planted(3, 0.999), sigma)
        assert jump == pytest.approx(stats.t.ppf(0.975, 1) / stats.norm.ppf(0.975), rel=0.01) and jump > 6.4


def test_birge_factor_only_with_three_residual_dof():
    for n, scaled in ((4, False), (2 + MIN_BIRGE_DOF, True)):
        x, y = planted(n, 4.0)
        fit = linear_fit(x, y, np.ones(n))
        assert fit.birge == (pytest.approx(2.0) if scaled else 1.0)


def test_satterthwaite_dof_from_each_points_dof():
    x = np.array([0.0, 1.0, 2.0, 3.0])
    sigma = np.array([1.0, 2.0, 1.0, 0.5])
    nu = np.array([3.0, 10.0, 30.0, 5.0])
    y = 1 + x + np.array([0.1, -0.1, 0.05, 0.0])                # χ²_red < 1 and 2 residual dof: S = 1
    fit = fit_model(np.column_stack([np.ones(4), x]), y, sigma, nu, ("intercept", "slope"))
    w = 1 / sigma ** 2
    g = (np.linalg.inv(fit.x.T @ (w[:, None] * fit.x)) @ fit.x.T * w)[1]
    expected = np.sum(g ** 2 * sigma ** 2) ** 2 / np.sum(g ** 4 * sigma ** 4 / nu)
    c = fit.param("slope")
    assert c.dof == pytest.approx(expected) and c.ci == pytest.approx(stats.t.ppf(0.975, expected) * c.stderr)
    # a point's dof that is larger makes the interval narrower, never wider
    assert fit_model(fit.x, y, sigma, nu * 10, ("intercept", "slope")).param("slope").ci < c.ci
    with pytest.raises(ValueError, match=r"dof = -1\.0"):
        fit_model(fit.x, y, sigma, [3, -1, 3, 3])
    with pytest.raises(ValueError, match=r"sigma = 0\.0"):
        fit_model(fit.x, y, [1, 0, 1, 1])


def test_ols_still_works_without_sigma():
    rng = np.random.default_rng(3)
    x = np.linspace(0, 1, 10)
    y = 1 + 2 * x + rng.normal(0, 0.1, 10)
    fit, ref = linear_fit(x, y), stats.linregress(x, y)
    assert fit.slope == pytest.approx(ref.slope) and fit.slope_ci == pytest.approx(stats.t.ppf(0.975, 8) * ref.stderr)


def hinge_points(kind, seed, sigma=1.5, nu=15.0):
    rng = np.random.default_rng(seed)
    fr = np.array([0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0])
    truth = {"plateau": 60 + 2 * np.minimum(fr, 1) + 20 * np.maximum(fr - 1, 0), "line": 40 + 20 * fr}[kind]
    s_hat = sigma * np.sqrt(rng.chisquare(nu, len(fr)) / nu)
    return fr, truth + rng.normal(0, sigma, len(fr)), s_hat, np.full(len(fr), nu)


def test_a_known_plateau_is_reproduced_and_a_straight_line_through_one_is_not():
    for seed in range(5):
        fr, f, s, nu = hinge_points("plateau", seed)
        assert plateau_test(fr, f, sigma=s, dof=nu)["plateau"] is True
        fr, f, s, nu = hinge_points("line", seed)
        out = plateau_test(fr, f, sigma=s, dof=nu)
        assert out["plateau"] is False and out["statistic"]["estimate"] == pytest.approx(10, abs=6)
    # the hinge is continuous at Fr = 1 and its statistic comes from the joint covariance
    x = hinge_design([0.5, 1.0, 2.0])
    assert x.tolist() == [[1, 0.5, 0], [1, 1, 0], [1, 1, 1]]


def test_plateau_with_a_steep_fall_below_is_not_a_plateau():
    fr = np.array([0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0])
    f = np.where(fr < 1, 100 - 30 * fr, 70 + 10 * (fr - 1))
    assert plateau_test(fr, f, sigma=np.full(7, 0.5))["plateau"] is False


def test_lack_of_fit_flags_a_convex_curve_and_passes_a_line_at_the_nominal_rate():
    x = np.linspace(0.5, 4.0, 8)
    sigma = np.ones(8)
    seeds = 600
    rejections = 0
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        fit = linear_fit(x, 3 + 2 * x + rng.normal(0, 1, 8), sigma)
        assert fit.lack_of_fit == (fit.p_lack_of_fit < 0.05)   # one test decides, not either of two
        rejections += fit.lack_of_fit
    # binomial: at p = 0.05 the rate over 600 seeds has sd √(0.05·0.95/600) = 0.0089; allow 3 sd
    assert abs(rejections / seeds - 0.05) < 3 * math.sqrt(0.05 * 0.95 / seeds)
    convex = [linear_fit(x, 3 + 2 * x + 1.5 * x ** 2 + np.random.default_rng(s).normal(0, 1, 8), sigma)
              for s in range(50)]
    # power of the χ² test against this bend ≈ 0.98 (measured over 200 seeds): 45 of 50 leaves room
    assert sum(f.lack_of_fit for f in convex) >= 45
    assert sum(f.shape == "convex" for f in convex) >= 45 and not any(f.shape == "concave" for f in convex)


def test_kappa_partly_when_linear_up_to_two_and_convex_above():
    fr = np.array([0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0])
    k = 0.97 + 0.24 * fr + 0.08 * np.maximum(fr - 2, 0) ** 2 * 4
    sigma = np.full(8, 0.02)
    out = kappa_fit(fr, k, sigma, np.full(8, 20.0))
    assert out["low_agrees"] is True
    assert out["verdict"].startswith("partly: κ = 0.97 + 0.24 Fr up to Fr = 2, convex above Fr = 2; all points: slope")
    assert kappa_fit(fr, 1 + fr / 5 + np.random.default_rng(0).normal(0, 0.02, 8), sigma)["verdict"] == "reproduced"
    assert kappa_fit(fr, 1.3 + fr / 3, sigma)["verdict"] == ("not reproduced (Fr ≤ 2: intercept 1.3 ± 0.031 outside "
                                                             "0.95–1.05, slope 0.333 ± 0.027 outside 0.182–0.222)")
    # a straight line steeper than the paper's whose Fr ≤ 2 interval is wide enough to reach the band: partly, and
    # the all-points slope that misses is named (the stored θ = 15° paper-bed case)
    # (σ = 0.015: slope ± 0.021 over Fr ≤ 2 reaches 0.222, ± 0.0086 over all points does not)
    steep = kappa_fit(fr, 0.97 + 0.235 * fr, np.full(8, 0.015), np.full(8, 30.0))
    assert steep["low_agrees"] is True and steep["all_agree"] is False
    assert steep["verdict"].startswith("partly: κ = ") and "all points: slope 0.23" in steep["verdict"]
    assert "above Fr = 2" not in steep["verdict"]                    # straight: no bend is claimed
    # intervals wider than the tolerance band cannot show agreement
    wide = kappa_fit(fr[:3], (1 + fr / 5)[:3] + np.array([0.2, -0.2, 0.2]), np.full(3, 0.3))
    assert wide["verdict"].startswith("inconclusive")


def test_bootstrap_agrees_with_the_analytic_interval_on_data_like_the_rule_assumes():
    fr, f, s, nu = hinge_points("plateau", 11, nu=8.0)
    fit = fit_model(hinge_design(fr), f, s, nu, ("a", "b_below", "b_above"))
    out = bootstrap_check(fit, {"d": [0, 1, -0.5]}, draws=2000, seed=1)["d"]
    assert out["agree"] and 0.8 < out["ratio"] < 1.2 and out["coverage"] > 0.93
    again = bootstrap_check(fit, {"d": [0, 1, -0.5]}, draws=2000, seed=1)["d"]
    assert again == out                                            # seeded
    # σ treated as exact (ν = ∞) while the points' σ scatter on 2 dof: the analytic interval is too narrow
    fr, f, s, nu = hinge_points("plateau", 12, nu=2.0)
    exact = fit_model(hinge_design(fr), f, s, None, ("a", "b_below", "b_above"))
    fit2 = fit_model(hinge_design(fr), f, s, nu, ("a", "b_below", "b_above"))
    assert exact.contrast([0, 1, -0.5]).ci < fit2.contrast([0, 1, -0.5]).ci


@pytest.mark.parametrize("seed", range(4))
def test_bootstrap_flags_weights_estimated_on_too_few_dof(seed):
    """WLS whose σ_i are estimated on 2 dof each: the weights are as noisy as the data, the estimate scatters more
    than V says and the rule undercovers (0.78–0.89 over these seeds) — the bootstrap says so.  A t interval that is
    with exact σ is not flagged."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 3.0, 8)
    s = np.sqrt(rng.chisquare(2.0, 8) / 2.0)
    fit = fit_model(np.column_stack([np.ones(8), x]), 1 + x + rng.normal(0, 1, 8) * s, s, np.full(8, 2.0))
    out = bootstrap_check(fit, {"slope": [0, 1]}, draws=2000, seed=0)["slope"]
    assert out["coverage"] < 0.9 and out["agree"] is False
    # exact σ on 3 points: no Birge factor, z interval, coverage nominal whatever the ratio
    good = fit_model(np.column_stack([np.ones(3), x[:3]]), 1 + x[:3] + rng.normal(0, 1, 3), np.ones(3))
    ok = bootstrap_check(good, {"slope": [0, 1]}, draws=2000, seed=1)["slope"]
    assert ok["agree"] is True and abs(ok["coverage"] - 0.95) < 0.02


def test_bootstrap_shows_the_birge_rule_undercovering_on_three_residual_dof():
    """A known limit of the rule, found by its bootstrap: 5 points scattering 3.5× their σ (S = 3.5 on 3 residual
    dof).  Draws whose χ² falls below 3 get S* = 1 and the Satterthwaite ν (3.6 here) exceeds 3, so the rule covers
    ≈ 0.91, not 0.95 (OLS t(3) would be exact); the report flags such a fit."""
    rng = np.random.default_rng(2)
    x = np.linspace(0.0, 3.0, 5)
    fit = fit_model(np.column_stack([np.ones(5), x]), 1 + x + rng.normal(0, 2, 5), np.ones(5), None, ("a", "b"))
    assert fit.birge > 3 and fit.param("b").dof == pytest.approx(3.56, abs=0.01)
    out = bootstrap_check(fit, {"b": [0, 1]}, draws=4000, seed=0)["b"]
    assert 0.88 < out["coverage"] < 0.93 and out["agree"] is False
