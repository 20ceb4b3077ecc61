"""Figures in the manner of the paper's Figs. 3–7, a tidy results table and a Markdown report.

``build_report(out)`` reads every finished job under ``out/jobs`` (nothing is rerun) and writes
``out/report/``: ``results.csv`` (and ``results.parquet`` when pyarrow is installed), ``analysis.json``,
``fig3_force_history.png``, ``fig4_force_frictional.png``, ``fig5_force_frictionless.png``,
``fig6_kappa.png``, ``fig7_power.png``, ``cross_engine.png`` (when two engines share a point),
``finite_size.csv`` (the finite-size study from these runs) and ``report.md`` stating, for each of the paper's
claims and each bed size, whether these runs reproduce it, with numbers, beside what the paper itself states
(validation/data/paper_figures.yaml).
"""
from __future__ import annotations

import json
import logging
import math
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from adapters.scene import atomic_write_bytes

from .analysis import analyse, bed_sizes, origins
from .branches import load_branch_studies
from .measure import cumulative_average
from .fluctuations import fluctuation_table
from .paired import load_drag_series, paired_table
from .sweep import load_rows

log = logging.getLogger(__name__)

__all__ = ["results_table", "build_report", "claims", "bed_claims", "Claim", "finite_size", "pair_summaries",
           "PAIR_JSON_KEYS", "two_sig", "branch_summaries", "BRANCH_JSON_KEYS", "separate_origins"]

#: per engine pair, the keys a --json consumer gets (unpaired and paired side by side)
PAIR_JSON_KEYS = ("engine", "reference", "comparison", "bed_key", "radius", "speed", "friction_angle", "froude", "ratio",
                  "ratio_ci", "overlap", "converged", "paired_ratio", "paired_ratio_ci", "paired_difference",
                  "paired_difference_ci", "trace_correlation", "decorrelation_time", "decorrelated",
                  "rms_difference", "interval_gain", "verdict")

MARKERS = "osD^vP*X"


def remeasure(out: str | os.PathLike, row: dict) -> dict:
    """A job row written before the current measurement fields (no ``dof``), measured again from its saved
    drag series with the current statistics, over the window its own set-up defined (job.json)."""
    from .measure import measure_run
    from .sweep import setup_from_dict

    job = Path(out) / "jobs" / row["key"]
    setup = setup_from_dict(json.loads((job / "job.json").read_text())["setup"])
    ts = pd.read_csv(job / "result" / "timeseries.csv")
    m = measure_run(ts, int(row["intruder"]), t_start=setup.transient, intruder_radius=setup.intruder_radius,
                    speed=setup.speed, grain_radius=setup.grain_radius, density=setup.density,
                    gravity=setup.gravity)
    log.info("report: job %s measured again with the current statistics", row["key"])
    return {"code": row["engine"], **row, **m.to_dict()}


def results_table(out: str | os.PathLike, pool: bool | None = None) -> pd.DataFrame:
    """The tidy table: one row per finished job, sorted by engine, θ, R, v (older rows re-measured), with its
    bed size (``box_x``, ``box_y``, ``box_area`` from its job's set-up and the label ``bed_size``).

    Rows of one engine made by different engine identities (binary version or adapter sources), or rows of
    one engine and set-up point on different beds, are never pooled silently: see :func:`separate_origins`
    (``pool``: its point-by-point rule; default True for a results store, which holds a campaign whose kernel
    changed while it ran, False for a sweep output).
    """
    out = Path(out)
    rows = [r if "dof" in r else remeasure(out, r) for r in load_rows(out)]
    if not rows:
        return pd.DataFrame()
    rows = [{**r, **_bed_size(out, r), **_steps_run(out, r)} for r in rows]
    df = pd.DataFrame(rows).drop(columns=["status"], errors="ignore")
    pool = (out / "store.json").exists() if pool is None else pool
    df = separate_origins(df, finished=pd.Series([_finished_at(out, r) for r in rows], index=df.index), pool=pool)
    return df.sort_values(["engine", "friction_angle", "radius", "speed"]).reset_index(drop=True)


def bed_size_label(preset: str, box_x: float, box_y: float, depth: float, intended: float | None = None) -> str:
    """A bed size as the report names it: preset, periodic box and the intruder's depth below the surface —
    the intended depth, or (``intended`` given) the depth the settled bed reached where it missed that."""
    if intended is None:
        return f"{preset} ({box_x:g} × {box_y:g} m, depth {depth:g} m)"
    return f"{preset} ({box_x:g} × {box_y:g} m, depth {depth:.3f} m, intended {intended:g} m)"


def _bed_info(out: Path, job: dict) -> dict | None:
    """The bed.json of a job's bed: in the store (``out/beds/<key>``), the sweep's cache or the job's bed_dir."""
    key = str(job.get("bed_key", ""))
    for directory in (out / "beds" / key, out / "cache" / "beds" / key, Path(job.get("bed_dir") or out / "none")):
        try:
            return json.loads((directory / "bed.json").read_text())
        except (OSError, ValueError):
            continue
    return None


def _bed_size(out: Path, row: dict) -> dict:
    """The bed-size columns of a row, from its job's set-up (job.json; checked with the row by load_rows).

    A bed whose intruder missed the intended depth by more than validation.drag.bed.depth_tolerance (beds of
    BED_FORMAT < 3, settled once from one packing guess) is another bed size, labelled by its real depth:
    drag grows with depth, so its runs are never fitted with those of a bed at the intended depth."""
    from .bed import misses_depth
    from .presets import DragSetup

    try:
        job = json.loads((out / "jobs" / str(row.get("key", "")) / "job.json").read_text())
        setup = job["setup"]
        bx, by, depth = float(setup["box_x"]), float(setup["box_y"]), float(setup["intruder_depth"])
    except (OSError, KeyError, TypeError, ValueError):
        return {}
    name = str(row.get("preset") or setup.get("name") or "unnamed")
    label = bed_size_label(name, bx, by, depth)
    bed = _bed_info(out, job)
    try:
        settled = float(bed["intruder_depth"])
        intended = DragSetup(intruder_depth=depth, grain_radius=float(setup.get("grain_radius", DragSetup.grain_radius)))
        if misses_depth(intended, settled):
            label = bed_size_label(name, bx, by, settled, intended=depth)
    except (TypeError, KeyError, ValueError):
        pass
    return {"box_x": bx, "box_y": by, "box_area": bx * by, "bed_size": label}


def _steps_run(out: Path, row: dict) -> dict:
    """``steps``: the steps the engine ran, from the job's run metadata (checked by its digest in load_rows).
    Rows written before the sweep recorded them carry the scene's planned steps, which an adaptive run
    (``--target-ci``) stopped short of."""
    try:
        meta = json.loads((out / "jobs" / str(row.get("key", "")) / "result" / "metadata.json").read_text())
        return {"steps": int(meta["steps"])}
    except (OSError, KeyError, TypeError, ValueError):
        return {}


#: the set-up point a row measures (rows of one engine at one point must come from one bed)
POINT_COLUMNS = ("bed_size", "preset", "radius", "speed", "friction_angle")


def _finished_at(out, row) -> float:
    """When a job finished: the modification time of its sealed job directory (0 when unknown)."""
    try:
        return (Path(out) / "jobs" / str(row.get("key", ""))).stat().st_mtime
    except OSError:
        return 0.0


