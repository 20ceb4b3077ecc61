"""Paired comparison of two engines that ran the same bed and the same set-up.

Every engine starts from the same settled bed, so for a while their drag traces F_a(t), F_b(t) lie on top
of each other: the difference series d = F_a − F_b has a far smaller variance than either trace, and its
mean (with the same honest interval as single means, :func:`validation.drag.statistics.estimate_mean`)
measures the systematic difference much more sharply than two independent intervals.  Chaos then
amplifies the last digits and the trajectories part; after that the paired interval is no sharper than
the unpaired one (d has variance ≈ 2σ²), but still honest.

Measured on the averaging window of both runs, at matched sample times:

* ``paired_difference`` ± ci: mean of d;
* ``paired_ratio`` ± ci: ā/b̄, with the delta-method (ratio-estimator) error: var(ā/b̄) ≈ var(z̄)/b̄² for
  z = a − (ā/b̄) b, which carries the paired covariance (Cochran, *Sampling Techniques*, 3rd ed., §6.3);
  z̄'s error from estimate_mean, so the autocorrelation of z is accounted for and the interval is Student t
  with that estimate's degrees of freedom;
* ``trace_correlation``: Pearson's r between the two traces;
* ``rms_difference``: √⟨d²⟩;
* ``decorrelation_time``: over the whole run, the first time the running RMS of d over
  :data:`ENVELOPE_SAMPLES` samples exceeds :data:`DECORRELATION_FRACTION` of the second trace's standard
  deviation over the window; when it never does, the run length with ``decorrelated = False``
  (reported as "> run length").
"""
from __future__ import annotations

import itertools
import logging
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .statistics import estimate_mean, t_halfwidth

log = logging.getLogger(__name__)

__all__ = ["PairedComparison", "match_series", "ratio_of_means", "decorrelation_time", "compare_pair",
           "load_drag_series", "paired_table", "pair_order", "precision_comparison", "DECORRELATION_FRACTION", "ENVELOPE_SAMPLES", "PAIR_KEYS"]

#: the two trajectories have parted once the running RMS difference exceeds this fraction of σ(F)
DECORRELATION_FRACTION = 0.5
#: samples in the running RMS of the difference (5 ms at ci-tiny's 0.5 ms sampling)
ENVELOPE_SAMPLES = 10
#: columns that define "the same bed and the same set-up"
PAIR_KEYS = ("bed_key", "radius", "speed", "friction_angle")


@dataclass(frozen=True)
class PairedComparison:
    """Paired statistics of trace a against trace b (b is the denominator of the ratio)."""
    samples: int
    paired_difference: float          #: mean of a − b over the window [N]
    paired_difference_ci: float
    paired_difference_converged: bool
    paired_ratio: float               #: ā / b̄
    paired_ratio_ci: float            #: 95 % half-width, t_{0.975, dof} · se
    paired_ratio_stderr: float
    paired_ratio_dof: float
    trace_correlation: float
    rms_difference: float             #: √⟨(a − b)²⟩ over the window [N]
    decorrelation_time: float         #: [s] from the start of the run; the run length when not decorrelated
    decorrelated: bool
    run_length: float                 #: the matched series' time span [s]

    def to_dict(self) -> dict:
        return asdict(self)


def match_series(t_a, f_a, t_b, f_b, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, a, b) at the sample times both series hold, matched on round(t/dt) (engines write the same grid)."""
    ia = np.rint(np.asarray(t_a, float) / dt).astype(np.int64)
    ib = np.rint(np.asarray(t_b, float) / dt).astype(np.int64)
    common, pa, pb = np.intersect1d(ia, ib, assume_unique=False, return_indices=True)
    return common * dt, np.asarray(f_a, float)[pa], np.asarray(f_b, float)[pb]


def ratio_of_means(a, b) -> tuple[float, float, float, bool]:
    """(r = ā/b̄, its standard error, dof, converged) for paired series (delta method, see module doc)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    mb = float(np.mean(b))
    if mb == 0:
        return math.nan, math.inf, 1.0, False
    r = float(np.mean(a)) / mb
    z = estimate_mean(a - r * b)
    return r, z.stderr / abs(mb), z.dof, z.converged


def decorrelation_time(t, a, b, sigma: float, *, fraction: float = DECORRELATION_FRACTION,
                       samples: int = ENVELOPE_SAMPLES) -> tuple[float, bool]:
    """(first t − t₀ where the running RMS of a − b over ``samples`` samples exceeds fraction·σ, True),
    or (run length, False) when it never does."""
    t, d = np.asarray(t, float), np.asarray(a, float) - np.asarray(b, float)
    if len(t) == 0:
        return 0.0, False
    run = float(t[-1] - t[0])
    w = max(1, min(int(samples), len(d)))
    csum = np.concatenate(([0.0], np.cumsum(d * d)))
    rms = np.sqrt((csum[w:] - csum[:-w]) / w)          # rms[i] covers samples i … i + w − 1
    above = np.flatnonzero(rms > fraction * sigma)
    if not math.isfinite(sigma) or sigma <= 0 or above.size == 0:
        return run, False
    return float(t[above[0] + w - 1] - t[0]), True


