"""The paper's claims, one function per claim, each judged on one bed size's runs.

:data:`CLAIMS` lists one function per claim of validation/data/paper_figures.yaml (named by its key, in the
report's order); :func:`claims` runs them on one bed size's table and analysis (validation/drag/analysis.py
``analyse``), then the :func:`method_checks`.  Each returns a :class:`Claim`: the verdict, the numbers with
their 95 % intervals, the paper's statement, the fits' engine fingerprints and the rule that decided it.  A
decided verdict resting on an unconverged or drifting mean, or a bed not at rest, becomes inconclusive
(:func:`gate`); one whose bootstrap disagrees with its analytic interval says so (:func:`_flagged`).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import pandas as pd

from ..analysis import FIT_RULE, LACK_OF_FIT_RULE, LineFit, bed_sizes, coverage_tolerance, origins
from .text import fmt

__all__ = ["Claim", "CLAIMS", "claims", "bed_claims", "bed_order", "method_checks", "gate", "rests_on",
           "short_verdict", "PLATEAU_WORDS"]


def gate(verdict: str, entries) -> str:
    """A decided verdict becomes ``inconclusive`` when any fit it rests on holds an unconverged or drifting
    mean, or one run on a bed not at rest (counts from analysis.unsettled); "not tested" and already-inconclusive verdicts pass through."""
    unconv = sum(int(e.get("unconverged", 0)) for e in entries)
    drift = sum(int(e.get("drifting", 0)) for e in entries)
    restless = sum(int(e.get("not_at_rest", 0)) for e in entries)
    if not (unconv or drift or restless) or verdict.startswith(("not tested", "inconclusive")):
        return verdict
    def means(n):
        return "mean" if n == 1 else "means"

    parts = [f"{unconv} unconverged {means(unconv)}" if unconv else "",
             f"{drift} drifting {means(drift)}" if drift else "",
             f"{restless} {means(restless)} on beds not at rest" if restless else ""]
    return f"inconclusive (would be '{verdict}'; rests on {' and '.join(p for p in parts if p)})"


class Claim(NamedTuple):
    """One paper claim's verdict on one bed size: the claim, the verdict, the measured numbers with their
    intervals, what the paper states (validation/data/paper_figures.yaml) and the engine sources it rests on."""
    claim: str
    verdict: str
    numbers: str
    paper: str
    rests_on: str
    rule: str = ""     #: the statistic's rule: what decided the verdict, and the interval it used


def rests_on(entries) -> str:
    """The engine source fingerprints of the fits a verdict rests on, with their runs ("" when none)."""
    counts: dict[str, int] = {}
    for e in entries:
        for fp, n in (e.get("fingerprints") or {}).items():
            counts[fp or "unknown"] = counts.get(fp or "unknown", 0) + int(n)
    return ", ".join(f"{fp[:8]} ({n} run{'s' if n != 1 else ''})" for fp, n in sorted(counts.items()))


def _one_bed(df: pd.DataFrame, analysis: dict, bed: str | None) -> tuple[pd.DataFrame, dict]:
    """The table rows and analysis entries of one bed size (all of them when the table holds one)."""
    beds = sorted(set(bed_sizes(df))) if not df.empty else []
    if bed is None:
        if len(beds) > 1:
            raise ValueError(f"bed = None: the table holds {len(beds)} bed sizes ({', '.join(beds)}); a verdict is "
                             "per bed size: name one, or use bed_claims")
        return df, analysis
    sub = df[bed_sizes(df) == bed] if not df.empty else df
    return sub, {k: [e for e in analysis.get(k, []) if e.get("bed_size", bed) == bed] for k in ("groups", "power", "kappa")}


def _who(g) -> str:
    """Which fit a number belongs to: engine, θ and (for force curves) R."""
    return f"{g['engine']} θ={g['friction_angle']:g}°" + (f" R={g['radius']:g}" if "radius" in g else "")


def _line(d: dict) -> dict:
    """The LineFit fields of a fit record (a record may carry its bootstrap beside them)."""
    return {k: v for k, v in d.items() if k in LineFit.__dataclass_fields__}


def _ci_above(c: dict) -> bool:
    return c.get("ci") is not None and math.isfinite(c["ci"]) and c["estimate"] - c["ci"] > 0


def _lof(fit: dict) -> str:
    """The lack-of-fit numbers of a line: weighted χ²_red with its p and the curvature term with its interval."""
    parts = []
    if math.isfinite(fit.get("p_lack_of_fit", math.nan)):
        parts.append(f"lack of fit χ²_red = {fit['chi2_red']:.3g} (p = {fit['p_lack_of_fit']:.2g})")
    if math.isfinite(fit.get("curvature_ci", math.nan)):
        parts.append(f"curvature {fmt(fit['curvature'], fit['curvature_ci'])}")
    return ", ".join(parts) or "no lack-of-fit test (unweighted or too few points)"


def _bent(fit: dict) -> str:
    """Why a line was rejected: its χ² p-value (the lack-of-fit test) and how it bends (the curvature term)."""
    lf = LineFit(**_line(fit))
    test = f"χ² p = {lf.p_lack_of_fit:.2g}" if math.isfinite(lf.p_lack_of_fit) else "curvature term"
    return f"{test}, {lf.shape if lf.shape != 'straight' else 'no bend beyond the curvature interval'}"


def _hinge(p: dict) -> str:
    """A hinge fit's statistic, slopes and lack of fit, for a claim's numbers."""
    d, b1, b2 = p["statistic"], p["below"], p["above"]
    ci = d["ci"] if d["ci"] is not None else math.inf
    dof = f", ν = {d['dof']:.3g}" if d.get("dof") is not None and math.isfinite(d["dof"]) else ""
    lof = (f", hinge χ²_red = {p['chi2_red']:.3g} (p = {p['p_lack_of_fit']:.2g})"
           if p.get("p_lack_of_fit") is not None and math.isfinite(p["p_lack_of_fit"]) else "")
    return (f"b_below − {p['flatness']:g}·b_above = {fmt(d['estimate'], ci)}{dof} (b_below = "
            f"{fmt(b1['estimate'], b1['ci'] if b1['ci'] is not None else math.inf)}, b_above = "
            f"{fmt(b2['estimate'], b2['ci'] if b2['ci'] is not None else math.inf)}; "
            f"{p['points']} points{lof}; plateau: {PLATEAU_WORDS[p.get('plateau')]})")


#: the hinge test's decision (analysis.plateau_test: True, False, None) in words
PLATEAU_WORDS = {True: "yes", False: "no", None: "undecided"}


def _plateau_flip(p: dict):
    """A function of a half-width h: the plateau decision with d ± h in place of d's analytic interval."""
    d, lo = p["statistic"], p["lower_statistic"]

    def decide(h: float):
        if d["estimate"] + h < 0 and lo["estimate"] - (lo["ci"] or 0.0) > 0:
            return True
        if d["estimate"] - h > 0 or lo["estimate"] + (lo["ci"] or 0.0) < 0:
            return False
        return None
    return lambda h: decide(h) != decide(d["ci"] if d["ci"] is not None else math.inf)