def separate_origins(df: pd.DataFrame, finished: pd.Series | None = None, pool: bool = False) -> pd.DataFrame:
    """Relabel rows that must not be pooled with the others of their engine, and say so in ``df.attrs``.

    ``finished``: when each row's job finished (default: row order).  An engine's rows made by an older
    identity (another binary version or adapter source fingerprint than its most recently finished job) become ``"<engine> [<fingerprint>]"``; an engine's rows at one set-up
    point on a bed other than its most recent one become ``"<engine> [bed <key>]"``.  Fits, ratios and
    pairs then treat them as a separate engine, and ``df.attrs["separated"]`` lists each relabelling (the
    report prints it), so a cache holding runs of a changed engine or of two beds never mixes them.

    ``pool=True`` (a results store, whose campaign outlives kernel versions that compute the same physics):
    an engine's identities are pooled point by point instead — at each set-up point the most recently finished
    run stands for the engine and only the older runs of that same point are relabelled (by fingerprint, or by
    bed when the identity is the same), so a curve run by two kernel fingerprints stays one curve.  Every fit
    then names the fingerprints it rests on (validation.drag.analysis.origins).  Different bed sizes are
    different points either way: they are never pooled (validation.drag.analysis.bed_sizes).
    """
    if df.empty or "engine" not in df:
        return df
    df = df.copy()
    order = finished if finished is not None else pd.Series(range(len(df)), index=df.index, dtype=float)
    notes = []
    origin = [c for c in ("version", "source_fingerprint") if c in df]
    if pool:
        return _pool_origins(df, order, origin, notes)
    for engine, group in df.groupby("engine", sort=True):
        if not origin:
            break
        ident = group[origin].astype(str).agg(" ".join, axis=1)
        if ident.nunique() > 1:
            newest = ident[order[group.index].idxmax()]
            for value in sorted(set(ident) - {newest}):
                idx = ident.index[ident == value]
                tag = str(group.loc[idx[0], origin[-1]])[:8]
                df.loc[idx, "engine"] = f"{engine} [{tag}]"
                notes.append(f"{len(idx)} {engine} run(s) by another engine identity ({value}) shown as "
                             f"'{engine} [{tag}]'")
    points = [c for c in POINT_COLUMNS if c in df]
    if "bed_key" in df and points:
        for (engine, *point), group in df.groupby(["engine", *points], sort=True, dropna=False):
            if group["bed_key"].nunique() < 2:
                continue
            newest = group.loc[order[group.index].idxmax(), "bed_key"]
            for bed in sorted(set(group["bed_key"]) - {newest}):
                idx = group.index[group["bed_key"] == bed]
                df.loc[idx, "engine"] = f"{engine} [bed {str(bed)[:8]}]"
                notes.append(f"{len(idx)} {engine} run(s) at {dict(zip(points, point))} on another bed "
                             f"({bed}) shown as '{engine} [bed {str(bed)[:8]}]'")
    for note in notes:
        log.warning("report: %s", note)
    df.attrs["separated"] = notes
    return df


def _pool_origins(df: pd.DataFrame, order: pd.Series, origin: list[str], notes: list[str]) -> pd.DataFrame:
    """:func:`separate_origins` with ``pool=True``: only the older runs of a point run twice are relabelled."""
    points = [c for c in POINT_COLUMNS if c in df]
    if points:
        for (engine, *point), group in df.groupby(["engine", *points], sort=True, dropna=False):
            if len(group) < 2:
                continue
            newest = order[group.index].idxmax()
            for idx in group.index.drop(newest):
                same = not origin or all(str(df.at[idx, c]) == str(df.at[newest, c]) for c in origin)
                tag = (f"bed {str(df.at[idx, 'bed_key'])[:8]}" if same and "bed_key" in df
                       else str(df.at[idx, origin[-1]])[:8] if origin else f"run {idx}")
                df.at[idx, "engine"] = f"{engine} [{tag}]"
                notes.append(f"1 {engine} run at {dict(zip(points, point))} also run later (that one is used) "
                             f"shown as '{engine} [{tag}]'")
    pooled = []
    if origin:
        for engine, group in df[~df["engine"].str.contains(" [", regex=False)].groupby("engine"):
            ident = group[origin].astype(str).agg(" ".join, axis=1)
            if ident.nunique() > 1:
                pooled.append(f"{engine}: runs of {ident.nunique()} engine identities pooled point by point "
                              f"({'; '.join(f'{v}: {n} run(s)' for v, n in sorted(ident.value_counts().items()))}); "
                              "each verdict names the fingerprints it rests on")
    for note in notes:
        log.warning("report: %s", note)
    for note in pooled:
        log.info("report: %s", note)
    df.attrs["separated"] = notes
    df.attrs["pooled"] = pooled
    return df


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def two_sig(x) -> str:
    """A positive quantity to two significant figures without exponent notation (wall times: 0.031, 1.5, 120)."""
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{float(f'{x:.2g}'):g}" if abs(x) >= 1e-4 or x == 0 else f"{x:.2g}"