def compare_pair(t, a, b, t_start: float) -> PairedComparison:
    """Paired statistics of matched traces a, b (same times ``t``); window t > t_start."""
    t, a, b = np.asarray(t, float), np.asarray(a, float), np.asarray(b, float)
    keep = t > t_start
    if np.count_nonzero(keep) < 8:
        raise ValueError(f"matched samples after t_start = {t_start}: {np.count_nonzero(keep)}; need at least 8")
    aw, bw = a[keep], b[keep]
    d = estimate_mean(aw - bw)
    r, se, dof, _ = ratio_of_means(aw, bw)
    sa, sb = float(np.std(aw)), float(np.std(bw))
    corr = float(np.corrcoef(aw, bw)[0, 1]) if sa > 0 and sb > 0 else math.nan
    tdec, dec = decorrelation_time(t, a, b, sb)
    return PairedComparison(
        samples=int(keep.sum()), paired_difference=d.mean, paired_difference_ci=d.ci95,
        paired_difference_converged=d.converged, paired_ratio=r, paired_ratio_ci=t_halfwidth(se, dof),
        paired_ratio_stderr=se, paired_ratio_dof=dof, trace_correlation=corr,
        rms_difference=float(np.sqrt(np.mean((aw - bw) ** 2))), decorrelation_time=tdec, decorrelated=dec,
        run_length=float(t[-1] - t[0]))


def load_drag_series(out: str | Path, row) -> tuple[np.ndarray, np.ndarray]:
    """(time, drag −F_x on the intruder) of one finished job, from ``out/jobs/<key>/result/timeseries.csv``."""
    ts = pd.read_csv(Path(out) / "jobs" / row["key"] / "result" / "timeseries.csv")
    return ts["time"].to_numpy(float), -ts[f"fx_{int(row['intruder'])}"].to_numpy(float)


def pair_order(x: str, y: str, reference: str) -> tuple[str, str]:
    """(numerator, denominator) of an engine pair.  The denominator is the reference engine, else a
    reference-engine run of another engine's model (label ``reference (<engine> model)``), else the
    alphabetically first."""
    def rank(name: str) -> int:
        return 0 if name == reference else 1 if name.startswith(f"{reference} (") else 2

    if (rank(y), y) < (rank(x), x):
        return x, y
    return y, x


def paired_table(out: str | Path, table: pd.DataFrame, reference: str = "reference",
                 sample_interval: float | None = None) -> list[dict]:
    """Paired records for every engine pair that ran the same bed and set-up (:data:`PAIR_KEYS`).

    Each record names the two jobs (``key``, ``reference_key``), the engines and the
    :class:`PairedComparison` fields.  Sample times are matched on the smallest spacing found in the
    first series unless ``sample_interval`` is given.
    """
    if table.empty or not set(PAIR_KEYS) <= set(table.columns):
        return []
    records = []
    for keys, grp in table.groupby(list(PAIR_KEYS)):
        rows = {r["engine"]: r for _, r in grp.iterrows()}
        for x, y in itertools.combinations(sorted(rows), 2):
            num, den = pair_order(x, y, reference)
            ra, rb = rows[num], rows[den]
            ta, fa = load_drag_series(out, ra)
            tb, fb = load_drag_series(out, rb)
            dt = sample_interval if sample_interval else float(np.min(np.diff(ta)))
            t, a, b = match_series(ta, fa, tb, fb, dt)
            try:
                cmp = compare_pair(t, a, b, float(max(ra["transient"], rb["transient"])))
            except ValueError as exc:           # e.g. the two runs share too few sample times
                log.warning("paired %s / %s (jobs %s, %s): %s", num, den, ra["key"], rb["key"], exc)
                continue
            records.append({**dict(zip(PAIR_KEYS, keys)), "engine": num, "reference": den, "key": ra["key"],
                            "reference_key": rb["key"], **cmp.to_dict()})
    return records


def precision_comparison(setup, cache_dir, workdir, engine: str = "reference",
                         precisions: tuple[str, str] = ("float32", "float64")) -> dict:
    """One engine at two precision builds on the same bed and set-up, paired: how long round-off alone
    keeps two runs on one trajectory (compare with the decorrelation time of two codes).

    Returns the :class:`PairedComparison` fields of precisions[0] against precisions[1], with the engine,
    the precisions and each run's wall time.
    """
    from .bed import drag_scene, prepare_bed
    from adapters.factory import batch_engine

    bed = prepare_bed(setup, cache_dir)
    scene = drag_scene(bed, setup)
    runs = {}
    for p in precisions:
        result = batch_engine(engine, precision=p).run(scene, Path(workdir) / p)
        runs[p] = result
    (pa, pb) = precisions
    ta, fa = runs[pa].timeseries["time"].to_numpy(float), -runs[pa].timeseries[f"fx_{bed.intruder}"].to_numpy(float)
    tb, fb = runs[pb].timeseries["time"].to_numpy(float), -runs[pb].timeseries[f"fx_{bed.intruder}"].to_numpy(float)
    t, a, b = match_series(ta, fa, tb, fb, setup.sample_interval)
    cmp = compare_pair(t, a, b, setup.transient)
    return {"engine": engine, "precision": pa, "reference_precision": pb,
            "wall_time": float(runs[pa].metadata.get("wall_time", math.nan)),
            "reference_wall_time": float(runs[pb].metadata.get("wall_time", math.nan)), **cmp.to_dict()}
