"""Fits and cross-engine comparisons on a sweep's tidy table (one row per finished job).

Every fit returns its parameters with 95 % confidence intervals (Student t on the residual degrees of
freedom), so the report can say whether a paper claim holds within this sweep's uncertainty.  Fits are per
engine and bed size (:func:`bed_sizes`): points of two bed sizes are never pooled in one fit.

- :func:`linear_fit` — F̄ = a + b Fr above Fr = 1 (paper: R² > 0.99 for frictional beds);
- :func:`plateau_test` — below Fr = 1 the slope is demonstrably flatter than above (frictional beds);
- :func:`sqrt_fit` — F̄ = c + a √Fr (frictionless beds), compared with a straight line in Fr;
- :func:`kappa_fit` — κ = a + b Fr against the paper's κ = 1 + Fr/5;
- :func:`power_fit` — F √(gR)/n = α + β v per friction angle (Eq. 7);
- :func:`cross_engine` — per bed and parameters, each engine's mean drag with its interval, the ratio to
  a reference engine and whether the intervals overlap.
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

__all__ = ["LineFit", "linear_fit", "birge_scale", "intervals_overlap", "plateau_test", "sqrt_fit", "kappa_fit",
           "power_fit", "unpaired_ratio", "cross_engine", "analyse", "PAIRED_FIELDS", "pair_verdict",
           "DETECTABLE_DIFFERENCE", "comparison_kind", "bed_sizes", "origins"]


@dataclass(frozen=True)
class LineFit:
    """y = intercept + slope·x by ordinary least squares, with 95 % half-widths and R²."""
    slope: float
    slope_ci: float
    intercept: float
    intercept_ci: float
    r2: float
    n: int
    chi2_red: float = math.nan    #: reduced χ² of a weighted fit (NaN for ordinary least squares)

    def to_dict(self) -> dict:
        return asdict(self)

    def contains_slope(self, value: float) -> bool:
        return abs(self.slope - value) <= self.slope_ci

    def contains_intercept(self, value: float) -> bool:
        return abs(self.intercept - value) <= self.intercept_ci


def linear_fit(x, y, sigma=None) -> LineFit:
    """Least-squares line through (x, y); needs ≥ 2 distinct x.

    Without ``sigma``: ordinary least squares, CIs t(0.975, n − 2)·SE (infinite for n = 2).  With
    ``sigma`` (the points' standard errors): weighted least squares, parameter covariance from those
    errors scaled by max(1, χ²_red), χ²_red = Σ((y − ŷ)/σ)²/(n − 2) — the errors are not trusted to be
    exact when the points scatter more than they say (Press et al., Numerical Recipes, §15.1; the
    Birge ratio).  CIs are t(0.975, n − 2)·SE when the scatter decided the scale, z(0.975)·SE when the
    points' own errors did (also for n = 2, where χ² = 0).  R² is always the unweighted coefficient of
    determination of the fitted line.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 2 or np.ptp(x) == 0:
        raise ValueError(f"points = {len(x)}: a line needs at least 2 distinct x values")
    n = len(x)
    if sigma is not None:
        from scipy.optimize import curve_fit

        sigma = np.asarray(sigma, float)
        if np.any(~np.isfinite(sigma)) or np.any(sigma <= 0):
            raise ValueError("sigma: every point needs a finite standard error > 0")
        (b, a), cov = curve_fit(lambda t, slope, icpt: icpt + slope * t, x, y, p0=(0.0, float(np.mean(y))),
                                sigma=sigma, absolute_sigma=True)
        resid = y - (a + b * x)
        ss_tot = float(np.sum((y - y.mean()) ** 2))
        r2 = 1.0 - float(np.sum(resid ** 2)) / ss_tot if ss_tot > 0 else 1.0
        chi2_red = float(np.sum((resid / sigma) ** 2)) / (n - 2) if n > 2 else 0.0
        scale = birge_scale(chi2_red)
        q = float(stats.t.ppf(0.975, n - 2)) if scale > 1 else float(stats.norm.ppf(0.975))
        return LineFit(float(b), q * scale * math.sqrt(cov[0, 0]), float(a), q * scale * math.sqrt(cov[1, 1]),
                       r2, n, chi2_red)
    res = stats.linregress(x, y)
    if n > 2:
        t = float(stats.t.ppf(0.975, n - 2))
        s_ci, i_ci = t * res.stderr, t * res.intercept_stderr
    else:
        s_ci = i_ci = math.inf
    return LineFit(float(res.slope), float(s_ci), float(res.intercept), float(i_ci), float(res.rvalue ** 2), n)


def birge_scale(chi2_red: float) -> float:
    """Factor on a weighted fit's parameter errors: max(1, √χ²_red) (NaN χ² → 1)."""
    return max(1.0, math.sqrt(chi2_red)) if math.isfinite(chi2_red) and chi2_red > 0 else 1.0


def intervals_overlap(a: float, a_ci: float, b: float, b_ci: float) -> bool:
    """Do the intervals a ± a_ci and b ± b_ci overlap, |a − b| ≤ a_ci + b_ci?"""
    return bool(abs(a - b) <= a_ci + b_ci)


def plateau_test(froude, force, fr_split: float = 1.0, flatness: float = 0.5, sigma=None) -> dict:
    """Is F̄(Fr) flat below ``fr_split``?

    Fits lines below and above the split (weighted by ``sigma``, the points' standard errors, when given).
    With a line above, ``plateau`` is True when the slope below is demonstrably flatter,
    |b_below| + ci_below < flatness · |b_above|; False when it is demonstrably not,
    |b_below| − ci_below > flatness · |b_above|; otherwise None (inconclusive).  Without points above,
    True/None from whether the slope below is consistent with 0.  Needs ≥ 2 points below.
    """
    fr, f = np.asarray(froude, float), np.asarray(force, float)
    sg = None if sigma is None else np.asarray(sigma, float)
    below, above = fr < fr_split, fr >= fr_split
    out = {"points_below": int(below.sum()), "points_above": int(above.sum()), "flatness": flatness,
           "weighted": sg is not None}
    if below.sum() < 2 or np.ptp(fr[below]) == 0:
        out.update(plateau=None, reason="fewer than 2 points below the split")
        return out
    lo = linear_fit(fr[below], f[below], None if sg is None else sg[below])
    out["below"] = lo.to_dict()
    if not math.isfinite(lo.slope_ci):
        out.update(plateau=None, reason="2 points below the split: no interval on the slope")
        return out
    hi = (linear_fit(fr[above], f[above], None if sg is None else sg[above])
          if above.sum() >= 2 and np.ptp(fr[above]) > 0 else None)
    if hi is not None:
        out["above"] = hi.to_dict()
        out["slope_ratio"] = lo.slope / hi.slope if hi.slope != 0 else math.nan
        limit = flatness * abs(hi.slope)
        if abs(lo.slope) + lo.slope_ci < limit:
            out["plateau"] = True
        elif abs(lo.slope) - lo.slope_ci > limit:
            out["plateau"] = False
        else:
            out.update(plateau=None, reason="the interval on the slope below straddles the flatness limit")
    else:
        out["plateau"] = True if lo.contains_slope(0.0) else False
    return out


def sqrt_fit(froude, force) -> dict:
    """F̄ = c + a √Fr (paper Fig. 5) and, for comparison, F̄ = c' + b Fr over the same points."""
    fr, f = np.asarray(froude, float), np.asarray(force, float)
    root = linear_fit(np.sqrt(fr), f)
    line = linear_fit(fr, f)
    return {"sqrt": root.to_dict(), "linear": line.to_dict(), "sqrt_better": root.r2 > line.r2}


def kappa_fit(froude, kappa) -> dict:
    """κ = a + b Fr against the paper's κ = 1 + Fr/5 (Sec. III, Fig. 6; the intercept and slope as printed, from
    validation/data/paper_figures.yaml): fitted line, and the RMS deviation from the paper's line."""
    from validation.paper import PAPER_CLAIMS

    paper = PAPER_CLAIMS["kappa"].values
    fr, k = np.asarray(froude, float), np.asarray(kappa, float)
    fit = linear_fit(fr, k)
    rms = float(np.sqrt(np.mean((k - (paper["intercept"] + paper["slope"] * fr)) ** 2)))
    return {"fit": fit.to_dict(), "rms_from_paper": rms, "intercept_is_1": fit.contains_intercept(paper["intercept"]),
            "slope_is_0.2": fit.contains_slope(paper["slope"])}


def power_fit(speed, power) -> LineFit:
    """F √(gR)/n = α + β v: intercept α [W], slope β [N]."""
    return linear_fit(speed, power)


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
                row["verdict"] = pair_verdict(p["paired_ratio"], p["paired_ratio_ci"])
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


#: a paired verdict decides only when its 95 % half-width is below this fraction of the ratio
DETECTABLE_DIFFERENCE = 0.02


def pair_verdict(paired_ratio: float, paired_ratio_ci: float, resolution: float = DETECTABLE_DIFFERENCE) -> str:
    """"same" when the paired ratio's interval contains 1 and is narrower than ± resolution; "different"
    when it excludes 1; otherwise "undecided" (the interval is too wide to detect a ``resolution`` difference)."""
    if not (math.isfinite(paired_ratio) and math.isfinite(paired_ratio_ci)):
        return "undecided"
    if abs(paired_ratio - 1.0) > paired_ratio_ci:
        return "different"
    return "same" if paired_ratio_ci < resolution * abs(paired_ratio) else "undecided"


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
    than 30 autocorrelation times) and ``drifting`` (the window's halves differ beyond their error)."""
    unconv = int((~g["converged"].astype(bool)).sum()) if "converged" in g else 0
    drift = int(g["drifting"].astype(bool).sum()) if "drifting" in g else 0
    return {"unconverged": unconv, "drifting": drift}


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


def analyse(table: pd.DataFrame, fr_split: float = 1.0, paired: list[dict] | None = None) -> dict:
    """All fits per engine × bed size × θ (× R for the force curves), plus the cross-engine table (as records).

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
        fr, f = g["froude"].to_numpy(), g["normalised_force"].to_numpy()
        entry = {"engine": engine, "bed_size": bed, "friction_angle": theta, "radius": radius, "points": len(g),
                 **unsettled(g), **origins(g)}
        above = fr >= fr_split
        entry["linear_above"] = _safe(linear_fit, fr[above], f[above]) if above.sum() >= 2 else None
        # the points' own standard errors (not a 95 % half-width divided by 1.96: those are Student t)
        sigma = g["normalised_stderr"].to_numpy() if "normalised_stderr" in g else None
        if sigma is not None and not np.all(np.isfinite(sigma) & (sigma > 0)):
            sigma = None
        entry["plateau"] = plateau_test(fr, f, fr_split, sigma=sigma)
        entry["sqrt"] = _safe(sqrt_fit, fr, f) if len(g) >= 2 else None
        out["groups"].append(entry)
    for (engine, bed, theta), g in table.groupby(["engine", "bed_size", "friction_angle"]):
        common = {"engine": engine, "bed_size": bed, "friction_angle": theta, "points": len(g), **unsettled(g),
                  **origins(g)}
        out["power"].append({**common,
                             "fit": _safe(power_fit, g["speed"].to_numpy(), g["power_per_contact"].to_numpy())
                             if g["speed"].nunique() >= 2 else None})
        out["kappa"].append({**common,
                             "fit": _safe(kappa_fit, g["froude"].to_numpy(), g["kappa"].to_numpy())
                             if g["froude"].nunique() >= 2 else None})
    out["cross_engine"] = cross_engine(table, paired=paired).to_dict("records")
    return out
