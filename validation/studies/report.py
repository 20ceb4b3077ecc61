"""Render study tables: tidy CSV, log–log Pareto plots (error vs wall time) and Markdown summaries.

Everything is written atomically (temporary file + rename), so a reader never sees half a report.
"""
from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import pandas as pd

from adapters.files import atomic_write_bytes, write_figure

from .cost import TARGETS, cheapest

log = logging.getLogger(__name__)

__all__ = ["pareto_front", "write_table", "pareto_plots", "cost_summary", "write_cost_report",
           "stability_table", "stability_markdown"]

ERROR_FLOOR = 1e-17      #: errors of exactly 0 are drawn at this floor on a log axis


def pareto_front(cost: np.ndarray, error: np.ndarray) -> np.ndarray:
    """Indices of the points not dominated in (cost, error), both minimised, ordered by cost."""
    cost, error = np.asarray(cost, float), np.asarray(error, float)
    order = np.lexsort((error, cost))
    front, best = [], math.inf
    for k in order:
        if np.isfinite(error[k]) and error[k] < best:
            front.append(int(k))
            best = error[k]
    return np.asarray(front, dtype=int)


def write_table(frame: pd.DataFrame, path: Path) -> Path:
    """``frame`` as CSV at ``path``, written atomically."""
    atomic_write_bytes(path, frame.to_csv(index=False).encode())
    return path


