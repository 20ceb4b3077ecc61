"""Fits and cross-engine comparisons on a sweep's tidy table (one row per finished job).

**One interval rule** (:func:`fit_model`, every fit below): weighted least squares with the points' own standard
errors σ_i (ordinary least squares when none are given).  A linear combination θ = cᵀβ of the parameters is a
linear combination Σ g_i y_i of the points, g = cᵀ(XᵀWX)⁻¹XᵀW, W = diag(σ⁻²), with variance V = Σ g_i² σ_i².
Its 95 % half-width is t_{0.975}(ν)·S·√V where

- S = max(1, √χ²_red) (the Birge ratio, χ²_red = Σ((y − ŷ)/σ)²/(n − p)) only where the fit has n − p ≥ 3 residual
  degrees of freedom (:data:`MIN_BIRGE_DOF`); with fewer, χ²_red is too noisy to rescale by, and S = 1;
- ν is a Welch–Satterthwaite effective dof (Satterthwaite, Biometrics Bull. 2, 110 (1946)).  Each σ_i is itself an
  estimate on ν_i dof (the sweep table's ``dof``), so V has ν_σ = V² / Σ g_i⁴ σ_i⁴/ν_i.  When S > 1, S²V is split
  into V (ν_σ) plus the excess (S² − 1)V estimated from the scatter on n − p dof, and the two components enter
  one Satterthwaite sum, ν = (S²V)² / (V²/ν_σ + ((S² − 1)V)²/(n − p)).  The excess vanishes at χ²_red = 1, so ν,
  and with it the half-width, is continuous in χ²: the former switch of quantile (z below χ²_red = 1, t(n − 2)
  above) made the half-width of a 3-point fit jump ×6.5 there.  (Taking min(ν_σ, n − p) when S > 1 would
  reintroduce that jump.)  Points without a dof count as exact (ν_i = ∞).
- Without σ (OLS): s² = RSS/(n − p) and t(n − p), infinite with no residual dof.

The rule is checked by :func:`bootstrap_check`, a parametric bootstrap that redraws each point from its fitted value
with its σ and each σ from its scaled χ² (σ_i² χ²_{ν_i}/ν_i).

Claims are tested with one joint model over all their points: :func:`plateau_test` (a continuous hinge at
Fr = 1), :func:`linear_fit` (a line with a weighted lack-of-fit χ² and a curvature term beside R²),
:func:`sqrt_fit` (c + a√Fr + b Fr), :func:`kappa_fit` (κ against 1 + Fr/5, with a stated tolerance) and
:func:`power_fit` (F √(gR)/n = α + β v, Eq. 7).  Fits are per engine and bed size (:func:`bed_sizes`).
Paired ratios get one of four verdicts (:func:`pair_verdict`, two one-sided tests at ±2 %).
"""
from __future__ import annotations

import itertools
import json
import math
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from scipy import stats

from .paired import PAIR_KEYS, pair_order
from .statistics import t_halfwidth

__all__ = ["LineFit", "ModelFit", "Contrast", "fit_model", "linear_fit", "birge_scale", "intervals_overlap",
           "plateau_test", "hinge_design", "sqrt_fit", "kappa_fit", "kappa_verdict", "power_fit", "bootstrap_check",
           "unpaired_ratio", "cross_engine", "analyse", "PAIRED_FIELDS", "pair_verdict", "PAIR_VERDICTS",
           "DETECTABLE_DIFFERENCE", "TOST_LEVEL", "LACK_OF_FIT_LEVEL", "LACK_OF_FIT_RULE", "MIN_BIRGE_DOF", "KAPPA_TOLERANCE",
           "FIT_RULE", "PAIR_RULE", "BOOTSTRAP_DRAWS", "coverage_tolerance", "line_bootstrap", "comparison_kind", "bed_sizes", "origins", "point_errors"]

#: the Birge factor rescales a weighted fit's errors only with at least this many residual dof
MIN_BIRGE_DOF = 3
#: a lack-of-fit p-value below this flags a model as not describing its points
LACK_OF_FIT_LEVEL = 0.05
#: the one test that a line describes its points (:attr:`LineFit.lack_of_fit`), as printed beside a verdict
LACK_OF_FIT_RULE = (f"no lack of fit: the weighted χ² on n − 2 dof has p ≥ {LACK_OF_FIT_LEVEL:g} (unweighted: the "
                    "curvature q of a + bx + q(x − x̄)² has a 95 % interval containing 0); q names the bend")
#: the rule every fit's interval follows, as printed beside a verdict
FIT_RULE = ("WLS with the points' σ; 95 % half-width t(ν_eff)·S·SE, S = max(1, √χ²_red) with ≥ 3 residual dof "
            "(else 1), ν_eff Satterthwaite from each point's dof")


def _interval(g, sigma, nu, chi2, resid_dof):
    """The rule of the module docstring, vectorised over leading axes of ``g`` (data weights of a contrast),
    ``sigma`` and ``chi2``: returns (S·√V, ν, half-width)."""
    g, sigma = np.asarray(g, float), np.asarray(sigma, float)
    gs2 = (g * sigma) ** 2
    v = gs2.sum(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        den = np.where(np.isfinite(nu), gs2 ** 2 / nu, 0.0).sum(axis=-1)
        nu_sigma = np.where(den > 0, v ** 2 / np.where(den > 0, den, 1.0), np.inf)
        if resid_dof >= MIN_BIRGE_DOF:
            s2 = np.maximum(1.0, np.asarray(chi2, float) / resid_dof)
        else:
            s2 = np.ones_like(v)
        excess = (s2 - 1.0) * v
        den = np.where(np.isfinite(nu_sigma), v ** 2 / nu_sigma, 0.0) + excess ** 2 / max(resid_dof, 1)
        nu_eff = np.where(den > 0, (s2 * v) ** 2 / np.where(den > 0, den, 1.0), np.inf)
    se = np.sqrt(s2 * v)
    q = stats.t.ppf(0.975, np.maximum(nu_eff, 1.0))
    return se, nu_eff, q * se


@dataclass(frozen=True)
class Contrast:
    """A linear combination cᵀβ of a fit's parameters with its standard error, effective dof and 95 % half-width."""
    estimate: float
    stderr: float
    dof: float
    ci: float

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(self).items()}

    def below(self, value: float = 0.0) -> bool:
        """The whole 95 % interval lies below ``value``."""
        return self.estimate + self.ci < value

    def above(self, value: float = 0.0) -> bool:
        """The whole 95 % interval lies above ``value``."""
        return self.estimate - self.ci > value


