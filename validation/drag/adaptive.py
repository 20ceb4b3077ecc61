"""Adaptive run length: stop a drag run once its mean drag is known to a target relative accuracy.

:class:`TargetInterval` is a stop condition for an engine that can check its own samples while it runs
(the reference engine's ``stop_if``): every ``cadence`` samples after the transient it estimates the mean
drag with :func:`validation.drag.statistics.estimate_mean` and asks for the run to end when the estimate
is converged (≥ 30 autocorrelation times) and its 95 % half-width is below ``target`` · |mean|.  Checking
at a fixed cadence rather than every sample keeps the cost of the check (an FFT of the window) small and
makes the stopping time reproducible.  The condition sees the samples recorded so far as Result rows
(dicts with ``time`` and ``fx_<intruder>``).
"""
from __future__ import annotations

import math

import numpy as np

from .statistics import estimate_mean

__all__ = ["TargetInterval"]


class TargetInterval:
    """Stop once the mean drag over t > ``t_start`` has a 95 % half-width below ``target`` · |mean|."""

    def __init__(self, intruder: int, t_start: float, target: float, *, cadence: int = 100, min_samples: int = 64):
        if not (math.isfinite(target) and target > 0):
            raise ValueError(f"target = {target!r}: must be a relative half-width > 0 (e.g. 0.03 for 3 %)")
        if int(cadence) != cadence or cadence < 1:
            raise ValueError(f"cadence = {cadence!r}: must be a whole number of samples >= 1")
        self.column = f"fx_{int(intruder)}"
        self.t_start, self.target, self.cadence = float(t_start), float(target), int(cadence)
        self.min_samples = int(min_samples)
        self.checked = 0          #: samples seen at the last check
        self.last = None          #: the last MeanEstimate, for the run's report

    def __call__(self, rows) -> str:
        """A reason string when the target is reached (the run should stop), else ""."""
        if len(rows) - self.checked < self.cadence:
            return ""
        self.checked = len(rows)
        drag = np.array([-r[self.column] for r in rows if r["time"] > self.t_start], float)
        if len(drag) < self.min_samples:
            return ""
        est = estimate_mean(drag)
        self.last = est
        if est.converged and est.ci95 < self.target * abs(est.mean):
            return (f"target interval reached: mean drag {est.mean:.6g} ± {est.ci95:.3g} N "
                    f"({est.ci95 / abs(est.mean):.2%} < {self.target:.2%}) over {len(drag)} samples")
        return ""
