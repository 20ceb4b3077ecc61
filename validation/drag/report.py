"""Figures in the manner of the paper's Figs. 3–7, a tidy results table and a Markdown report.

``build_report(out)`` reads every finished job under ``out/jobs`` (nothing is rerun) and writes
``out/report/``: ``results.csv`` (and ``results.parquet`` when pyarrow is installed), ``analysis.json``,
``fig3_force_history.png``, ``fig4_force_frictional.png``, ``fig5_force_frictionless.png``,
``fig6_kappa.png``, ``fig7_power.png``, ``cross_engine.png`` (when two engines share a point) and
``report.md`` stating, for each of the paper's claims, whether this sweep reproduces it, with numbers.
"""
from __future__ import annotations

import json
import logging
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from adapters.scene import atomic_write_bytes

from .analysis import analyse
from .measure import cumulative_average
from .sweep import load_rows

log = logging.getLogger(__name__)

__all__ = ["results_table", "build_report", "claims"]

MARKERS = "osD^vP*X"


def results_table(out: str | os.PathLike) -> pd.DataFrame:
    """The tidy table: one row per finished job, sorted by engine, θ, R, v."""
    rows = load_rows(out)
    if not rows:
        return pd.DataFrame()
    df = pd.DataFrame(rows).drop(columns=["status"], errors="ignore")
    return df.sort_values(["engine", "friction_angle", "radius", "speed"]).reset_index(drop=True)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _fmt(x, ci=None, digits=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if ci is None:
        return f"{x:.{digits}g}"
    return f"{x:.{digits}g} ± {ci:.2g}" if math.isfinite(ci) else f"{x:.{digits}g} (± ∞, 2 points)"


def fig_history(df: pd.DataFrame, out: Path, path: Path) -> Path | None:
    """Fig. 3: instantaneous drag and its cumulative average after the transient.

    Shows the (R, v, θ) point run by the most engines (ties: the one closest to the median Fr), once per
    engine, so engines are compared on the same run.
    """
    if df.empty:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    keys = ["radius", "speed", "friction_angle"]
    counts = df.groupby(keys)["engine"].nunique().rename("engines").reset_index()
    counts["distance"] = np.abs(df.groupby(keys)["froude"].first().to_numpy() - df["froude"].median())
    best = counts.sort_values(["engines", "distance"], ascending=[False, True]).iloc[0]
    chosen = df[(df["radius"] == best["radius"]) & (df["speed"] == best["speed"])
                & (df["friction_angle"] == best["friction_angle"])]
    for _, row in chosen.iterrows():
        engine = row["engine"]
        ts = pd.read_csv(out / "jobs" / row["key"] / "result" / "timeseries.csv")
        t, f = ts["time"].to_numpy(), -ts[f"fx_{int(row['intruder'])}"].to_numpy()
        t0 = t[-1] - float(row["window"])        # the end of the transient
        ax.plot(t, f, lw=0.5, alpha=0.5, label=f"{engine}: instantaneous")
        tc, fc = cumulative_average(t, f, t0)
        ax.plot(tc, fc, lw=2, label=f"{engine}: cumulative average (R={row['radius']:g} m, v={row['speed']:g} m/s, "
                f"θ={row['friction_angle']:g}°)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("drag −F_x [N]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _force_panels(df, analysis, path, frictional: bool):
    plt = _plt()
    sub = df[(df["friction_angle"] > 0) == frictional]
    if sub.empty:
        return None
    thetas = sorted(sub["friction_angle"].unique())
    engines = sorted(sub["engine"].unique())
    fig, axes = plt.subplots(len(thetas), len(engines), figsize=(5 * len(engines), 3.6 * len(thetas)),
                             squeeze=False)
    for i, th in enumerate(thetas):
        for j, eng in enumerate(engines):
            ax = axes[i][j]
            g = sub[(sub["friction_angle"] == th) & (sub["engine"] == eng)]
            for k, (radius, gr) in enumerate(g.groupby("radius")):
                gr = gr.sort_values("froude")
                ax.errorbar(gr["froude"], gr["normalised_force"], yerr=gr["normalised_force_ci"],
                            fmt=MARKERS[k % len(MARKERS)], ms=4, capsize=2, label=f"R = {radius * 1000:g} mm")
                entry = next((e for e in analysis["groups"] if e["engine"] == eng and e["friction_angle"] == th
                              and e["radius"] == radius), None)
                x = np.linspace(0, gr["froude"].max() * 1.05, 50)
                if frictional and entry and entry.get("linear_above") and "slope" in entry["linear_above"]:
                    fit = entry["linear_above"]
                    ax.plot(x[x >= 1], fit["intercept"] + fit["slope"] * x[x >= 1], "k-", lw=1)
                    ax.plot(x[x < 1], fit["intercept"] + fit["slope"] * x[x < 1], "k--", lw=1)
                if not frictional and entry and entry.get("sqrt") and "sqrt" in entry["sqrt"]:
                    fit = entry["sqrt"]["sqrt"]
                    ax.plot(x, fit["intercept"] + fit["slope"] * np.sqrt(x), "k-", lw=1)
            ax.set_title(f"{eng}, θ = {th:g}°", fontsize=9)
            ax.set_xlabel("Fr = 2v/√(gR)")
            ax.set_ylabel("F̄ = F / (m̄ g)")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fig_kappa(df, path):
    plt = _plt()
    if df.empty:
        return None
    fig, ax = plt.subplots(figsize=(6, 4))
    for k, ((eng, th), g) in enumerate(df.groupby(["engine", "friction_angle"])):
        ax.plot(g["froude"], g["kappa"], MARKERS[k % len(MARKERS)], label=f"{eng}, θ = {th:g}°")
    x = np.linspace(0, df["froude"].max() * 1.05, 20)
    ax.plot(x, 1 + x / 5, "k-", label="paper: κ = 1 + Fr/5")
    ax.set_xlabel("Fr")
    ax.set_ylabel("κ = Z (R+r)² / (n 2√3 r²)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fig_power(df, analysis, path):
    plt = _plt()
    if df.empty:
        return None
    fig, ax = plt.subplots(figsize=(6, 4))
    for k, ((eng, th), g) in enumerate(df.groupby(["engine", "friction_angle"])):
        line = ax.plot(g["speed"], g["power_per_contact"], MARKERS[k % len(MARKERS)], label=f"{eng}, θ = {th:g}°")[0]
        entry = next((e for e in analysis["power"] if e["engine"] == eng and e["friction_angle"] == th), None)
        if entry and entry.get("fit") and "slope" in entry["fit"]:
            x = np.linspace(0, g["speed"].max() * 1.05, 20)
            ax.plot(x, entry["fit"]["intercept"] + entry["fit"]["slope"] * x, "-", color=line.get_color(), lw=1)
    ax.set_xlabel("v [m/s]")
    ax.set_ylabel("F √(gR) / n [W]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fig_cross(cross: pd.DataFrame, path):
    if cross.empty:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for k, (eng, g) in enumerate(cross.groupby("engine")):
        ax.errorbar(g["froude"], g["ratio"], yerr=g["ratio_ci"], fmt=MARKERS[k % len(MARKERS)], capsize=3,
                    label=f"{eng} / {g['reference'].iloc[0]}")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("Fr")
    ax.set_ylabel("mean drag ratio (95 % interval)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def claims(df: pd.DataFrame, analysis: dict) -> list[tuple[str, str, str]]:
    """(paper claim, verdict, numbers) rows for the Markdown report."""
    out = []
    fr_groups = [g for g in analysis["groups"] if g["friction_angle"] > 0]
    fl_groups = [g for g in analysis["groups"] if g["friction_angle"] == 0]
    # 1. linear above Fr = 1, R² > 0.99
    lines = [g for g in fr_groups if g.get("linear_above") and "r2" in g["linear_above"]]
    if lines:
        decisive = [g for g in lines if g["linear_above"]["n"] >= 3]
        ok = [g for g in decisive if g["linear_above"]["r2"] > 0.99]
        nums = "; ".join(f"{g['engine']} θ={g['friction_angle']:g}° R={g['radius']:g}: slope "
                         f"{_fmt(g['linear_above']['slope'], g['linear_above']['slope_ci'])}, intercept "
                         f"{_fmt(g['linear_above']['intercept'], g['linear_above']['intercept_ci'])}, "
                         f"R² = {g['linear_above']['r2']:.4f} (n = {g['linear_above']['n']})" for g in lines)
        verdict = ("not tested (fewer than 3 points above Fr = 1)" if not decisive else "reproduced"
                   if len(ok) == len(decisive) else ("partly" if ok else "not reproduced"))
        out.append(("Frictional beds: F̄ linear in Fr above Fr = 1 with R² > 0.99", verdict, nums))
    else:
        out.append(("Frictional beds: F̄ linear in Fr above Fr = 1 with R² > 0.99", "not tested",
                    "fewer than 2 frictional points with Fr ≥ 1"))
    # 2. plateau below Fr = 1 in frictional beds
    pl = [g for g in fr_groups if "below" in g["plateau"]]
    if pl:
        decided = [g for g in pl if g["plateau"].get("plateau") is not None]
        ok = [g for g in decided if g["plateau"]["plateau"]]
        nums = "; ".join(f"{g['engine']} θ={g['friction_angle']:g}° R={g['radius']:g}: slope below "
                         f"{_fmt(g['plateau']['below']['slope'], g['plateau']['below']['slope_ci'])}"
                         + (f" vs above {_fmt(g['plateau']['above']['slope'], g['plateau']['above']['slope_ci'])}"
                            if "above" in g["plateau"] else "")
                         + f" (weighted by the points' intervals; plateau: {g['plateau'].get('plateau')})"
                         for g in pl)
        verdict = ("inconclusive (intervals too wide)" if not decided else "reproduced" if len(ok) == len(decided)
                   else ("partly" if ok else "not reproduced"))
        out.append(("Frictional beds: plateau below Fr = 1 (slope there < half the slope above)", verdict, nums))
    else:
        out.append(("Frictional beds: plateau below Fr = 1 (slope there < half the slope above)", "not tested",
                    "fewer than 2 points below Fr = 1"))
    # 3. frictionless: no plateau, sqrt form
    sq = [g for g in fl_groups if g.get("sqrt") and "sqrt" in g["sqrt"]]
    if sq:
        nums = "; ".join(f"{g['engine']} R={g['radius']:g}: slope below Fr = 1 "
                         + (f"{_fmt(g['plateau']['below']['slope'], g['plateau']['below']['slope_ci'])}"
                            if "below" in g["plateau"] else "n/a")
                         + (f" vs above {_fmt(g['plateau']['above']['slope'], g['plateau']['above']['slope_ci'])}"
                            if "above" in g["plateau"] else "")
                         + f" (plateau: {g['plateau'].get('plateau')})" for g in sq)
        decided = [g for g in sq if g["plateau"].get("plateau") is not None]
        ok = [g for g in decided if g["plateau"]["plateau"] is False]
        out.append(("Frictionless bed: no plateau below Fr = 1", "inconclusive" if not decided else
                    "reproduced" if len(ok) == len(decided) else ("partly" if ok else "not reproduced"), nums))
        nums = "; ".join(f"{g['engine']} R={g['radius']:g}: F̄ = {_fmt(g['sqrt']['sqrt']['intercept'])} + "
                         f"{_fmt(g['sqrt']['sqrt']['slope'], g['sqrt']['sqrt']['slope_ci'])}·√Fr, R² = "
                         f"{g['sqrt']['sqrt']['r2']:.4f}; straight line in Fr: R² = {g['sqrt']['linear']['r2']:.4f}"
                         for g in sq)
        fits = [g for g in sq if g["sqrt"]["sqrt"]["r2"] > 0.95 and g["sqrt"]["sqrt"]["slope"] > 0]
        better = [g for g in fits if g["sqrt"]["sqrt_better"]]
        verdict = ("reproduced" if len(better) == len(sq) else
                   "partly (the √Fr form fits, but a straight line in Fr fits better)" if fits else "not reproduced")
        out.append(("Frictionless bed: F̄ − c ∝ √Fr (and better than a straight line)", verdict, nums))
    else:
        out.append(("Frictionless bed: F̄ − c ∝ √Fr (and better than a straight line)", "not tested",
                    "no frictionless points"))
    # 4. nonzero drag as Fr → 0
    ints = [(g, g["sqrt"]["sqrt"]["intercept"] if g["friction_angle"] == 0 else
             (g["linear_above"] or {}).get("intercept")) for g in analysis["groups"]
            if g.get("sqrt") and "sqrt" in g["sqrt"]]
    ints = [(g, c) for g, c in ints if c is not None and math.isfinite(c)]
    if ints:
        out.append(("Nonzero drag as Fr → 0 (fitted intercept > 0)",
                    "reproduced" if all(c > 0 for _, c in ints) else "not reproduced",
                    "; ".join(f"{g['engine']} θ={g['friction_angle']:g}° R={g['radius']:g}: {c:.3g}" for g, c in ints)))
    # 5. kappa
    ks = [k for k in analysis["kappa"] if k.get("fit") and "fit" in k["fit"]]
    if ks:
        nums = "; ".join(f"{k['engine']} θ={k['friction_angle']:g}°: κ = {_fmt(k['fit']['fit']['intercept'], k['fit']['fit']['intercept_ci'])}"
                         f" + {_fmt(k['fit']['fit']['slope'], k['fit']['fit']['slope_ci'])}·Fr, RMS from 1 + Fr/5 = "
                         f"{k['fit']['rms_from_paper']:.3g}" for k in ks)
        ks = [k for k in ks if math.isfinite(k["fit"]["fit"]["slope_ci"])] or ks
        ok = [k for k in ks if k["fit"]["intercept_is_1"] and k["fit"]["slope_is_0.2"]
              and math.isfinite(k["fit"]["fit"]["slope_ci"])]
        verdict = ("inconclusive (2 points: no interval)" if not math.isfinite(ks[0]["fit"]["fit"]["slope_ci"])
                   else "reproduced" if len(ok) == len(ks) else ("partly" if ok else "not reproduced"))
        out.append(("κ = 1 + Fr/5 (Eq. 6 as printed)", verdict, nums))
    # 6. power per contact
    ps = [p for p in analysis["power"] if p.get("fit") and "slope" in p["fit"]]
    if ps:
        nums = "; ".join(f"{p['engine']} θ={p['friction_angle']:g}°: α = {_fmt(p['fit']['intercept'], p['fit']['intercept_ci'])} W,"
                         f" β = {_fmt(p['fit']['slope'], p['fit']['slope_ci'])} N, R² = {p['fit']['r2']:.4f}" for p in ps)
        ok = [p for p in ps if p["fit"]["r2"] > 0.95 and p["fit"]["slope"] - p["fit"]["slope_ci"] > 0
              and p["fit"]["intercept"] - p["fit"]["intercept_ci"] > 0]
        out.append(("F√(gR)/n = α + βv (R² > 0.95), α > 0 and β > 0 beyond their intervals, every θ (θ = 0 included)",
                    "reproduced" if len(ok) == len(ps) else ("partly" if ok else "not reproduced"), nums))
    # 7. convergence of the means
    if not df.empty:
        conv = int(df["converged"].sum())
        out.append(("(method) block averaging found a plateau for every mean", "yes" if conv == len(df) else "no",
                    f"{conv} of {len(df)} runs converged; the others report the largest block estimate"))
    return out


def bed_table(df: pd.DataFrame, cache_dir: Path) -> list[str]:
    """Markdown rows describing each bed used (settling outcome, surface, intruder depth)."""
    lines = []
    for key in sorted(df["bed_key"].unique()):
        path = cache_dir / "beds" / key / "bed.json"
        if not path.exists():
            lines.append(f"| {key} | (bed not in {cache_dir}) | | | | | | |")
            continue
        b = json.loads(path.read_text())
        met = "yes" if b.get("stopped") else "no (time cap)"
        lines.append(f"| {key} | {b['setup']['friction_angle']:g} | {b['setup']['intruder_radius']:g} | "
                     f"{b['free_grains']} | {b['settle_time']:.3g} | {b['ke_per_grain']:.2g} / {b['ke_threshold']:.2g} "
                     f"({met}) | {b['surface_height']:.3f} | {b['intruder_depth']:.3f} | {b['coordination']:.3g} |")
    return lines


def build_report(out: str | os.PathLike, cache_dir: str | os.PathLike | None = None) -> Path:
    """Rebuild ``out/report`` from the finished jobs (beds described from ``cache_dir``, default out/cache)."""
    out = Path(out)
    cache_dir = Path(cache_dir) if cache_dir else out / "cache"
    rep = out / "report"
    rep.mkdir(parents=True, exist_ok=True)
    df = results_table(out)
    analysis = analyse(df)
    atomic_write_bytes(rep / "results.csv", df.to_csv(index=False).encode())
    try:
        import pyarrow  # noqa: F401

        df.to_parquet(rep / "results.parquet", index=False)
    except ImportError:
        log.info("report: pyarrow not installed; no Parquet table")
    atomic_write_bytes(rep / "analysis.json", json.dumps(analysis, indent=2, default=float).encode())
    cross = pd.DataFrame(analysis["cross_engine"])
    figs = {
        "Fig. 3 — drag history and cumulative average": fig_history(df, out, rep / "fig3_force_history.png"),
        "Fig. 4 — F̄ vs Fr, frictional": _force_panels(df, analysis, rep / "fig4_force_frictional.png", True),
        "Fig. 5 — F̄ vs Fr, frictionless": _force_panels(df, analysis, rep / "fig5_force_frictionless.png", False),
        "Fig. 6 — κ vs Fr": fig_kappa(df, rep / "fig6_kappa.png"),
        "Fig. 7 — power per contact vs v": fig_power(df, analysis, rep / "fig7_power.png"),
        "Cross-engine drag ratios": fig_cross(cross, rep / "cross_engine.png"),
    }
    lines = ["# Intruder drag: sweep report", ""]
    if df.empty:
        lines += ["No finished jobs under this directory."]
    else:
        lines += [f"{len(df)} finished runs; engines: {', '.join(sorted(df['engine'].unique()))}; presets: "
                  f"{', '.join(sorted(df['preset'].unique()))}.",
                  "",
                  "F̄ = F/(m̄ g) with m̄ g = (4/3)πr̄³ρg, the mean grain weight (the paper prints F/(4πρr²), "
                  "which has units m²/s² and is not dimensionless). Drag = −⟨F_x⟩ over the averaging window; "
                  "intervals are 95 % from block averaging of the correlated samples. κ uses Eq. 6 as printed, "
                  "κ = Z(R+r)²/(n·2√3 r²), which equals 1 in the paper's stated static limit.", "",
                  "## Paper claims", "", "| claim | this sweep | numbers |", "|---|---|---|"]
        for claim, verdict, nums in claims(df, analysis):
            lines.append(f"| {claim} | {verdict} | {nums} |")
        lines += ["", "## Cross-engine comparison", ""]
        if cross.empty:
            lines.append("No point was run on more than one engine.")
        else:
            lines += ["| engine | R [m] | v [m/s] | θ [°] | Fr | drag [N] | reference drag [N] | ratio | intervals overlap |"
                      " n (engine / ref) | wall s (engine / ref) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
            for r in cross.itertuples():
                lines.append(f"| {r.engine} | {r.radius:g} | {r.speed:g} | {r.friction_angle:g} | {r.froude:.3g} | "
                             f"{_fmt(r.force, r.force_ci)} | {_fmt(r.reference_force, r.reference_force_ci)} | "
                             f"{_fmt(r.ratio, r.ratio_ci)} | {'yes' if r.overlap else 'no'} | "
                             f"{r.contacts:.3g} / {r.reference_contacts:.3g} | {r.wall_time:.0f} / {r.reference_wall_time:.0f} |")
        lines += ["", "## Runs", "", "| engine | θ [°] | R [m] | v [m/s] | Fr | F̄ | n | Z | κ | F√(gR)/n [W] |"
                  " block converged | first/second half drag [N] | window [s] | wall s |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in df.itertuples():
            lines.append(f"| {r.engine} | {r.friction_angle:g} | {r.radius:g} | {r.speed:g} | {r.froude:.3g} | "
                         f"{_fmt(r.normalised_force, r.normalised_force_ci)} | {r.contacts:.3g} | {r.coordination:.3g} | "
                         f"{r.kappa:.3g} | {r.power_per_contact:.3g} | {'yes' if r.converged else 'no'} | "
                         f"{r.first_half_force:.4g} / {r.second_half_force:.4g} | {r.window:.3g} | {r.wall_time:.0f} |")
        lines += ["", "## Beds", "", "| bed key | θ [°] | R [m] | free grains | settled for [s] | KE per grain / "
                  "threshold [J] (met) | surface z [m] | intruder depth [m] | Z at end |",
                  "|---|---|---|---|---|---|---|---|---|"] + bed_table(df, cache_dir)
        devs = sorted({d for d in df.get("deviations", pd.Series(dtype=str)).fillna("") if d})
        if devs:
            lines += ["", "## Contact-model deviations (closest realizable option)", ""] + [f"- {d}" for d in devs]
    lines += ["", "## Figures", ""]
    for title, p in figs.items():
        if p is not None:
            lines.append(f"![{title}]({Path(p).name})")
    failed = sorted((out / "failed").glob("*.json")) if (out / "failed").exists() else []
    if failed:
        lines += ["", "## Failed jobs", ""]
        for f in failed:
            rec = json.loads(f.read_text())
            lines.append(f"- {rec['engine']} R={rec['radius']:g} v={rec['speed']:g} θ={rec['friction_angle']:g}: "
                         f"{rec['error'].splitlines()[0]} (work directory {rec['workdir']})")
    path = rep / "report.md"
    atomic_write_bytes(path, ("\n".join(lines) + "\n").encode())
    return path
