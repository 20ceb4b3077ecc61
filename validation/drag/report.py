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

from adapters.files import atomic_write_bytes, write_figure

from .analysis import (FIT_RULE, LACK_OF_FIT_RULE, PAIR_RULE, LineFit, analyse, bed_sizes, coverage_tolerance,
                       origins, pair_verdict)
from .branches import load_branch_studies
from .measure import cumulative_average
from .fluctuations import fluctuation_table
from .paired import load_drag_series, paired_table
from .presets import froude
from .sweep import load_rows

log = logging.getLogger(__name__)

__all__ = ["results_table", "build_report", "claims", "bed_claims", "Claim", "finite_size", "pair_summaries",
           "PAIR_JSON_KEYS", "two_sig", "branch_summaries", "BRANCH_JSON_KEYS", "separate_origins"]

#: per engine pair, the keys a --json consumer gets (unpaired and paired side by side)
PAIR_JSON_KEYS = ("engine", "reference", "comparison", "bed_key", "radius", "speed", "friction_angle", "froude", "ratio",
                  "ratio_ci", "overlap", "converged", "paired_ratio", "paired_ratio_ci", "paired_difference",
                  "paired_difference_ci", "trace_correlation", "decorrelation_time", "decorrelated",
                  "rms_difference", "interval_gain", "verdict", "rule")

MARKERS = "osD^vP*X"


def steady_window_start(setup) -> float:
    """Start of a run's averaging window under today's steady-state rule [s]: the later of the run's own
    transient (its job.json set-up) and the transient today's preset of the same name gives at the run's
    speed (``presets.DragSetup.transient``: since the stored paper-scale series were measured, 1.25 m of
    travel for the paper-depth presets, where the pooled running drag stops rising; it was 0.2 m).  A set-up
    whose name is no preset keeps its own transient."""
    import dataclasses

    from .presets import PRESETS, preset

    own = setup.transient
    if setup.name not in PRESETS:
        return own
    rule = preset(setup.name)
    today = dataclasses.replace(setup, settle_time=rule.settle_time,
                                transient_diameters=rule.transient_diameters).transient
    return max(own, today)


def window_change_lines(df: pd.DataFrame) -> list[str]:
    """Markdown: the runs whose averaging window today's steady-state rule moved, with the stored mean (its
    window from the run's own transient) beside the mean over today's window, both with 95 % intervals."""
    moved = df[df["window_start"] > df["stored_window_start"] + 1e-9]
    lines = ["## Averaging windows moved by today's steady-state rule", "",
             "Stored runs averaged from their own transient (at most 0.2 m of travel) are measured again from "
             "today's (`steady_window_start`); the fits below use the new means.", "",
             "| engine | bed | θ [°] | Fr | window from [s]: stored → today | mean drag [N]: stored → today |",
             "|---|---|---|---|---|---|"]
    for r in moved.itertuples():
        lines.append(f"| {r.engine} | {r.bed_size} | {r.friction_angle:g} | {r.froude:.3g} | "
                     f"{r.stored_window_start:.3g} → {r.window_start:.3g} | "
                     f"{r.stored_mean_force:.4g} ± {r.stored_mean_force_ci:.2g} → {r.mean_force:.4g} ± {r.mean_force_ci:.2g} |")
    return lines + [""]


