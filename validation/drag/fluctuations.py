"""Drag fluctuations as a cross-engine observable: force drops, power spectra and a two-sample test.

Means can agree while the stick–slip content does not (paper Fig. 3 inset: the drag rises slowly as
grains jam ahead of the intruder and drops when a force chain fails).

* **Force drops** (as in Albert et al., "Stick-slip fluctuations in granular drag", PRE 64, 031307
  (2001)): maximal runs of consecutive decreasing samples F_{i+1} < F_i; a drop's size is
  F_start − F_end [N] and its duration (end − start)·Δt [s].  Drops smaller than ``min_size`` (default
  :data:`MIN_DROP_FRACTION` of the window's standard deviation) are sampling noise and are not counted.
* **Power spectrum**: Welch's estimate (scipy.signal.welch, Hann window, segments of ``nperseg``
  samples, mean removed) of the drag over the averaging window, as a one-sided PSD [N²/Hz].
* **Two-sample test** between engines on the same bed: Kolmogorov–Smirnov on the drop sizes
  (scipy.stats.ks_2samp).  Its p-value assumes independent drops; two engines that still track one
  trajectory (see paired.py's decorrelation time) produce nearly the same drops, so a high p-value there
  says the codes agree on that trajectory, not that two independent steady states share a distribution.
"""
from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from scipy import signal, stats

from .paired import PAIR_KEYS, pair_order, load_drag_series

__all__ = ["force_drops", "DropStatistics", "drop_statistics", "power_spectrum", "drop_size_test",
           "fluctuation_table", "MIN_DROP_FRACTION"]

#: drops smaller than this fraction of the window's standard deviation are not counted
MIN_DROP_FRACTION = 0.05


def force_drops(force, dt: float, min_size: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(sizes [N], durations [s]) of the maximal runs of decreasing samples with size ≥ ``min_size``."""
    f = np.asarray(force, float)
    if len(f) < 2:
        return np.empty(0), np.empty(0)
    down = np.diff(f) < 0
    edges = np.diff(np.concatenate(([0], down.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)    # run covers f[start … end]
    sizes = f[starts] - f[ends]
    durations = (ends - starts) * dt
    keep = sizes >= min_size
    return sizes[keep], durations[keep]


@dataclass(frozen=True)
class DropStatistics:
    """Summary of one run's force drops over its averaging window."""
    drops: int
    drop_rate: float             #: drops per second
    mean_drop: float             #: [N]
    median_drop: float
    max_drop: float
    mean_drop_duration: float    #: [s]
    spectral_peak: float         #: frequency of the PSD maximum above the lowest bin [Hz]
    spectral_centroid: float     #: Σ f S(f) / Σ S(f) [Hz]

    def to_dict(self) -> dict:
        return asdict(self)


def power_spectrum(force, dt: float, nperseg: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies [Hz], one-sided PSD [N²/Hz]) by Welch's method (see module docstring)."""
    f = np.asarray(force, float)
    return signal.welch(f, fs=1.0 / dt, nperseg=min(nperseg, len(f)), detrend="constant")


def drop_statistics(force, dt: float, min_fraction: float = MIN_DROP_FRACTION) -> tuple[DropStatistics, np.ndarray]:
    """(summary, drop sizes) of one window of drag samples spaced ``dt``."""
    f = np.asarray(force, float)
    sizes, durations = force_drops(f, dt, min_fraction * float(np.std(f)))
    freq, psd = power_spectrum(f, dt)
    body = slice(1, None) if len(freq) > 1 else slice(None)
    peak = float(freq[body][np.argmax(psd[body])]) if len(freq) else float("nan")
    centroid = float(np.sum(freq * psd) / np.sum(psd)) if np.sum(psd) > 0 else float("nan")
    span = len(f) * dt
    nan = float("nan")
    return DropStatistics(
        drops=int(len(sizes)), drop_rate=len(sizes) / span if span > 0 else nan,
        mean_drop=float(np.mean(sizes)) if len(sizes) else nan,
        median_drop=float(np.median(sizes)) if len(sizes) else nan,
        max_drop=float(np.max(sizes)) if len(sizes) else nan,
        mean_drop_duration=float(np.mean(durations)) if len(durations) else nan,
        spectral_peak=peak, spectral_centroid=centroid), sizes


def drop_size_test(sizes_a, sizes_b) -> dict:
    """Two-sample Kolmogorov–Smirnov test on two runs' drop sizes: statistic D, p-value, sample sizes."""
    a, b = np.asarray(sizes_a, float), np.asarray(sizes_b, float)
    if len(a) < 2 or len(b) < 2:
        return {"ks_statistic": float("nan"), "ks_pvalue": float("nan"), "drops": len(a), "reference_drops": len(b)}
    res = stats.ks_2samp(a, b)
    return {"ks_statistic": float(res.statistic), "ks_pvalue": float(res.pvalue), "drops": len(a),
            "reference_drops": len(b)}


def _window(out, row) -> tuple[np.ndarray, float]:
    t, f = load_drag_series(out, row)
    keep = t > float(row["transient"])
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    return f[keep], dt


def fluctuation_table(out, table: pd.DataFrame, reference: str = "reference") -> dict:
    """{"runs": per-job drop statistics, "pairs": KS tests per engine pair on the same point (PAIR_KEYS)}."""
    runs, pairs = [], []
    if table.empty:
        return {"runs": runs, "pairs": pairs}
    sizes = {}
    for _, row in table.iterrows():
        f, dt = _window(out, row)
        summary, s = drop_statistics(f, dt)
        sizes[row["key"]] = s
        runs.append({"key": row["key"], "engine": row["engine"], **{k: row[k] for k in PAIR_KEYS},
                     "froude": row.get("froude"), **summary.to_dict()})
    for keys, grp in table.groupby(list(PAIR_KEYS)):
        by = {r["engine"]: r for _, r in grp.iterrows()}
        for x, y in itertools.combinations(sorted(by), 2):
            num, den = pair_order(x, y, reference)
            pairs.append({**dict(zip(PAIR_KEYS, keys)), "engine": num, "reference": den,
                          **drop_size_test(sizes[by[num]["key"]], sizes[by[den]["key"]])})
    return {"runs": runs, "pairs": pairs}
