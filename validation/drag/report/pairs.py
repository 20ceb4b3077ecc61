"""Do the engines compute the same drag on the same bed? The report's verdicts per engine pair.

Two sources: the full runs compared pairwise (validation/drag/analysis.py ``cross_engine``: the unpaired ratio
of means beside the paired statistics of validation/drag/paired.py), and the steady-state branch studies
(validation/drag/branches.py: every engine restarted from K states of one reference run).  Each verdict is
analysis.pair_verdict's, named with its statistic, interval, bed, Fr and the engines' run options;
:func:`pair_summaries` and :func:`branch_summaries` give the same for ``dragbench drag --json``.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pandas as pd

from ..analysis import PAIR_RULE, pair_verdict
from ..branches import load_branch_studies
from ..presets import froude
from .text import fmt, two_sig

__all__ = ["PAIR_JSON_KEYS", "BRANCH_JSON_KEYS", "cross_engine_lines", "verdict_lines", "branch_verdict",
           "branch_verdict_lines", "branch_context", "engine_settings", "branch_summaries", "pair_summaries"]


#: per engine pair, the keys a --json consumer gets (unpaired and paired side by side)
PAIR_JSON_KEYS = ("engine", "reference", "comparison", "bed_key", "radius", "speed", "friction_angle", "froude", "ratio",
                  "ratio_ci", "overlap", "converged", "paired_ratio", "paired_ratio_ci", "paired_difference",
                  "paired_difference_ci", "trace_correlation", "decorrelation_time", "decorrelated",
                  "rms_difference", "interval_gain", "verdict", "rule")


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
                     f"{fmt(r['paired_difference'], r['paired_difference_ci'])} | {r['interval_gain']:.3g}× | "
                     f"{r['trace_correlation']:.4f} | {r['rms_difference']:.3g} | {dec}")
        else:
            pcols = "n/a | n/a | n/a | n/a | n/a | n/a"
        lines.append(f"| {r['engine']} / {r['reference']} | {r.get('comparison', 'unknown')} | {r['radius']:g} | {r['speed']:g} | {r['friction_angle']:g} | "
                     f"{r['froude']:.3g} | {fmt(r['force'], r['force_ci'])} | "
                     f"{fmt(r['reference_force'], r['reference_force_ci'])} | {fmt(r['ratio'], r['ratio_ci'])}"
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
                     f"{r.get('paired_ratio_dof', math.nan):.3g}; unpaired {fmt(r['ratio'], r['ratio_ci'])})")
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