def pareto_plots(frame: pd.DataFrame, directory: Path) -> list[Path]:
    """One PNG per (study, engine, quantity): log–log error against wall time, the front joined."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for (study, engine, quantity), g in frame.groupby(["study", "engine", "quantity"], sort=True):
        g = g[np.isfinite(g["error"].astype(float)) & (g["wall_time"].astype(float) > 0)]
        if g.empty:
            continue
        fig, ax = plt.subplots(figsize=(5.2, 3.8))
        cost = g["wall_time"].to_numpy(float)
        err = np.maximum(g["error"].to_numpy(float), ERROR_FLOOR)
        ax.loglog(cost, err, "o", color="C0")
        for c, e, label in zip(cost, err, g["setting"]):
            ax.annotate(str(label), (c, e), fontsize=6, xytext=(3, 3), textcoords="offset points")
        front = pareto_front(cost, err)
        ax.loglog(cost[front], err[front], "-", color="C1", label="Pareto front")
        target = TARGETS.get(quantity)
        if target:
            ax.axhline(target, color="C3", ls="--", lw=0.8, label=f"target {target:g}")
        ax.set_xlabel("wall time [s]")
        ax.set_ylabel(f"error in {quantity}")
        ax.set_title(f"{study}: {engine}", fontsize=9)
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = write_figure(fig, directory / f"pareto_{study}_{engine}_{quantity}.png", format="png", dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def _fmt(x) -> str:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not math.isfinite(x):
        return "—"
    return f"{x:.3g}"


def cost_summary(frame: pd.DataFrame, study: str, command: str = "") -> str:
    """Markdown: the cheapest setting meeting each target, then the full table."""
    best = cheapest(frame)
    lines = [f"# Cost study: {study}", ""]
    if command:
        lines += [f"Command: `{command}`", ""]
    lines += ["## Cheapest setting within the target error", "",
              "| engine | quantity | target | cheapest setting | its error | its wall time [s] | ranked by | "
              "resolvable | settings tried |",
              "|---|---|---|---|---|---|---|---|---|"]
    for _, r in best.iterrows():
        resolved = "yes" if r["resolved"] else f"no: reference ±{r['reference_interval']:.1%}"
        lines.append(f"| {r['engine']} | {r['quantity']} | {r['target']:g} | {r['cheapest_setting']} | "
                     f"{_fmt(r['error'])} | {_fmt(r['wall_time'])} | {r['ranked_by']} | {resolved} | "
                     f"{r['settings_tried']} |")
    lines += ["", "\"Resolvable: no\" marks a comparison whose reference run has a 95 % interval wider than the "
              "target: the error there is mostly noise (chaotic trajectories), and a longer window or a bigger "
              "bed is needed before the target can be judged."]
    from .drag_cost import price_markdown

    prices = price_markdown(frame)        # the drag rows priced with an interval (validation/studies/drag_cost.py)
    if prices:
        lines += ["", prices.rstrip("\n"), "", f"![price list](plots/price_list_{study}.png)"]
    eff = frame[frame["quantity"] == "wall_per_step"]
    if len(eff):
        base = eff[eff["setting"] == "all effects"]
        t0 = float(base["value"].iloc[0]) if len(base) else math.nan
        lines += ["", "## Cost per step, relative to all effects on", "",
                  "| setting | us/step | relative | mean-drag change | neighbour pairs | notes |", "|---|---|---|---|---|---|"]
        for _, r in eff.iterrows():
            lines.append(f"| {r['setting']} | {1e6 * float(r['value']):.1f} | {float(r['value']) / t0:.2f} | "
                         f"{_fmt(r['error'])} | {r['pairs']} | {r['notes']} |")
        lines += ["", "Dropping an effect changes the physics (the drag change is over a few hundredths of a second "
                  "only), so no \"cheapest\" effect is named; the default skin (0.2 r) runs the same physics as "
                  "\"all effects\", and the difference of their timings is the timing noise."]
    refs = frame.groupby("quantity")["reference"].first()
    lines += ["", "Errors are measured against:", ""]
    lines += [f"- `{q}`: {ref}" for q, ref in refs.items()]
    lines += ["", "## All measurements", "",
              "| engine | setting | quantity | value | error | wall [s] | steps | notes |", "|---|---|---|---|---|---|---|---|"]
    for _, r in frame.iterrows():
        lines.append(f"| {r['engine']} | {r['setting']} | {r['quantity']} | {_fmt(r['value'])} | {_fmt(r['error'])} | "
                     f"{_fmt(r['wall_time'])} | {r['steps']} | {r['notes']} |")
    return "\n".join(lines) + "\n"


def write_cost_report(frame: pd.DataFrame, study: str, out: Path, command: str = "") -> dict[str, Path]:
    """cost_<study>.csv, the Pareto plots and the Markdown summary of one cost study in ``out``, all built
    in a temporary directory first and moved in together (:func:`validation.staged.commit_files`): a build
    that fails midway (a full disk) leaves the previous report's files as they were."""
    from ..staged import commit_files

    out = Path(out)

    def build(tmp: Path) -> list[Path]:
        csv = write_table(frame, tmp / f"cost_{study}.csv")
        md = tmp / f"cost_{study}.md"
        atomic_write_bytes(md, cost_summary(frame, study, command).encode())
        from .drag_cost import price_figure

        price = price_figure(frame, tmp / "plots" / f"price_list_{study}.png")
        return [csv, md, *pareto_plots(frame, tmp / "plots"), *([price] if price is not None else [])]

    csv, md, *plots = commit_files(out, build)
    return {"csv": csv, "summary": md, "plots": plots}


def stability_table(results) -> pd.DataFrame:
    """One row per critical-time-step result (probes left out)."""
    return pd.DataFrame([r.to_dict(probes=False) for r in results])


def stability_markdown(frame: pd.DataFrame, command: str = "") -> str:
    """A Markdown table of the critical time step per engine and case, headed by the command that made it."""
    lines = ["# Critical time step per engine and case", ""]
    if command:
        lines += [f"Command: `{command}`", ""]
    lines += ["| case | engine | critical dt [s] | first unstable dt [s] | evidence | Rayleigh dt [s] | p-wave dt [s] | "
              "critical / Rayleigh | critical / p-wave |", "|---|---|---|---|---|---|---|---|---|"]
    for _, r in frame.iterrows():
        lines.append(f"| {r['case']} | {r['engine']} | {_fmt(r['critical_dt'])} | {_fmt(r['unstable_dt'])} | "
                     f"{r['unstable_evidence']} | {_fmt(r['rayleigh_dt'])} | {_fmt(r['pwave_dt'])} | "
                     f"{_fmt(r['critical_over_rayleigh'])} | {_fmt(r['critical_over_pwave'])} |")
    return "\n".join(lines) + "\n"