def _boot(b: dict | None, name: str, flips=None) -> tuple[str, bool]:
    """(" ; bootstrap …" text, disagrees) for the parametric bootstrap of statistic ``name`` (analysis.bootstrap_check):
    they disagree when the rule's coverage on the draws is off 0.95 by more than analysis.coverage_tolerance or, with
    ``flips`` (a function of a half-width), when the verdict under the bootstrap half-width differs."""
    if not b or name not in b:
        return "", False
    s = b[name]
    flip = bool(flips(s["bootstrap"])) if flips is not None else False
    bad = (not s["agree"]) or flip
    tol = coverage_tolerance(s["draws"])
    what = ("verdict flips under the bootstrap half-width" if flip else
            f"the rule's coverage is off 0.95 ± {tol:.2g}") if bad else "agree"
    return (f"; bootstrap ({s['draws']} draws, σ redrawn from its χ²): ± {s['bootstrap']:.3g} vs analytic ± "
            f"{s['analytic']:.3g}, coverage of the rule {s['coverage']:.3f} — {what}"), bad


def _flagged(verdict: str, notes) -> str:
    """The verdict, with a note when a fit's bootstrap disagrees with its analytic interval."""
    n = sum(1 for _, bad in notes if bad)
    return verdict + (f" (bootstrap disagrees on {n} fit{'s' if n > 1 else ''}: see numbers)" if n else "")