def _legend(ax):
    """Legend outside the axes (right), so it never covers data."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def _fmt(x, ci=None, digits=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if ci is None:
        return f"{x:.{digits}g}"
    return f"{x:.{digits}g} ± {ci:.2g}" if math.isfinite(ci) else f"{x:.{digits}g} (± ∞, 2 points)"


def showcase_point(df: pd.DataFrame) -> pd.DataFrame:
    """The rows of the (R, v, θ) point run by the most engines (ties: the one closest to the median Fr)."""
    keys = ["radius", "speed", "friction_angle"]
    counts = df.groupby(keys)["engine"].nunique().rename("engines").reset_index()
    counts["distance"] = np.abs(df.groupby(keys)["froude"].first().to_numpy() - df["froude"].median())
    best = counts.sort_values(["engines", "distance"], ascending=[False, True]).iloc[0]
    return df[(df["radius"] == best["radius"]) & (df["speed"] == best["speed"])
              & (df["friction_angle"] == best["friction_angle"])]


def fig_fluctuations(df: pd.DataFrame, out: Path, path: Path) -> Path | None:
    """Stick–slip content on the showcase point, per engine: power spectrum (Welch) and the complementary
    cumulative distribution of force-drop sizes (validation/drag/fluctuations.py)."""
    from .fluctuations import MIN_DROP_FRACTION, force_drops, power_spectrum

    if df.empty:
        return None
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for _, row in showcase_point(df).iterrows():
        t, f = load_drag_series(out, row)
        keep = t > float(row["transient"])
        dt = float(np.median(np.diff(t)))
        freq, psd = power_spectrum(f[keep], dt)
        ax1.loglog(freq[1:], psd[1:], label=row["engine"])
        sizes, _ = force_drops(f[keep], dt, MIN_DROP_FRACTION * float(np.std(f[keep])))
        if len(sizes):
            s = np.sort(sizes)[::-1]
            ax2.loglog(s, np.arange(1, len(s) + 1) / len(s), drawstyle="steps-post", label=row["engine"])
    ax1.set_xlabel("frequency [Hz]")
    ax1.set_ylabel("drag PSD [N²/Hz]")
    from matplotlib.ticker import NullFormatter

    for axis in (ax2.xaxis, ax2.yaxis):        # minor labels of a short log axis overprint each other
        axis.set_minor_formatter(NullFormatter())
    ax2.set_xlabel("force-drop size ΔF [N]")
    ax2.set_ylabel("fraction of drops ≥ ΔF")
    for ax in (ax1, ax2):
        _legend(ax)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fluctuation_lines(fl: dict) -> list[str]:
    """Markdown: per-run drop statistics and spectra, then the KS test per engine pair."""
    lines = ["Force drops are maximal runs of falling samples larger than 5 % of the window's standard deviation; "
             "spectra are Welch estimates over the averaging window (validation/drag/fluctuations.py). The KS "
             "p-value assumes independent drops: engines still on one trajectory share their drops.", "",
             "| engine | R [m] | v [m/s] | θ [°] | drops | per s | mean / median / max drop [N] | mean duration [s] |"
             " PSD peak [Hz] | spectral centroid [Hz] |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in fl["runs"]:
        lines.append(f"| {r['engine']} | {r['radius']:g} | {r['speed']:g} | {r['friction_angle']:g} | {r['drops']} | "
                     f"{r['drop_rate']:.3g} | {_fmt(r['mean_drop'])} / {_fmt(r['median_drop'])} / {_fmt(r['max_drop'])} | "
                     f"{_fmt(r['mean_drop_duration'])} | {_fmt(r['spectral_peak'])} | {_fmt(r['spectral_centroid'])} |")
    if fl["pairs"]:
        lines += ["", "| engine / reference | R [m] | v [m/s] | θ [°] | drops | KS D | KS p |", "|---|---|---|---|---|---|---|"]
        for p in fl["pairs"]:
            lines.append(f"| {p['engine']} / {p['reference']} | {p['radius']:g} | {p['speed']:g} | {p['friction_angle']:g}"
                         f" | {p['drops']} / {p['reference_drops']} | {_fmt(p['ks_statistic'])} | {_fmt(p['ks_pvalue'])} |")
    return lines


def fig_history(df: pd.DataFrame, out: Path, path: Path) -> Path | None:
    """Fig. 3: instantaneous drag and its cumulative average after the transient.

    Shows the (R, v, θ) point run by the most engines (ties: the one closest to the median Fr), once per
    engine, so engines are compared on the same run.
    """
    if df.empty:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4))
    chosen = showcase_point(df)
    best = chosen.iloc[0]
    for _, row in chosen.iterrows():
        engine = row["engine"]
        t, f = load_drag_series(out, row)
        ax.plot(t, f, lw=0.5, alpha=0.5, label=f"{engine}: instantaneous")
        tc, fc = cumulative_average(t, f, float(row["transient"]))
        ax.plot(tc, fc, lw=2, label=f"{engine}: cumulative average")
    ax.axvline(float(chosen["transient"].max()), color="k", lw=0.6, ls=":", label="end of transient")
    ax.set_title(f"R = {best['radius']:g} m, v = {best['speed']:g} m/s, θ = {best['friction_angle']:g}°", fontsize=9)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("drag −F_x [N]")
    _legend(ax)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _force_panels(df, analysis, path, frictional: bool):
    """Figs. 4/5: F̄ vs Fr with 95 % error bars, one panel per θ holding every engine and R (a panel with a
    single point is not drawn), and the fitted line (Fig. 4) or √Fr form (Fig. 5) per engine and R."""
    plt = _plt()
    sub = df[(df["friction_angle"] > 0) == frictional]
    thetas = [th for th in sorted(sub["friction_angle"].unique()) if (sub["friction_angle"] == th).sum() >= 2]
    if not thetas:
        return None
    from validation.paper import PAPER_CLAIMS

    sub = sub.assign(bed_size=bed_sizes(sub))
    fig, axes = plt.subplots(len(thetas), 1, figsize=(10, 3.8 * len(thetas)), squeeze=False)
    for i, th in enumerate(thetas):
        ax = axes[i][0]
        g = sub[sub["friction_angle"] == th]
        for k, ((eng, bed, radius), gr) in enumerate(g.groupby(["engine", "bed_size", "radius"])):
            gr = gr.sort_values("froude")
            line = ax.errorbar(gr["froude"], gr["normalised_force"], yerr=gr["normalised_force_ci"],
                               fmt=MARKERS[k % len(MARKERS)], ms=4, capsize=2,
                               label=f"{eng}, {bed}, R = {radius * 1000:g} mm")
            color = line[0].get_color()
            entry = next((e for e in analysis["groups"] if e["engine"] == eng and e["friction_angle"] == th
                          and e["radius"] == radius and e.get("bed_size", bed) == bed), None)
            x = np.linspace(0, gr["froude"].max() * 1.05, 50)
            if frictional and entry and entry.get("linear_above") and "slope" in entry["linear_above"]:
                fit = entry["linear_above"]
                ax.plot(x[x >= 1], fit["intercept"] + fit["slope"] * x[x >= 1], "-", color=color, lw=1)
                ax.plot(x[x < 1], fit["intercept"] + fit["slope"] * x[x < 1], "--", color=color, lw=1)
            if not frictional and entry and entry.get("sqrt") and "sqrt" in entry["sqrt"]:
                fit = entry["sqrt"]["sqrt"]
                ax.plot(x, fit["intercept"] + fit["slope"] * np.sqrt(x), "-", color=color, lw=1)
        if frictional:
            lin = PAPER_CLAIMS["linear_above"]
            ax.axvline(lin.values["fr_split"], color="0.4", lw=0.8, ls=":",
                       label=f"paper (Fig. 4): linear above Fr ~ {lin.values['fr_split']:g}, "
                             f"R² > {lin.values['r2_min']:g}\n(no slope or intercept printed)")
        else:
            sq = PAPER_CLAIMS["frictionless_sqrt"]
            ax.plot([], [], " ", label=f"paper (Fig. 5): {sq.stated}\n(no constants printed)")
        ax.set_title(f"θ = {th:g}° (95 % intervals)", fontsize=9)
        ax.set_xlabel("Fr = 2v/√(gR)")
        ax.set_ylabel("F̄ = F / (m̄ g)")
        _legend(ax)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def kappa_ci(df: pd.DataFrame) -> np.ndarray:
    """95 % half-width of κ = n₀/n from the interval on n (δκ = κ δn / n); Z's error is neglected."""
    return (df["kappa"] * df["contacts_ci"] / df["contacts"]).to_numpy(float)


def power_ci(df: pd.DataFrame) -> np.ndarray:
    """95 % half-width of F √(gR)/n from those on F and n, combined in quadrature."""
    rel = np.hypot(df["mean_force_ci"] / df["mean_force"], df["contacts_ci"] / df["contacts"])
    return (df["power_per_contact"].abs() * rel).to_numpy(float)