class ModelFit:
    """y = Xβ fitted by :func:`fit_model`; :meth:`contrast` gives any cᵀβ under the module's interval rule."""

    def __init__(self, x, y, sigma, dof, names):
        self.x, self.y, self.names = x, y, tuple(names)
        self.n, self.p = x.shape
        self.resid_dof = self.n - self.p
        self.weighted = sigma is not None
        self.sigma = sigma if sigma is not None else np.ones(self.n)
        self.dof = dof if dof is not None else np.full(self.n, np.inf)
        w = 1.0 / self.sigma ** 2
        self._a = np.linalg.inv(x.T @ (w[:, None] * x))
        self._g = self._a @ x.T * w                       # (p, n): β = G y
        self.params = self._g @ y
        resid = y - x @ self.params
        self.chi2 = float(np.sum((resid / self.sigma) ** 2))
        ss_tot = float(np.sum((y - y.mean()) ** 2))
        self.r2 = 1.0 - float(np.sum(resid ** 2)) / ss_tot if ss_tot > 0 else 1.0

    @property
    def chi2_red(self) -> float:
        return self.chi2 / self.resid_dof if self.resid_dof > 0 else (0.0 if self.weighted else math.nan)

    @property
    def birge(self) -> float:
        """S of the rule: max(1, √χ²_red) with ≥ MIN_BIRGE_DOF residual dof, else 1 (1 for OLS)."""
        return birge_scale(self.chi2_red) if self.weighted and self.resid_dof >= MIN_BIRGE_DOF else 1.0

    @property
    def p_lack_of_fit(self) -> float:
        """P(χ²_{n−p} ≥ χ²) of the weighted residuals (NaN without σ or without residual dof)."""
        if not self.weighted or self.resid_dof < 1:
            return math.nan
        return float(stats.chi2.sf(self.chi2, self.resid_dof))

    def contrast(self, c) -> Contrast:
        c = np.asarray(c, float)
        g = c @ self._g
        est = float(g @ self.y)
        if self.weighted:
            se, nu, ci = _interval(g, self.sigma, self.dof, self.chi2, self.resid_dof)
            return Contrast(est, float(se), float(nu), float(ci))
        if self.resid_dof < 1:
            return Contrast(est, math.inf, 0.0, math.inf)
        s2 = self.chi2 / self.resid_dof                   # σ = 1: χ² is the RSS
        se = math.sqrt(s2 * float(c @ self._a @ c))
        return Contrast(est, se, float(self.resid_dof), t_halfwidth(se, self.resid_dof))

    def param(self, name: str) -> Contrast:
        return self.contrast(np.eye(self.p)[self.names.index(name)])


def _errors(n, sigma, dof):
    if sigma is None:
        if dof is not None:
            raise ValueError("dof: given without sigma; a point's dof belongs to its standard error")
        return None, None
    sigma = np.broadcast_to(np.asarray(sigma, float), (n,)).copy()
    if np.any(~np.isfinite(sigma)) or np.any(sigma <= 0):
        bad = float(sigma[~(np.isfinite(sigma) & (sigma > 0))][0])
        raise ValueError(f"sigma = {bad!r}: every point needs a finite standard error > 0")
    if dof is None:
        return sigma, None
    dof = np.broadcast_to(np.asarray(dof, float), (n,)).copy()
    dof = np.where(np.isnan(dof), np.inf, dof)
    if np.any(dof <= 0):
        raise ValueError(f"dof = {float(dof[dof <= 0][0])!r}: each point's degrees of freedom must be > 0 "
                         "(or NaN: exact)")
    return sigma, dof


def fit_model(x, y, sigma=None, dof=None, names=None) -> ModelFit:
    """Least squares y = Xβ (``x``: the n × p design matrix) under the module's interval rule.

    ``sigma``: the points' standard errors (WLS; OLS without); ``dof``: each σ's degrees of freedom (NaN or
    None: exact).  ValueError when X has fewer rows than columns or is rank-deficient."""
    x, y = np.atleast_2d(np.asarray(x, float)), np.asarray(y, float)
    n, p = x.shape
    if n != len(y):
        raise ValueError(f"points = {len(y)}: the design has {n} rows")
    if n < p or np.linalg.matrix_rank(x) < p:
        raise ValueError(f"points = {n}: the {p}-parameter model {tuple(names or ())} is not determined by them "
                         "(too few points, or too few distinct x values)")
    sigma, dof = _errors(n, sigma, dof)
    return ModelFit(x, y, sigma, dof, names or tuple(f"b{i}" for i in range(p)))