def short_verdict(verdict: str) -> str:
    """A verdict's first words for the per-bed matrix (the block below gives it in full)."""
    for head in ("not reproduced", "reproduced", "partly", "inconclusive", "not tested", "yes", "no",
                 "equivalent within", "different but within", "different beyond", "undecided"):
        if verdict.startswith(head):
            return head
    return verdict


def _claim(key: str, text: str, verdict: str, nums: str, entries=(), rule: str = "") -> Claim:
    """A :class:`Claim` with the paper's statement of claim ``key`` (validation/data/paper_figures.yaml; ""
    for a method check, which the paper does not state) and the fingerprints of the fits it rests on."""
    from validation.paper import PAPER_CLAIMS

    paper = PAPER_CLAIMS[key].summary() if key in PAPER_CLAIMS else ""
    return Claim(text, verdict, nums, paper, rests_on(entries), rule)


def linear_above(df: pd.DataFrame, analysis: dict) -> Claim:
    """Frictional beds: F̄ linear in Fr above Fr = 1 with R² > 0.99 (Sec. III, Fig. 4), with a lack-of-fit test
    beside R²: reproduced when every fit of at least 3 points passes both."""
    from validation.paper import PAPER_CLAIMS

    lin = PAPER_CLAIMS["linear_above"].values
    fr_groups = [g for g in analysis["groups"] if g["friction_angle"] > 0]
    text = f"Frictional beds: F̄ linear in Fr above Fr = {lin['fr_split']:g} with R² > {lin['r2_min']:g}"
    lines = [g for g in fr_groups if g.get("linear_above") and "r2" in g["linear_above"]]
    rule = f"R² > {lin['r2_min']:g} (paper) and {LACK_OF_FIT_RULE}; {FIT_RULE}"
    if not lines:
        return _claim("linear_above", text, "not tested", f"fewer than 2 frictional points with Fr ≥ {lin['fr_split']:g}")
    decisive = [g for g in lines if g["linear_above"]["n"] >= 3]
    by_r2 = [g for g in decisive if g["linear_above"]["r2"] > lin["r2_min"]]
    ok = [g for g in by_r2 if not LineFit(**_line(g["linear_above"])).lack_of_fit]
    nums = "; ".join(f"{_who(g)}: slope {fmt(g['linear_above']['slope'], g['linear_above']['slope_ci'])}, "
                     f"intercept {fmt(g['linear_above']['intercept'], g['linear_above']['intercept_ci'])}, "
                     f"R² = {g['linear_above']['r2']:.4f} (n = {g['linear_above']['n']}), "
                     + _lof(g["linear_above"]) + _boot(g["linear_above"].get("bootstrap"), "curvature")[0]
                     for g in lines)
    if not decisive:
        verdict = f"not tested (fewer than 3 points above Fr = {lin['fr_split']:g})"
    elif len(ok) == len(decisive):
        verdict = "reproduced"
    elif len(by_r2) == len(decisive):
        verdict = "partly (R² > 0.99, but a lack-of-fit test rejects the straight line)"
    else:
        verdict = "partly" if ok else "not reproduced"
    return _claim("linear_above", text, gate(verdict, [{**g, **g.get("above_unsettled", {})} for g in lines]), nums,
                  lines, rule)