def fig_kappa(df, path):
    """Fig. 6: κ vs Fr with 95 % error bars and the paper's 1 + Fr/5 (not drawn for a single point)."""
    plt = _plt()
    if len(df) < 2:
        return None
    from validation.paper import PAPER_CLAIMS

    paper = PAPER_CLAIMS["kappa"]
    fig, ax = plt.subplots(figsize=(10, 4))
    for k, ((eng, bed, th), g) in enumerate(df.assign(bed_size=bed_sizes(df)).groupby(["engine", "bed_size", "friction_angle"])):
        ax.errorbar(g["froude"], g["kappa"], yerr=kappa_ci(g), fmt=MARKERS[k % len(MARKERS)], capsize=2,
                    label=f"{eng}, {bed}, θ = {th:g}°")
    x = np.linspace(0, df["froude"].max() * 1.05, 20)
    ax.plot(x, paper.values["intercept"] + paper.values["slope"] * x, "k-",
            label=f"paper (Fig. 6): {paper.stated}")
    ax.set_xlabel("Fr")
    ax.set_ylabel("κ = Z (R+r)² / (n 2√3 r²)")
    _legend(ax)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fig_power(df, analysis, path):
    """Fig. 7: F √(gR)/n vs v with 95 % error bars and the fitted α + βv (not drawn for a single point)."""
    plt = _plt()
    if len(df) < 2:
        return None
    from validation.paper import PAPER_CLAIMS

    paper = PAPER_CLAIMS["power"]
    fig, ax = plt.subplots(figsize=(10, 4))
    for k, ((eng, bed, th), g) in enumerate(df.assign(bed_size=bed_sizes(df)).groupby(["engine", "bed_size", "friction_angle"])):
        line = ax.errorbar(g["speed"], g["power_per_contact"], yerr=power_ci(g), fmt=MARKERS[k % len(MARKERS)],
                           capsize=2, label=f"{eng}, {bed}, θ = {th:g}°")[0]
        entry = next((e for e in analysis["power"] if e["engine"] == eng and e["friction_angle"] == th
                      and e.get("bed_size", bed) == bed), None)
        if entry and entry.get("fit") and "slope" in entry["fit"]:
            x = np.linspace(0, g["speed"].max() * 1.05, 20)
            ax.plot(x, entry["fit"]["intercept"] + entry["fit"]["slope"] * x, "-", color=line.get_color(), lw=1)
    ax.plot([], [], " ", label=f"paper (Fig. 7, Eq. 7): {paper.stated}\n(no α or β printed)")
    ax.set_xlabel("v [m/s]")
    ax.set_ylabel("F √(gR) / n [W]")
    _legend(ax)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fig_cross(cross: pd.DataFrame, path):
    """Cross-engine drag ratios per engine pair: the unpaired ratio of means and, beside it (shifted right),
    the paired ratio, each with its 95 % interval; a second panel shows the paired intervals alone, since
    they are often too narrow to see on the first panel's scale."""
    if cross.empty:
        return None
    plt = _plt()
    has_paired = "paired_ratio" in cross and cross["paired_ratio"].notna().any()
    fig, axes = plt.subplots(1, 2 if has_paired else 1, figsize=(11 if has_paired else 7, 4), squeeze=False)
    span = float(np.ptp(cross["froude"])) if len(cross) > 1 else 0.0
    dx = 0.015 * (span or 1.0)
    for k, ((eng, ref), g) in enumerate(cross.groupby(["engine", "reference"])):
        off = (k - 0.5 * (cross.groupby(["engine", "reference"]).ngroups - 1)) * 3 * dx
        line = axes[0][0].errorbar(g["froude"] + off, g["ratio"], yerr=g["ratio_ci"], fmt=MARKERS[k % len(MARKERS)],
                                   mfc="none", capsize=3, label=f"{eng} / {ref}: unpaired")[0]
        if has_paired:
            for ax, lab in ((axes[0][0], ": paired"), (axes[0][1], "")):
                ax.errorbar(g["froude"] + off + (dx if ax is axes[0][0] else 0), g["paired_ratio"],
                            yerr=g["paired_ratio_ci"], fmt=MARKERS[k % len(MARKERS)], color=line.get_color(),
                            capsize=3, label=f"{eng} / {ref}: paired" if lab else f"{eng} / {ref}")
    for ax, title in zip(axes[0], ("unpaired and paired", "paired only")):
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_xlabel("Fr (engine pairs offset for legibility)")
        ax.set_ylabel("mean drag ratio (95 % interval)")
        ax.set_title(title, fontsize=9)
        _legend(ax)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def gate(verdict: str, entries) -> str:
    """A decided verdict becomes ``inconclusive`` when any fit it rests on holds an unconverged or drifting
    mean (counts from analysis.unsettled); "not tested" and already-inconclusive verdicts pass through."""
    unconv = sum(int(e.get("unconverged", 0)) for e in entries)
    drift = sum(int(e.get("drifting", 0)) for e in entries)
    if not (unconv or drift) or verdict.startswith(("not tested", "inconclusive")):
        return verdict
    parts = [f"{unconv} unconverged" if unconv else "", f"{drift} drifting" if drift else ""]
    return f"inconclusive (would be '{verdict}'; rests on {' and '.join(p for p in parts if p)} means)"


class Claim(NamedTuple):
    """One paper claim's verdict on one bed size: the claim, the verdict, the measured numbers with their
    intervals, what the paper states (validation/data/paper_figures.yaml) and the engine sources it rests on."""
    claim: str
    verdict: str
    numbers: str
    paper: str
    rests_on: str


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


