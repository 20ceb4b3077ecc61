"""Progress of a subprocess engine (YADE, LIGGGHTS, LAMMPS), read from its log while it runs.

Each adapter asks its engine to print a progress line every :func:`progress_every` steps (LAMMPS-family
``thermo`` rows, the YADE driver's ``dragbench-driver: step s of n`` lines) and names a pure parser of its
log, ``latest_step(text) -> int | None``.  :func:`adapters.base.run_logged`, given a :class:`LogProgress`,
waits for the engine through :func:`follow_log`: every ``poll`` seconds it reads what the engine appended,
hands the complete new lines to the parser and passes the step to the reference engine's presenter
(:class:`reference_engine.progress.Progress`: a bar, or with bars off a line every 30 s giving the step, the
simulated time step · Δt, steps/s and the ETA from the planned steps).

Nothing here changes what an engine computes, so this module is part of no engine's source fingerprint
(adapters/identity.py): tuning how progress is shown never invalidates a cache.
"""
from __future__ import annotations

import logging
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from reference_engine.progress import LOG_EVERY, Progress, wants_bar

log = logging.getLogger(__name__)

__all__ = ["LogProgress", "log_progress", "follow_log", "progress_every", "PROGRESS_FRACTION",
           "PROGRESS_MAX_STEPS", "POLL", "LOG_EVERY"]

#: a run prints progress at least every PROGRESS_FRACTION of its steps, and at least every PROGRESS_MAX_STEPS
PROGRESS_FRACTION = 0.01
PROGRESS_MAX_STEPS = 2000
#: seconds between two reads of a running engine's log
POLL = 0.5


def progress_every(n_steps: int) -> int:
    """Steps between two progress lines an engine prints into its log (LAMMPS-family ``thermo``, the YADE
    driver's progress runner): max(1, min(⌊n_steps · PROGRESS_FRACTION⌋, PROGRESS_MAX_STEPS)) — at least every
    1 % of a run and every 2000 steps (seconds on a 50 000-grain bed), so a long run's ETA stays fresh while
    its log stays small (100 lines, or one per 2000 steps beyond 200 000 steps)."""
    return max(1, min(int(n_steps * PROGRESS_FRACTION), PROGRESS_MAX_STEPS))


@dataclass(frozen=True)
class LogProgress:
    """What :func:`follow_log` presents while an engine runs: ``latest_step(text) -> int | None`` (a pure
    parser of the engine's log: the last step count in ``text``, which holds only complete lines appended
    since the previous call) and the run's ``n_steps`` and Δt ``dt`` [s]; ``label`` names the run; ``bar``: a
    progress bar, else one log line every ``log_every`` s; ``poll``: seconds between two reads of the log."""
    latest_step: Callable[[str], int | None]
    n_steps: int
    dt: float
    label: str
    bar: bool = False
    poll: float = POLL
    log_every: float = LOG_EVERY


def log_progress(engine, scene, latest_step: Callable[[str], int | None]) -> LogProgress:
    """The LogProgress of ``engine`` running ``scene`` (whose log ``latest_step`` reads): labelled '<engine>
    <scene name>', a bar per the engine's ``progress`` option (``reference_engine.progress.wants_bar``: None
    → for runs of more than 5e7 particle-steps), read every :data:`POLL` s, a line every :data:`LOG_EVERY` s
    with bars off (this module's values when called)."""
    return LogProgress(latest_step, scene.n_steps, scene.dt, f"{engine.name} {scene.name or 'scene'}",
                       bar=wants_bar(getattr(engine, "progress", None), scene.particles.count, scene.n_steps),
                       poll=POLL, log_every=LOG_EVERY)


class _Appended:
    """The complete lines appended to a log file since the last :meth:`read` (an incomplete last line is kept
    for the next read), decoded leniently: an engine may write anything."""

    def __init__(self, path: Path):
        self.path, self.fh, self.rest = path, None, b""

    def read(self) -> str:
        if self.fh is None:
            try:
                self.fh = open(self.path, "rb")
            except OSError:
                return ""
        data = self.rest + self.fh.read()
        cut = data.rfind(b"\n") + 1
        self.rest = data[cut:]
        return data[:cut].decode(errors="replace")

    def close(self) -> None:
        if self.fh is not None:
            self.fh.close()


def follow_log(proc: subprocess.Popen, logfile: Path, spec: LogProgress, timeout: float | None,
               start: float) -> None:
    """``proc.wait(timeout)`` (TimeoutExpired once ``timeout`` seconds have passed since ``start``, a
    ``time.perf_counter`` reading) that meanwhile reads, every ``spec.poll`` s, what the engine appended to
    ``logfile`` and presents the step ``spec.latest_step`` finds in it.  Progress never fails a run: a
    parser that raises is reported once and the run goes on unwatched."""
    # its lines go to the presenter's own logger, as the reference engine's (the CLI shows them at INFO)
    presenter = Progress(spec.label, spec.n_steps, spec.dt, bar=spec.bar, log_every=spec.log_every)
    appended = _Appended(logfile)
    watching = True

    def look() -> None:
        nonlocal watching
        text = appended.read()
        if not (watching and text):
            return
        try:
            step = spec.latest_step(text)
            if step is not None:
                presenter.update(step)
        except Exception as exc:              # a progress report is never worth a run
            watching = False
            log.warning("%s: progress not shown: reading the log failed (%s: %s)", spec.label,
                        type(exc).__name__, exc)

    try:
        while True:
            wait = spec.poll if timeout is None else min(spec.poll, max(0.0, start + timeout - time.perf_counter()))
            try:
                proc.wait(timeout=wait)
                break
            except subprocess.TimeoutExpired:
                if timeout is not None and time.perf_counter() - start >= timeout:
                    raise
            look()
        look()
    finally:
        appended.close()
        presenter.close()
