"""Progress of a subprocess engine (YADE, LIGGGHTS, LAMMPS), read from its log while it runs.

Each adapter asks its engine to print a progress line every :func:`progress_every` steps (LAMMPS-family
``thermo`` rows, the YADE driver's ``dragbench-driver: step s of n`` lines) and names a pure parser of its
log, ``latest_step(text) -> int | None``.  :func:`adapters.base.run_logged`, given a :class:`LogProgress`,
waits for the engine through :func:`follow_log`: every ``poll`` seconds it reads what the engine appended,
hands the complete new lines to the parser and passes the step to the reference engine's presenter
(:class:`reference_engine.progress.Progress`: a bar, or with bars off a line :data:`FIRST_LINE` s after the
first step seen and then every 30 s, giving the step, the simulated time step · Δt, steps/s and the ETA from
the planned steps).

An engine writing its screen output to a file through C stdio buffers it in 4 kB blocks (LIGGGHTS' screen
ignores ``thermo_modify flush yes``, which flushes its log file only): a run whose thermo rows fill a block in
30 s shows no progress until then.  :func:`line_buffered_env` is the environment of coreutils ``stdbuf -oL``
(its ``LD_PRELOAD`` library sets the stream line-buffered before ``main``), so each row reaches the file as it
is printed; mpirun passes the environment on to its ranks.

Nothing here changes what an engine computes, so this module is part of no engine's source fingerprint
(adapters/identity.py): tuning how progress is shown never invalidates a cache.
"""
from __future__ import annotations

import functools
import logging
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from reference_engine.progress import LOG_EVERY, Progress, wants_bar

log = logging.getLogger(__name__)

__all__ = ["LogProgress", "log_progress", "follow_log", "progress_every", "line_buffered_env", "PROGRESS_FRACTION",
           "PROGRESS_MAX_STEPS", "POLL", "LOG_EVERY", "FIRST_LINE"]

#: a run prints progress at least every PROGRESS_FRACTION of its steps, and at least every PROGRESS_MAX_STEPS
PROGRESS_FRACTION = 0.01
PROGRESS_MAX_STEPS = 2000
#: seconds between two reads of a running engine's log
POLL = 0.5
#: wall seconds from the first step seen to the first progress line (bars off), whatever the run's size; the
#: later lines come every LOG_EVERY s
FIRST_LINE = 5.0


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
    progress bar, else a log line ``first_line`` s after the first step seen and then every ``log_every`` s;
    ``poll``: seconds between two reads of the log."""
    latest_step: Callable[[str], int | None]
    n_steps: int
    dt: float
    label: str
    bar: bool = False
    poll: float = POLL
    log_every: float = LOG_EVERY
    first_line: float = FIRST_LINE


def log_progress(engine, scene, latest_step: Callable[[str], int | None]) -> LogProgress:
    """The LogProgress of ``engine`` running ``scene`` (whose log ``latest_step`` reads): labelled '<engine>
    <scene name>', a bar per the engine's ``progress`` option (``reference_engine.progress.wants_bar``: None
    → for runs of more than 5e7 particle-steps), read every :data:`POLL` s, with bars off a line after
    :data:`FIRST_LINE` s and then every :data:`LOG_EVERY` s (this module's values when called)."""
    return LogProgress(latest_step, scene.n_steps, scene.dt, f"{engine.name} {scene.name or 'scene'}",
                       bar=wants_bar(getattr(engine, "progress", None), scene.particles.count, scene.n_steps),
                       poll=POLL, log_every=LOG_EVERY, first_line=min(FIRST_LINE, LOG_EVERY))


@functools.cache
def line_buffered_env() -> dict[str, str]:
    """The variables ``stdbuf -oL`` sets to make a C-stdio program's stdout line-buffered (``LD_PRELOAD`` of
    coreutils' libstdbuf, ``_STDBUF_O=L``), read once from ``stdbuf -oL env`` so that the library's path is the
    installed one; {} when stdbuf is absent or fails (the run goes on block-buffered)."""
    stdbuf = shutil.which("stdbuf")
    if stdbuf is None:
        log.debug("stdbuf not found: engine output stays block-buffered (progress in 4 kB steps)")
        return {}
    try:
        out = subprocess.run([stdbuf, "-oL", "env"], capture_output=True, text=True, timeout=10,
                             stdin=subprocess.DEVNULL, check=True).stdout
    except (OSError, subprocess.SubprocessError) as exc:
        log.debug("stdbuf -oL env failed (%s): engine output stays block-buffered", exc)
        return {}
    found = dict(line.split("=", 1) for line in out.splitlines() if line.startswith(("LD_PRELOAD=", "_STDBUF_O=")))
    return found if found.get("_STDBUF_O") == "L" and found.get("LD_PRELOAD") else {}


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
    # the first line after spec.first_line s, the later ones every spec.log_every s (the presenter's cadence
    # is switched once it has written its first line)
    presenter = Progress(spec.label, spec.n_steps, spec.dt, bar=spec.bar,
                         log_every=min(spec.first_line, spec.log_every))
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
                if presenter.lines:
                    presenter.log_every = spec.log_every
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