@dataclass(frozen=True)
class LineFit:
    """y = intercept + slope·x (:func:`fit_model`), with 95 % half-widths, R², and the lack-of-fit checks."""
    slope: float
    slope_ci: float
    intercept: float
    intercept_ci: float
    r2: float
    n: int
    chi2_red: float = math.nan    #: reduced χ² of a weighted fit (NaN for ordinary least squares)
    p_lack_of_fit: float = math.nan  #: P(χ²_{n−2} ≥ χ²), weighted fits with n ≥ 3
    birge: float = 1.0            #: S of the interval rule
    slope_dof: float = math.nan   #: ν of the slope's interval
    curvature: float = math.nan   #: q in y = a + b x + q (x − x̄)², with n ≥ 3 (weighted) or 4 (OLS)
    curvature_ci: float = math.nan
    rule: str = FIT_RULE

    def to_dict(self) -> dict:
        return asdict(self)

    def contains_slope(self, value: float) -> bool:
        return abs(self.slope - value) <= self.slope_ci

    def contains_intercept(self, value: float) -> bool:
        return abs(self.intercept - value) <= self.intercept_ci

    @property
    def lack_of_fit(self) -> bool:
        """The line does not describe the points, by one test at LACK_OF_FIT_LEVEL: a weighted fit's χ² on
        n − 2 dof (p < level); an unweighted one (no χ² to test) its curvature term nonzero beyond its 95 %
        interval.  One test, not either of two: the two together would reject a true line more often than 5 %."""
        if math.isfinite(self.p_lack_of_fit):
            return bool(self.p_lack_of_fit < LACK_OF_FIT_LEVEL)
        return bool(math.isfinite(self.curvature_ci) and abs(self.curvature) > self.curvature_ci)

    @property
    def shape(self) -> str:
        """"convex" / "concave" when the curvature term is nonzero beyond its 95 % interval, else "straight"
        (how the points bend; whether the line is rejected is :attr:`lack_of_fit`)."""
        if math.isfinite(self.curvature_ci) and abs(self.curvature) > self.curvature_ci:
            return "convex" if self.curvature > 0 else "concave"
        return "straight"


def linear_fit(x, y, sigma=None, dof=None) -> LineFit:
    """Line through (x, y) under the module's interval rule (:func:`fit_model`); needs ≥ 2 distinct x.

    Beside R² (unweighted), a weighted fit reports the lack-of-fit p-value of its χ² on n − 2 dof and the
    curvature q of y = a + b x + q (x − x̄)² over the same points with its interval (same rule).  Without
    ``sigma``: OLS, t(n − 2), infinite half-widths for n = 2."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 2 or np.ptp(x) == 0:
        raise ValueError(f"points = {len(x)}: a line needs at least 2 distinct x values")
    fit = fit_model(np.column_stack([np.ones_like(x), x]), y, sigma, dof, ("intercept", "slope"))
    b, a = fit.param("slope"), fit.param("intercept")
    q = Contrast(math.nan, math.nan, math.nan, math.nan)
    if len(np.unique(x)) >= (3 if fit.weighted else 4):
        u = x - x.mean()
        quad = fit_model(np.column_stack([np.ones_like(x), u, u ** 2]), y, sigma, dof, ("a", "b", "q"))
        q = quad.param("q")
    return LineFit(b.estimate, b.ci, a.estimate, a.ci, fit.r2, fit.n, fit.chi2_red, fit.p_lack_of_fit, fit.birge,
                   b.dof, q.estimate, q.ci)


def birge_scale(chi2_red: float) -> float:
    """Factor on a weighted fit's parameter errors: max(1, √χ²_red) (NaN χ² → 1)."""
    return max(1.0, math.sqrt(chi2_red)) if math.isfinite(chi2_red) and chi2_red > 0 else 1.0


def intervals_overlap(a: float, a_ci: float, b: float, b_ci: float) -> bool:
    """Do the intervals a ± a_ci and b ± b_ci overlap, |a − b| ≤ a_ci + b_ci?"""
    return bool(abs(a - b) <= a_ci + b_ci)


def bootstrap_check(fit, contrasts: dict, draws: int = 2000, seed: int = 0) -> dict:
    """Parametric bootstrap of a weighted :class:`ModelFit`: each draw takes y*_i = ŷ_i + S σ_i ε_i and
    σ*_i² = σ_i² χ²_{ν_i}/ν_i (ε standard normal; σ exact where ν_i = ∞; S the fit's Birge factor, so that the
    draws scatter as much as the points did — with S = 1 wherever the rule does not rescale), refits with σ*,
    and applies the module's interval rule.  Per named contrast c: ``analytic`` (the fit's 95 % half-width), ``bootstrap``
    (half the central 95 % range of the draws' estimates), ``ratio`` = analytic / bootstrap, ``coverage`` (fraction
    of draws whose own interval, by the rule, contains the fitted value; nominal 0.95) and ``agree``: the coverage
    within :func:`coverage_tolerance` of 0.95.  Coverage, not the ratio, decides: a correct t interval on few dof
    is wider than the draws' 95 % range (ratio ≈ t_{0.975}(ν)/1.96, 1.6 at ν = 3), while WLS with σ estimated on
    few dof (ν_i ≲ 3) scatters more than V says and undercovers (0.8–0.9) — the case the check is there to
    catch.  {} for an unweighted fit (no σ to draw from)."""
    if not fit.weighted:
        return {}
    rng = np.random.default_rng(seed)
    x, sigma, nu = fit.x, fit.sigma, fit.dof
    yhat = x @ fit.params
    ys = yhat + fit.birge * sigma * rng.standard_normal((draws, fit.n))
    chi = np.where(np.isfinite(nu), rng.chisquare(np.where(np.isfinite(nu), nu, 1.0), (draws, fit.n))
                   / np.where(np.isfinite(nu), nu, 1.0), 1.0)
    ss = sigma * np.sqrt(chi)
    w = 1.0 / ss ** 2
    a = np.linalg.inv(np.einsum("ni,dn,nj->dij", x, w, x))
    g = np.einsum("dij,nj,dn->din", a, x, w)              # (draws, p, n)
    beta = np.einsum("din,dn->di", g, ys)
    chi2 = np.sum(((ys - beta @ x.T) / ss) ** 2, axis=1)
    out = {}
    for name, c in contrasts.items():
        c = np.asarray(c, float)
        truth = float(c @ fit.params)
        est = beta @ c
        _, _, ci = _interval(np.einsum("i,din->dn", c, g), ss, nu, chi2, fit.resid_dof)
        lo, hi = np.percentile(est, [2.5, 97.5])
        boot = float(hi - lo) / 2.0
        analytic = fit.contrast(c).ci
        ratio = analytic / boot if boot > 0 else math.inf
        coverage = float(np.mean(np.abs(est - truth) <= ci))
        out[name] = {"analytic": analytic, "bootstrap": boot, "ratio": ratio, "coverage": coverage,
                     "agree": bool(abs(coverage - 0.95) <= coverage_tolerance(draws)), "draws": draws, "seed": seed}
    return out


