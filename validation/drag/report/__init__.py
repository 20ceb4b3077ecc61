"""Figures in the manner of the paper's Figs. 3–7, a tidy results table and a Markdown report.

``build_report(out)`` reads every finished job under ``out/jobs`` (nothing is rerun) and writes
``out/report/``: ``results.csv`` (and ``results.parquet`` when pyarrow is installed), ``analysis.json``,
``fig3_force_history.png``, ``fig4_force_frictional.png``, ``fig5_force_frictionless.png``,
``fig6_kappa.png``, ``fig7_power.png``, ``cross_engine.png`` (when two engines share a point),
``fluctuations.png``, ``finite_size.csv`` (the finite-size study from these runs), ``claims.json`` and
``report.md`` stating, for each of the paper's claims and each bed size, whether these runs reproduce it,
with numbers, beside what the paper itself states (validation/data/paper_figures.yaml).

The package, one job per module (each imports only those above it in this list):

* ``text`` — how a number is written (two significant figures, a value with its 95 % half-width);
* ``steady`` — today's averaging window and the *Steady state by travel* section;
* ``origins`` — runs of one engine that must not be pooled (other identities, other beds);
* ``rows`` — the results table (:func:`results_table`);
* ``pairs`` — the engine-pair verdicts (full runs and branch studies) and their ``--json`` summaries;
* ``figures`` — the seven figures, all written by one atomic writer (``figures.save``);
* ``claims`` — one function per paper claim (``claims.CLAIMS``) and the method checks;
* ``tables`` — the Markdown tables of runs and beds, and the finite-size study (:func:`finite_size`);
* ``markdown`` — ``report.md``, its sections in order;
* ``build`` — :func:`build_report`, every file of the report built whole or not at all.

This module re-exports the names callers use (``from validation.drag.report import build_report``).
"""
from __future__ import annotations

from .build import build_report
from .claims import CLAIMS, PLATEAU_WORDS, Claim, bed_claims, claims
from .figures import branch_ratio_points, by_bed, fig_cross, fig_fluctuations
from .origins import point_text, separate_origins
from .pairs import (BRANCH_JSON_KEYS, PAIR_JSON_KEYS, branch_summaries, branch_verdict, branch_verdict_lines,
                    pair_summaries, verdict_lines)
from .rows import by_mean_grain_weight, results_table
from .steady import steady_state_lines, steady_state_runs
from .tables import coordination_lines, finite_size, fluctuation_lines, normalisation_lines, target_lines
from .text import two_sig

__all__ = ["results_table", "build_report", "claims", "bed_claims", "Claim", "CLAIMS", "finite_size",
           "pair_summaries", "PAIR_JSON_KEYS", "two_sig", "branch_summaries", "BRANCH_JSON_KEYS", "separate_origins",
           "branch_verdict", "branch_verdict_lines", "verdict_lines", "by_mean_grain_weight", "point_text",
           "PLATEAU_WORDS", "steady_state_lines", "steady_state_runs", "target_lines", "fluctuation_lines",
           "normalisation_lines", "coordination_lines", "fig_fluctuations", "fig_cross", "branch_ratio_points",
           "by_bed"]
