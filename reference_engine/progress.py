"""How a long run shows where it is — one presenter for every engine.

A run reports the steps it has done; :class:`Progress` turns that into simulated time (step · Δt), steps per
second and an ETA from the planned steps, and presents it either as a tqdm bar (interactive runs) or, with
bars off (a sweep's workers), as one log line every ``log_every`` wall seconds, formatted by
:func:`progress_line` — the same line a checkpoint writes (adapters/checkpoints.py).  The reference engine
feeds it from its step loop (reference_engine/simulation.py); the subprocess engines (YADE, LIGGGHTS,
LAMMPS) from the step counts parsed out of their logs while they run (adapters/progress.py).

Nothing here depends on an engine; it holds no physics.
"""
from __future__ import annotations

import logging
import math
import time

log = logging.getLogger(__name__)

__all__ = ["Progress", "progress_line", "rate_and_eta", "simulated", "progress_bar", "wants_bar", "LOG_EVERY"]

#: wall seconds between two progress log lines when bars are off
LOG_EVERY = 30.0
#: particle-steps above which a run shows a bar by default (a run longer than a few seconds)
BAR_WORK = 5e7


def wants_bar(progress: bool | None, particles: int, n_steps: int) -> bool:
    """Whether a run shows a bar: ``progress`` when given, else when particles × steps > :data:`BAR_WORK`."""
    return bool(progress) if progress is not None else particles * n_steps > BAR_WORK


def rate_and_eta(step: int, first_step: int, elapsed: float, n_steps: int) -> tuple[float, float]:
    """(steps/s, ETA [s]): rate = (step − first_step) / elapsed over this attempt, ETA = (n_steps − step) / rate
    (inf while no step has been measured)."""
    rate = (step - first_step) / max(elapsed, 1e-9)
    return rate, (n_steps - step) / rate if rate > 0 else math.inf


def progress_line(label: str, step: int, n_steps: int, t: float, rate: float, eta: float) -> str:
    """'<label>: step S of N (t = T s), R steps/s, ETA E s' — one progress line."""
    return f"{label}: step {step} of {n_steps} (t = {t:.6g} s), {rate:.4g} steps/s, ETA {eta:.0f} s"


def simulated(step: int, n_steps: int, dt: float) -> str:
    """The progress bar's simulated time: 't = <reached> / <planned> s'."""
    return f"t = {step * dt:.4g} / {n_steps * dt:.4g} s"


def progress_bar(n_steps: int, done: int, dt: float, desc: str = "reference"):
    """A tqdm bar over the run's steps, starting at ``done`` (a resumed run), with steps/s, the ETA and the
    simulated time."""
    from tqdm.auto import tqdm

    bar = tqdm(total=n_steps, initial=done, unit="step", unit_scale=True, desc=desc, leave=False)
    bar.set_postfix_str(simulated(done, n_steps, dt), refresh=False)
    return bar


class Progress:
    """Presents a run's progress: ``update(step)`` with the steps done so far (never decreasing), ``close()``
    at the end.

    ``bar``: a tqdm bar (:func:`progress_bar`: steps/s and ETA are tqdm's); otherwise one INFO line on
    ``logger`` (this module's by default) every ``log_every`` wall seconds, with steps/s and the ETA measured
    from the first step this presenter saw (``start_step``, or the first update) — so an engine's start-up
    (imports, scene building, kernel compilation) does not count against its speed.  ``clock`` is the wall
    clock (monotonic seconds)."""

    def __init__(self, label: str, n_steps: int, dt: float, *, bar: bool, start_step: int | None = None,
                 log_every: float = LOG_EVERY, logger: logging.Logger | None = None, clock=time.monotonic):
        self.label, self.n_steps, self.dt = label, int(n_steps), float(dt)
        self.log_every, self.logger, self.clock = float(log_every), logger or log, clock
        self.step = self.first_step = start_step
        self.first_time = self.logged_at = clock() if start_step is not None else None
        self.lines = 0                            #: log lines written
        self.bar = progress_bar(self.n_steps, start_step or 0, self.dt, desc=label) if bar else None

    def rate_and_eta(self) -> tuple[float, float]:
        """(steps/s, ETA [s]) so far (see :func:`rate_and_eta`)."""
        if self.step is None:
            return 0.0, math.inf
        return rate_and_eta(self.step, self.first_step, self.clock() - self.first_time, self.n_steps)

    def update(self, step: int) -> None:
        step = int(step)
        now = self.clock()
        if self.step is None:
            self.step = self.first_step = step
            self.first_time = self.logged_at = now
            self._advance_bar(step)
            return
        if step <= self.step:
            return
        self._advance_bar(step)
        self.step = step
        if self.bar is None and now - self.logged_at >= self.log_every:
            self.logged_at = now
            self.lines += 1
            self.logger.info("%s", progress_line(self.label, step, self.n_steps, step * self.dt,
                                                 *self.rate_and_eta()))

    def _advance_bar(self, step: int) -> None:
        """The bar at ``step``, its simulated time set before it redraws (so it shows this step's)."""
        if self.bar is not None:
            self.bar.set_postfix_str(simulated(step, self.n_steps, self.dt), refresh=False)
            self.bar.update(step - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