def coverage_tolerance(draws: int) -> float:
    """How far a bootstrap coverage may sit from 0.95 and still agree: 0.02, or three binomial standard errors
    √(0.95·0.05/draws) when those are wider (fewer than ≈ 1 000 draws)."""
    return max(0.02, 3.0 * math.sqrt(0.95 * 0.05 / max(draws, 1)))


def hinge_design(froude, fr_split: float = 1.0) -> np.ndarray:
    """Columns 1, min(Fr, s), max(Fr − s, 0) (s = ``fr_split``) of the continuous hinge
    F = a + b_below·min(Fr, split) + b_above·max(Fr − split, 0)."""
    fr = np.asarray(froude, float)
    return np.column_stack([np.ones_like(fr), np.minimum(fr, fr_split), np.maximum(fr - fr_split, 0.0)])


def plateau_test(froude, force, fr_split: float = 1.0, flatness: float = 0.5, sigma=None, dof=None,
                 bootstrap: int = 0, seed: int = 0) -> dict:
    """Is F̄(Fr) flat below ``fr_split``?  One joint model over all points: the continuous hinge
    F = a + b_below·min(Fr, s) + b_above·max(Fr − s, 0) (:func:`hinge_design`, s = ``fr_split``), fitted under the
    module's interval rule.

    The statistic is d = b_below − flatness·b_above with its interval from the joint covariance (the two slopes
    share the point at the hinge and the intercept, so two separate fits would misstate it).  ``plateau`` is
    True when the slope below is demonstrably within ± flatness·b_above: d's 95 % interval lies below 0 and that
    of b_below + flatness·b_above above 0 (an intersection–union test); False when either lies beyond 0 the
    other way; None otherwise.  Needs 2 distinct Fr ≤ s and 1 above.  ``bootstrap`` > 0: that many draws of
    :func:`bootstrap_check` on d (weighted fits only)."""
    fr, f = np.asarray(froude, float), np.asarray(force, float)
    below, above = fr < fr_split, fr > fr_split
    out = {"points_below": int((fr <= fr_split).sum()), "points_above": int(above.sum()), "flatness": flatness,
           "fr_split": fr_split, "weighted": sigma is not None, "model": "hinge", "rule":
           f"hinge at Fr = {fr_split:g}: d = b_below − {flatness:g}·b_above, plateau when d < 0 and "
           f"b_below + {flatness:g}·b_above > 0 beyond their 95 % intervals; {FIT_RULE}"}
    if len(np.unique(fr[fr <= fr_split])) < 2 or not above.any():
        out.update(plateau=None, reason=f"the hinge needs 2 distinct Fr ≤ {fr_split:g} and 1 above")
        return out
    fit = fit_model(hinge_design(fr, fr_split), f, sigma, dof, ("a", "b_below", "b_above"))
    d = fit.contrast([0.0, 1.0, -flatness])
    lower = fit.contrast([0.0, 1.0, flatness])
    a, b1, b2 = fit.param("a"), fit.param("b_below"), fit.param("b_above")
    out.update(intercept=a.to_dict(), below=b1.to_dict(), above=b2.to_dict(), statistic=d.to_dict(),
               lower_statistic=lower.to_dict(), chi2_red=fit.chi2_red, p_lack_of_fit=fit.p_lack_of_fit,
               birge=fit.birge, points=fit.n, points_strictly_below=int(below.sum()))
    if math.isfinite(d.ci) and d.below(0.0) and lower.above(0.0):
        out["plateau"] = True
    elif math.isfinite(d.ci) and (d.above(0.0) or lower.below(0.0)):
        out["plateau"] = False
    else:
        out.update(plateau=None, reason="the interval on b_below − flatness·b_above straddles 0")
    if bootstrap and fit.weighted:
        out["bootstrap"] = bootstrap_check(fit, {"statistic": [0.0, 1.0, -flatness],
                                                 "intercept": [1.0, 0.0, 0.0]}, bootstrap, seed)
    return out


def sqrt_fit(froude, force, sigma=None, dof=None, bootstrap: int = 0, seed: int = 0) -> dict:
    """F̄ = c + a √Fr (paper Fig. 5) and F̄ = c' + b Fr over the same points, each a :func:`linear_fit` with its
    lack-of-fit checks, and the joint model F̄ = c + a √Fr + b Fr that nests both: the √Fr form is preferred by
    the data when its a is nonzero beyond its interval there (``joint_sqrt``) and its b is not (``joint_linear``).
    ``sqrt_better``: the √Fr fit's χ² (weighted) or residual sum (OLS) is the smaller."""
    fr, f = np.asarray(froude, float), np.asarray(force, float)
    root = linear_fit(np.sqrt(fr), f, sigma, dof)
    line = linear_fit(fr, f, sigma, dof)
    out = {"sqrt": root.to_dict(), "linear": line.to_dict(), "rule": f"joint c + a√Fr + b·Fr; {FIT_RULE}"}
    r_sqrt = np.sum((f - root.intercept - root.slope * np.sqrt(fr)) ** 2 / (1.0 if sigma is None else
                                                                          np.asarray(sigma, float) ** 2))
    r_line = np.sum((f - line.intercept - line.slope * fr) ** 2 / (1.0 if sigma is None else
                                                                 np.asarray(sigma, float) ** 2))
    out["sqrt_better"] = bool(r_sqrt < r_line)
    if len(np.unique(fr)) >= 3:
        joint = fit_model(np.column_stack([np.ones_like(fr), np.sqrt(fr), fr]), f, sigma, dof, ("c", "a", "b"))
        out["joint_sqrt"], out["joint_linear"] = joint.param("a").to_dict(), joint.param("b").to_dict()
        if bootstrap and joint.weighted:
            out["bootstrap"] = bootstrap_check(joint, {"joint_sqrt": [0.0, 1.0, 0.0]}, bootstrap, seed)
    return out


#: how close a fitted κ line must be to the paper's 1 + Fr/5 to be "well fitted" (see :func:`kappa_fit`)
KAPPA_TOLERANCE = {"intercept": (0.95, 1.05), "slope": (1.0 / 5.5, 1.0 / 4.5)}


