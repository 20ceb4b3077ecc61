"""A directory of reference-engine checkpoints for one run: written atomically, the last two kept, the newest
good one found again after a kill.

Each checkpoint is one file ``step-<step>.npz`` in the format of :mod:`reference_engine.checkpoint` (state,
owner identity, digest), written through :func:`adapters.files.atomic_write_bytes`, so a kill mid-write leaves
the previous files intact and at most a temporary file behind.  After each write only the two newest are
kept: if the newest turns out unreadable (a disk fault, a damaged copy), the one before it still resumes the
run.  :meth:`CheckpointDirectory.latest` tries them newest first; a damaged or foreign file is logged (file
and reason), renamed ``<name>.refused`` so it is never tried again, and the next is tried — the run resumes
from the newest good checkpoint or starts from scratch, and never resumes a state that is not its own.
A write the disk refuses (full, read-only) skips that checkpoint with a warning; the run goes on.

A run can also be asked to stop (:func:`request_stop`, what a drag sweep's pool worker does on SIGTERM): it
then writes its checkpoint at its next step boundary and raises :class:`RunInterrupted`.
"""
from __future__ import annotations

import logging
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

from reference_engine.checkpoint import Checkpointing, DamagedCheckpoint, RunState, decode, encode
from reference_engine.progress import progress_line, rate_and_eta

from .files import atomic_write_bytes

log = logging.getLogger(__name__)

__all__ = ["CheckpointDirectory", "KEEP", "RunInterrupted", "StoppableCheckpointing", "request_stop",
           "stop_requested", "stop_pending", "stoppable_run"]

#: checkpoints kept after each write (the newest, and one to fall back on)
KEEP = 2
_NAME = re.compile(r"^step-(\d+)\.npz$")


class CheckpointDirectory:
    """The checkpoints of the run that ``identity`` (a JSON-able dict: scene hash, engine identity, dtype,
    threads, ...) names, in ``path`` (created on the first write).  One run at a time uses a directory (the
    sweep holds a lock per job)."""

    def __init__(self, path: str | os.PathLike, identity: dict):
        self.path, self.identity = Path(path), dict(identity)

    def files(self) -> list[Path]:
        """The checkpoint files, oldest first (by step)."""
        if not self.path.is_dir():
            return []
        found = [(int(m.group(1)), p) for p in self.path.iterdir() if (m := _NAME.match(p.name))]
        return [p for _, p in sorted(found)]

    def target(self, step: int) -> Path:
        """The file of the checkpoint at ``step``."""
        return self.path / f"step-{step:012d}.npz"

    def save(self, state: RunState) -> Path:
        """Write ``state`` atomically as ``step-<step>.npz``, then remove all but the :data:`KEEP` newest."""
        target = self.target(state.step)
        atomic_write_bytes(target, encode(state, self.identity))
        for old in self.files()[:-KEEP]:
            old.unlink(missing_ok=True)
        log.debug("checkpoint %s (step %d)", target, state.step)
        return target

    def latest(self) -> RunState | None:
        """The newest checkpoint that reads back sound and is this run's; None when there is none.  Each one
        refused on the way is logged with its file and why, and renamed ``<name>.refused``."""
        if self.path.is_dir():              # what a writer killed mid-write left (one run owns the directory)
            for tmp in self.path.glob(".step-*.tmp"):
                tmp.unlink(missing_ok=True)
        for path in reversed(self.files()):
            try:
                return decode(path.read_bytes(), self.identity, str(path))
            except OSError as exc:
                why = f"unreadable ({exc.strerror or exc})"
            except DamagedCheckpoint as exc:
                why = exc.why
            log.warning("checkpoint %s refused: %s; trying an earlier one or starting from scratch", path, why)
            try:
                os.replace(path, path.with_name(path.name + ".refused"))
            except OSError:
                pass
        return None

    def log_resume(self, label: str, state: RunState, n_steps: int) -> None:
        """The one line that says a run goes on from a checkpoint."""
        log.info("resuming %s from step %d of %d (t = %.6g s)", label, state.step, n_steps, state.time)

    def writer(self, label: str, n_steps: int, resume: RunState | None = None):
        """``write(state)`` for ``Checkpointing``: :meth:`save`, then one progress line (step, simulated time,
        steps/s and ETA of this attempt) — how a long run in a sweep, whose progress bars are off, shows
        where it is.  A write that fails with an OSError (ENOSPC, EROFS, EIO) skips that checkpoint with one
        warning naming the path and the error: the run goes on, the checkpoints already written are kept
        (:meth:`save` prunes only after a write succeeded) and the next one is tried at its time."""
        first_step = resume.step if resume is not None else 0
        first_wall = resume.wall_time if resume is not None else 0.0

        def write(state: RunState) -> None:
            try:
                path = self.save(state)
            except OSError as exc:       # a full or read-only disk: this checkpoint only, never the run
                log.warning("checkpoint of %s at step %d not written: %s: %s; the run goes on (an earlier "
                            "checkpoint, if any, still resumes it)", label, state.step,
                            exc.filename or self.target(state.step), exc.strerror or exc)
                return
            rate, eta = rate_and_eta(state.step, first_step, state.wall_time - first_wall, n_steps)
            log.info("%s; checkpoint %s", progress_line(label, state.step, n_steps, state.time, rate, eta), path.name)
        return write

    def remove(self) -> None:
        """Remove the directory and everything in it (the run is finished)."""
        shutil.rmtree(self.path, ignore_errors=True)


