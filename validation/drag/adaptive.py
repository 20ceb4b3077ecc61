"""Adaptive run length: stop a drag run once its mean drag is known to a target relative accuracy.

:class:`TargetInterval` is a stop condition for an engine that can check its own samples while it runs
(the reference engine's ``stop_if``): every ``cadence`` samples after the transient it estimates the mean
drag with :func:`validation.drag.statistics.estimate_mean` and asks for the run to end when the estimate
is converged (≥ 30 autocorrelation times) and its 95 % half-width is below ``target`` · |mean|.  Checking
at a fixed cadence rather than every sample keeps the cost of the check (an FFT of the window) small and
makes the stopping time reproducible.  The condition sees the samples recorded so far as Result rows
(dicts with ``time`` and ``fx_<intruder>``).

:class:`RunTarget` wires it into a reference-engine run: the engine calls ``stop_if(system, samples)``
after recording each sample (reference_engine/simulation.py, ``simulate``), with the rows recorded so far —
the very rows the Result will hold.  The stop reason starts with :data:`TARGET_REASON`, which the sweep accepts as
a complete run (validation/drag/sweep.py, ``check_complete``).
"""
from __future__ import annotations

import math

import numpy as np

from .statistics import estimate_mean

__all__ = ["TargetInterval", "RunTarget", "TARGET_REASON", "stopped_on_target"]

#: the start of every stop reason a reached target gives
TARGET_REASON = "target interval reached"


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
        self.checked = 0          #: samples seen at the last check (for the report; the cadence is ``due``)
        self.last = None          #: the last MeanEstimate, for the run's report

    def due(self, count: int) -> bool:
        """Whether the check runs at ``count`` samples: at every multiple of the cadence.  A rule of the
        sample count alone, so a run resumed from a checkpoint (a fresh condition, seeing all rows, old and
        new) checks — and stops — at the samples the uninterrupted run would have."""
        return count >= self.cadence and count % self.cadence == 0

    def __call__(self, rows) -> str:
        """A reason string when the target is reached (the run should stop), else ""."""
        if not self.due(len(rows)):
            return ""
        self.checked = len(rows)
        drag = np.array([-r[self.column] for r in rows if r["time"] > self.t_start], float)
        if len(drag) < self.min_samples:
            return ""
        est = estimate_mean(drag)
        self.last = est
        if est.converged and est.ci95 < self.target * abs(est.mean):
            return (f"{TARGET_REASON}: mean drag {est.mean:.6g} ± {est.ci95:.3g} N "
                    f"({est.ci95 / abs(est.mean):.2%} < {self.target:.2%}) over {len(drag)} samples")
        return ""


def stopped_on_target(metadata: dict) -> bool:
    """Whether a Result's metadata says the run ended early because its target interval was reached."""
    return str(metadata.get("stopped") or "").startswith(TARGET_REASON)


class RunTarget:
    """``stop_if(system, samples)`` for the reference engine: :class:`TargetInterval` on the samples recorded
    so far (the engine passes them: reference_engine/simulation.py, ``simulate``)."""

    def __init__(self, condition: TargetInterval):
        self.condition = condition

    def __call__(self, system, samples) -> str:
        if not self.condition.due(len(samples)):
            return ""                                # between checks: no work
        return self.condition(samples)