def _band_test(est: float, ci: float, band: tuple[float, float]) -> bool | None:
    """True when est ± ci reaches the band and is no wider than it (ci ≤ band width: a wider interval would reach
    any value near the band), False when it misses the band, None otherwise (too wide to tell)."""
    if not math.isfinite(ci):
        return None
    if est - ci > band[1] or est + ci < band[0]:
        return False
    return True if ci <= band[1] - band[0] else None


def _line_agrees(fit: LineFit) -> bool | None:
    """:func:`_band_test` of a κ line's intercept and slope against :data:`KAPPA_TOLERANCE`: False when either
    misses, True when both agree, None otherwise."""
    tests = [_band_test(fit.intercept, fit.intercept_ci, KAPPA_TOLERANCE["intercept"]),
             _band_test(fit.slope, fit.slope_ci, KAPPA_TOLERANCE["slope"])]
    return False if False in tests else (True if all(tests) else None)


def kappa_fit(froude, kappa, sigma=None, dof=None, fr_max: float = 2.0, bootstrap: int = 0, seed: int = 0) -> dict:
    """κ = a + b Fr against the paper's κ = 1 + Fr/5 (Sec. III, Fig. 6; the values from
    validation/data/paper_figures.yaml), fitted over Fr ≤ ``fr_max`` (``low``) and over all points (``fit``,
    with its curvature term and lack-of-fit p).

    Tolerance for "well fitted": the paper prints the coefficients as round numbers and no uncertainty, so a
    fitted coefficient agrees when its 95 % interval reaches the band of values that would be printed so:
    intercept 1 ± 0.05 (one decimal), slope between 1/5.5 and 1/4.5 (written as 1/n, nearer n = 5 than
    4 or 6) — :data:`KAPPA_TOLERANCE`.  ``intercept_is_1`` / ``slope_is_0.2``: that test on the all-points fit.
    ``verdict`` (:func:`kappa_verdict`) combines the two ranges with the curvature."""
    from validation.paper import PAPER_CLAIMS

    paper = PAPER_CLAIMS["kappa"].values
    fr, k = np.asarray(froude, float), np.asarray(kappa, float)
    fit = linear_fit(fr, k, sigma, dof)
    rms = float(np.sqrt(np.mean((k - (paper["intercept"] + paper["slope"] * fr)) ** 2)))
    band = KAPPA_TOLERANCE
    out = {"fit": fit.to_dict(), "rms_from_paper": rms, "fr_max": fr_max,
           "intercept_is_1": _band_test(fit.intercept, fit.intercept_ci, band["intercept"]),
           "slope_is_0.2": _band_test(fit.slope, fit.slope_ci, band["slope"]), "all_agree": _line_agrees(fit),
           "rule": f"a coefficient agrees when its 95 % interval reaches its band and is no wider than it: intercept "
                   f"{band['intercept'][0]:g}–{band['intercept'][1]:g}, slope {band['slope'][0]:.3f}–"
                   f"{band['slope'][1]:.3f}; lines over Fr ≤ {fr_max:g} and all points, curvature term; {FIT_RULE}"}
    low = fr <= fr_max
    if len(np.unique(fr[low])) >= 2:
        lo = linear_fit(fr[low], k[low], None if sigma is None else np.asarray(sigma, float)[low],
                        None if dof is None else np.asarray(dof, float)[low])
        out["low"] = lo.to_dict()
        out["low_agrees"] = _line_agrees(lo)
        if bootstrap and sigma is not None:
            lm = fit_model(np.column_stack([np.ones(low.sum()), fr[low]]), k[low], np.asarray(sigma, float)[low],
                           None if dof is None else np.asarray(dof, float)[low], ("intercept", "slope"))
            out["bootstrap"] = bootstrap_check(lm, {"intercept": [1.0, 0.0], "slope": [0.0, 1.0]}, bootstrap, seed)
    out["verdict"] = kappa_verdict(out)
    return out


def _misses(fit: dict) -> str:
    """The coefficients of a κ line whose 95 % interval misses its :data:`KAPPA_TOLERANCE` band, in words."""
    out = []
    for name in ("intercept", "slope"):
        band = KAPPA_TOLERANCE[name]
        if _band_test(fit[name], fit[f"{name}_ci"], band) is False:
            out.append(f"{name} {fit[name]:.3g} ± {fit[f'{name}_ci']:.2g} outside {band[0]:.3g}–{band[1]:.3g}")
    return ", ".join(out)


def kappa_verdict(k: dict) -> str:
    """Verdict on κ = 1 + Fr/5 from :func:`kappa_fit`'s output (agreement by its tolerance; "a line" by the one
    lack-of-fit test of :attr:`LineFit.lack_of_fit`, its bend by the curvature term):

    - "reproduced": the all-points line agrees and is a line;
    - "partly: κ = a + b Fr up to Fr = fr_max, <convex | concave | not a line> above Fr = fr_max; all points:
      <coefficient outside its band>": the Fr ≤ fr_max line agrees, the whole range does not (each failing part
      named), or only the all-points line agrees and is bent;
    - "not reproduced": the Fr ≤ fr_max line misses a band (or, without one, the all-points line does);
    - "inconclusive": no interval is finite or narrow enough to tell."""
    fit = k["fit"]
    if not (math.isfinite(fit["slope_ci"]) and math.isfinite(fit["intercept_ci"])):
        return "inconclusive (2 points: no interval)"
    lf = LineFit(**{f: v for f, v in fit.items() if f in LineFit.__dataclass_fields__})
    fr_max = k["fr_max"]
    bend = (f"{lf.shape} above Fr = {fr_max:g}" if lf.shape != "straight" else
            f"not a line above Fr = {fr_max:g} (χ² p = {lf.p_lack_of_fit:.2g})" if lf.lack_of_fit else "")
    if k["all_agree"] and not lf.lack_of_fit:
        return "reproduced"
    low, low_ok = k.get("low"), k.get("low_agrees")
    if low_ok:
        miss = _misses(fit)
        text = f"partly: κ = {low['intercept']:.3g} + {low['slope']:.2g} Fr up to Fr = {fr_max:g}"
        text += f", {bend}" if bend else ""
        if miss:
            text += f"; all points: {miss}"
        elif not bend:
            text += "; all points: intervals wider than the tolerance"
        return text
    if k["all_agree"]:
        return f"partly: the all-points line agrees but is {bend or 'not a line'}"
    if low_ok is False:
        return f"not reproduced (Fr ≤ {fr_max:g}: {_misses(low)})"
    if k["all_agree"] is False:
        return (f"not reproduced ({_misses(fit)})" if low is None else
                f"not reproduced over all points ({_misses(fit)}; up to Fr = {fr_max:g}: intervals wider than the "
                "tolerance)")
    return "inconclusive (intervals wider than the tolerance)"


