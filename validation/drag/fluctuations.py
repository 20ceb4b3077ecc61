"""Drag fluctuations as a cross-engine observable: force drops, power spectra and a two-sample test.

Means can agree while the stick–slip content does not (paper Fig. 3 inset: the drag rises slowly as
grains jam ahead of the intruder and drops when a force chain fails).

* **Force drops** (as in Albert et al., "Stick-slip fluctuations in granular drag", PRE 64, 031307
  (2001)): maximal runs of consecutive decreasing samples F_{i+1} < F_i; a drop's size is
  F_start − F_end [N] and its duration (end − start)·Δt [s].  Drops smaller than ``min_size`` (default
  :data:`MIN_DROP_FRACTION` of the window's standard deviation) are sampling noise and are not counted.
* **Power spectrum**: Welch's estimate (scipy.signal.welch: Hann window, segments of ``nperseg`` ≥
  :data:`MIN_SEGMENT` samples overlapping by half, each segment's mean removed) of the drag over the
  averaging window, as a one-sided PSD G(f) [N²/Hz].  Shorter segments resolve nothing below fs/nperseg
  (64 samples at 1 kHz: 15.6 Hz), so the maximum of a red spectrum lands in the first bin and reads as a
  "stick–slip frequency"; a window shorter than one segment gets no spectrum, and says so.
* **Low-frequency level** S(0) and the interval of the mean.  For a stationary series the variance of
  the mean over a window T is σ²_mean ≈ S₂(0)/T, S₂ the two-sided PSD (the Wiener–Khinchin theorem:
  S₂(0) = Δt Σ_k γ_k, and Var(x̄) ≈ Σ_k γ_k / N; Priestley, *Spectral Analysis and Time Series* (1981)
  §5.3).  scipy's one-sided density doubles every bin above 0 (G = 2 S₂), so σ²_mean ≈ G(0⁺)/(2T).
  G(0⁺) is the mean of Welch bins 2 and 3 (:data:`LOW_BINS`): bin 0 and, through the Hann window's main
  lobe, bin 1 lose power to each segment's mean removal, while the Hann window's transform vanishes at
  whole bins ≥ 2.  The level stands for S(0) only while the spectrum is flat below 3 fs/nperseg, i.e.
  while the drag decorrelates well within a segment; √(G(0⁺)/(2T)) beside the blocking / Sokal standard
  error is the cross-check of that interval.
* **Spectral peak**: claimed only where the spectrum has one — the maximum above bin 0 lies above the
  lowest :data:`RED_BINS` bins and stands above the low-frequency level beyond its sampling spread (a
  Welch bin is S·χ²_ν/ν with ν ≈ 2 × segments; Bonferroni over the bins, :data:`PEAK_LEVEL`).  A
  spectrum highest at its lowest bins is *red* (the drag wanders slowly, no stick–slip period) and
  gets no peak frequency.
* **Two-sample test** between engines on the same bed: Kolmogorov–Smirnov on the drop sizes
  (scipy.stats.ks_2samp).  Its p-value assumes independent drops; two engines that still track one
  trajectory (see paired.py's decorrelation time) produce nearly the same drops, so a high p-value there
  says the codes agree on that trajectory, not that two independent steady states share a distribution.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from scipy import signal, stats

from .paired import PAIR_KEYS, pair_order, load_drag_series

__all__ = ["force_drops", "DropStatistics", "drop_statistics", "power_spectrum", "Spectrum", "spectrum",
           "drop_size_test", "fluctuation_table", "MIN_DROP_FRACTION", "MIN_SEGMENT", "LOW_BINS", "RED_BINS",
           "PEAK_LEVEL"]

#: drops smaller than this fraction of the window's standard deviation are not counted
MIN_DROP_FRACTION = 0.05
MIN_SEGMENT = 1024          #: shortest Welch segment [samples] (≈ 1 Hz resolution at 1 kHz sampling)
LOW_BINS = (2, 3)           #: Welch bins whose mean is the low-frequency level G(0⁺) (see module doc)
RED_BINS = 3                #: a spectrum whose maximum lies in bins 1 … RED_BINS is red: no peak frequency
PEAK_LEVEL = 0.01           #: family-wise false-peak rate of the peak test over all bins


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


def _check_segment(nperseg) -> int:
    if isinstance(nperseg, bool) or not isinstance(nperseg, (int, np.integer)) or nperseg < MIN_SEGMENT:
        raise ValueError(f"nperseg = {nperseg!r}: must be a whole number of samples >= {MIN_SEGMENT}")
    return int(nperseg)


def power_spectrum(force, dt: float, nperseg: int = MIN_SEGMENT) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies [Hz], one-sided PSD [N²/Hz]) by Welch's method (see module docstring); ValueError for a
    series shorter than one segment of ``nperseg`` (≥ :data:`MIN_SEGMENT`) samples."""
    nperseg = _check_segment(nperseg)
    f = np.asarray(force, float)
    if len(f) < nperseg:
        raise ValueError(f"drag series of {len(f)} samples: a Welch spectrum needs at least one segment of "
                         f"{nperseg} samples")
    return signal.welch(f, fs=1.0 / dt, nperseg=nperseg, detrend="constant")


@dataclass(frozen=True)
class Spectrum:
    """One window's Welch spectrum and what is read from it (NaN and ``note`` where it has none)."""
    frequencies: np.ndarray      #: [Hz] (empty without a spectrum)
    psd: np.ndarray              #: one-sided [N²/Hz]
    nperseg: int
    segments: int                #: Welch segments (half-overlapping)
    low_level: float             #: G(0⁺), mean one-sided PSD over LOW_BINS [N²/Hz]
    mean_stderr: float           #: √(G(0⁺) / (2T)), the mean's standard error from the spectrum [N]
    peak: float                  #: frequency of a significant peak [Hz]; NaN for a red or flat spectrum
    red: bool                    #: the maximum above bin 0 lies in bins 1 … RED_BINS
    centroid: float              #: Σ f G(f) / Σ G(f) [Hz]
    note: str                    #: why there is no spectrum or no peak ("" when there is a peak)