def plateau(df: pd.DataFrame, analysis: dict) -> Claim:
    """Frictional beds: a plateau below Fr = 1, by one hinge fit over all points (analysis.plateau_test)."""
    text = "Frictional beds: plateau below Fr = 1 (slope there < half the slope above)"
    pl = [g for g in analysis["groups"] if g["friction_angle"] > 0 and "statistic" in (g.get("plateau") or {})]
    if not pl:
        return _claim("plateau", text, "not tested", "fewer than 2 points below Fr = 1 or none above")
    decided = [g for g in pl if g["plateau"].get("plateau") is not None]
    ok = [g for g in decided if g["plateau"]["plateau"]]
    notes = [_boot(g["plateau"].get("bootstrap"), "statistic", _plateau_flip(g["plateau"])) for g in pl]
    nums = "; ".join(f"{_who(g)}: {_hinge(g['plateau'])}{note}" for g, (note, _) in zip(pl, notes))
    verdict = ("inconclusive (the interval of b_below − ½ b_above straddles 0)" if not decided
               else "reproduced" if len(ok) == len(decided) else ("partly" if ok else "not reproduced"))
    return _claim("plateau", text, _flagged(gate(verdict, pl), notes), nums, pl, pl[0]["plateau"]["rule"])


def _sqrt_groups(analysis: dict) -> list[dict]:
    """The frictionless fits that carry a √Fr line (what both frictionless claims rest on)."""
    return [g for g in analysis["groups"] if g["friction_angle"] == 0 and g.get("sqrt") and "sqrt" in g["sqrt"]]


def frictionless_no_plateau(df: pd.DataFrame, analysis: dict) -> Claim | None:
    """Frictionless bed: no plateau below Fr = 1, by the same hinge as :func:`plateau` (d > 0 beyond its
    interval); not stated when the bed has no √Fr fit (:func:`frictionless_sqrt` says "not tested")."""
    sq = _sqrt_groups(analysis)
    if not sq:
        return None
    hs = [g for g in sq if "statistic" in (g.get("plateau") or {})]
    notes = [_boot(g["plateau"].get("bootstrap"), "statistic", _plateau_flip(g["plateau"])) for g in hs]
    nums = "; ".join(f"{_who(g)}: {_hinge(g['plateau'])}{note}" for g, (note, _) in zip(hs, notes))
    decided = [g for g in hs if g["plateau"].get("plateau") is not None]
    ok = [g for g in decided if g["plateau"]["plateau"] is False]
    verdict = ("inconclusive (no hinge fit)" if not hs else "inconclusive (the interval of b_below − ½ b_above "
               "straddles 0)" if not decided else "reproduced" if len(ok) == len(decided)
               else ("partly" if ok else "not reproduced"))
    return _claim("frictionless_no_plateau", "Frictionless bed: no plateau below Fr = 1",
                  _flagged(gate(verdict, hs or sq), notes),
                  nums or "; ".join(f"{_who(g)}: no hinge fit ({(g.get('plateau') or {}).get('reason', 'no points')})"
                                    for g in sq), hs or sq,
                  hs[0]["plateau"]["rule"].replace("plateau when", "no plateau when d > 0 beyond its interval; plateau when")
                  if hs else FIT_RULE)


