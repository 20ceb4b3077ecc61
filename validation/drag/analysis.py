"""Fits and cross-engine comparisons on a sweep's tidy table (one row per finished job).

Every fit returns its parameters with 95 % confidence intervals (Student t on the residual degrees of
freedom), so the report can say whether a paper claim holds within this sweep's uncertainty:

- :func:`linear_fit` — F̄ = a + b Fr above Fr = 1 (paper: R² > 0.99 for frictional beds);
- :func:`plateau_test` — below Fr = 1 the slope is demonstrably flatter than above (frictional beds);
- :func:`sqrt_fit` — F̄ = c + a √Fr (frictionless beds), compared with a straight line in Fr;
- :func:`kappa_fit` — κ = a + b Fr against the paper's κ = 1 + Fr/5;
- :func:`power_fit` — F √(gR)/n = α + β v per friction angle (Eq. 7);
- :func:`cross_engine` — per bed and parameters, each engine's mean drag with its interval, the ratio to
  a reference engine and whether the intervals overlap.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from scipy import stats

__all__ = ["LineFit", "linear_fit", "plateau_test", "sqrt_fit", "kappa_fit", "power_fit", "cross_engine",
           "analyse"]


@dataclass(frozen=True)
class LineFit:
    """y = intercept + slope·x by ordinary least squares, with 95 % half-widths and R²."""
    slope: float
    slope_ci: float
    intercept: float
    intercept_ci: float
    r2: float
    n: int

    def to_dict(self) -> dict:
        return asdict(self)

    def contains_slope(self, value: float) -> bool:
        return abs(self.slope - value) <= self.slope_ci

    def contains_intercept(self, value: float) -> bool:
        return abs(self.intercept - value) <= self.intercept_ci


def linear_fit(x, y, sigma=None) -> LineFit:
    """Least-squares line through (x, y); needs ≥ 2 distinct x.

    Without ``sigma``: ordinary least squares, CIs t(0.975, n − 2)·SE (infinite for n = 2).  With
    ``sigma`` (the points' standard errors): weighted least squares with those errors taken as known
    (scipy ``curve_fit(absolute_sigma=True)``), CIs 1.96·SE, finite even for 2 points.  R² is always the
    unweighted coefficient of determination of the fitted line.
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
        z = float(stats.norm.ppf(0.975))
        return LineFit(float(b), z * math.sqrt(cov[0, 0]), float(a), z * math.sqrt(cov[1, 1]), r2, n)
    res = stats.linregress(x, y)
    if n > 2:
        t = float(stats.t.ppf(0.975, n - 2))
        s_ci, i_ci = t * res.stderr, t * res.intercept_stderr
    else:
        s_ci = i_ci = math.inf
    return LineFit(float(res.slope), float(s_ci), float(res.intercept), float(i_ci), float(res.rvalue ** 2), n)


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
    """κ = a + b Fr against the paper's 1 + Fr/5: fitted line, and the RMS deviation from 1 + Fr/5."""
    fr, k = np.asarray(froude, float), np.asarray(kappa, float)
    fit = linear_fit(fr, k)
    rms = float(np.sqrt(np.mean((k - (1 + fr / 5)) ** 2)))
    return {"fit": fit.to_dict(), "rms_from_paper": rms, "intercept_is_1": fit.contains_intercept(1.0),
            "slope_is_0.2": fit.contains_slope(0.2)}


def power_fit(speed, power) -> LineFit:
    """F √(gR)/n = α + β v: intercept α [W], slope β [N]."""
    return linear_fit(speed, power)


def cross_engine(table: pd.DataFrame, reference: str = "reference") -> pd.DataFrame:
    """One row per (bed, R, v, θ, engine ≠ reference) present for both engines.

    ratio = F_engine / F_reference with 95 % half-width ratio·√((ci_e/F_e)² + (ci_r/F_r)²);
    ``overlap``: |F_e − F_r| ≤ ci_e + ci_r.
    """
    keys = ["bed_key", "radius", "speed", "friction_angle"]
    rows = []
    for k, grp in table.groupby(keys):
        by = {r.engine: r for r in grp.itertuples()}
        if reference not in by:
            continue
        ref = by[reference]
        for name, r in by.items():
            if name == reference:
                continue
            ratio = r.mean_force / ref.mean_force if ref.mean_force else math.nan
            rel = math.hypot(r.mean_force_ci / r.mean_force if r.mean_force else math.inf,
                             ref.mean_force_ci / ref.mean_force if ref.mean_force else math.inf)
            rows.append({**dict(zip(keys, k)), "engine": name, "reference": reference,
                         "froude": ref.froude, "force": r.mean_force, "force_ci": r.mean_force_ci,
                         "reference_force": ref.mean_force, "reference_force_ci": ref.mean_force_ci,
                         "ratio": ratio, "ratio_ci": abs(ratio) * rel,
                         "overlap": bool(abs(r.mean_force - ref.mean_force) <= r.mean_force_ci + ref.mean_force_ci),
                         "contacts": r.contacts, "reference_contacts": ref.contacts,
                         "wall_time": r.wall_time, "reference_wall_time": ref.wall_time})
    return pd.DataFrame(rows)


def _safe(fn, *args):
    try:
        out = fn(*args)
        return out.to_dict() if isinstance(out, LineFit) else out
    except ValueError as exc:
        return {"error": str(exc)}


def analyse(table: pd.DataFrame, fr_split: float = 1.0) -> dict:
    """All fits per engine × θ (× R for the force curves), plus the cross-engine table (as records)."""
    out = {"groups": [], "power": [], "kappa": []}
    if table.empty:
        out["cross_engine"] = []
        return out
    for (engine, theta, radius), g in table.groupby(["engine", "friction_angle", "radius"]):
        g = g.sort_values("froude")
        fr, f = g["froude"].to_numpy(), g["normalised_force"].to_numpy()
        entry = {"engine": engine, "friction_angle": theta, "radius": radius, "points": len(g)}
        above = fr >= fr_split
        entry["linear_above"] = _safe(linear_fit, fr[above], f[above]) if above.sum() >= 2 else None
        sigma = g["normalised_force_ci"].to_numpy() / 1.96 if "normalised_force_ci" in g else None
        if sigma is not None and not np.all(np.isfinite(sigma) & (sigma > 0)):
            sigma = None
        entry["plateau"] = plateau_test(fr, f, fr_split, sigma=sigma)
        entry["sqrt"] = _safe(sqrt_fit, fr, f) if len(g) >= 2 else None
        out["groups"].append(entry)
    for (engine, theta), g in table.groupby(["engine", "friction_angle"]):
        out["power"].append({"engine": engine, "friction_angle": theta, "points": len(g),
                             "fit": _safe(power_fit, g["speed"].to_numpy(), g["power_per_contact"].to_numpy())
                             if g["speed"].nunique() >= 2 else None})
        out["kappa"].append({"engine": engine, "friction_angle": theta, "points": len(g),
                             "fit": _safe(kappa_fit, g["froude"].to_numpy(), g["kappa"].to_numpy())
                             if g["froude"].nunique() >= 2 else None})
    out["cross_engine"] = cross_engine(table).to_dict("records")
    return out