def spectrum(force, dt: float, nperseg: int = MIN_SEGMENT) -> Spectrum:
    """The Welch spectrum of ``force`` (samples spaced ``dt``) with its low-frequency level, the mean's
    standard error read from it, and a peak only where one stands out (module docstring: the rules)."""
    nperseg = _check_segment(nperseg)
    f = np.asarray(force, float)
    nan = float("nan")
    if len(f) < nperseg:
        return Spectrum(np.empty(0), np.empty(0), nperseg, 0, nan, nan, nan, False, nan,
                        f"{len(f)} samples, fewer than one {nperseg}-sample Welch segment: no spectrum")
    freq, psd = power_spectrum(f, dt, nperseg)
    segments = (len(f) - nperseg) // (nperseg // 2) + 1
    low = float(np.mean(psd[list(LOW_BINS)]))
    span = len(f) * dt
    k = 1 + int(np.argmax(psd[1:]))
    red = k <= RED_BINS
    nu = 2.0 * segments
    bound = low * stats.chi2.ppf(1.0 - PEAK_LEVEL / (len(psd) - 1), nu) / nu
    if red:
        peak, note = nan, f"red spectrum: highest at its lowest bins (≤ {freq[RED_BINS]:.3g} Hz), no peak frequency"
    elif psd[k] <= bound:
        peak, note = nan, "no peak above the low-frequency level beyond its sampling spread"
    else:
        peak, note = float(freq[k]), ""
    total = float(np.sum(psd))
    return Spectrum(freq, psd, nperseg, segments, low, math.sqrt(low / (2.0 * span)), peak, red,
                    float(np.sum(freq * psd) / total) if total > 0 else nan, note)


@dataclass(frozen=True)
class DropStatistics:
    """Summary of one run's force drops and spectrum over its averaging window."""
    drops: int
    drop_rate: float             #: drops per second
    mean_drop: float             #: [N]
    median_drop: float
    max_drop: float
    mean_drop_duration: float    #: [s]
    spectral_peak: float         #: frequency of a significant PSD peak [Hz]; NaN for a red spectrum or none
    spectral_centroid: float     #: Σ f S(f) / Σ S(f) [Hz]
    red_spectrum: bool           #: the spectrum is highest at its lowest bins
    spectrum_segments: int       #: Welch segments of MIN_SEGMENT samples (0: too short for a spectrum)
    low_frequency_level: float   #: G(0⁺) [N²/Hz]
    spectral_stderr: float       #: √(G(0⁺)/(2T)) [N], the cross-check of the mean's standard error
    spectrum_note: str

    def to_dict(self) -> dict:
        return asdict(self)


def drop_statistics(force, dt: float, min_fraction: float = MIN_DROP_FRACTION) -> tuple[DropStatistics, np.ndarray]:
    """(summary, drop sizes) of one window of drag samples spaced ``dt``."""
    f = np.asarray(force, float)
    sizes, durations = force_drops(f, dt, min_fraction * float(np.std(f)))
    sp = spectrum(f, dt)
    span = len(f) * dt
    nan = float("nan")
    return DropStatistics(
        drops=int(len(sizes)), drop_rate=len(sizes) / span if span > 0 else nan,
        mean_drop=float(np.mean(sizes)) if len(sizes) else nan,
        median_drop=float(np.median(sizes)) if len(sizes) else nan,
        max_drop=float(np.max(sizes)) if len(sizes) else nan,
        mean_drop_duration=float(np.mean(durations)) if len(durations) else nan,
        spectral_peak=sp.peak, spectral_centroid=sp.centroid, red_spectrum=sp.red, spectrum_segments=sp.segments,
        low_frequency_level=sp.low_level, spectral_stderr=sp.mean_stderr, spectrum_note=sp.note), sizes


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
    """{"runs": per-job drop statistics and spectra, "pairs": KS tests per engine pair on the same point
    (PAIR_KEYS)}.  Each run carries its mean's standard error (``stderr``, blocking / Sokal) beside the one
    its spectrum gives (``spectral_stderr``) and their ratio ``spectral_to_stderr``."""
    runs, pairs = [], []
    if table.empty:
        return {"runs": runs, "pairs": pairs}
    sizes = {}
    for _, row in table.iterrows():
        f, dt = _window(out, row)
        summary, s = drop_statistics(f, dt)
        sizes[row["key"]] = s
        se = float(row["stderr"]) if "stderr" in row and pd.notna(row["stderr"]) else float("nan")
        runs.append({"key": row["key"], "engine": row["engine"], **{k: row[k] for k in PAIR_KEYS},
                     "froude": row.get("froude"), **summary.to_dict(), "stderr": se,
                     "spectral_to_stderr": summary.spectral_stderr / se if se > 0 else float("nan")})
    for keys, grp in table.groupby(list(PAIR_KEYS)):
        by = {r["engine"]: r for _, r in grp.iterrows()}
        for x, y in itertools.combinations(sorted(by), 2):
            num, den = pair_order(x, y, reference)
            pairs.append({**dict(zip(PAIR_KEYS, keys)), "engine": num, "reference": den,
                          **drop_size_test(sizes[by[num]["key"]], sizes[by[den]["key"]])})
    return {"runs": runs, "pairs": pairs}
