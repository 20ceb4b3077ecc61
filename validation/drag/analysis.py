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


def linear_fit(x, y) -> LineFit:
    """OLS line through (x, y); needs ≥ 2 distinct x.  CIs are t(0.975, n − 2)·SE (infinite for n = 2)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 2 or np.ptp(x) == 0:
        raise ValueError(f"points = {len(x)}: a line needs at least 2 distinct x values")
    res = stats.linregress(x, y)
    n = len(x)
    if n > 2:
        t = float(stats.t.ppf(0.975, n - 2))
        s_ci, i_ci = t * res.stderr, t * res.intercept_stderr
    else:
        s_ci = i_ci = math.inf
    return LineFit(float(res.slope), float(s_ci), float(res.intercept), float(i_ci), float(res.rvalue ** 2), n)


def plateau_test(froude, force, fr_split: float = 1.0, flatness: float = 0.5) -> dict:
    """Is F̄(Fr) flat below ``fr_split``?

    Fits lines below and above the split.  With a line above, ``plateau`` is True when the slope below is
    demonstrably flatter: |b_below| + ci_below < flatness · |b_above| (ci the 95 % half-width); False
    otherwise.  Without points above, True when the slope below is consistent with 0.  With exactly 2
    points below the interval is infinite and ``plateau`` is None (inconclusive).
    """
    fr, f = np.asarray(froude, float), np.asarray(force, float)
    below, above = fr < fr_split, fr >= fr_split
    out = {"points_below": int(below.sum()), "points_above": int(above.sum()), "flatness": flatness}
    if below.sum() < 2 or np.ptp(fr[below]) == 0:
        out.update(plateau=None, reason="fewer than 2 points below the split")
        return out
    lo = linear_fit(fr[below], f[below])
    out["below"] = lo.to_dict()
    if not math.isfinite(lo.slope_ci):
        out.update(plateau=None, reason="2 points below the split: no interval on the slope")
        return out
    hi = linear_fit(fr[above], f[above]) if above.sum() >= 2 and np.ptp(fr[above]) > 0 else None
    if hi is not None:
        out["above"] = hi.to_dict()
        out["slope_ratio"] = lo.slope / hi.slope if hi.slope != 0 else math.nan
        out["plateau"] = bool(abs(lo.slope) + lo.slope_ci < flatness * abs(hi.slope))
    else:
        out["plateau"] = bool(lo.contains_slope(0.0))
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
        entry["plateau"] = plateau_test(fr, f, fr_split)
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
