"""The drag report's Markdown tables of runs and beds, and the finite-size study built from the runs.

Each function takes the results table (validation/drag/report/rows.py) and returns the Markdown lines of one
section: fluctuations, normalisation, coordination, adaptive run length, the runs, the beds, and the
finite-size study (:func:`finite_size`, which also returns its tidy frame for ``finite_size.csv``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis import bed_sizes
from .text import fmt, two_sig

__all__ = ["fluctuation_lines", "normalisation_lines", "coordination_lines", "target_lines", "runs_lines",
           "finite_size", "bed_table"]


def fluctuation_lines(fl: dict) -> list[str]:
    """Markdown: per-run drop statistics and spectra, then the KS test per engine pair."""
    from ..fluctuations import MIN_SEGMENT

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
        peak = fmt(r["spectral_peak"]) if not np.isnan(r["spectral_peak"]) else (
            "red" if r.get("red_spectrum") else "none")
        if not r.get("spectrum_segments"):
            peak = "no spectrum: " + str(r.get("spectrum_note", ""))
        ratio = r.get("spectral_to_stderr", float("nan"))
        cross = (f"{fmt(r.get('spectral_stderr', float('nan')))} / {fmt(r.get('stderr', float('nan')))}"
                 + (f" ({ratio:.2f})" if ratio == ratio else ""))
        lines.append(f"| {r['engine']} | {r['radius']:g} | {r['speed']:g} | {r['friction_angle']:g} | {r['drops']} | "
                     f"{r['drop_rate']:.3g} | {fmt(r['mean_drop'])} / {fmt(r['median_drop'])} / {fmt(r['max_drop'])} | "
                     f"{fmt(r['mean_drop_duration'])} | {peak} | {fmt(r['spectral_centroid'])} | "
                     f"{r.get('spectrum_segments', 0)} | {cross} |")
    if fl["pairs"]:
        lines += ["", "| engine / reference | R [m] | v [m/s] | θ [°] | drops | KS D | KS p |", "|---|---|---|---|---|---|---|"]
        for p in fl["pairs"]:
            lines.append(f"| {p['engine']} / {p['reference']} | {p['radius']:g} | {p['speed']:g} | {p['friction_angle']:g}"
                         f" | {p['drops']} / {p['reference_drops']} | {fmt(p['ks_statistic'])} | {fmt(p['ks_pvalue'])} |")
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
        basis = f"{fmt(w, digits=4)} ({grains})" if grains else f"{fmt(w, digits=4)} (m(r̄)g)"
        lines.append(f"| {r.engine} | {r.friction_angle:g} | {r.radius:g} | {r.speed:g} | {fmt(r.mean_force, digits=4)} | "
                     f"{basis} | {fmt(r.normalised_force, r.normalised_force_ci, 4)} | "
                     f"{fmt(getattr(r, 'paper_normalised_force', float('nan')), digits=4)} |")
    return lines


def coordination_lines(df: pd.DataFrame) -> list[str]:
    """Markdown: per run Z in shells around the intruder and in the bulk (rattlers and surface grains left out),
    at the run's start and end (validation/drag/coordination.py, module doc: the rules); "—" for a row stored
    before they were recorded."""
    from ..coordination import RATTLER_CONTACTS, SHELLS, SURFACE_LAYER

    def z(r, field):
        a, b = (getattr(r, f"{field}_{when}", float("nan")) for when in ("start", "end"))
        return "—" if a != a and b != b else f"{fmt(a)} → {fmt(b)}"

    lines = [f"Contacts counted from each run's first and last state: shells of one mean grain diameter d from the "
             f"intruder's surface (shell 1 holds the grains touching it), and the bulk beyond {SHELLS}d and more than "
             f"{SURFACE_LAYER:g}d below the free surface without rattlers (< {RATTLER_CONTACTS} contacts). The engine's "
             "own Z is over all grains. A bulk Z rising from start to end: the bed compacted during the run.", "",
             "| engine | θ [°] | R [m] | v [m/s] | Z engine (all) | "
             + " | ".join(f"Z shell {k}" for k in range(1, SHELLS + 1)) + " | Z bulk | bulk rattlers |",
             "|---|---|---|---|---|" + "---|" * (SHELLS + 2)]
    for r in df.itertuples():
        lines.append(f"| {r.engine} | {r.friction_angle:g} | {r.radius:g} | {r.speed:g} | {fmt(r.coordination)} | "
                     + " | ".join(z(r, f"z_shell_{k}") for k in range(1, SHELLS + 1))
                     + f" | {z(r, 'z_bulk')} | {z(r, 'rattler_fraction')} |")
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


def runs_lines(df: pd.DataFrame) -> list[str]:
    """Markdown: the *Runs* table, one row per run of the results table with its bed size, kernel
    fingerprint, F̄ and its interval, contacts, Z, κ, power, τ, convergence, drift, transient and window."""
    lines = ["| engine | bed | bed key | kernel | θ [°] | R [m] | v [m/s] | Fr | F̄ | n | Z | κ | F√(gR)/n [W] |"
             " τ [samples] | converged | first / second half drag [N] | drifting | transient [s] (travel [m]) |"
             " window [s] | wall s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    beds = bed_sizes(df)
    for i, r in zip(df.index, df.itertuples()):
        lines.append(f"| {r.engine} | {beds[i]} | {str(getattr(r, 'bed_key', '') or '—')[:8]} | "
                     f"{str(getattr(r, 'source_fingerprint', '') or '—')[:8]} | "
                     f"{r.friction_angle:g} | {r.radius:g} | {r.speed:g} | {r.froude:.3g} | "
                     f"{fmt(r.normalised_force, r.normalised_force_ci)} | {r.contacts:.3g} | {r.coordination:.3g} | "
                     f"{r.kappa:.3g} | {r.power_per_contact:.3g} | {r.tau:.3g} | {'yes' if r.converged else 'no'} | "
                     f"{fmt(r.first_half_force, r.first_half_ci, 4)} / {fmt(r.second_half_force, r.second_half_ci, 4)}"
                     f" | {'yes' if r.drifting else 'no'} (±{r.drift_ci:.2g}) | {r.transient:.3g} "
                     f"({r.transient_travel:.3g}) | {r.window:.3g} | {two_sig(r.wall_time)} |")
    return lines


def finite_size(df: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """The finite-size study from the table's own rows (validation.drag.finite_size.size_beds / size_rows: the
    same table ``dragbench cost --study drag-size`` builds from a fresh sweep): per bed of the study, smallest
    first, each run at θ = 15°, Fr = 0.5, 1, 2 with particles, steps, wall time, its interval and the largest
    bed's comparison; a bed without runs is "not run yet" (or refused by its preset).  The study's radius comes
    first; rows at other radii of that point set are listed apart, each against its own largest bed.  Returns
    (tidy frame for the CSV, Markdown lines)."""
    from ..finite_size import (SIZE_BEDS, SIZE_FRICTION, SIZE_FROUDE, SIZE_RADIUS, size_beds, size_point_refused,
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
                                 f"{fmt(d['value'], d['interval'])} | {_versus(d)} | {k['value']:.3g} | "
                                 f"{_versus(k)} | {'yes' if d['converged'] else 'no'} | {d['steps']} | "
                                 f"{two_sig(d['wall_time'])} | {str(d['source_fingerprint'])[:8] or '—'} |")
            if not table.empty:
                fits = table[table["quantity"] == "fit_slope"]
                lines += ["", "| bed | fit slope dF̄/dFr (least squares over the Fr both it and the largest bed ran) "
                          "| over Fr | vs largest bed | wall s, all its runs |", "|---|---|---|---|---|"]
                lines += [f"| {r['bed']} | {fmt(r['value'])} | {r.get('fit_points') or '—'} | {_versus(r)} | "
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
    from ..store import bed_description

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
