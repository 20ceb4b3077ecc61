"""Comparing engines' Results of one scene, quantity by quantity, paired sample by sample (``dragbench run``,
examples/two_engines.py, the README's Python API).

The compared quantities (:func:`compared_columns`) are the kinetic energy, the coordination and, for each
recorded body, the force components and contact count; each engine's series is paired with the first
engine's with the drag report's paired statistics (:func:`validation.drag.paired.compare_pair`).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd

__all__ = ["compare_results", "compared_columns"]


def compared_columns(scene) -> list[str]:
    """The time-series columns every engine writes for ``scene``: kinetic_energy, coordination, and per
    recorded body fx, fy, fz and contacts."""
    cols = [c for c, on in (("kinetic_energy", scene.recording.kinetic_energy),
                            ("coordination", scene.recording.coordination)) if on]
    for b in scene.recording.bodies:
        cols += [f"fx_{b}", f"fy_{b}", f"fz_{b}", f"contacts_{b}"]
    return cols


def compare_results(results: dict, scene, tolerance: float | None = None, t_start: float = 0.0) -> pd.DataFrame:
    """One row per (engine, quantity): the engine's series paired with the first engine's on the sample
    times both hold after ``t_start`` (:func:`validation.drag.paired.compare_pair`, the drag report's paired
    statistics), with the window means and ``relative_rms`` = RMS(a − b) / RMS(b) (0 when both vanish, inf
    when only b does); ``passed`` is relative_rms <= ``tolerance`` (None without one)."""
    from ..drag.paired import compare_pair, match_series

    names = list(results)
    rows = []
    if len(names) < 2:
        return pd.DataFrame(rows)
    first = results[names[0]].timeseries
    for name in names[1:]:
        ts = results[name].timeseries
        for col in compared_columns(scene):
            t, a, b = match_series(ts["time"], ts[col], first["time"], first[col], scene.dt)
            pair = compare_pair(t, a, b, t_start)
            keep = t > t_start
            scale = float(np.sqrt(np.mean(b[keep] ** 2)))
            rel = pair.rms_difference / scale if scale > 0 else (0.0 if pair.rms_difference == 0 else math.inf)
            passed = None if tolerance is None else bool(rel <= tolerance)
            rows.append({"engine": name, "against": names[0], "quantity": col, "mean_a": float(np.mean(a[keep])),
                         "mean_b": float(np.mean(b[keep])), **dataclasses.asdict(pair), "relative_rms": rel,
                         "tolerance": tolerance, "passed": passed})
    return pd.DataFrame(rows)
