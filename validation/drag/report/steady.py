"""Steady state in the drag report: today's averaging window, and the drag binned by travel.

:func:`steady_window_start` is where a run's averaging window starts under today's rule (the results table
measures a store's runs again from there, :func:`window_change_lines` lists the windows it moved);
:func:`steady_state_lines` is the *Steady state by travel* section: where the pooled running drag stops
changing per (preset, θ, R), and per run the slope of drag against travel over its window
(validation/drag/statistics.py ``travel_bins``, ``steady_start``, ``linear_trend``).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd

from .text import two_sig

__all__ = ["steady_window_start", "window_change_lines", "STEADY_BIN", "steady_state_runs", "steady_state_lines"]


def steady_window_start(setup) -> float:
    """Start of a run's averaging window under today's steady-state rule [s]: the later of the run's own
    transient (its job.json set-up) and the transient today's preset of the same name gives at the run's
    speed (``presets.DragSetup.transient``: since the stored paper-scale series were measured, 1.25 m of
    travel for the paper-depth presets, where the pooled running drag stops rising; it was 0.2 m).  A set-up
    whose name is no preset keeps its own transient."""
    import dataclasses

    from ..presets import PRESETS, preset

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


#: travel-bin width of the steady-state section [m]: 2.5 R at R = 0.1 m, 8–60 drag autocorrelation times
STEADY_BIN = 0.25


def steady_state_runs(out: str | os.PathLike, engine: str = "reference") -> dict[tuple, list[dict]]:
    """Every stored job of ``engine`` grouped by (preset, θ, R): its drag binned by travel v·t
    (:func:`validation.drag.statistics.travel_bins`, :data:`STEADY_BIN`) and the slope of drag against travel
    over its averaging window (:func:`validation.drag.statistics.linear_trend`)."""
    from ..statistics import linear_trend, travel_bins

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
        from ..sweep import setup_from_dict
        keep = t > setup_from_dict(s).transient
        run = {"key": job.parent.name, "speed": float(s["speed"]), "bins": travel_bins(travel, drag, STEADY_BIN),
               "trend": linear_trend(travel[keep], drag[keep]) if keep.sum() >= 16 else None}
        groups.setdefault((s["name"], float(s["friction_angle"]), float(s["intruder_radius"])), []).append(run)
    return groups


def _bin_means(bins, first: int = 6, fmt: str = ".4g") -> str:
    """The first ``first`` bin means with their 95 % half-widths (t on each bin's dof), then how many more."""
    from ..statistics import t_halfwidth

    text = " ".join(f"{m:{fmt}}±{two_sig(t_halfwidth(s, nu))}" for m, s, nu in
                    zip(bins.means[:first], bins.stderr[:first], bins.dof[:first]))
    return text + (f" … (+{len(bins.means) - first})" if len(bins.means) > first else "")


def steady_state_lines(out: str | os.PathLike) -> list[str]:
    """The *Steady state by travel* section: per (preset, θ, R) where the pooled running drag stops changing
    (:func:`validation.drag.statistics.steady_start` on :func:`~validation.drag.statistics.pool_bins`, with the
    rule's bootstrap interval) beside the preset's transient; per run the slope of drag against travel over
    its window with its 95 % interval and the rise it detects with power 0.8 (not two halves)."""
    from ..presets import PRESETS
    from ..statistics import pool_bins, steady_start, steady_start_interval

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