def claims(df: pd.DataFrame, analysis: dict, bed: str | None = None) -> list[Claim]:
    """The paper's claims, each with its verdict on one bed size (``bed``: a :func:`bed_sizes` label; None
    when the table holds a single bed size — ValueError when it holds more: verdicts are never pooled)."""
    from validation.paper import PAPER_CLAIMS

    df, analysis = _one_bed(df, analysis, bed)
    paper = {k: c.summary() for k, c in PAPER_CLAIMS.items()}
    lin = PAPER_CLAIMS["linear_above"].values
    out: list[Claim] = []

    def add(key, text, verdict, nums, entries=()):
        out.append(Claim(text, verdict, nums, paper.get(key, ""), rests_on(entries)))

    fr_groups = [g for g in analysis["groups"] if g["friction_angle"] > 0]
    fl_groups = [g for g in analysis["groups"] if g["friction_angle"] == 0]
    # 1. linear above Fr = 1, R² > 0.99 (Sec. III, Fig. 4)
    text = f"Frictional beds: F̄ linear in Fr above Fr = {lin['fr_split']:g} with R² > {lin['r2_min']:g}"
    lines = [g for g in fr_groups if g.get("linear_above") and "r2" in g["linear_above"]]
    if lines:
        decisive = [g for g in lines if g["linear_above"]["n"] >= 3]
        ok = [g for g in decisive if g["linear_above"]["r2"] > lin["r2_min"]]
        nums = "; ".join(f"{g['engine']} θ={g['friction_angle']:g}° R={g['radius']:g}: slope "
                         f"{_fmt(g['linear_above']['slope'], g['linear_above']['slope_ci'])}, intercept "
                         f"{_fmt(g['linear_above']['intercept'], g['linear_above']['intercept_ci'])}, "
                         f"R² = {g['linear_above']['r2']:.4f} (n = {g['linear_above']['n']})" for g in lines)
        verdict = (f"not tested (fewer than 3 points above Fr = {lin['fr_split']:g})" if not decisive else "reproduced"
                   if len(ok) == len(decisive) else ("partly" if ok else "not reproduced"))
        add("linear_above", text, gate(verdict, lines), nums, lines)
    else:
        add("linear_above", text, "not tested", f"fewer than 2 frictional points with Fr ≥ {lin['fr_split']:g}")
    # 2. plateau below Fr = 1 in frictional beds
    text = "Frictional beds: plateau below Fr = 1 (slope there < half the slope above)"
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
        add("plateau", text, gate(verdict, pl), nums, pl)
    else:
        add("plateau", text, "not tested", "fewer than 2 points below Fr = 1")
    # 3. frictionless: no plateau, sqrt form (Fig. 5)
    sq = [g for g in fl_groups if g.get("sqrt") and "sqrt" in g["sqrt"]]
    text = "Frictionless bed: F̄ − c ∝ √Fr (and better than a straight line)"
    if sq:
        nums = "; ".join(f"{g['engine']} R={g['radius']:g}: slope below Fr = 1 "
                         + (f"{_fmt(g['plateau']['below']['slope'], g['plateau']['below']['slope_ci'])}"
                            if "below" in g["plateau"] else "n/a")
                         + (f" vs above {_fmt(g['plateau']['above']['slope'], g['plateau']['above']['slope_ci'])}"
                            if "above" in g["plateau"] else "")
                         + f" (plateau: {g['plateau'].get('plateau')})" for g in sq)
        decided = [g for g in sq if g["plateau"].get("plateau") is not None]
        ok = [g for g in decided if g["plateau"]["plateau"] is False]
        add("frictionless_no_plateau", "Frictionless bed: no plateau below Fr = 1",
            gate("inconclusive" if not decided else "reproduced" if len(ok) == len(decided)
                 else ("partly" if ok else "not reproduced"), sq), nums, sq)
        nums = "; ".join(f"{g['engine']} R={g['radius']:g}: F̄ = {_fmt(g['sqrt']['sqrt']['intercept'])} + "
                         f"{_fmt(g['sqrt']['sqrt']['slope'], g['sqrt']['sqrt']['slope_ci'])}·√Fr, R² = "
                         f"{g['sqrt']['sqrt']['r2']:.4f}; straight line in Fr: R² = {g['sqrt']['linear']['r2']:.4f}"
                         for g in sq)
        fits = [g for g in sq if g["sqrt"]["sqrt"]["r2"] > 0.95 and g["sqrt"]["sqrt"]["slope"] > 0]
        better = [g for g in fits if g["sqrt"]["sqrt_better"]]
        verdict = ("reproduced" if len(better) == len(sq) else
                   "partly (the √Fr form fits, but a straight line in Fr fits better)" if fits else "not reproduced")
        add("frictionless_sqrt", text, gate(verdict, sq), nums, sq)
    else:
        add("frictionless_sqrt", text, "not tested", "no frictionless points")
    # 4. nonzero drag as Fr → 0
    fits4 = [(g, g["sqrt"]["sqrt"] if g["friction_angle"] == 0 else (g["linear_above"] or {}))
             for g in analysis["groups"] if g.get("sqrt") and "sqrt" in g["sqrt"]]
    ints = [(g, f["intercept"], f.get("intercept_ci", math.inf)) for g, f in fits4
            if f.get("intercept") is not None and math.isfinite(f["intercept"])]
    if ints:
        # decided only beyond the intercept's interval (a two-point line has none)
        if any(c + ci < 0 for _, c, ci in ints):
            verdict = "not reproduced"
        elif all(c - ci > 0 for _, c, ci in ints):
            verdict = "reproduced"
        else:
            verdict = ("inconclusive (2 points: no interval)" if all(not math.isfinite(ci) for _, _, ci in ints)
                       else "inconclusive (an intercept's interval includes 0)")
        add("nonzero_intercept", "Nonzero drag as Fr → 0 (fitted intercept > 0 beyond its interval)",
            gate(verdict, [g for g, _, _ in ints]),
            "; ".join(f"{g['engine']} θ={g['friction_angle']:g}° R={g['radius']:g}: {_fmt(c, ci)}" for g, c, ci in ints),
            [g for g, _, _ in ints])
    # 5. kappa (Fig. 6)
    kp = PAPER_CLAIMS["kappa"].values
    text = f"κ = {kp['intercept']:g} + {kp['slope']:g}·Fr (Fig. 6; κ by Eq. 6 as printed)"
    ks = [k for k in analysis["kappa"] if k.get("fit") and "fit" in k["fit"]]
    if ks:
        nums = "; ".join(f"{k['engine']} θ={k['friction_angle']:g}°: κ = {_fmt(k['fit']['fit']['intercept'], k['fit']['fit']['intercept_ci'])}"
                         f" + {_fmt(k['fit']['fit']['slope'], k['fit']['fit']['slope_ci'])}·Fr, RMS from the paper's "
                         f"line = {k['fit']['rms_from_paper']:.3g}" for k in ks)
        ks = [k for k in ks if math.isfinite(k["fit"]["fit"]["slope_ci"])] or ks
        ok = [k for k in ks if k["fit"]["intercept_is_1"] and k["fit"]["slope_is_0.2"]
              and math.isfinite(k["fit"]["fit"]["slope_ci"])]
        verdict = ("inconclusive (2 points: no interval)" if not math.isfinite(ks[0]["fit"]["fit"]["slope_ci"])
                   else "reproduced" if len(ok) == len(ks) else ("partly" if ok else "not reproduced"))
        add("kappa", text, gate(verdict, ks), nums, ks)
    # 6. power per contact (Fig. 7, Eq. 7)
    ps = [p for p in analysis["power"] if p.get("fit") and "slope" in p["fit"]]
    if ps:
        nums = "; ".join(f"{p['engine']} θ={p['friction_angle']:g}°: α = {_fmt(p['fit']['intercept'], p['fit']['intercept_ci'])} W,"
                         f" β = {_fmt(p['fit']['slope'], p['fit']['slope_ci'])} N, R² = {p['fit']['r2']:.4f}" for p in ps)
        # a two-point line has no interval on α or β: "beyond their intervals" cannot be decided from it
        decided = [p for p in ps if math.isfinite(p["fit"]["slope_ci"]) and math.isfinite(p["fit"]["intercept_ci"])]
        ok = [p for p in decided if p["fit"]["r2"] > 0.95 and p["fit"]["slope"] - p["fit"]["slope_ci"] > 0
              and p["fit"]["intercept"] - p["fit"]["intercept_ci"] > 0]
        if not decided:
            verdict = "inconclusive (2 points: no interval)"
        elif len(ok) < len(decided):
            verdict = "partly" if ok else "not reproduced"
        elif len(decided) < len(ps):
            verdict = f"inconclusive ({len(ps) - len(decided)} of {len(ps)} fits have 2 points: no interval)"
        else:
            verdict = "reproduced"
        add("power", "F√(gR)/n = α + βv (R² > 0.95), α > 0 and β > 0 beyond their intervals, every θ (θ = 0 included)",
            gate(verdict, decided or ps), nums, ps)
    # 7. convergence and stationarity of the means
    if not df.empty:
        conv = int(df["converged"].sum())
        drift = int(df["drifting"].sum()) if "drifting" in df else 0
        every = [origins(df)]
        add("", "(method) every mean converged: window ≥ 30 autocorrelation times",
            "yes" if conv == len(df) else "no", f"{conv} of {len(df)} runs converged; verdicts resting on "
            "the others are inconclusive", every)
        add("", "(method) no run drifts: first- and second-half means agree within their combined error",
            "yes" if drift == 0 else "no", f"{drift} of {len(df)} runs drifting", every)
    return out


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