def power_fit(speed, power, sigma=None, dof=None) -> LineFit:
    """F √(gR)/n = α + β v (paper Eq. 7): intercept α [W], slope β [N], by :func:`linear_fit` (lack of fit and
    curvature beside R² when ``sigma`` is given)."""
    return linear_fit(speed, power, sigma, dof)


def point_errors(g: pd.DataFrame, quantity: str) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(σ_i, ν_i) of a derived per-run quantity, or (None, None) when the table lacks them.

    ``normalised_force``: the run's ``normalised_stderr`` and ``dof``.  ``power_per_contact`` = F√(gR)/n and
    ``kappa`` = n₀/n (measure.py): relative σ from the drag's stderr and the contact count's (``contacts_ci``/1.96,
    the table stores no contact dof; 1.96 is the smallest quantile, so the σ is not understated) combined in
    quadrature, (σ_P/P)² = (σ_F/F)² + (σ_n/n)²; κ's from n alone (Z is a bulk average over every grain, its
    error far smaller).  ν_i: the run's ``dof`` for each (both series are sampled over the same window)."""
    need = {"normalised_force": ["normalised_stderr"], "power_per_contact": ["stderr", "mean_force", "contacts_ci"],
            "kappa": ["contacts", "contacts_ci"]}[quantity]
    if any(c not in g for c in need):
        return None, None
    rel_n = (g["contacts_ci"] / 1.96 / g["contacts"]).to_numpy(float) if "contacts_ci" in g else None
    if quantity == "normalised_force":
        sigma = g["normalised_stderr"].to_numpy(float)
    elif quantity == "power_per_contact":
        rel = np.hypot(g["stderr"].to_numpy(float) / g["mean_force"].to_numpy(float), rel_n)
        sigma = np.abs(g["power_per_contact"].to_numpy(float)) * rel
    else:
        sigma = np.abs(g["kappa"].to_numpy(float)) * rel_n
    if not np.all(np.isfinite(sigma) & (sigma > 0)):
        return None, None
    dof = g["dof"].to_numpy(float) if "dof" in g else None
    if dof is not None and not np.all((dof > 0) | np.isnan(dof)):
        dof = None
    return sigma, dof


def unpaired_ratio(a: float, se_a: float, dof_a: float, b: float, se_b: float, dof_b: float) -> tuple[float, float]:
    """(a/b, 95 % half-width) of independent means: se = |a/b| √((se_a/a)² + (se_b/b)²) (delta method),
    Student t with the Welch–Satterthwaite ν = (u_a + u_b)² / (u_a²/ν_a + u_b²/ν_b), u = (se/mean)²."""
    if a == 0 or b == 0:
        return (a / b if b else math.nan), math.inf
    ratio = a / b
    ua, ub = (se_a / a) ** 2, (se_b / b) ** 2
    den = ua ** 2 / dof_a + ub ** 2 / dof_b
    nu = (ua + ub) ** 2 / den if den > 0 else 1.0
    return ratio, t_halfwidth(abs(ratio) * math.sqrt(ua + ub), nu)


def cross_engine(table: pd.DataFrame, reference: str = "reference", paired: list[dict] | None = None) -> pd.DataFrame:
    """One row per engine pair that ran the same (bed, R, v, θ); the reference engine is the denominator.

    Unpaired: ``ratio`` ± ``ratio_ci`` from the two independent means (:func:`unpaired_ratio`),
    ``overlap`` = :func:`intervals_overlap` of the two 95 % intervals.  Paired (when ``paired`` records
    from :func:`validation.drag.paired.paired_table` are given, matched on the two job keys):
    ``paired_ratio``, ``paired_ratio_ci``, ``paired_difference`` (± ci), ``trace_correlation``,
    ``rms_difference``, ``decorrelation_time``, ``decorrelated``, and ``interval_gain`` = ratio_ci /
    paired_ratio_ci.  ``converged`` is False when either mean is unconverged.
    """
    keys = list(PAIR_KEYS)
    by_keys = {(p["key"], p["reference_key"]): p for p in (paired or [])}
    rows = []
    for k, grp in table.groupby(keys):
        by = {r.engine: r for r in grp.itertuples()}
        for x, y in itertools.combinations(sorted(by), 2):
            num, den = pair_order(x, y, reference)
            r, ref = by[num], by[den]
            ratio, ratio_ci = unpaired_ratio(r.mean_force, r.stderr, r.dof, ref.mean_force, ref.stderr, ref.dof)
            row = {**dict(zip(keys, k)), "engine": num, "reference": den, "comparison": comparison_kind(r, ref),
                   "froude": ref.froude, "force": r.mean_force, "force_ci": r.mean_force_ci,
                   "reference_force": ref.mean_force, "reference_force_ci": ref.mean_force_ci,
                   "ratio": ratio, "ratio_ci": ratio_ci,
                   "overlap": intervals_overlap(r.mean_force, r.mean_force_ci, ref.mean_force, ref.mean_force_ci),
                   "converged": bool(r.converged and ref.converged),
                   "contacts": r.contacts, "reference_contacts": ref.contacts,
                   "wall_time": r.wall_time, "reference_wall_time": ref.wall_time}
            p = by_keys.get((getattr(r, "key", None), getattr(ref, "key", None)))
            if p is not None:
                row.update({f: p[f] for f in PAIRED_FIELDS})
                row["interval_gain"] = (ratio_ci / p["paired_ratio_ci"] if p["paired_ratio_ci"] > 0
                                        else math.inf)
                row["verdict"] = pair_verdict(p["paired_ratio"], p["paired_ratio_ci"],
                                              p.get("paired_ratio_dof", math.nan))
                row["paired_ratio_dof"] = p.get("paired_ratio_dof", math.nan)
                row["rule"] = PAIR_RULE
            rows.append(row)
    return pd.DataFrame(rows)