# ------------------------------------------------------------------------- stopping a run at a step boundary
# A run of the reference engine steps inside this process, in compiled chunks between which Python runs; a
# signal handler cannot stop it cleanly from inside a chunk, so it asks instead (request_stop) and the run,
# at its next step boundary, writes its checkpoint and raises RunInterrupted — the pool workers of a drag
# sweep stop this way (validation/drag/sweep.py), and a rerun resumes the run from that checkpoint.
_STOP = {"requested": False, "running": 0}


class RunInterrupted(KeyboardInterrupt):
    """A run stopped on request at step ``step`` (:func:`request_stop`); ``checkpoint``: the file a rerun
    resumes from — its state at ``step``, or where the disk refused that write the newest earlier one — None
    when there is none (checkpoints off, or no write succeeded)."""

    def __init__(self, label: str, step: int, checkpoint: Path | None):
        self.label, self.step, self.checkpoint = label, step, checkpoint
        where = f"checkpoint {checkpoint}" if checkpoint is not None else "no checkpoint written"
        super().__init__(f"{label}: stopped on request at step {step} ({where})")


def request_stop() -> bool:
    """Ask the run stepping in this process (:func:`stoppable_run`) to stop at its next step boundary;
    return whether one is running and had not been asked yet (else the caller must stop it by other means).
    Safe to call from a signal handler."""
    if _STOP["running"] <= 0 or _STOP["requested"]:
        return False
    _STOP["requested"] = True
    return True


def stop_requested() -> bool:
    """Whether a stop was requested and not yet taken by a run."""
    return _STOP["requested"]


def stop_pending() -> bool:
    """Whether a run is stepping in this process and a stop was requested that it has not yet taken: a
    second signal then must not cut its checkpoint short (the sweep's parent SIGKILLs a worker that is still
    alive :data:`validation.drag.sweep.STOP_GRACE` seconds later)."""
    return _STOP["requested"] and _STOP["running"] > 0


class stoppable_run:
    """``with stoppable_run():`` around a run that hands a :class:`StoppableCheckpointing` to ``simulate``:
    marks it as running, so that :func:`request_stop` knows a run will take the request."""

    def __enter__(self):
        _STOP["running"] += 1
        return self

    def __exit__(self, *exc):
        _STOP["running"] -= 1
        return False


@dataclass(frozen=True)
class StoppableCheckpointing(Checkpointing):
    """A ``Checkpointing`` whose write is also due at the first step boundary after :func:`request_stop`:
    the state is then handed to the run's own writer (if it has one: checkpoints on) and
    :class:`RunInterrupted` is raised.  Without a stop request it keeps the cadence it was built with
    (``every_steps = every_seconds = 0``: it never writes), so the run's bits are unchanged
    (``reference_engine.checkpoint.Checkpointing``: a write never changes the state)."""

    def due(self, steps: int, seconds: float) -> bool:
        return _STOP["requested"] or super().due(steps, seconds)

    @classmethod
    def around(cls, inner: Checkpointing | None, label: str, directory: "CheckpointDirectory | None" = None):
        """Stoppable with ``inner``'s cadence and writer (None: no checkpoints, only the stop); ``directory``:
        where ``inner`` writes, to name the checkpoint in the :class:`RunInterrupted`."""
        def write(state: RunState) -> None:
            stopping = _STOP["requested"]
            if inner is not None:
                inner.write(state)
            if stopping:
                _STOP["requested"] = False
                path = None
                if directory is not None:      # this state's file, or (the disk refused it) the newest one
                    written = directory.target(state.step)
                    path = written if written.exists() else next(iter(directory.files()[::-1]), None)
                raise RunInterrupted(label, state.step, path)

        return cls(write, inner.every_steps if inner else 0, inner.every_seconds if inner else 0.0)
