"""The drag report's seven figures, in the manner of the paper's Figs. 3–7, each written by :func:`save`.

Fig. 3 (drag history and cumulative average), Figs. 4/5 (F̄ vs Fr, frictional and frictionless), Fig. 6 (κ vs
Fr), Fig. 7 (power per contact vs v), the cross-engine drag ratios and the drag fluctuations.  A figure that
has nothing to draw returns None and is not written; :func:`write_figures` writes all seven into a report
directory and returns them by title, in the order report.md lists them.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from adapters.files import write_figure

from ..analysis import bed_sizes
from ..measure import cumulative_average
from ..paired import load_drag_series
from ..presets import froude
from .pairs import branch_context, engine_settings

__all__ = ["write_figures", "save", "fig_history", "fig_force", "fig_kappa", "fig_power", "fig_cross",
           "fig_fluctuations", "branch_ratio_points", "by_bed", "showcase_point", "kappa_ci", "power_ci"]

#: one marker per series of a panel, cycled
MARKERS = "osD^vP*X"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _legend(ax):
    """Legend outside the axes (right), so it never covers data."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def save(fig, path) -> Path:
    """The one way the drag report writes a figure: laid out, rendered at 120 dpi and written atomically
    (adapters/files.py ``write_figure``: a symlink at ``path`` is replaced, never followed, and a reader never
    sees half an image), then closed; returns ``path``."""
    fig.tight_layout()
    write_figure(fig, path, dpi=120)
    _plt().close(fig)
    return Path(path)


def showcase_point(df: pd.DataFrame) -> pd.DataFrame:
    """The rows of the (R, v, θ) point run by the most engines (ties: the one closest to the median Fr)."""
    keys = ["radius", "speed", "friction_angle"]
    counts = df.groupby(keys)["engine"].nunique().rename("engines").reset_index()
    counts["distance"] = np.abs(df.groupby(keys)["froude"].first().to_numpy() - df["froude"].median())
    best = counts.sort_values(["engines", "distance"], ascending=[False, True]).iloc[0]
    return df[(df["radius"] == best["radius"]) & (df["speed"] == best["speed"])
              & (df["friction_angle"] == best["friction_angle"])]


def _bed_of(row) -> str:
    """A row's bed as a figure names it: its size label and key prefix (what is known of them)."""
    size = row.get("bed_size") if isinstance(row.get("bed_size"), str) else ""
    key = str(row.get("bed_key"))[:8] if isinstance(row.get("bed_key"), str) else ""
    return f"{size} [{key}]" if size and key else size or (f"bed {key}" if key else "")