def comparison_kind(a, b) -> str:
    """What differs between two runs of one point: "same model, two codes", "same code, two models",
    "two codes, two models" (or "same code, same model"), from their ``code`` and ``realized_model``
    (the ContactModel each engine actually ran, from its Result metadata)."""
    code_a, code_b = getattr(a, "code", None), getattr(b, "code", None)
    model_a, model_b = getattr(a, "realized_model", None), getattr(b, "realized_model", None)
    if code_a is None or model_a is None or code_b is None or model_b is None:
        return "unknown"
    same_code, same_model = code_a == code_b, _same_model(model_a, model_b)
    if same_model:
        return "same code, same model" if same_code else "same model, two codes"
    return "same code, two models" if same_code else "two codes, two models"


def _same_model(a: str, b: str) -> bool:
    """Equal realized ContactModels (JSON text), floats compared to 1e-9 relative."""
    da, db = json.loads(a) if isinstance(a, str) else a, json.loads(b) if isinstance(b, str) else b
    if set(da) != set(db):
        return False
    for k in da:
        x, y = da[k], db[k]
        if isinstance(x, float) or isinstance(y, float):
            if not math.isclose(float(x), float(y), rel_tol=1e-9, abs_tol=1e-12):
                return False
        elif x != y:
            return False
    return True


#: the equivalence margin of a paired verdict: a drag difference the comparison is meant to detect
DETECTABLE_DIFFERENCE = 0.02
#: two one-sided tests, each at this level, i.e. the (1 − 2·TOST_LEVEL) = 90 % interval inside the margin
TOST_LEVEL = 0.05
#: the four paired verdicts, in words that say what was tested
PAIR_VERDICTS = ("equivalent within ±2 %", "different but within 2 %", "different beyond 2 %", "undecided")


def pair_verdict(ratio: float, ratio_ci: float, dof: float, margin: float = DETECTABLE_DIFFERENCE) -> str:
    """One of :data:`PAIR_VERDICTS` for a paired ratio r with 95 % half-width ``ratio_ci`` (Student t on ``dof``).

    With se = ratio_ci / t_{0.975}(dof) and the margin m (default ±2 %):

    - **equivalent within ±m**: two one-sided tests at level 5 % each (Schuirmann, J. Pharmacokin. Biopharm. 15,
      657 (1987)), i.e. the 90 % interval r ± t_{0.95}·se lies inside [1 − m, 1 + m], and the 95 % interval
      contains 1;
    - **different but within m**: the same equivalence, but the 95 % interval excludes 1 (a real difference
      smaller than the margin);
    - **different beyond m**: the whole 95 % interval lies outside [1 − m, 1 + m];
    - **undecided**: none of these (the interval is too wide, or straddles a margin).
    The words carry the margin (a margin other than 2 % is written in)."""
    pct = f"{100 * margin:g} %"
    words = (f"equivalent within ±{pct}", f"different but within {pct}", f"different beyond {pct}", "undecided")
    if not (math.isfinite(ratio) and math.isfinite(ratio_ci) and ratio_ci >= 0):
        return words[3]
    if ratio_ci == 0:                                # identical traces: the ratio is exact, whatever its dof
        ci90 = 0.0
    elif not dof > 0:                                # NaN dof compares False: undecided
        return words[3]
    else:
        nu = max(float(dof), 1.0)
        se = ratio_ci / float(stats.t.ppf(0.975, nu))
        ci90 = float(stats.t.ppf(1.0 - TOST_LEVEL, nu)) * se
    lo, hi = 1.0 - margin, 1.0 + margin
    if ratio - ci90 > lo and ratio + ci90 < hi:
        return words[0] if abs(ratio - 1.0) <= ratio_ci else words[1]
    if ratio - ratio_ci > hi or ratio + ratio_ci < lo:
        return words[2]
    return words[3]


#: the rule a paired verdict follows, as printed beside it
PAIR_RULE = (f"paired ratio: equivalent when two one-sided tests at {100 * TOST_LEVEL:g} % put the 90 % interval inside "
             f"[{1 - DETECTABLE_DIFFERENCE:g}, {1 + DETECTABLE_DIFFERENCE:g}]; different when the 95 % interval "
             "excludes 1; beyond 2 % when it lies outside the band")


#: the paired fields a cross-engine row carries (see validation/drag/paired.py)
PAIRED_FIELDS = ("paired_ratio", "paired_ratio_ci", "paired_difference", "paired_difference_ci",
                 "paired_difference_converged", "trace_correlation", "rms_difference", "decorrelation_time",
                 "decorrelated", "run_length", "samples")


def _safe(fn, *args):
    try:
        out = fn(*args)
        return out.to_dict() if isinstance(out, LineFit) else out
    except ValueError as exc:
        return {"error": str(exc)}


def unsettled(g: pd.DataFrame) -> dict:
    """Points of a group whose mean a verdict cannot rest on: ``unconverged`` (the window holds fewer
    than 30 autocorrelation times), ``drifting`` (the drag's slope against time is non-zero beyond its
    interval, validation/drag/measure.py) and ``not_at_rest`` (run on a bed that ended settling above its
    kinetic-energy threshold, which kept compacting under the intruder: validation/drag/bed.py
    ``bed_at_rest``; the column ``bed_at_rest`` False)."""
    unconv = int((~g["converged"].astype(bool)).sum()) if "converged" in g else 0
    drift = int(g["drifting"].astype(bool).sum()) if "drifting" in g else 0
    restless = int(g["bed_at_rest"].eq(False).sum()) if "bed_at_rest" in g else 0
    return {"unconverged": unconv, "drifting": drift, "not_at_rest": restless}