def frictionless_sqrt(df: pd.DataFrame, analysis: dict) -> Claim:
    """Frictionless bed: F̄ − c ∝ √Fr (Fig. 5), and better than a straight line in Fr by the joint model
    c + a√Fr + b·Fr (a > 0 beyond its interval)."""
    sq = _sqrt_groups(analysis)
    text = "Frictionless bed: F̄ − c ∝ √Fr (and better than a straight line)"
    if not sq:
        return _claim("frictionless_sqrt", text, "not tested", "no frictionless points")
    notes = [_boot(g["sqrt"].get("bootstrap"), "joint_sqrt") for g in sq]
    nums = "; ".join(f"{_who(g)}: F̄ = {fmt(g['sqrt']['sqrt']['intercept'])} + "
                     f"{fmt(g['sqrt']['sqrt']['slope'], g['sqrt']['sqrt']['slope_ci'])}·√Fr, R² = "
                     f"{g['sqrt']['sqrt']['r2']:.4f}, " + _lof(g["sqrt"]["sqrt"]) + "; straight line in Fr: "
                     f"R² = {g['sqrt']['linear']['r2']:.4f}, " + _lof(g["sqrt"]["linear"])
                     + (f"; joint c + a√Fr + b·Fr: a = {fmt(g['sqrt']['joint_sqrt']['estimate'], g['sqrt']['joint_sqrt']['ci'])}, "
                        f"b = {fmt(g['sqrt']['joint_linear']['estimate'], g['sqrt']['joint_linear']['ci'])}"
                        if "joint_sqrt" in g["sqrt"] else "") + note
                     for g, (note, _) in zip(sq, notes))
    fits = [g for g in sq if g["sqrt"]["sqrt"]["slope"] - g["sqrt"]["sqrt"]["slope_ci"] > 0
            and not LineFit(**_line(g["sqrt"]["sqrt"])).lack_of_fit]
    better = [g for g in fits if "joint_sqrt" in g["sqrt"] and _ci_above(g["sqrt"]["joint_sqrt"])]
    verdict = ("reproduced" if len(better) == len(sq) else
               "partly (the √Fr form fits, but the joint model cannot tell it from a straight line in Fr)"
               if len(fits) == len(sq) else "partly" if fits else "not reproduced")
    return _claim("frictionless_sqrt", text, _flagged(gate(verdict, sq), notes), nums, sq,
                  f"√Fr line: slope > 0 beyond its interval and {LACK_OF_FIT_RULE}; "
                  f"better than a straight line: a of the joint c + a√Fr + b·Fr > 0 beyond its interval; {FIT_RULE}")


def nonzero_intercept(df: pd.DataFrame, analysis: dict) -> Claim | None:
    """Nonzero drag as Fr → 0: the drag at Fr = 0 of each fit's joint model — the hinge's a (frictional; the
    line above Fr = 1 where there is no hinge) or the √Fr line's c (frictionless) — > 0 beyond its interval;
    not stated when no fit gives one."""
    ints = []
    for g in analysis["groups"]:
        if g["friction_angle"] == 0 and g.get("sqrt") and "sqrt" in g["sqrt"]:
            ints.append((g, g["sqrt"]["sqrt"]["intercept"], g["sqrt"]["sqrt"]["intercept_ci"]))
        elif g["friction_angle"] > 0 and "intercept" in (g.get("plateau") or {}):
            c = g["plateau"]["intercept"]
            ints.append((g, c["estimate"], c["ci"] if c["ci"] is not None else math.inf))
        elif g["friction_angle"] > 0 and "intercept" in (g.get("linear_above") or {}):   # no hinge: the line above
            ints.append((g, g["linear_above"]["intercept"], g["linear_above"]["intercept_ci"]))
    ints = [(g, c, ci) for g, c, ci in ints if c is not None and math.isfinite(c)]
    if not ints:
        return None
    # decided only beyond the intercept's interval (a two-point line has none)
    if any(c + ci < 0 for _, c, ci in ints):
        verdict = "not reproduced"
    elif all(c - ci > 0 for _, c, ci in ints):
        verdict = "reproduced"
    else:
        verdict = ("inconclusive (2 points: no interval)" if all(not math.isfinite(ci) for _, _, ci in ints)
                   else "inconclusive (an intercept's interval includes 0)")
    return _claim("nonzero_intercept", "Nonzero drag as Fr → 0 (fitted intercept > 0 beyond its interval)",
                  gate(verdict, [g for g, _, _ in ints]),
                  "; ".join(f"{_who(g)}: {fmt(c, ci)} ({'√Fr line c' if g['friction_angle'] == 0 else 'hinge a' if 'intercept' in (g.get('plateau') or {}) else 'line above Fr = 1, extrapolated'})"
                            for g, c, ci in ints),
                  [g for g, _, _ in ints], f"drag at Fr = 0 of the claim's joint model (frictional: hinge a, or the line above "
                                           f"Fr = 1 without points below; frictionless: c of c + a√Fr) > 0 beyond its 95 % interval; {FIT_RULE}")


