"""Adaptive run length: stop a drag run once its mean drag is known to a target relative accuracy.

:class:`TargetInterval` is a stop condition for an engine that can check its own samples while it runs
(the reference engine's ``stop_if``): every ``cadence`` samples after the transient it estimates the mean
drag with :func:`validation.drag.statistics.estimate_mean` and asks for the run to end when the estimate
is converged (≥ 30 autocorrelation times) and its 95 % half-width is below ``target`` · |mean|, at this
check and at the one before.  Checking at a fixed cadence rather than every sample keeps the cost of the
check (an FFT of the window) small and makes the stopping time reproducible.  The condition sees the samples recorded so far as Result rows
(dicts with ``time`` and ``fx_<intruder>``).

Not picking its luck.  A stop rule that ends a run at the first check whose interval happens to scatter
narrow reports that narrow interval (optional stopping).  Three rules keep the reported interval honest:

* the blocking estimate is the plateau's upper edge over the levels with ≥ 8 blocks at or above the
  block size the autocorrelation suggests (:func:`validation.drag.statistics.block_average`), so a deeper
  level that becomes eligible as the run grows can raise the estimate but never lower it;
* the target must hold at two consecutive checks (``cadence`` samples apart), not one;
* the interval the run reports is not the stop check's: it is the measurement's
  (:func:`validation.drag.measure.measure_run`, :func:`validation.drag.statistics.estimate_mean` over the
  whole window), the same rule as for a run of that fixed length, whatever made it stop.

tests/validation/drag/test_drag_adaptive.py checks the interval at stop time: coverage ≥ 0.95 and bias
≤ 0.1 σ on AR(1), AR(2) and block-bootstrap surrogates of a stored paper-scale run.

:class:`RunTarget` wires it into a reference-engine run: the engine calls ``stop_if(system, samples)``
after recording each sample (reference_engine/simulation.py, ``simulate``), with the rows recorded so far —
the very rows the Result will hold.  The stop reason starts with :data:`TARGET_REASON`, which the sweep accepts as
a complete run (validation/drag/sweep.py, ``check_complete``).
"""
from __future__ import annotations

import math

import numpy as np

from .statistics import estimate_mean

__all__ = ["TargetInterval", "RunTarget", "TARGET_REASON", "stopped_on_target", "target_met", "stop_count"]

#: the start of every stop reason a reached target gives
TARGET_REASON = "target interval reached"


def target_met(drag, target: float, min_samples: int = 64):
    """(whether the target holds, the MeanEstimate or None below ``min_samples``): the mean of ``drag`` by
    :func:`validation.drag.statistics.estimate_mean` is converged and its 95 % half-width is below
    target · |mean|."""
    drag = np.asarray(drag, float)
    if len(drag) < min_samples:
        return False, None
    est = estimate_mean(drag)
    return bool(est.converged and est.ci95 < target * abs(est.mean)), est


def stop_count(drag, target: float, cadence: int, min_samples: int = 64, transient: int = 0):
    """The sample count at which :class:`TargetInterval` stops a run whose rows carry ``transient`` samples
    before the window and then ``drag`` (None: it never stops within ``drag``): the first multiple of
    ``cadence`` at which the target holds there and at the multiple before.  The same rule as the class, on
    an array (for studies of the rule on many synthetic series)."""
    drag = np.asarray(drag, float)
    before = False
    for count in range(cadence, transient + len(drag) + 1, cadence):
        ok = target_met(drag[:max(count - transient, 0)], target, min_samples)[0]
        if ok and before:
            return count
        before = ok
    return None


class TargetInterval:
    """Stop once the mean drag over t > ``t_start`` has a 95 % half-width below ``target`` · |mean| at two
    consecutive checks (:meth:`__call__`)."""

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
        self._verdict = None      #: (row count, target met) of the last check

    def due(self, count: int) -> bool:
        """Whether the check runs at ``count`` samples: at every multiple of the cadence.  A rule of the
        sample count alone, so a run resumed from a checkpoint (a fresh condition, seeing all rows, old and
        new) checks — and stops — at the samples the uninterrupted run would have."""
        return count >= self.cadence and count % self.cadence == 0

    def met(self, rows, count: int):
        """:func:`target_met` on the window's drag (−fx over t > t_start) of the first ``count`` rows."""
        drag = np.array([-r[self.column] for r in rows[:count] if r["time"] > self.t_start], float)
        return target_met(drag, self.target, self.min_samples)

    def __call__(self, rows) -> str:
        """A reason string when the target is reached (the run should stop), else "".

        The target must hold at this check **and** at the one before (``cadence`` rows earlier): one check
        that happens to scatter low does not end the run.  Both verdicts are functions of ``rows`` alone
        (the previous check's verdict is remembered by its row count and recomputed when it is not), so a
        resumed run stops at the sample the uninterrupted run would have.
        """
        count = len(rows)
        if not self.due(count):
            return ""
        self.checked = count
        ok, est = self.met(rows, count)
        previous = count - self.cadence
        remembered = self._verdict
        self._verdict = (count, ok)
        if est is not None:
            self.last = est
        if not ok:
            return ""
        if remembered is not None and remembered[0] == previous:
            ok_before = remembered[1]
        else:
            ok_before = previous >= self.cadence and self.met(rows, previous)[0]
        if not ok_before:
            return ""
        return (f"{TARGET_REASON}: mean drag {est.mean:.6g} ± {est.ci95:.3g} N "
                f"({est.ci95 / abs(est.mean):.2%} < {self.target:.2%}) over {est.samples} samples, "
                f"as at the check before")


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
