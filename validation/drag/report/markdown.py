"""The drag report's ``report.md``: its sections in order, from the results table, analysis and claims.

:func:`report_markdown` assembles the document: the engine-pair verdicts first (validation/drag/report/pairs.py),
the runs kept apart or moved to today's window, then per bed size the paper's claims
(validation/drag/report/claims.py, :func:`claims_lines`) beside what the paper states (:func:`paper_lines`), the
finite-size study, the cross-engine comparison and the tables of runs and beds
(validation/drag/report/tables.py), the figures and the failed jobs.
"""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from ..analysis import bed_sizes
from .claims import Claim, short_verdict
from .pairs import branch_verdict_lines, cross_engine_lines, verdict_lines
from .steady import steady_state_lines, window_change_lines
from .tables import (bed_table, coordination_lines, fluctuation_lines, normalisation_lines, runs_lines,
                     target_lines)

__all__ = ["report_markdown", "claims_lines", "paper_lines"]

#: what every sweep report says of its numbers before the claims (normalisation, window, intervals, κ)
METHOD_TEXT = ("F̄ = F/(⟨m⟩g) with ⟨m⟩g = (4/3)πρg⟨r³⟩ over the bed's free grains, the mean grain weight "
               "(1.007–1.02 × the weight m(r̄)g of a grain of the mean radius for these ±10 % beds; the paper "
               "prints F/(4πρr²), which has units m²/s² and is not dimensionless; the tables give it beside). "
               "The averaging window starts where today's steady-state rule says (the preset's transient by "
               "travel). Drag = −⟨F_x⟩ over the averaging window; "
               "intervals are 95 % Student t, from the more conservative of block averaging and Sokal's "
               "integrated autocorrelation time of the correlated samples; a mean is unconverged when its window "
               "holds fewer than 30 autocorrelation times τ, and a claim resting on one is inconclusive. "
               "κ uses Eq. 6 as printed, "
               "κ = Z(R+r)²/(n·2√3 r²), which equals 1 in the paper's stated static limit.")


def report_markdown(out: Path, df: pd.DataFrame, analysis: dict, per_bed: dict[str, list[Claim]],
                    size_lines: list[str], figs: dict[str, Path | None], studies: list[dict],
                    cache_dir: Path) -> str:
    """The text of ``report.md`` for the runs ``df`` of ``out`` (a sweep output or a results store):
    ``analysis`` their analysis, ``per_bed`` their claims per bed size (validation/drag/report/claims.py
    ``bed_claims``), ``size_lines`` the finite-size section (tables.finite_size), ``figs`` the figures by
    title (figures.write_figures), ``studies`` the branch studies of ``out``; beds described from
    ``cache_dir`` where ``out`` holds no copy."""
    cross = pd.DataFrame(analysis["cross_engine"])
    lines = _opening_lines(out, df, cross, studies)
    if df.empty:
        lines += ["No finished jobs under this directory."]
    else:
        lines += _run_lines(out, df, analysis, cross, per_bed, size_lines, cache_dir)
    lines += ["", "## Figures", ""]
    for title, p in figs.items():
        if p is not None:
            lines.append(f"![{title}]({Path(p).name})")
    lines += failed_lines(out)
    return "\n".join(lines) + "\n"


def _opening_lines(out: Path, df: pd.DataFrame, cross: pd.DataFrame, studies: list[dict]) -> list[str]:
    """The title, the engine-pair verdicts, and the runs kept apart, left out, moved or pooled."""
    lines = [f"# Intruder drag: {'campaign report (results store)' if (out / 'store.json').exists() else 'sweep report'}", ""]
    beds = (dict(zip(df["bed_key"].astype(str), df["bed_size"].astype(str)))
            if {"bed_key", "bed_size"} <= set(df.columns) else {})
    top = branch_verdict_lines(studies, out, beds) + ([] if cross.empty else verdict_lines(cross, beds))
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
    return lines


def _run_lines(out: Path, df: pd.DataFrame, analysis: dict, cross: pd.DataFrame, per_bed: dict[str, list[Claim]],
               size_lines: list[str], cache_dir: Path) -> list[str]:
    """The sections of a report with runs: the claims per bed size, the paper, bed size, cross-engine
    comparison, run length, fluctuations, normalisation, coordination, steady state, runs, beds, deviations."""
    lines = [f"{len(df)} finished runs; engines: {', '.join(sorted(df['engine'].unique()))}; presets: "
             f"{', '.join(sorted(df['preset'].unique()))}.", "", METHOD_TEXT, "",
             "## Paper claims, per bed size", ""]
    lines += claims_lines(per_bed, bed_sizes(df).value_counts().to_dict())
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
    lines += ["", "## Runs", ""] + runs_lines(df)
    lines += ["", "## Beds", "", "Beds of one recipe (preset, θ, R, seed) settled by kernels or on machines that give other bits "
              "are other realizations of the same bed size, pooled by the claims above; the settled scene's hash "
              "tells them apart (equal hashes: the same grains bit for bit).", "",
              "| bed key | θ [°] | R [m] | free grains | settled for [s] | KE per grain / "
              "threshold [J] (met) | surface z [m] | intruder depth [m] | Z at end | settled scene |",
              "|---|---|---|---|---|---|---|---|---|---|"] + bed_table(df, cache_dir, out)
    devs = sorted({d for d in df.get("deviations", pd.Series(dtype=str)).fillna("") if d})
    if devs:
        lines += ["", "## Contact-model deviations (closest realizable option)", ""] + [f"- {d}" for d in devs]
    return lines


def failed_lines(out: Path) -> list[str]:
    """The *Failed jobs* section: one line per record under ``out/failed`` ([] when none)."""
    failed = sorted((out / "failed").glob("*.json")) if (out / "failed").exists() else []
    if not failed:
        return []
    lines = ["", "## Failed jobs", ""]
    for f in failed:
        rec = json.loads(f.read_text())
        lines.append(f"- {rec['engine']} R={rec['radius']:g} v={rec['speed']:g} θ={rec['friction_angle']:g}: "
                     f"{rec['error'].splitlines()[0]} (work directory {rec['workdir']})")
    return lines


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
            cells.append(short_verdict(c.verdict) if c else "not tested")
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