def kappa(df: pd.DataFrame, analysis: dict) -> Claim | None:
    """κ = 1 + Fr/5 (Fig. 6; κ by Eq. 6 as printed): per θ the fit's verdict against the paper's stated
    tolerance (lines over Fr ≤ 2 and over all points, curvature), combined over θ; not stated without a fit."""
    from validation.paper import PAPER_CLAIMS

    kp = PAPER_CLAIMS["kappa"].values
    text = f"κ = {kp['intercept']:g} + {kp['slope']:g}·Fr (Fig. 6; κ by Eq. 6 as printed)"
    ks = [k for k in analysis["kappa"] if k.get("fit") and "verdict" in k["fit"]]
    if not ks:
        return None
    notes = [_boot(k["fit"].get("bootstrap"), "slope") for k in ks]
    nums = "; ".join(f"{_who(k)}: all points κ = {fmt(k['fit']['fit']['intercept'], k['fit']['fit']['intercept_ci'])}"
                     f" + {fmt(k['fit']['fit']['slope'], k['fit']['fit']['slope_ci'])}·Fr, {_lof(k['fit']['fit'])}"
                     + (f"; Fr ≤ {k['fit']['fr_max']:g}: κ = {fmt(k['fit']['low']['intercept'], k['fit']['low']['intercept_ci'])}"
                        f" + {fmt(k['fit']['low']['slope'], k['fit']['low']['slope_ci'])}·Fr" if "low" in k["fit"] else "")
                     + f"; RMS from the paper's line = {k['fit']['rms_from_paper']:.3g} → {k['fit']['verdict']}{note}"
                     for k, (note, _) in zip(ks, notes))
    each = [k["fit"]["verdict"] for k in ks]
    heads = {short_verdict(v) for v in each}
    if len(each) == 1 or len(set(each)) == 1:
        verdict = each[0]
    elif heads == {"inconclusive"}:
        verdict = "inconclusive"
    elif heads & {"reproduced", "partly"}:
        verdict = "partly (" + "; ".join(f"θ = {k['friction_angle']:g}°: {v}" for k, v in zip(ks, each)) + ")"
    else:
        verdict = "not reproduced"
    return _claim("kappa", text, _flagged(gate(verdict, ks), notes), nums, ks, ks[0]["fit"]["rule"])


def power(df: pd.DataFrame, analysis: dict) -> Claim | None:
    """Power per contact F√(gR)/n = α + βv (Fig. 7, Eq. 7): α, β > 0 beyond their intervals, and linear by R²
    and a lack-of-fit test, every θ; not stated without a fit."""
    ps = [p for p in analysis["power"] if p.get("fit") and "slope" in p["fit"]]
    if not ps:
        return None
    notes = [_boot(p["fit"].get("bootstrap"), "curvature") for p in ps]
    nums = "; ".join(f"{_who(p)}: α = {fmt(p['fit']['intercept'], p['fit']['intercept_ci'])} W,"
                     f" β = {fmt(p['fit']['slope'], p['fit']['slope_ci'])} N, R² = {p['fit']['r2']:.4f}, "
                     + _lof(p["fit"]) + note for p, (note, _) in zip(ps, notes))
    # a two-point line has no interval on α or β: "beyond their intervals" cannot be decided from it
    decided = [p for p in ps if math.isfinite(p["fit"]["slope_ci"]) and math.isfinite(p["fit"]["intercept_ci"])]
    signs = [p for p in decided if p["fit"]["r2"] > 0.95 and p["fit"]["slope"] - p["fit"]["slope_ci"] > 0
             and p["fit"]["intercept"] - p["fit"]["intercept_ci"] > 0]
    ok = [p for p in signs if not LineFit(**_line(p["fit"])).lack_of_fit]
    if not decided:
        verdict = "inconclusive (2 points: no interval)"
    elif len(signs) < len(decided):
        verdict = "partly" if signs else "not reproduced"
    elif len(ok) < len(signs):
        bent = [p for p in signs if p not in ok]
        verdict = ("partly: α, β > 0 and R² > 0.95, but the lack-of-fit test rejects the line at "
                   + ", ".join(f"θ = {p['friction_angle']:g}° ({_bent(p['fit'])})" for p in bent))
    elif len(decided) < len(ps):
        verdict = f"inconclusive ({len(ps) - len(decided)} of {len(ps)} fits have 2 points: no interval)"
    else:
        verdict = "reproduced"
    return _claim("power", "F√(gR)/n = α + βv (R² > 0.95), α > 0 and β > 0 beyond their intervals, every θ (θ = 0 included)",
                  _flagged(gate(verdict, decided or ps), notes), nums, ps,
                  f"α, β > 0 beyond their 95 % intervals, R² > 0.95 and {LACK_OF_FIT_RULE}; {FIT_RULE}")