def remeasure(out: str | os.PathLike, row: dict, force: bool = False) -> dict:
    """A job row measured again from its saved drag series with the current statistics, over the window
    today's steady-state rule gives (:func:`steady_window_start`): done for a row written before the current
    measurement fields (no ``dof``) and, with ``force``, for any row (a results store, whose runs were
    averaged under earlier rules).  The row's stored mean and window start stay beside the new ones as
    ``stored_mean_force``, ``stored_mean_force_ci`` and ``stored_window_start``; a run too short for the
    new window (fewer than 8 samples after it) keeps its stored measurement, with a warning."""
    from .measure import measure_run
    from .sweep import setup_from_dict

    job = Path(out) / "jobs" / row["key"]
    try:
        setup = setup_from_dict(json.loads((job / "job.json").read_text())["setup"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        if "dof" not in row:
            raise
        # a row whose set-up cannot be read again keeps its measurement (load_rows checked it with its job)
        log.warning("report: job %s keeps its stored measurement (its set-up: %s)", row.get("key"), exc)
        return row
    start = steady_window_start(setup)
    stored = {"stored_mean_force": row.get("mean_force", math.nan),
              "stored_mean_force_ci": row.get("mean_force_ci", math.nan), "stored_window_start": setup.transient,
              "window_start": start}
    if "dof" in row and not force:
        return row
    ts = pd.read_csv(job / "result" / "timeseries.csv")
    try:
        m = measure_run(ts, int(row["intruder"]), t_start=start, intruder_radius=setup.intruder_radius,
                        speed=setup.speed, grain_radius=setup.grain_radius, density=setup.density,
                        gravity=setup.gravity)
    except ValueError as exc:
        # the run ended inside today's transient: it has no steady window, and is left out of every fit
        log.warning("report: job %s has no steady window under today's rule (%s): left out of the fits",
                    row["key"], exc)
        return {**row, **stored, "steady_window": False}
    log.info("report: job %s measured again with the current statistics from t = %.3g s", row["key"], start)
    # the new measurement is normalised by m(r̄)g; by_mean_grain_weight renormalises it by ⟨m⟩g
    return {"code": row["engine"], **row, **m.to_dict(), **stored}


def by_mean_grain_weight(out: str | os.PathLike, row: dict) -> dict:
    """A row normalised by m(r̄) g (``weight_grains`` 0 or absent: stored before the bed's mean grain weight
    was recorded) renormalised by ⟨m⟩ g over its bed's grains (validation/drag/measure.py ``renormalised``):
    in a sweep output the bed's scene where the job's bed directory still holds it, else the radii drawn
    again from its bed.json (validation.drag.store.bed_description, seal checked; validation/drag/bed.py
    ``recorded_grain_radii``).  A results store is self-contained: the job's ``bed_dir`` (a path of the
    machine that ran it) is never read there.  The row unchanged (and a warning) when neither is found."""
    from adapters.files import DamagedArtefact
    from .bed import grain_radii, load_bed, recorded_grain_radii
    from .measure import renormalised
    from .store import bed_description
    from .sweep import setup_from_dict

    if row.get("weight_grains"):
        return row
    try:
        job = json.loads((Path(out) / "jobs" / row["key"] / "job.json").read_text())
        setup = setup_from_dict(job["setup"])
        try:
            if (Path(out) / "store.json").exists() or not job.get("bed_dir"):
                raise FileNotFoundError("no bed directory to read")
            radii = grain_radii(load_bed(Path(job["bed_dir"]), row["bed_key"]))
        except (DamagedArtefact, OSError):
            info, why = bed_description(out, row["bed_key"], [row["key"]])
            if info is None:
                raise ValueError(why) from None
            radii = recorded_grain_radii(setup, info)
    except (DamagedArtefact, OSError, KeyError, TypeError, ValueError) as exc:
        log.warning("report: job %s stays normalised by m(r̄)g (its bed's grains not found: %s)", row.get("key"), exc)
        return row
    return renormalised(row, radii, setup.grain_radius, setup.density, setup.gravity)


def results_table(out: str | os.PathLike, pool: bool | None = None) -> pd.DataFrame:
    """The tidy table: one row per finished job, sorted by engine, θ, R, v (older rows re-measured), with its
    bed size (``box_x``, ``box_y``, ``box_area`` from its job's set-up and the label ``bed_size``).

    Rows of one engine made by different engine identities (binary version or adapter sources), or rows of
    one engine and set-up point on different beds, are never pooled silently: see :func:`separate_origins`
    (``pool``: its point-by-point rule; default True for a results store, which holds a campaign whose kernel
    changed while it ran, False for a sweep output).
    """
    out = Path(out)
    # a results store's runs were averaged under the rules of their day: measured again under today's
    # steady-state rule (their stored means kept beside, for the before/after table)
    in_store = (out / "store.json").exists()
    rows = [remeasure(out, r, force=in_store) if in_store or "dof" not in r else r for r in load_rows(out)]
    rows = [by_mean_grain_weight(out, r) for r in rows]
    if not rows:
        return pd.DataFrame()
    rows = [{**r, **_bed_size(out, r), **_steps_run(out, r), **_bed_rest(out, r)} for r in rows]
    df = pd.DataFrame(rows).drop(columns=["status"], errors="ignore")
    pool = (out / "store.json").exists() if pool is None else pool
    df = separate_origins(df, finished=pd.Series([_finished_at(out, r) for r in rows], index=df.index), pool=pool)
    df = df.sort_values(["engine", "friction_angle", "radius", "speed"]).reset_index(drop=True)
    attrs = dict(df.attrs)
    if "steady_window" in df:
        short = df["steady_window"].eq(False)
        attrs["no_steady_window"] = [
            f"{r.engine} {r.preset} θ = {r.friction_angle:g}°, Fr = {r.froude:.3g} (job {r.key}): the run ended "
            f"before today's window start {r.window_start:.3g} s" for r in df[short].itertuples()]
        df = df[~short].drop(columns=["steady_window"]).reset_index(drop=True)
    df.attrs.update(attrs)
    return df


def bed_size_label(preset: str, box_x: float, box_y: float, depth: float, intended: float | None = None) -> str:
    """A bed size as the report names it: preset, periodic box and the intruder's depth below the surface —
    the intended depth, or (``intended`` given) the depth the settled bed reached where it missed that."""
    if intended is None:
        return f"{preset} ({box_x:g} × {box_y:g} m, depth {depth:g} m)"
    return f"{preset} ({box_x:g} × {box_y:g} m, depth {depth:.3f} m, intended {intended:g} m)"


def _bed_info(out: Path, job: dict, key: str = "") -> dict | None:
    """The bed.json of job ``key``'s bed, sealed for its bed key (validation.drag.store.bed_description): in a
    results store the job's own copy or ``out/beds/<bed key>``, never a path a file records; in a sweep output
    also its bed cache and the job's ``bed_dir``."""
    from .store import bed_description

    return bed_description(out, job.get("bed_key"), [key] if key else [], bed_dir=job.get("bed_dir"))[0]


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
    bed = _bed_info(out, job, str(row.get("key", "")))
    try:
        settled = float(bed["intruder_depth"])
        intended = DragSetup(intruder_depth=depth, grain_radius=float(setup.get("grain_radius", DragSetup.grain_radius)))
        if misses_depth(intended, settled):
            label = bed_size_label(name, bx, by, settled, intended=depth)
    except (TypeError, KeyError, ValueError):
        pass
    return {"box_x": bx, "box_y": by, "box_area": bx * by, "bed_size": label}


def _bed_rest(out: Path, row: dict) -> dict:
    """``bed_at_rest``: whether the row's bed ended settling below its kinetic-energy threshold (its sealed
    description, :func:`_bed_info`; validation/drag/bed.py ``bed_at_rest``); {} when no description is found."""
    try:
        job = json.loads((out / "jobs" / str(row["key"]) / "job.json").read_text())
    except (OSError, ValueError, KeyError):
        return {}
    info = _bed_info(out, {**job, "bed_key": row.get("bed_key", job.get("bed_key"))}, str(row["key"]))
    if not info or "ke_per_grain" not in info or "ke_threshold" not in info:
        return {}
    return {"bed_at_rest": bool(info["ke_per_grain"] < info["ke_threshold"])}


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


def point_text(columns, values) -> str:
    """A set-up point as a reader names it, never a Python dict: "`paper` bed paper (2 × 2 m, depth 0.7 m),
    R = 0.1 m, Fr = 1 (v = 0.495 m/s), θ = 0°" (Fr = 2v/√(gR), presets.froude, from R and v when both given)."""
    d = dict(zip(columns, values))
    parts = []
    if d.get("preset") is not None:
        parts.append(f"`{d['preset']}`")
    if d.get("bed_size") is not None:
        parts.append(f"bed {d['bed_size']}")
    if d.get("radius") is not None:
        parts.append(f"R = {d['radius']:g} m")
    if d.get("speed") is not None:
        v = float(d["speed"])
        parts.append(f"Fr = {froude(v, d['radius']):.3g} (v = {v:.3g} m/s)" if d.get("radius") else f"v = {v:.3g} m/s")
    if d.get("friction_angle") is not None:
        parts.append(f"θ = {d['friction_angle']:g}°")
    return ", ".join(parts) if parts else "every point"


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
                notes.append(f"{len(idx)} {engine} run(s) at {point_text(points, point)} on another bed "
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
                notes.append(f"1 {engine} run at {point_text(points, point)} also run later (that one is used) "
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
    from .fluctuations import MIN_DROP_FRACTION, force_drops, spectrum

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
    fig.tight_layout()
    write_figure(fig, path, dpi=120)          # atomic: a symlink at path is replaced, not followed
    plt.close(fig)
    return path


def fluctuation_lines(fl: dict) -> list[str]:
    """Markdown: per-run drop statistics and spectra, then the KS test per engine pair."""
    from .fluctuations import MIN_SEGMENT

    lines = ["Force drops are maximal runs of falling samples larger than 5 % of the window's standard deviation; "
             f"spectra are Welch estimates over the averaging window in half-overlapping {MIN_SEGMENT}-sample "
             "segments (validation/drag/fluctuations.py). A PSD peak is given only where one stands above the "
             "low-frequency level; a spectrum highest at its lowest bins is red (slow wandering, no stick–slip "
             "period). σ from S(0) = √(G(0⁺)/2T), from the one-sided level G(0⁺), cross-checks the mean's "
             "standard error (blocking / Sokal): a ratio far from 1 says one of them misjudges the correlation. "
             "The KS p-value assumes independent drops: engines still on one trajectory share their drops.", "",
             "| engine | R [m] | v [m/s] | θ [°] | drops | per s | mean / median / max drop [N] | mean duration [s] |"
             " PSD peak [Hz] | spectral centroid [Hz] | segments | σ from S(0) / stderr [N] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in fl["runs"]:
        peak = _fmt(r["spectral_peak"]) if not np.isnan(r["spectral_peak"]) else (
            "red" if r.get("red_spectrum") else "none")
        if not r.get("spectrum_segments"):
            peak = "no spectrum: " + str(r.get("spectrum_note", ""))
        ratio = r.get("spectral_to_stderr", float("nan"))
        cross = (f"{_fmt(r.get('spectral_stderr', float('nan')))} / {_fmt(r.get('stderr', float('nan')))}"
                 + (f" ({ratio:.2f})" if ratio == ratio else ""))
        lines.append(f"| {r['engine']} | {r['radius']:g} | {r['speed']:g} | {r['friction_angle']:g} | {r['drops']} | "
                     f"{r['drop_rate']:.3g} | {_fmt(r['mean_drop'])} / {_fmt(r['median_drop'])} / {_fmt(r['max_drop'])} | "
                     f"{_fmt(r['mean_drop_duration'])} | {peak} | {_fmt(r['spectral_centroid'])} | "
                     f"{r.get('spectrum_segments', 0)} | {cross} |")
    if fl["pairs"]:
        lines += ["", "| engine / reference | R [m] | v [m/s] | θ [°] | drops | KS D | KS p |", "|---|---|---|---|---|---|---|"]
        for p in fl["pairs"]:
            lines.append(f"| {p['engine']} / {p['reference']} | {p['radius']:g} | {p['speed']:g} | {p['friction_angle']:g}"
                         f" | {p['drops']} / {p['reference_drops']} | {_fmt(p['ks_statistic'])} | {_fmt(p['ks_pvalue'])} |")
    return lines


def normalisation_lines(df: pd.DataFrame) -> list[str]:
    """Markdown: per run F̄ = F/(⟨m⟩g) with ⟨m⟩g over the bed's grains, beside the paper's printed F/(4πρr̄²)
    (validation/drag/measure.py, module doc: why the two differ and why the printed one is not dimensionless)."""
    lines = ["F̄ divides the mean drag by the mean weight of the bed's grains ⟨m⟩g = (4/3)πρg⟨r³⟩, \"the average "
             "weight of a particle in the bed\" (Hilton & Tordesillas 2013, §III); the paper prints F̄ = F/(4πρr²), "
             "which has units m²/s², shown beside it. The weight of the mean grain m(r̄)g is ≈ 1 % lower for radii "
             "uniform in r̄(1 ± 0.1) (⟨r³⟩ = r̄³(1 + s²)); a row marked m(r̄)g had no bed grains to average.", "",
             "| engine | θ [°] | R [m] | v [m/s] | F [N] | ⟨m⟩g [N] (grains) | F̄ = F/⟨m⟩g | F/(4πρr̄²) [m²/s²] |",
             "|---|---|---|---|---|---|---|---|"]
    for r in df.itertuples():
        grains = int(getattr(r, "weight_grains", 0) or 0)
        w = getattr(r, "grain_weight", float("nan"))
        basis = f"{_fmt(w, digits=4)} ({grains})" if grains else f"{_fmt(w, digits=4)} (m(r̄)g)"
        lines.append(f"| {r.engine} | {r.friction_angle:g} | {r.radius:g} | {r.speed:g} | {_fmt(r.mean_force, digits=4)} | "
                     f"{basis} | {_fmt(r.normalised_force, r.normalised_force_ci, 4)} | "
                     f"{_fmt(getattr(r, 'paper_normalised_force', float('nan')), digits=4)} |")
    return lines


def coordination_lines(df: pd.DataFrame) -> list[str]:
    """Markdown: per run Z in shells around the intruder and in the bulk (rattlers and surface grains left out),
    at the run's start and end (validation/drag/coordination.py, module doc: the rules); "—" for a row stored
    before they were recorded."""
    from .coordination import RATTLER_CONTACTS, SHELLS, SURFACE_LAYER

    def z(r, field):
        a, b = (getattr(r, f"{field}_{when}", float("nan")) for when in ("start", "end"))
        return "—" if a != a and b != b else f"{_fmt(a)} → {_fmt(b)}"

    lines = [f"Contacts counted from each run's first and last state: shells of one mean grain diameter d from the "
             f"intruder's surface (shell 1 holds the grains touching it), and the bulk beyond {SHELLS}d and more than "
             f"{SURFACE_LAYER:g}d below the free surface without rattlers (< {RATTLER_CONTACTS} contacts). The engine's "
             "own Z is over all grains. A bulk Z rising from start to end: the bed compacted during the run.", "",
             "| engine | θ [°] | R [m] | v [m/s] | Z engine (all) | "
             + " | ".join(f"Z shell {k}" for k in range(1, SHELLS + 1)) + " | Z bulk | bulk rattlers |",
             "|---|---|---|---|---|" + "---|" * (SHELLS + 2)]
    for r in df.itertuples():
        lines.append(f"| {r.engine} | {r.friction_angle:g} | {r.radius:g} | {r.speed:g} | {_fmt(r.coordination)} | "
                     + " | ".join(z(r, f"z_shell_{k}") for k in range(1, SHELLS + 1))
                     + f" | {z(r, 'z_bulk')} | {z(r, 'rattler_fraction')} |")
    return lines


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
    fig.tight_layout()
    write_figure(fig, path, dpi=120)          # atomic: a symlink at path is replaced, not followed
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
        ax.set_ylabel("F̄ = F / (⟨m⟩g)")
        _legend(ax)
    fig.tight_layout()
    write_figure(fig, path, dpi=120)          # atomic: a symlink at path is replaced, not followed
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
    write_figure(fig, path, dpi=120)          # atomic: a symlink at path is replaced, not followed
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
    write_figure(fig, path, dpi=120)          # atomic: a symlink at path is replaced, not followed
    plt.close(fig)
    return path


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
        fig.tight_layout()
        write_figure(fig, path, dpi=120)
        plt.close(fig)
        return path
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
    fig.tight_layout()
    write_figure(fig, path, dpi=120)          # atomic: a symlink at path is replaced, not followed
    plt.close(fig)
    return path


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
        parts.append(f"curvature {_fmt(fit['curvature'], fit['curvature_ci'])}")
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
    return (f"b_below − {p['flatness']:g}·b_above = {_fmt(d['estimate'], ci)}{dof} (b_below = "
            f"{_fmt(b1['estimate'], b1['ci'] if b1['ci'] is not None else math.inf)}, b_above = "
            f"{_fmt(b2['estimate'], b2['ci'] if b2['ci'] is not None else math.inf)}; "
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


def claims(df: pd.DataFrame, analysis: dict, bed: str | None = None) -> list[Claim]:
    """The paper's claims, each with its verdict on one bed size (``bed``: a :func:`bed_sizes` label; None
    when the table holds a single bed size — ValueError when it holds more: verdicts are never pooled)."""
    from validation.paper import PAPER_CLAIMS

    df, analysis = _one_bed(df, analysis, bed)
    paper = {k: c.summary() for k, c in PAPER_CLAIMS.items()}
    lin = PAPER_CLAIMS["linear_above"].values
    out: list[Claim] = []

    def add(key, text, verdict, nums, entries=(), rule=""):
        out.append(Claim(text, verdict, nums, paper.get(key, ""), rests_on(entries), rule))

    fr_groups = [g for g in analysis["groups"] if g["friction_angle"] > 0]
    fl_groups = [g for g in analysis["groups"] if g["friction_angle"] == 0]
    # 1. linear above Fr = 1, R² > 0.99 (Sec. III, Fig. 4), with a lack-of-fit test beside R²
    text = f"Frictional beds: F̄ linear in Fr above Fr = {lin['fr_split']:g} with R² > {lin['r2_min']:g}"
    lines = [g for g in fr_groups if g.get("linear_above") and "r2" in g["linear_above"]]
    rule = f"R² > {lin['r2_min']:g} (paper) and {LACK_OF_FIT_RULE}; {FIT_RULE}"
    if lines:
        decisive = [g for g in lines if g["linear_above"]["n"] >= 3]
        by_r2 = [g for g in decisive if g["linear_above"]["r2"] > lin["r2_min"]]
        ok = [g for g in by_r2 if not LineFit(**_line(g["linear_above"])).lack_of_fit]
        nums = "; ".join(f"{_who(g)}: slope {_fmt(g['linear_above']['slope'], g['linear_above']['slope_ci'])}, "
                         f"intercept {_fmt(g['linear_above']['intercept'], g['linear_above']['intercept_ci'])}, "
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
        add("linear_above", text, gate(verdict, [{**g, **g.get("above_unsettled", {})} for g in lines]), nums,
            lines, rule)
    else:
        add("linear_above", text, "not tested", f"fewer than 2 frictional points with Fr ≥ {lin['fr_split']:g}")
    # 2. plateau below Fr = 1 in frictional beds: one hinge over all points
    text = "Frictional beds: plateau below Fr = 1 (slope there < half the slope above)"
    pl = [g for g in fr_groups if "statistic" in (g.get("plateau") or {})]
    if pl:
        decided = [g for g in pl if g["plateau"].get("plateau") is not None]
        ok = [g for g in decided if g["plateau"]["plateau"]]
        notes = [_boot(g["plateau"].get("bootstrap"), "statistic", _plateau_flip(g["plateau"])) for g in pl]
        nums = "; ".join(f"{_who(g)}: {_hinge(g['plateau'])}{note}" for g, (note, _) in zip(pl, notes))
        verdict = ("inconclusive (the interval of b_below − ½ b_above straddles 0)" if not decided
                   else "reproduced" if len(ok) == len(decided) else ("partly" if ok else "not reproduced"))
        add("plateau", text, _flagged(gate(verdict, pl), notes), nums, pl, pl[0]["plateau"]["rule"])
    else:
        add("plateau", text, "not tested", "fewer than 2 points below Fr = 1 or none above")
    # 3. frictionless: no plateau (the same hinge), √Fr form (joint model c + a√Fr + b Fr) (Fig. 5)
    sq = [g for g in fl_groups if g.get("sqrt") and "sqrt" in g["sqrt"]]
    text = "Frictionless bed: F̄ − c ∝ √Fr (and better than a straight line)"
    if sq:
        hs = [g for g in sq if "statistic" in (g.get("plateau") or {})]
        notes = [_boot(g["plateau"].get("bootstrap"), "statistic", _plateau_flip(g["plateau"])) for g in hs]
        nums = "; ".join(f"{_who(g)}: {_hinge(g['plateau'])}{note}" for g, (note, _) in zip(hs, notes))
        decided = [g for g in hs if g["plateau"].get("plateau") is not None]
        ok = [g for g in decided if g["plateau"]["plateau"] is False]
        verdict = ("inconclusive (no hinge fit)" if not hs else "inconclusive (the interval of b_below − ½ b_above "
                   "straddles 0)" if not decided else "reproduced" if len(ok) == len(decided)
                   else ("partly" if ok else "not reproduced"))
        add("frictionless_no_plateau", "Frictionless bed: no plateau below Fr = 1",
            _flagged(gate(verdict, hs or sq), notes),
            nums or "; ".join(f"{_who(g)}: no hinge fit ({(g.get('plateau') or {}).get('reason', 'no points')})"
                              for g in sq), hs or sq,
            hs[0]["plateau"]["rule"].replace("plateau when", "no plateau when d > 0 beyond its interval; plateau when")
            if hs else FIT_RULE)
        notes = [_boot(g["sqrt"].get("bootstrap"), "joint_sqrt") for g in sq]
        nums = "; ".join(f"{_who(g)}: F̄ = {_fmt(g['sqrt']['sqrt']['intercept'])} + "
                         f"{_fmt(g['sqrt']['sqrt']['slope'], g['sqrt']['sqrt']['slope_ci'])}·√Fr, R² = "
                         f"{g['sqrt']['sqrt']['r2']:.4f}, " + _lof(g["sqrt"]["sqrt"]) + "; straight line in Fr: "
                         f"R² = {g['sqrt']['linear']['r2']:.4f}, " + _lof(g["sqrt"]["linear"])
                         + (f"; joint c + a√Fr + b·Fr: a = {_fmt(g['sqrt']['joint_sqrt']['estimate'], g['sqrt']['joint_sqrt']['ci'])}, "
                            f"b = {_fmt(g['sqrt']['joint_linear']['estimate'], g['sqrt']['joint_linear']['ci'])}"
                            if "joint_sqrt" in g["sqrt"] else "") + note
                         for g, (note, _) in zip(sq, notes))
        fits = [g for g in sq if g["sqrt"]["sqrt"]["slope"] - g["sqrt"]["sqrt"]["slope_ci"] > 0
                and not LineFit(**_line(g["sqrt"]["sqrt"])).lack_of_fit]
        better = [g for g in fits if "joint_sqrt" in g["sqrt"] and _ci_above(g["sqrt"]["joint_sqrt"])]
        verdict = ("reproduced" if len(better) == len(sq) else
                   "partly (the √Fr form fits, but the joint model cannot tell it from a straight line in Fr)"
                   if len(fits) == len(sq) else "partly" if fits else "not reproduced")
        add("frictionless_sqrt", text, _flagged(gate(verdict, sq), notes), nums, sq,
            f"√Fr line: slope > 0 beyond its interval and {LACK_OF_FIT_RULE}; "
            f"better than a straight line: a of the joint c + a√Fr + b·Fr > 0 beyond its interval; {FIT_RULE}")
    else:
        add("frictionless_sqrt", text, "not tested", "no frictionless points")
    # 4. nonzero drag as Fr → 0: the hinge's a (frictional) or the √Fr line's c (frictionless), the drag at Fr = 0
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
            "; ".join(f"{_who(g)}: {_fmt(c, ci)} ({'√Fr line c' if g['friction_angle'] == 0 else 'hinge a' if 'intercept' in (g.get('plateau') or {}) else 'line above Fr = 1, extrapolated'})"
                      for g, c, ci in ints),
            [g for g, _, _ in ints], f"drag at Fr = 0 of the claim's joint model (frictional: hinge a, or the line above "
                                     f"Fr = 1 without points below; frictionless: c of c + a√Fr) > 0 beyond its 95 % interval; {FIT_RULE}")
    # 5. kappa (Fig. 6): a stated tolerance, lines over Fr ≤ 2 and all points, curvature
    kp = PAPER_CLAIMS["kappa"].values
    text = f"κ = {kp['intercept']:g} + {kp['slope']:g}·Fr (Fig. 6; κ by Eq. 6 as printed)"
    ks = [k for k in analysis["kappa"] if k.get("fit") and "verdict" in k["fit"]]
    if ks:
        notes = [_boot(k["fit"].get("bootstrap"), "slope") for k in ks]
        nums = "; ".join(f"{_who(k)}: all points κ = {_fmt(k['fit']['fit']['intercept'], k['fit']['fit']['intercept_ci'])}"
                         f" + {_fmt(k['fit']['fit']['slope'], k['fit']['fit']['slope_ci'])}·Fr, {_lof(k['fit']['fit'])}"
                         + (f"; Fr ≤ {k['fit']['fr_max']:g}: κ = {_fmt(k['fit']['low']['intercept'], k['fit']['low']['intercept_ci'])}"
                            f" + {_fmt(k['fit']['low']['slope'], k['fit']['low']['slope_ci'])}·Fr" if "low" in k["fit"] else "")
                         + f"; RMS from the paper's line = {k['fit']['rms_from_paper']:.3g} → {k['fit']['verdict']}{note}"
                         for k, (note, _) in zip(ks, notes))
        each = [k["fit"]["verdict"] for k in ks]
        heads = {_short(v) for v in each}
        if len(each) == 1 or len(set(each)) == 1:
            verdict = each[0]
        elif heads == {"inconclusive"}:
            verdict = "inconclusive"
        elif heads & {"reproduced", "partly"}:
            verdict = "partly (" + "; ".join(f"θ = {k['friction_angle']:g}°: {v}" for k, v in zip(ks, each)) + ")"
        else:
            verdict = "not reproduced"
        add("kappa", text, _flagged(gate(verdict, ks), notes), nums, ks, ks[0]["fit"]["rule"])
    # 6. power per contact (Fig. 7, Eq. 7): α, β > 0 beyond their intervals, and linear by R² and lack of fit
    ps = [p for p in analysis["power"] if p.get("fit") and "slope" in p["fit"]]
    if ps:
        notes = [_boot(p["fit"].get("bootstrap"), "curvature") for p in ps]
        nums = "; ".join(f"{_who(p)}: α = {_fmt(p['fit']['intercept'], p['fit']['intercept_ci'])} W,"
                         f" β = {_fmt(p['fit']['slope'], p['fit']['slope_ci'])} N, R² = {p['fit']['r2']:.4f}, "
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
        add("power", "F√(gR)/n = α + βv (R² > 0.95), α > 0 and β > 0 beyond their intervals, every θ (θ = 0 included)",
            _flagged(gate(verdict, decided or ps), notes), nums, ps,
            f"α, β > 0 beyond their 95 % intervals, R² > 0.95 and {LACK_OF_FIT_RULE}; {FIT_RULE}")
    # 7. convergence and stationarity of the means
    if not df.empty:
        conv = int(df["converged"].sum())
        drift = int(df["drifting"].sum()) if "drifting" in df else 0
        every = [origins(df)]
        add("", "(method) every mean converged: window ≥ 30 autocorrelation times",
            "yes" if conv == len(df) else "no", f"{conv} of {len(df)} runs converged; verdicts resting on "
            "the others are inconclusive", every)
        add("", "(method) no run drifts: the drag's slope against time is zero within its 95 % interval",
            "yes" if drift == 0 else "no", f"{drift} of {len(df)} runs drifting", every)
        if "bed_at_rest" in df:
            restless = int(df["bed_at_rest"].eq(False).sum())
            add("", "(method) every bed at rest: settling ended below its kinetic-energy threshold",
                "yes" if restless == 0 else "no", f"{len(df) - restless} of {len(df)} runs on beds at rest; "
                "verdicts resting on the others are inconclusive", every)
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


def verdict_lines(cross: pd.DataFrame, beds: dict | None = None) -> list[str]:
    """Markdown bullets: per engine pair, do the two compute the same drag on this bed (paired, at ±2 %)?
    The verdict is analysis.pair_verdict's, named with its statistic and interval, its bed (``beds``: bed
    key → size), Fr, and the engines' options where the run recorded them."""
    if "verdict" not in cross:
        return []
    lines = [f"On one trajectory, paired over the run's window ({PAIR_RULE}; valid while the traces track each "
             "other, see the decorrelation times below):", ""]
    for r in cross.to_dict("records"):
        if not isinstance(r.get("verdict"), str):
            continue
        key = str(r.get("bed_key") or "")
        bed = (f"bed {(beds or {})[key]} [{key[:8]}], " if key in (beds or {}) else f"bed {key[:8]}, " if key else "")
        fr = r.get("froude")
        fr = froude(r["speed"], r["radius"]) if fr is None or fr != fr else fr
        lines.append(f"- {r['engine']} vs {r['reference']} ({r['comparison']}; {bed}Fr = {fr:.3g} (R = "
                     f"{r['radius']:g} m, v = {r['speed']:.3g} m/s), θ = {r['friction_angle']:g}°"
                     f"{_run_options(r)}): **{r['verdict']}** — paired ratio "
                     f"{r['paired_ratio']:.5g} ± {r['paired_ratio_ci']:.2g} (95 %, ν = "
                     f"{r.get('paired_ratio_dof', math.nan):.3g}; unpaired {_fmt(r['ratio'], r['ratio_ci'])})")
    return lines + [""]


def _run_options(row: dict) -> str:
    """"; engine on 2 MPI ranks" from a cross-engine row's options columns, where the table has them."""
    said = [f"{n:g} MPI ranks" for n in [row.get("mpi_ranks")] if isinstance(n, (int, float)) and n == n and n > 1]
    said += [f"{n:g} threads" for n in [row.get("threads")] if isinstance(n, (int, float)) and n == n and n > 1]
    return f"; {row['engine']} on {', '.join(said)}" if said else ""


def branch_verdict(c: dict) -> str:
    """A stored branch comparison's verdict, derived again by analysis.pair_verdict from its ratio, 95 %
    half-width and K − 1 dof (a study stored before the four verdicts carries an older word)."""
    return pair_verdict(c["ratio"], c["ratio_ci"], c["branches"] - 1)


#: per branch comparison, the keys a --json consumer gets
BRANCH_JSON_KEYS = ("engine", "reference", "comparison", "radius", "speed", "friction_angle", "froude", "branches",
                    "ratio", "ratio_ci", "difference", "difference_ci", "unpaired_ratio_ci", "verdict")


def engine_settings(engines_text: str, engine: str) -> str:
    """The run options (MPI ranks, threads) a provenance's engines line gives ``engine``, e.g. "2 MPI ranks"
    from "…, LIGGGHTS-PUBLIC 3.8.0 (Debian package, 2 MPI ranks)"; '' when it names none."""
    import re

    for part in re.findall(r"([^,()]+)\(([^()]*)\)", engines_text or ""):
        name, inside = part[0].strip().lower(), part[1]
        if name.startswith(engine.lower()) or name.split(" ")[0].startswith(engine.lower()):
            found = re.findall(r"\d+ MPI ranks?|\d+ threads?|-j\s?\d+", inside)
            # YADE's "-jN" is its thread count
            found = [re.sub(r"-j\s?(\d+)", lambda m: f"{m[1]} thread{'s' if m[1] != '1' else ''}", f) for f in found]
            return ", ".join(found)
    return ""


def branch_context(out: str | os.PathLike | None, study: dict, beds: dict | None = None) -> dict:
    """What a branch study's verdict lines name beside its set-up: ``bed`` (its bed key, with the size the
    results table gives that key in ``beds``) and ``engines`` (the provenance's engines line), from the
    study's ``provenance.json`` in a results store ({} of each where there is none, as in a sweep's output)."""
    prov = {}
    if out is not None and study.get("key"):
        try:
            prov = json.loads((Path(out) / "branches" / study["key"] / "provenance.json").read_text())
        except (OSError, ValueError):
            prov = {}
    key = prov.get("bed_key") or study.get("bed_key")
    size = (beds or {}).get(key)
    bed = f"bed {size} [{str(key)[:8]}]" if key and size else f"bed {str(key)[:8]}" if key else ""
    return {"bed": bed, "engines": prov.get("engines", "")}


def _study_where(study: dict, context: dict, engine: str) -> str:
    """Preset, bed, Fr (with R and v), θ and ``engine``'s run options of one branch study, for its verdict line."""
    fr = study.get("froude")
    fr = froude(study["speed"], study["radius"]) if fr is None else fr
    where = [f"`{study['preset']}`" if study.get("preset") else "", context.get("bed", ""),
             f"Fr = {fr:.3g} (R = {study['radius']:g} m, v = {study['speed']:.3g} m/s)",
             f"θ = {study['friction_angle']:g}°"]
    options = engine_settings(context.get("engines", ""), engine)
    where.append(f"{engine} on {options}" if options else
                 "engine options not recorded" if not context.get("engines") else f"{engine} with its defaults")
    return ", ".join(w for w in where if w)


def branch_verdict_lines(studies: list[dict], out: str | os.PathLike | None = None,
                         beds: dict | None = None) -> list[str]:
    """Markdown bullets: per engine pair, the steady-state verdict from paired branches (branches.py), each
    naming its preset, bed, Fr and the engine's run options (:func:`branch_context`)."""
    if not studies:
        return []
    lines = ["Steady state, paired branches (every engine restarted from K states of one reference run, each "
             "for a window shorter than the engines' decorrelation time; the ratio of the branch means has K − 1 "
             f"degrees of freedom; {PAIR_RULE}):", ""]
    for st in studies:
        context = branch_context(out, st, beds)
        for c in st["comparisons"]:
            engine = c["engine"].split(" (")[0]
            lines.append(f"- {c['engine']} vs {c['reference']} ({c['comparison']}; {_study_where(st, context, engine)}): "
                         f"**{branch_verdict(c)}** — "
                         f"ratio {c['ratio']:.5g} ± {c['ratio_ci']:.2g} (95 %, ν = {c['branches'] - 1}) over "
                         f"{c['branches']} branches of "
                         f"{st['window']:g} s (the same branches unpaired: ± {c['unpaired_ratio_ci']:.2g})")
        if st.get("superseded"):               # branches.superseded: windows in the transient, or young springs
            lines.append(f"- **superseded** (not steady state): {st['superseded']}")
        elif st.get("history") is not None:
            reset = [label for label, h in st["history"].items() if not h]
            lines.append(f"- branch points over {st['travel'][0]:.3g}–{st['travel'][1]:.3g} m of travel (transient "
                         f"{st['transient']:.3g} s); "
                         f"{', '.join(label for label, h in st['history'].items() if h)} carry the chain's springs"
                         + (f"; {', '.join(reset)} start from zero springs and skip their first {st['skip']:g} s"
                            if reset else ""))
        cpu = ", ".join(f"{e} {two_sig(t)} s" for e, t in st["cpu_time"].items())
        lines.append(f"- cost: {st['count']} branches {st['spacing']:g} s apart; engine time {cpu}; chain "
                     f"{two_sig(st['chain_wall_time'])} s; study {two_sig(st.get('wall_time'))} s")
    return lines + [""]


def branch_summaries(out: str | os.PathLike) -> list[dict]:
    """Per branch comparison, the :data:`BRANCH_JSON_KEYS` (for ``--json``)."""
    return [{**{k: st.get(k) for k in ("radius", "speed", "friction_angle", "froude")},
             **{k: c.get(k) for k in BRANCH_JSON_KEYS if k in c}, "verdict": branch_verdict(c), "rule": PAIR_RULE,
             "superseded": st.get("superseded", ""), "ratio_by_time": c.get("ratio_by_time")}
            for st in load_branch_studies(out) for c in st["comparisons"]]


def pair_summaries(out: str | os.PathLike) -> list[dict]:
    """Per engine pair, the :data:`PAIR_JSON_KEYS` of ``out/report/analysis.json`` (for ``--json``)."""
    analysis = json.loads((Path(out) / "report" / "analysis.json").read_text())

    def plain(v):                                  # JSON has no infinity or NaN: null instead
        return None if isinstance(v, float) and not math.isfinite(v) else v

    return [{k: plain(r.get(k)) for k in PAIR_JSON_KEYS} for r in analysis.get("cross_engine", [])]


#: travel-bin width of the steady-state section [m]: 2.5 R at R = 0.1 m, 8–60 drag autocorrelation times
STEADY_BIN = 0.25


def steady_state_runs(out: str | os.PathLike, engine: str = "reference") -> dict[tuple, list[dict]]:
    """Every stored job of ``engine`` grouped by (preset, θ, R): its drag binned by travel v·t
    (:func:`validation.drag.statistics.travel_bins`, :data:`STEADY_BIN`) and the slope of drag against travel
    over its averaging window (:func:`validation.drag.statistics.linear_trend`)."""
    from .statistics import linear_trend, travel_bins

    groups: dict[tuple, list[dict]] = {}
    from adapters.identity import is_cache_key

    for job in sorted((Path(out) / "jobs").glob("*/job.json")):
        if not is_cache_key(job.parent.name):          # a quarantined copy (<key>.damaged-…) or a stray entry
            continue
        try:
            spec = json.loads(job.read_text())
        except (OSError, ValueError):                  # a damaged job: load_rows reports it and leaves it out
            continue
        if spec.get("engine") != engine:
            continue
        s = spec["setup"]
        ts = pd.read_csv(job.parent / "result" / "timeseries.csv")
        fx = [c for c in ts.columns if c.startswith("fx_")]
        if len(fx) != 1 or len(ts) < 16:
            continue
        t, drag = ts["time"].to_numpy(float), -ts[fx[0]].to_numpy(float)
        travel = float(s["speed"]) * t
        from .sweep import setup_from_dict
        keep = t > setup_from_dict(s).transient
        run = {"key": job.parent.name, "speed": float(s["speed"]), "bins": travel_bins(travel, drag, STEADY_BIN),
               "trend": linear_trend(travel[keep], drag[keep]) if keep.sum() >= 16 else None}
        groups.setdefault((s["name"], float(s["friction_angle"]), float(s["intruder_radius"])), []).append(run)
    return groups


def _bin_means(bins, first: int = 6, fmt: str = ".4g") -> str:
    """The first ``first`` bin means with their 95 % half-widths (t on each bin's dof), then how many more."""
    from .statistics import t_halfwidth

    text = " ".join(f"{m:{fmt}}±{two_sig(t_halfwidth(s, nu))}" for m, s, nu in
                    zip(bins.means[:first], bins.stderr[:first], bins.dof[:first]))
    return text + (f" … (+{len(bins.means) - first})" if len(bins.means) > first else "")


def steady_state_lines(out: str | os.PathLike) -> list[str]:
    """The *Steady state by travel* section: per (preset, θ, R) where the pooled running drag stops changing
    (:func:`validation.drag.statistics.steady_start` on :func:`~validation.drag.statistics.pool_bins`, with the
    rule's bootstrap interval) beside the preset's transient; per run the slope of drag against travel over
    its window with its 95 % interval and the rise it detects with power 0.8 (not two halves)."""
    from .presets import PRESETS
    from .statistics import pool_bins, steady_start, steady_start_interval

    groups = steady_state_runs(out)
    if not groups:
        return []
    lines = [f"Reference-engine runs binned by travel ({STEADY_BIN:g} m), each divided by the mean of its later "
             "half of bins and pooled bin by bin; steady from the first bin after which no slope is left and the "
             "next two bins agree with the rest (95 %, `validation.drag.statistics.steady_start`; interval: "
             "parametric bootstrap of the rule).", "",
             "| preset | θ [°] | R [m] | runs | steady from [m] (95 % of the rule) | preset transient [m] | "
             "pooled bin means (each ± 95 %) |", "|---|---|---|---|---|---|---|"]
    for (name, theta, radius), runs in sorted(groups.items()):
        bins = [r["bins"] for r in runs if len(r["bins"].means) >= 2]
        if not bins:
            continue
        pooled = pool_bins(bins)
        st = steady_start(pooled)
        preset = f"{PRESETS[name].with_(intruder_radius=radius).transient_travel:.3g}" if name in PRESETS else "—"
        if st.found:
            lo, hi = steady_start_interval(pooled)
            found = f"{st.start:.3g} ({lo:.3g} – {hi:.3g})"
        else:
            found = f"not within {pooled.edges[-1]:.3g} m"
        lines.append(f"| {name} | {theta:g} | {radius:g} | {len(bins)} | {found} | {preset} | "
                     f"{_bin_means(pooled, 8, '.3f')} |")
    lines += ["", "Per run, over its averaging window: least-squares slope of drag against travel with a "
              "Newey–West interval (`linear_trend`), the rise over the window it gives, and the rise the test "
              "detects with power 0.8.", "",
              "| preset | θ [°] | R [m] | v [m/s] | job | window travel [m] | rise over window | detectable rise | "
              f"drifting | drag per {STEADY_BIN:g} m of travel from 0 [N] (± 95 %) |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for (name, theta, radius), runs in sorted(groups.items()):
        for r in sorted(runs, key=lambda r: r["speed"]):
            tr = r["trend"]
            if tr is None:
                continue
            lines.append(f"| {name} | {theta:g} | {radius:g} | {r['speed']:.3g} | {r['key'][:8]} | {tr.span:.3g} | "
                         f"{tr.rise:+.1%} ± {tr.rise_ci:.1%} | {tr.detectable:.1%} | "
                         f"{'yes' if tr.drifting else 'no'} | {_bin_means(r['bins'])} |")
    return lines


def target_lines(df: pd.DataFrame) -> list[str]:
    """Markdown: the adaptive run length of every run that had a target (``--target-ci``), [] when none."""
    if "target_ci" not in df or not (df["target_ci"].fillna(0) > 0).any():
        return []
    lines = ["Each reference-engine run stopped once the 95 % half-width of its mean drag was below the target "
             "fraction of the mean at two consecutive checks (a fixed cadence of simulated time, and only once the "
             "window held 30 autocorrelation times; runs stored before that rule stopped at the first such check), "
             "or at the set-up's duration; the half-width shown is the measurement's, the fixed-length rule over "
             "the whole window (validation/drag/adaptive.py). YADE, LIGGGHTS and LAMMPS cannot check "
             "their samples while they run: they ran the full duration, so **the target is reference-only**.", "",
             "| engine | bed | θ [°] | R [m] | v [m/s] | Fr | target | achieved half-width | simulated time [s] (of) | "
             "stopped by the target | wall s |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in df[df["target_ci"].fillna(0) > 0].to_dict("records"):
        how = ("yes" if r["target_reached"] else "no (duration reached)") if r["target_applied"] else \
            "no (reference-only target)"
        bed = r.get("bed_size") if isinstance(r.get("bed_size"), str) else r.get("preset", "")
        lines.append(f"| {r['engine']} | {bed} | {r['friction_angle']:g} | {r['radius']:g} | {r['speed']:.3g} | "
                     f"{r['froude']:.3g} | "
                     f"±{r['target_ci']:.1%} | ±{r['achieved_ci']:.2%} | {r['simulated_time']:.3g} "
                     f"({r['planned_time']:.3g}) | {how} | {two_sig(r['wall_time'])} |")
    return lines + [""]




def _short(verdict: str) -> str:
    """A verdict's first words for the per-bed matrix (the block below gives it in full)."""
    for head in ("not reproduced", "reproduced", "partly", "inconclusive", "not tested", "yes", "no",
                 "equivalent within", "different but within", "different beyond", "undecided"):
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
        lines += ["", f"### {b}", "", "| claim | verdict | numbers (95 % intervals) | rule | runs by kernel (fingerprint) |",
                  "|---|---|---|---|---|"]
        lines += [f"| {c.claim} | {c.verdict} | {c.numbers} | {c.rule or '—'} | {c.rests_on or '—'} |"
                  for c in per_bed[b]]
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
    """The finite-size study from the table's own rows (validation.drag.finite_size.size_beds / size_rows: the
    same table ``dragbench cost --study drag-size`` builds from a fresh sweep): per bed of the study, smallest
    first, each run at θ = 15°, Fr = 0.5, 1, 2 with particles, steps, wall time, its interval and the largest
    bed's comparison; a bed without runs is "not run yet" (or refused by its preset).  The study's radius comes
    first; rows at other radii of that point set are listed apart, each against its own largest bed.  Returns
    (tidy frame for the CSV, Markdown lines)."""
    from .finite_size import (SIZE_BEDS, SIZE_FRICTION, SIZE_FROUDE, SIZE_RADIUS, size_beds, size_point_refused,
                              size_rows)

    plain = df[~df["engine"].astype(str).str.contains(" [", regex=False)] if not df.empty else df
    rows = plain.to_dict("records")
    others = sorted({float(r["radius"]) for r in rows
                     if any(size_beds([r], radius=float(r["radius"])).values())} - {SIZE_RADIUS})
    frames = []
    lines = [f"The finite-size point set: θ = {SIZE_FRICTION:g}°, Fr = {', '.join(f'{f:g}' for f in SIZE_FROUDE)} on the "
             f"beds {', '.join(f'`{b}`' for b in SIZE_BEDS)} (smallest first), each against the largest bed measured "
             "(signed relative difference F/F_largest − 1 with its 95 % half-width, the two runs taken as independent; "
             "\"reference\" on the largest bed itself). Built from the stored runs by the same code as "
             "`dragbench cost --study drag-size` (validation/drag/finite_size.py, size_rows); also in "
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


def bed_table(df: pd.DataFrame, cache_dir: Path, out: Path | None = None) -> list[str]:
    """Markdown rows describing each bed used (settling outcome, surface, intruder depth), from its description
    sealed for its key (validation.drag.store.bed_description: in the results store or sweep output ``out``
    the jobs' own copies first; a sweep's bed cache ``cache_dir``)."""
    from .store import bed_description

    lines = []
    for key in sorted(df["bed_key"].unique()):
        jobs = list(df.loc[df["bed_key"] == key, "key"].astype(str)) if "key" in df else []
        b, why = bed_description(Path(out) if out is not None else Path(cache_dir), key, jobs, cache_dir=cache_dir)
        if b is None:
            lines.append(f"| {key} | ({why}) | | | | | | | | |")
            continue
        # at rest by the KE rule itself (validation/drag/bed.py bed_at_rest): a settle extended past its first
        # cap ends "stopped" only by its extension, and a bed not at rest is refused for drag runs
        met = "yes" if b["ke_per_grain"] < b["ke_threshold"] else "no (time cap): not at rest, refused for drag runs"
        lines.append(f"| {key} | {b['setup']['friction_angle']:g} | {b['setup']['intruder_radius']:g} | "
                     f"{b['free_grains']} | {b['settle_time']:.3g} | {b['ke_per_grain']:.2g} / {b['ke_threshold']:.2g} "
                     f"({met}) | {b['surface_height']:.3f} | {b['intruder_depth']:.3f} | {b['coordination']:.3g} | "
                     f"{str(b.get('scene_hash') or '—')[:12]} |")
    return lines


def build_report(out: str | os.PathLike, cache_dir: str | os.PathLike | None = None) -> Path:
    """Rebuild ``out/report`` from the finished jobs (beds described from ``cache_dir``, default out/cache);
    return its ``report.md``.

    The report is built whole in a temporary sibling directory and swapped in only once every table, figure
    and the Markdown are written (:func:`validation.staged.replace_directory`): a build that fails midway (a
    full disk) leaves the previous report as it was, never a new ``results.csv`` beside an old ``report.md``."""
    from ..staged import replace_directory

    out = Path(out)
    cache_dir = Path(cache_dir) if cache_dir else out / "cache"
    final = replace_directory(out / "report", lambda tmp: _write_report(out, cache_dir, tmp))
    return final / "report.md"


def _write_report(out: Path, cache_dir: Path, rep: Path) -> Path:
    """Every file of the report of ``out`` into the (empty) directory ``rep``; the path of its report.md."""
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
        "Cross-engine drag ratios": fig_cross(cross, rep / "cross_engine.png",
                                              branch_ratio_points(load_branch_studies(out), out)),
        "Drag fluctuations — spectra and force drops": fig_fluctuations(df, out, rep / "fluctuations.png"),
    }
    lines = [f"# Intruder drag: {'campaign report (results store)' if (out / 'store.json').exists() else 'sweep report'}", ""]
    beds = (dict(zip(df["bed_key"].astype(str), df["bed_size"].astype(str)))
            if {"bed_key", "bed_size"} <= set(df.columns) else {})
    top = branch_verdict_lines(load_branch_studies(out), out, beds) + ([] if cross.empty else verdict_lines(cross, beds))
    if top:
        lines += ["## Verdicts: do the engines compute the same drag on the same bed?", ""] + top
    if df.attrs.get("separated"):
        lines += ["## Runs kept apart", "", "These runs were not pooled with the others of their engine:", ""]
        lines += [f"- {note}" for note in df.attrs["separated"]] + [""]
    if df.attrs.get("no_steady_window"):
        lines += ["## Runs without a steady window", "", "These stored runs ended before the averaging window "
                  "today's steady-state rule gives them (``steady_window_start``: the preset's transient by travel) "
                  "and are left out of every fit:", ""]
        lines += [f"- {note}" for note in df.attrs["no_steady_window"]] + [""]
    if "stored_window_start" in df and (df["window_start"] > df["stored_window_start"] + 1e-9).any():
        lines += window_change_lines(df)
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
                  "F̄ = F/(⟨m⟩g) with ⟨m⟩g = (4/3)πρg⟨r³⟩ over the bed's free grains, the mean grain weight "
                  "(1.007–1.02 × the weight m(r̄)g of a grain of the mean radius for these ±10 % beds; the paper "
                  "prints F/(4πρr²), which has units m²/s² and is not dimensionless; the tables give it beside). "
                  "The averaging window starts where today's steady-state rule says (the preset's transient by "
                  "travel). Drag = −⟨F_x⟩ over the averaging window; "
                  "intervals are 95 % Student t, from the more conservative of block averaging and Sokal's "
                  "integrated autocorrelation time of the correlated samples; a mean is unconverged when its window "
                  "holds fewer than 30 autocorrelation times τ, and a claim resting on one is inconclusive. "
                  "κ uses Eq. 6 as printed, "
                  "κ = Z(R+r)²/(n·2√3 r²), which equals 1 in the paper's stated static limit.", "",
                  "## Paper claims, per bed size", ""]
        runs = bed_sizes(df).value_counts().to_dict()
        per_bed = bed_claims(df, analysis)
        # the same verdict words as report.md, for a --json consumer or a before/after table
        atomic_write_bytes(rep / "claims.json", json.dumps(
            {bed: [c._asdict() for c in cs] for bed, cs in per_bed.items()}, indent=2, ensure_ascii=False).encode())
        lines += claims_lines(per_bed, runs)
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
        lines += ["", "## Normalisation", ""] + normalisation_lines(df)
        lines += ["", "## Coordination around the intruder", ""] + coordination_lines(df)
        steady = steady_state_lines(out)
        if steady:
            lines += ["", "## Steady state by travel", ""] + steady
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
                  "|---|---|---|---|---|---|---|---|---|---|"] + bed_table(df, cache_dir, out)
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