def by_bed(rows: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """``rows`` split by bed (:func:`_bed_of`), the bed with the most engines first (ties: the most rows), so
    that no figure draws two beds' runs under one engine's name."""
    beds = rows.apply(_bed_of, axis=1) if len(rows) else pd.Series([], dtype=str)
    groups = [(bed, rows[beds == bed]) for bed in dict.fromkeys(beds)]
    return sorted(groups, key=lambda g: (-g[1]["engine"].nunique(), -len(g[1])))


def _point_title(row) -> str:
    return (f"R = {row['radius']:g} m, Fr = {row['froude']:.3g} (v = {row['speed']:.3g} m/s), "
            f"θ = {row['friction_angle']:g}°")


def fig_fluctuations(df: pd.DataFrame, out: Path, path: Path) -> Path | None:
    """Stick–slip content on the showcase point, per engine: power spectrum (Welch) and the complementary
    cumulative distribution of force-drop sizes (validation/drag/fluctuations.py).  Each spectrum shows its
    low-frequency level G(0⁺) (dashed) and a marker only at a peak that stands above it; a red spectrum is
    labelled so, and a window shorter than one Welch segment is named in the legend without a curve."""
    from ..fluctuations import MIN_DROP_FRACTION, force_drops, spectrum

    if df.empty:
        return None
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    bed, rows = by_bed(showcase_point(df))[0]          # one bed: each engine's curve is one run
    fig.suptitle(f"{_point_title(rows.iloc[0])}{', bed ' + bed if bed else ''}", fontsize=9)
    for _, row in rows.iterrows():
        t, f = load_drag_series(out, row)
        keep = t > float(row["transient"])
        dt = float(np.median(np.diff(t)))
        sp = spectrum(f[keep], dt)
        if sp.segments == 0:
            ax1.plot([], [], label=f"{row['engine']}: no spectrum ({int(np.sum(keep))} samples)")
        else:
            kind = "red" if sp.red else "no peak" if np.isnan(sp.peak) else f"peak {sp.peak:.3g} Hz"
            (line,) = ax1.loglog(sp.frequencies[1:], sp.psd[1:], label=f"{row['engine']} ({kind})")
            ax1.axhline(sp.low_level, color=line.get_color(), ls="--", lw=0.8)
            if not np.isnan(sp.peak):
                ax1.plot([sp.peak], [sp.psd[np.searchsorted(sp.frequencies, sp.peak)]], "v", color=line.get_color())
        sizes, _ = force_drops(f[keep], dt, MIN_DROP_FRACTION * float(np.std(f[keep])))
        if len(sizes):
            s = np.sort(sizes)[::-1]
            ax2.loglog(s, np.arange(1, len(s) + 1) / len(s), drawstyle="steps-post", label=row["engine"])
    ax1.set_xlabel("frequency [Hz]")
    ax1.set_ylabel("drag PSD [N²/Hz]")
    from matplotlib.ticker import NullFormatter

    for axis in (ax1.xaxis, ax1.yaxis, ax2.xaxis, ax2.yaxis):   # minor labels of a log axis overprint
        axis.set_minor_formatter(NullFormatter())
    ax2.set_xlabel("force-drop size ΔF [N]")
    ax2.set_ylabel("fraction of drops ≥ ΔF")
    for ax in (ax1, ax2):
        _legend(ax)
    return save(fig, path)


def fig_history(df: pd.DataFrame, out: Path, path: Path) -> Path | None:
    """Fig. 3: instantaneous drag and its cumulative average after the transient.

    Shows the (R, v, θ) point run by the most engines (ties: the one closest to the median Fr), once per
    engine, so engines are compared on the same run; one panel per bed that point was run on (:func:`by_bed`).
    """
    if df.empty:
        return None
    plt = _plt()
    beds = by_bed(showcase_point(df))                  # one panel per bed: never two beds under one name
    fig, axes = plt.subplots(len(beds), 1, figsize=(9, 3.2 * len(beds) + 0.8), squeeze=False, sharex=True)
    for ax, (bed, chosen) in zip(axes[:, 0], beds):
        for _, row in chosen.iterrows():
            engine = row["engine"]
            t, f = load_drag_series(out, row)
            ax.plot(t, f, lw=0.5, alpha=0.5, label=f"{engine}: instantaneous")
            tc, fc = cumulative_average(t, f, float(row["transient"]))
            ax.plot(tc, fc, lw=2, label=f"{engine}: cumulative average")
        ax.axvline(float(chosen["transient"].max()), color="k", lw=0.6, ls=":", label="end of transient")
        ax.set_title(f"{_point_title(chosen.iloc[0])}{'; bed ' + bed if bed else ''}", fontsize=9)
        ax.set_ylabel("drag −F_x [N]")
        _legend(ax)
    axes[-1, 0].set_xlabel("time [s]")
    return save(fig, path)


def fig_force(df, analysis, path, frictional: bool):
    """Figs. 4/5: F̄ vs Fr with 95 % error bars, one panel per θ holding every engine and R (a panel with a
    single point is not drawn), and the fitted line (Fig. 4) or √Fr form (Fig. 5) per engine and R; None
    for an empty table (a sweep whose every job failed has no columns to select)."""
    if df.empty:
        return None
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
        ax.set_ylabel("F̄ = F / (⟨m⟩g)")
        _legend(ax)
    return save(fig, path)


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
    return save(fig, path)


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
    return save(fig, path)


def branch_ratio_points(studies: list[dict], out: str | os.PathLike | None = None) -> pd.DataFrame:
    """One row per branch comparison of the steady-state studies (superseded ones included, flagged): Fr,
    the pair's label (engine / reference, with the engine's run options where recorded), same_model
    (the comparison is "same model, two codes"), the ratio and its 95 % half-width."""
    rows = []
    for st in studies:
        context = branch_context(out, st)
        fr = st.get("froude")
        fr = froude(st["speed"], st["radius"]) if fr is None else fr
        for c in st["comparisons"]:
            options = engine_settings(context.get("engines", ""), c["engine"].split(" (")[0])
            rows.append({"froude": fr, "pair": f"{c['engine']} / {c['reference']}" + (f" ({options})" if options else ""),
                         "same_model": str(c.get("comparison", "")).startswith("same model"), "ratio": c["ratio"],
                         "ratio_ci": c["ratio_ci"], "superseded": bool(st.get("superseded"))})
    return pd.DataFrame(rows, columns=["froude", "pair", "same_model", "ratio", "ratio_ci", "superseded"])


def _branch_panel(ax, points: pd.DataFrame) -> None:
    """The branch studies' ratios per Fr and engine pair with 95 % intervals: filled markers for same-model
    pairs, open for two-model ones, the ±2 % band of the equivalence rule shaded."""
    ax.axhspan(0.98, 1.02, color="0.9", zorder=0, label="±2 % (equivalence band)")
    pairs = list(dict.fromkeys(points["pair"]))
    span = float(np.ptp(points["froude"])) if len(points) > 1 else 0.0
    dx = 0.02 * (span or 1.0)
    for k, pair in enumerate(pairs):
        g = points[points["pair"] == pair]
        same = bool(g["same_model"].iloc[0])
        ax.errorbar(g["froude"] + (k - 0.5 * (len(pairs) - 1)) * dx, g["ratio"], yerr=g["ratio_ci"],
                    fmt=MARKERS[k % len(MARKERS)], mfc=None if same else "none", capsize=3,
                    label=f"{pair} ({'same model' if same else 'two models'})")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("Fr (engine pairs offset for legibility)")
    ax.set_ylabel("branch-mean drag ratio (95 % interval)")
    stale = int(points["superseded"].sum()) if "superseded" in points else 0
    ax.set_title("paired branches" + (f" ({stale} of {len(points)} ratios from superseded studies: not steady "
                                      "state)" if stale else " (steady-state verdicts)"), fontsize=9)
    _legend(ax)


def fig_cross(cross: pd.DataFrame, path, branches: pd.DataFrame | None = None):
    """Cross-engine drag ratios per engine pair: first the branch studies' ratios (:func:`_branch_panel`, what
    the headline verdicts rest on), then the full runs' unpaired ratio of means and, beside it (shifted right),
    the paired ratio, each with its 95 % interval, and the full runs' paired intervals alone, since they are
    often too narrow to see on the previous panel's scale."""
    has_branches = branches is not None and not branches.empty
    if cross.empty and not has_branches:
        return None
    plt = _plt()
    has_paired = not cross.empty and "paired_ratio" in cross and cross["paired_ratio"].notna().any()
    n = int(has_branches) + (0 if cross.empty else 2 if has_paired else 1)
    fig, all_axes = plt.subplots(n, 1, figsize=(9, 3.6 * n), squeeze=False)
    if has_branches:
        _branch_panel(all_axes[0][0], branches)
    if cross.empty:
        return save(fig, path)
    axes = [[ax for ax in all_axes[int(has_branches):, 0]]]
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
    for ax, title in zip(axes[0], ("full runs: unpaired and paired", "full runs: paired only")):
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_xlabel("Fr (engine pairs offset for legibility)")
        ax.set_ylabel("mean drag ratio (95 % interval)")
        ax.set_title(title, fontsize=9)
        _legend(ax)
    return save(fig, path)


def write_figures(df: pd.DataFrame, analysis: dict, out: Path, rep: Path, studies: list[dict]) -> dict[str, Path | None]:
    """The seven figures of the runs ``df`` (``analysis``: their analysis; ``studies``: the branch studies of
    ``out``, validation/drag/branches.py ``load_branch_studies``) written into ``rep``: title → path, None for
    a figure with nothing to draw."""
    cross = pd.DataFrame(analysis["cross_engine"])
    return {
        "Fig. 3 — drag history and cumulative average": fig_history(df, out, rep / "fig3_force_history.png"),
        "Fig. 4 — F̄ vs Fr, frictional": fig_force(df, analysis, rep / "fig4_force_frictional.png", True),
        "Fig. 5 — F̄ vs Fr, frictionless": fig_force(df, analysis, rep / "fig5_force_frictionless.png", False),
        "Fig. 6 — κ vs Fr": fig_kappa(df, rep / "fig6_kappa.png"),
        "Fig. 7 — power per contact vs v": fig_power(df, analysis, rep / "fig7_power.png"),
        "Cross-engine drag ratios": fig_cross(cross, rep / "cross_engine.png", branch_ratio_points(studies, out)),
        "Drag fluctuations — spectra and force drops": fig_fluctuations(df, out, rep / "fluctuations.png"),
    }