def cross_engine_lines(cross: pd.DataFrame) -> list[str]:
    """Markdown: per engine pair, the unpaired ratio of independent means beside the paired statistics."""
    lines = ["Unpaired: ratio of the two runs' means, each with its own interval (delta method, Welch dof). "
             "Paired: the same two runs compared sample by sample at matched times over the same window — the "
             "ratio's interval carries their covariance (validation/drag/paired.py). Pairing is sharp only while "
             "the trajectories track each other: the decorrelation time is when the running RMS difference first "
             "exceeds half the drag's standard deviation (\"> T\": never within the run of length T).", "",
             "| engine / reference | what differs | R [m] | v [m/s] | θ [°] | Fr | drag [N] | reference drag [N] | unpaired ratio |"
             " intervals overlap | paired ratio | paired difference [N] | interval gain | trace correlation |"
             " RMS difference [N] | decorrelation time [s] | n (engine / ref) | wall s (engine / ref) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in cross.to_dict("records"):
        paired = "paired_ratio" in r and r["paired_ratio"] is not None and math.isfinite(r["paired_ratio"])
        if paired:
            dec = (f"{r['decorrelation_time']:.3g}" if r["decorrelated"] else f"> {r['decorrelation_time']:.3g}")
            pcols = (f"{r['paired_ratio']:.5g} ± {r['paired_ratio_ci']:.2g} | "
                     f"{_fmt(r['paired_difference'], r['paired_difference_ci'])} | {r['interval_gain']:.3g}× | "
                     f"{r['trace_correlation']:.4f} | {r['rms_difference']:.3g} | {dec}")
        else:
            pcols = "n/a | n/a | n/a | n/a | n/a | n/a"
        lines.append(f"| {r['engine']} / {r['reference']} | {r.get('comparison', 'unknown')} | {r['radius']:g} | {r['speed']:g} | {r['friction_angle']:g} | "
                     f"{r['froude']:.3g} | {_fmt(r['force'], r['force_ci'])} | "
                     f"{_fmt(r['reference_force'], r['reference_force_ci'])} | {_fmt(r['ratio'], r['ratio_ci'])}"
                     f"{'' if r['converged'] else ' (unconverged)'} | {'yes' if r['overlap'] else 'no'} | {pcols} | "
                     f"{r['contacts']:.3g} / {r['reference_contacts']:.3g} | "
                     f"{two_sig(r['wall_time'])} / {two_sig(r['reference_wall_time'])} |")
    return lines


_VERDICT_WORDS = {"same": "the same drag", "different": "different drag", "undecided": "undecided at ± 2 %"}


def verdict_lines(cross: pd.DataFrame) -> list[str]:
    """Markdown bullets: per engine pair, do the two compute the same drag on this bed (paired, at 2 %)?"""
    if "verdict" not in cross:
        return []
    lines = ["On one trajectory, paired over the run's window (the paired ratio's 95 % interval must exclude 1 "
             "for \"different\", and be narrower than ± 2 % and contain 1 for \"the same\"; valid while the "
             "traces track each other, see the decorrelation times below):", ""]
    for r in cross.to_dict("records"):
        if not isinstance(r.get("verdict"), str):
            continue
        lines.append(f"- {r['engine']} vs {r['reference']} ({r['comparison']}; R = {r['radius']:g} m, v = "
                     f"{r['speed']:g} m/s, θ = {r['friction_angle']:g}°): **{_VERDICT_WORDS[r['verdict']]}** — paired ratio "
                     f"{r['paired_ratio']:.5g} ± {r['paired_ratio_ci']:.2g} (unpaired {_fmt(r['ratio'], r['ratio_ci'])})")
    return lines + [""]


#: per branch comparison, the keys a --json consumer gets
BRANCH_JSON_KEYS = ("engine", "reference", "comparison", "radius", "speed", "friction_angle", "froude", "branches",
                    "ratio", "ratio_ci", "difference", "difference_ci", "unpaired_ratio_ci", "verdict")


def branch_verdict_lines(studies: list[dict]) -> list[str]:
    """Markdown bullets: per engine pair, the steady-state verdict from paired branches (branches.py)."""
    if not studies:
        return []
    lines = ["Steady state, paired branches (every engine restarted from K states of one reference run, each "
             "for a window shorter than the engines' decorrelation time; the ratio of the branch means has K − 1 "
             "degrees of freedom; \"the same\" needs a 95 % interval narrower than ± 2 % that contains 1, "
             "\"different\" one that excludes 1):", ""]
    for st in studies:
        for c in st["comparisons"]:
            where = f"`{st['preset']}`, " if st.get("preset") else ""
            lines.append(f"- {c['engine']} vs {c['reference']} ({c['comparison']}; {where}R = {st['radius']:g} m, v = "
                         f"{st['speed']:g} m/s, θ = {st['friction_angle']:g}°): **{_VERDICT_WORDS[c['verdict']]}** — "
                         f"ratio {c['ratio']:.5g} ± {c['ratio_ci']:.2g} over {c['branches']} branches of "
                         f"{st['window']:g} s (the same branches unpaired: ± {c['unpaired_ratio_ci']:.2g})")
        cpu = ", ".join(f"{e} {two_sig(t)} s" for e, t in st["cpu_time"].items())
        lines.append(f"- cost: {st['count']} branches {st['spacing']:g} s apart; engine time {cpu}; chain "
                     f"{two_sig(st['chain_wall_time'])} s; study {two_sig(st.get('wall_time'))} s")
    return lines + [""]


def branch_summaries(out: str | os.PathLike) -> list[dict]:
    """Per branch comparison, the :data:`BRANCH_JSON_KEYS` (for ``--json``)."""
    return [{**{k: st.get(k) for k in ("radius", "speed", "friction_angle", "froude")},
             **{k: c.get(k) for k in BRANCH_JSON_KEYS if k in c}}
            for st in load_branch_studies(out) for c in st["comparisons"]]


def pair_summaries(out: str | os.PathLike) -> list[dict]:
    """Per engine pair, the :data:`PAIR_JSON_KEYS` of ``out/report/analysis.json`` (for ``--json``)."""
    analysis = json.loads((Path(out) / "report" / "analysis.json").read_text())

    def plain(v):                                  # JSON has no infinity or NaN: null instead
        return None if isinstance(v, float) and not math.isfinite(v) else v

    return [{k: plain(r.get(k)) for k in PAIR_JSON_KEYS} for r in analysis.get("cross_engine", [])]


def target_lines(df: pd.DataFrame) -> list[str]:
    """Markdown: the adaptive run length of every run that had a target (``--target-ci``), [] when none."""
    if "target_ci" not in df or not (df["target_ci"].fillna(0) > 0).any():
        return []
    lines = ["Each reference-engine run stopped once the 95 % half-width of its mean drag was below the target "
             "fraction of the mean (checked at a fixed cadence of simulated time, and only once the window held "
             "30 autocorrelation times), or at the set-up's duration. YADE, LIGGGHTS and LAMMPS cannot check "
             "their samples while they run: they ran the full duration, so **the target is reference-only**.", "",
             "| engine | θ [°] | R [m] | v [m/s] | Fr | target | achieved half-width | simulated time [s] (of) | "
             "stopped by the target | wall s |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in df[df["target_ci"].fillna(0) > 0].to_dict("records"):
        how = ("yes" if r["target_reached"] else "no (duration reached)") if r["target_applied"] else \
            "no (reference-only target)"
        lines.append(f"| {r['engine']} | {r['friction_angle']:g} | {r['radius']:g} | {r['speed']:g} | {r['froude']:.3g} | "
                     f"±{r['target_ci']:.1%} | ±{r['achieved_ci']:.2%} | {r['simulated_time']:.3g} "
                     f"({r['planned_time']:.3g}) | {how} | {two_sig(r['wall_time'])} |")
    return lines + [""]




def _short(verdict: str) -> str:
    """A verdict's first words for the per-bed matrix (the block below gives it in full)."""
    for head in ("not reproduced", "reproduced", "partly", "inconclusive", "not tested", "yes", "no"):
        if verdict.startswith(head):
            return head
    return verdict


def claims_lines(per_bed: dict[str, list[Claim]], runs: dict[str, int]) -> list[str]:
    """Markdown: one verdict per paper claim and bed size (a column per bed, smallest first), then per bed the
    verdicts in full with the numbers, their 95 % intervals, the paper's statement and the sources used."""
    beds = list(per_bed)
    if not beds:
        return []
    names = list(dict.fromkeys(c.claim for cl in per_bed.values() for c in cl))
    paper = {c.claim: c.paper for cl in per_bed.values() for c in cl}
    lines = ["Each bed size is judged on its own runs: points of different beds are never fitted together (the "
             "paper warns that much smaller domains accumulate net motion, Sec. II).", "",
             "| claim | paper | " + " | ".join(f"{b} ({runs.get(b, 0)} run{'' if runs.get(b, 0) == 1 else 's'})"
                                              for b in beds) + " |",
             "|---|---|" + "---|" * len(beds)]
    for name in names:
        cells = []
        for b in beds:
            c = next((c for c in per_bed[b] if c.claim == name), None)
            cells.append(_short(c.verdict) if c else "not tested")
        lines.append(f"| {name} | {paper.get(name) or '—'} | " + " | ".join(cells) + " |")
    for b in beds:
        lines += ["", f"### {b}", "", "| claim | verdict | numbers (95 % intervals) | runs by kernel (fingerprint) |",
                  "|---|---|---|---|"]
        lines += [f"| {c.claim} | {c.verdict} | {c.numbers} | {c.rests_on or '—'} |" for c in per_bed[b]]
    return lines


def paper_lines() -> list[str]:
    """Markdown: what the paper states about each claim (validation/data/paper_figures.yaml), with provenance."""
    from validation.paper import CLAIMS_FILE, NOT_GIVEN, PAPER_CLAIMS

    lines = [f"From validation/{CLAIMS_FILE.parent.name}/{CLAIMS_FILE.name} (Hilton & Tordesillas, PRE 88, 062203 (2013)). "
             f"The paper prints no data table and no fitted slope, intercept, α or β; where it gives no number the "
             f"report says \"{NOT_GIVEN}\". Its figures are not digitised here.", "",
             "| claim | stated for | where | the paper's words | numbers | compared how |", "|---|---|---|---|---|---|"]
    for c in PAPER_CLAIMS.values():
        nums = ", ".join(f"{k} = {v:g}" for k, v in c.values.items())
        if c.not_given:
            nums = "; ".join(p for p in (nums, f"{', '.join(c.not_given)}: {NOT_GIVEN}") if p)
        lines.append(f"| {c.name} | {c.applies_to} | {c.where} | “{c.quote}” | {nums or NOT_GIVEN} | {c.tolerance}"
                     f"{' — ' + c.note if c.note else ''} |")
    return lines


def finite_size(df: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """The finite-size study from the table's own rows (validation.studies.cost.size_beds / size_rows: the
    same table ``dragbench cost --study drag-size`` builds from a fresh sweep): per bed of the study, smallest
    first, each run at θ = 15°, Fr = 0.5, 1, 2 with particles, steps, wall time, its interval and the largest
    bed's comparison; a bed without runs is "not run yet" (or refused by its preset).  The study's radius comes
    first; rows at other radii of that point set are listed apart, each against its own largest bed.  Returns
    (tidy frame for the CSV, Markdown lines)."""
    from validation.studies.cost import (SIZE_BEDS, SIZE_FRICTION, SIZE_FROUDE, SIZE_RADIUS, size_beds,
                                         size_point_refused, size_rows)

    plain = df[~df["engine"].astype(str).str.contains(" [", regex=False)] if not df.empty else df
    rows = plain.to_dict("records")
    others = sorted({float(r["radius"]) for r in rows
                     if any(size_beds([r], radius=float(r["radius"])).values())} - {SIZE_RADIUS})
    frames = []
    lines = [f"The finite-size point set: θ = {SIZE_FRICTION:g}°, Fr = {', '.join(f'{f:g}' for f in SIZE_FROUDE)} on the "
             f"beds {', '.join(f'`{b}`' for b in SIZE_BEDS)} (smallest first), each against the largest bed measured "
             "(signed relative difference F/F_largest − 1 with its 95 % half-width, the two runs taken as independent; "
             "\"reference\" on the largest bed itself). Built from the stored runs by the same code as "
             "`dragbench cost --study drag-size` (validation/studies/cost.py, size_rows); also in "
             "`finite_size.csv`. Wall time and steps are per run; a run's interval is its 95 % half-width."]
    for radius in [SIZE_RADIUS, *others]:
        engines = sorted({r["engine"] for r in rows if any(size_beds([r], radius=radius).values())}) or ["reference"]
        for engine in engines:
            beds = size_beds([r for r in rows if r["engine"] == engine], radius=radius)
            table = pd.DataFrame(size_rows(engine, beds))
            title = (f"R = {radius:g} m (the study's radius), {engine}" if radius == SIZE_RADIUS else
                     f"R = {radius:g} m ({engine}; not the study's R = {SIZE_RADIUS:g} m: listed apart)")
            lines += ["", f"### {title}", "",
                      "| bed | box [m²] | particles | Fr | mean drag F [N] ± 95 % | F vs largest bed | κ | κ vs largest bed "
                      "| converged | steps | wall s per run | kernel |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
            missing = []
            for name in SIZE_BEDS:
                sub = table[table["bed"] == name] if not table.empty else table
                if sub.empty and radius != SIZE_RADIUS:
                    continue                # another radius: only what was run
                if sub.empty:
                    why = size_point_refused(name, radius)
                    status = f"refused by the preset: {why}" if why else "not run yet"
                    area = SIZE_BEDS[name].box_x * SIZE_BEDS[name].box_y
                    lines.append(f"| {name} | {area:g} | — | — | {status} | | | | | | | |")
                    missing.append({"study": "drag-size", "engine": engine, "bed": name, "knob_value": area,
                                    "status": status})
                    continue
                drag = sub[sub["quantity"] == "mean_drag"].set_index("froude")
                kap = sub[sub["quantity"] == "kappa"].set_index("froude")
                for fr, d in drag.iterrows():
                    k = kap.loc[fr]
                    lines.append(f"| {name} | {d['knob_value']:g} | {d['particles']} | {fr:.3g} | "
                                 f"{_fmt(d['value'], d['interval'])} | {_versus(d)} | {k['value']:.3g} | "
                                 f"{_versus(k)} | {'yes' if d['converged'] else 'no'} | {d['steps']} | "
                                 f"{two_sig(d['wall_time'])} | {str(d['source_fingerprint'])[:8] or '—'} |")
            if not table.empty:
                fits = table[table["quantity"] == "fit_slope"]
                lines += ["", "| bed | fit slope dF̄/dFr (least squares over the Fr both it and the largest bed ran) "
                          "| over Fr | vs largest bed | wall s, all its runs |", "|---|---|---|---|---|"]
                lines += [f"| {r['bed']} | {_fmt(r['value'])} | {r.get('fit_points') or '—'} | {_versus(r)} | "
                          f"{two_sig(r['wall_time'])} |"
                          for r in fits.to_dict("records")]
            frames.append(pd.concat([table.assign(status="measured"), pd.DataFrame(missing)], ignore_index=True)
                          .assign(radius=radius))
    return (pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()), lines


def _versus(row) -> str:
    """A bed's value against the largest bed's: "−45.0 % ± 2.6 %" (signed, with its 95 % half-width where
    known), "reference" on the largest bed's own rows, "—" where nothing is compared."""
    if bool(row.get("is_reference", False)) and math.isfinite(float(row.get("difference", math.nan))):
        return "reference"
    diff = float(row.get("difference", math.nan))
    if not math.isfinite(diff):
        return "—"
    ci = float(row.get("difference_ci", math.nan))
    return f"{100 * diff:+.1f} %" + (f" ± {100 * ci:.1f} %" if math.isfinite(ci) else "")


def bed_table(df: pd.DataFrame, cache_dir: Path) -> list[str]:
    """Markdown rows describing each bed used (settling outcome, surface, intruder depth)."""
    lines = []
    for key in sorted(df["bed_key"].unique()):
        path = cache_dir / "beds" / key / "bed.json"
        if not path.exists():
            lines.append(f"| {key} | (bed not in {cache_dir}) | | | | | | | | |")
            continue
        b = json.loads(path.read_text())
        met = "yes" if b.get("stopped") else "no (time cap)"
        lines.append(f"| {key} | {b['setup']['friction_angle']:g} | {b['setup']['intruder_radius']:g} | "
                     f"{b['free_grains']} | {b['settle_time']:.3g} | {b['ke_per_grain']:.2g} / {b['ke_threshold']:.2g} "
                     f"({met}) | {b['surface_height']:.3f} | {b['intruder_depth']:.3f} | {b['coordination']:.3g} | "
                     f"{str(b.get('scene_hash') or '—')[:12]} |")
    return lines


def build_report(out: str | os.PathLike, cache_dir: str | os.PathLike | None = None) -> Path:
    """Rebuild ``out/report`` from the finished jobs (beds described from ``cache_dir``, default out/cache)."""
    out = Path(out)
    cache_dir = Path(cache_dir) if cache_dir else out / "cache"
    rep = out / "report"
    rep.mkdir(parents=True, exist_ok=True)
    df = results_table(out)
    analysis = analyse(df, paired=paired_table(out, df))
    analysis["fluctuations"] = fluctuation_table(out, df)
    atomic_write_bytes(rep / "results.csv", df.to_csv(index=False).encode())
    try:
        import io

        import pyarrow  # noqa: F401

        buf = io.BytesIO()
        df.to_parquet(buf, index=False)
        atomic_write_bytes(rep / "results.parquet", buf.getvalue())
    except ImportError:
        log.info("report: pyarrow not installed; no Parquet table")
    atomic_write_bytes(rep / "analysis.json", json.dumps(analysis, indent=2, default=float).encode())
    if not df.empty:
        sizes, size_lines = finite_size(df)
        atomic_write_bytes(rep / "finite_size.csv", sizes.to_csv(index=False).encode())
    cross = pd.DataFrame(analysis["cross_engine"])
    figs = {
        "Fig. 3 — drag history and cumulative average": fig_history(df, out, rep / "fig3_force_history.png"),
        "Fig. 4 — F̄ vs Fr, frictional": _force_panels(df, analysis, rep / "fig4_force_frictional.png", True),
        "Fig. 5 — F̄ vs Fr, frictionless": _force_panels(df, analysis, rep / "fig5_force_frictionless.png", False),
        "Fig. 6 — κ vs Fr": fig_kappa(df, rep / "fig6_kappa.png"),
        "Fig. 7 — power per contact vs v": fig_power(df, analysis, rep / "fig7_power.png"),
        "Cross-engine drag ratios": fig_cross(cross, rep / "cross_engine.png"),
        "Drag fluctuations — spectra and force drops": fig_fluctuations(df, out, rep / "fluctuations.png"),
    }
    lines = [f"# Intruder drag: {'campaign report (results store)' if (out / 'store.json').exists() else 'sweep report'}", ""]
    top = branch_verdict_lines(load_branch_studies(out)) + ([] if cross.empty else verdict_lines(cross))
    if top:
        lines += ["## Verdicts: do the engines compute the same drag on the same bed?", ""] + top
    if df.attrs.get("separated"):
        lines += ["## Runs kept apart", "", "These runs were not pooled with the others of their engine:", ""]
        lines += [f"- {note}" for note in df.attrs["separated"]] + [""]
    if df.attrs.get("pooled"):
        lines += ["## Engine identities pooled", "", "A results store's campaign outlives kernel versions (the "
                  "physics the same to round-off): these engines' runs of different identities are fitted together, "
                  "point by point, and each verdict below names the fingerprints it rests on:", ""]
        lines += [f"- {note}" for note in df.attrs["pooled"]] + [""]
    if df.empty:
        lines += ["No finished jobs under this directory."]
    else:
        lines += [f"{len(df)} finished runs; engines: {', '.join(sorted(df['engine'].unique()))}; presets: "
                  f"{', '.join(sorted(df['preset'].unique()))}.",
                  "",
                  "F̄ = F/(m̄ g) with m̄ g = (4/3)πr̄³ρg, the mean grain weight (the paper prints F/(4πρr²), "
                  "which has units m²/s² and is not dimensionless). Drag = −⟨F_x⟩ over the averaging window; "
                  "intervals are 95 % Student t, from the more conservative of block averaging and Sokal's "
                  "integrated autocorrelation time of the correlated samples; a mean is unconverged when its window "
                  "holds fewer than 30 autocorrelation times τ, and a claim resting on one is inconclusive. "
                  "κ uses Eq. 6 as printed, "
                  "κ = Z(R+r)²/(n·2√3 r²), which equals 1 in the paper's stated static limit.", "",
                  "## Paper claims, per bed size", ""]
        runs = bed_sizes(df).value_counts().to_dict()
        lines += claims_lines(bed_claims(df, analysis), runs)
        lines += ["", "## What the paper states", ""] + paper_lines()
        lines += ["", "## What bed size costs", ""] + size_lines
        lines += ["", "## Cross-engine comparison", ""]
        if cross.empty:
            lines.append("No point was run on more than one engine.")
        else:
            lines += cross_engine_lines(cross)
        adaptive = target_lines(df)
        if adaptive:
            lines += ["", "## Adaptive run length", ""] + adaptive
        lines += ["", "## Fluctuations", ""] + fluctuation_lines(analysis["fluctuations"])
        lines += ["", "## Runs", "", "| engine | bed | bed key | kernel | θ [°] | R [m] | v [m/s] | Fr | F̄ | n | Z | κ | F√(gR)/n [W] |"
                  " τ [samples] | converged | first / second half drag [N] | drifting | transient [s] (travel [m]) |"
                  " window [s] | wall s |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        beds = bed_sizes(df)
        for i, r in zip(df.index, df.itertuples()):
            lines.append(f"| {r.engine} | {beds[i]} | {str(getattr(r, 'bed_key', '') or '—')[:8]} | "
                         f"{str(getattr(r, 'source_fingerprint', '') or '—')[:8]} | "
                         f"{r.friction_angle:g} | {r.radius:g} | {r.speed:g} | {r.froude:.3g} | "
                         f"{_fmt(r.normalised_force, r.normalised_force_ci)} | {r.contacts:.3g} | {r.coordination:.3g} | "
                         f"{r.kappa:.3g} | {r.power_per_contact:.3g} | {r.tau:.3g} | {'yes' if r.converged else 'no'} | "
                         f"{_fmt(r.first_half_force, r.first_half_ci, 4)} / {_fmt(r.second_half_force, r.second_half_ci, 4)}"
                         f" | {'yes' if r.drifting else 'no'} (±{r.drift_ci:.2g}) | {r.transient:.3g} "
                         f"({r.transient_travel:.3g}) | {r.window:.3g} | {two_sig(r.wall_time)} |")
        lines += ["", "## Beds", "", "Beds of one recipe (preset, θ, R, seed) settled by kernels or on machines that give other bits "
                  "are other realizations of the same bed size, pooled by the claims above; the settled scene's hash "
                  "tells them apart (equal hashes: the same grains bit for bit).", "",
                  "| bed key | θ [°] | R [m] | free grains | settled for [s] | KE per grain / "
                  "threshold [J] (met) | surface z [m] | intruder depth [m] | Z at end | settled scene |",
                  "|---|---|---|---|---|---|---|---|---|---|"] + bed_table(df, cache_dir)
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