def origins(g: pd.DataFrame) -> dict:
    """The engine sources a fit rests on: ``fingerprints`` {source fingerprint: runs} of its rows (the
    fingerprint changes with the engine's code, e.g. a faster kernel; "" when the rows carry none)."""
    if "source_fingerprint" not in g:
        return {"fingerprints": {}}
    counts = g["source_fingerprint"].fillna("").astype(str).value_counts()
    return {"fingerprints": {fp: int(n) for fp, n in sorted(counts.items())}}


def bed_sizes(table: pd.DataFrame) -> pd.Series:
    """The bed size of each row: its ``bed_size`` label when the table has one (the report's, from the preset
    and box), else its ``preset``, else one bed for all.  Rows of different bed sizes are never fitted
    together: the paper warns that much smaller domains accumulate net motion (Sec. II), so a trend is a
    property of one bed size."""
    for column in ("bed_size", "preset"):
        if column in table:
            return table[column].fillna("unknown bed").astype(str)
    return pd.Series("one bed", index=table.index)


#: draws of every claim's parametric bootstrap in :func:`analyse` (seeded: the report is reproducible)
BOOTSTRAP_DRAWS = 2000


def line_bootstrap(x, y, sigma, dof, draws: int = BOOTSTRAP_DRAWS, seed: int = 0) -> dict:
    """:func:`bootstrap_check` of a weighted line's intercept and slope and of the curvature q of
    y = a + b x + q (x − x̄)² (as in :func:`linear_fit`); {} without σ."""
    if sigma is None or draws <= 0:
        return {}
    x = np.asarray(x, float)
    line = fit_model(np.column_stack([np.ones_like(x), x]), y, sigma, dof, ("intercept", "slope"))
    out = bootstrap_check(line, {"intercept": [1.0, 0.0], "slope": [0.0, 1.0]}, draws, seed)
    if len(np.unique(x)) >= 3:
        u = x - x.mean()
        quad = fit_model(np.column_stack([np.ones_like(x), u, u ** 2]), y, sigma, dof, ("a", "b", "q"))
        out.update(bootstrap_check(quad, {"curvature": [0.0, 0.0, 1.0]}, draws, seed))
    return out


def analyse(table: pd.DataFrame, fr_split: float = 1.0, paired: list[dict] | None = None,
            bootstrap: int = BOOTSTRAP_DRAWS) -> dict:
    """All fits per engine × bed size × θ (× R for the force curves), plus the cross-engine table (as records).

    Every fit is weighted by the points' own standard errors and dof where the table has them
    (:func:`point_errors`) and carries its parametric bootstrap check (``bootstrap`` draws, seeded; 0: none).
    Every fit entry carries :func:`unsettled` counts, from which the report calls a verdict resting on
    such a point ``inconclusive``, its ``bed_size`` (:func:`bed_sizes`) and the engine sources it rests on
    (:func:`origins`).  ``paired``: records from validation.drag.paired.paired_table, merged into the
    cross-engine rows.
    """
    out = {"groups": [], "power": [], "kappa": []}
    if table.empty:
        out["cross_engine"] = []
        return out
    table = table.assign(bed_size=bed_sizes(table))
    for (engine, bed, theta, radius), g in table.groupby(["engine", "bed_size", "friction_angle", "radius"]):
        g = g.sort_values("froude")
        fr, f = g["froude"].to_numpy(float), g["normalised_force"].to_numpy(float)
        entry = {"engine": engine, "bed_size": bed, "friction_angle": theta, "radius": radius, "points": len(g),
                 **unsettled(g), **origins(g)}
        # the points' own standard errors (not a 95 % half-width divided by 1.96: those are Student t)
        sigma, dof = point_errors(g, "normalised_force")
        above = fr >= fr_split

        def sub(mask, arr):
            return None if arr is None else arr[mask]

        entry["linear_above"] = (_safe(linear_fit, fr[above], f[above], sub(above, sigma), sub(above, dof))
                                 if above.sum() >= 2 and np.ptp(fr[above]) > 0 else None)
        # the claim on the points above the split rests on those points only
        entry["above_unsettled"] = unsettled(g[above])
        if entry["linear_above"] and "slope" in entry["linear_above"] and above.sum() >= 3:
            entry["linear_above"]["bootstrap"] = line_bootstrap(fr[above], f[above], sub(above, sigma),
                                                                sub(above, dof), bootstrap)
        entry["plateau"] = _safe(plateau_test, fr, f, fr_split, 0.5, sigma, dof, bootstrap)
        entry["sqrt"] = _safe(sqrt_fit, fr, f, sigma, dof, bootstrap) if len(np.unique(fr)) >= 2 else None
        out["groups"].append(entry)
    for (engine, bed, theta), g in table.groupby(["engine", "bed_size", "friction_angle"]):
        g = g.sort_values("froude")
        common = {"engine": engine, "bed_size": bed, "friction_angle": theta, "points": len(g), **unsettled(g),
                  **origins(g)}
        v, pw = g["speed"].to_numpy(float), g["power_per_contact"].to_numpy(float)
        ps, pd_ = point_errors(g, "power_per_contact")
        power = _safe(power_fit, v, pw, ps, pd_) if g["speed"].nunique() >= 2 else None
        if power and "slope" in power and len(np.unique(v)) >= 3:
            power["bootstrap"] = line_bootstrap(v, pw, ps, pd_, bootstrap)
        out["power"].append({**common, "fit": power})
        ks, kd = point_errors(g, "kappa")
        out["kappa"].append({**common,
                             "fit": _safe(kappa_fit, g["froude"].to_numpy(float), g["kappa"].to_numpy(float), ks, kd,
                                          2.0, bootstrap)
                             if g["froude"].nunique() >= 2 else None})
    out["cross_engine"] = cross_engine(table, paired=paired).to_dict("records")
    return out