#: one function per paper claim (validation/data/paper_figures.yaml), named by its key, in the report's order:
#: each takes one bed size's table and analysis and returns its Claim, or None where the report states nothing
CLAIMS = (linear_above, plateau, frictionless_no_plateau, frictionless_sqrt, nonzero_intercept, kappa, power)


def method_checks(df: pd.DataFrame) -> list[Claim]:
    """The checks of the method the verdicts rest on, as claims the paper does not make: every mean converged,
    none drifting and (where recorded) every bed at rest; [] for an empty table."""
    if df.empty:
        return []
    conv = int(df["converged"].sum())
    drift = int(df["drifting"].sum()) if "drifting" in df else 0
    every = [origins(df)]
    out = [_claim("", "(method) every mean converged: window ≥ 30 autocorrelation times",
                  "yes" if conv == len(df) else "no", f"{conv} of {len(df)} runs converged; verdicts resting on "
                  "the others are inconclusive", every),
           _claim("", "(method) no run drifts: the drag's slope against time is zero within its 95 % interval",
                  "yes" if drift == 0 else "no", f"{drift} of {len(df)} runs drifting", every)]
    if "bed_at_rest" in df:
        restless = int(df["bed_at_rest"].eq(False).sum())
        out.append(_claim("", "(method) every bed at rest: settling ended below its kinetic-energy threshold",
                          "yes" if restless == 0 else "no", f"{len(df) - restless} of {len(df)} runs on beds at rest; "
                          "verdicts resting on the others are inconclusive", every))
    return out


def claims(df: pd.DataFrame, analysis: dict, bed: str | None = None) -> list[Claim]:
    """The paper's claims (:data:`CLAIMS`, then the :func:`method_checks`), each with its verdict on one bed
    size (``bed``: a :func:`bed_sizes` label; None when the table holds a single bed size — ValueError when it
    holds more: verdicts are never pooled)."""
    df, analysis = _one_bed(df, analysis, bed)
    stated = [claim(df, analysis) for claim in CLAIMS]
    return [c for c in stated if c is not None] + method_checks(df)


def bed_order(df: pd.DataFrame) -> list[str]:
    """The table's bed sizes, smallest box first (then by name)."""
    if df.empty:
        return []
    beds = bed_sizes(df)
    area = df["box_area"] if "box_area" in df else pd.Series(0.0, index=df.index)
    size = area.groupby(beds).min().fillna(0.0)
    return sorted(size.index, key=lambda b: (float(size[b]), b))


def bed_claims(df: pd.DataFrame, analysis: dict) -> dict[str, list[Claim]]:
    """Per bed size (smallest first), the :func:`claims` on that bed's runs alone."""
    return {bed: claims(df, analysis, bed) for bed in bed_order(df)}
