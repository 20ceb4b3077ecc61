"""A directory of reference-engine checkpoints for one run: written atomically, the last two kept, the newest
good one found again after a kill.

Each checkpoint is one file ``step-<step>.npz`` in the format of :mod:`reference_engine.checkpoint` (state,
owner identity, digest), written through :func:`adapters.io.atomic_write_bytes`, so a kill mid-write leaves
the previous files intact and at most a temporary file behind.  After each write only the two newest are
kept: if the newest turns out unreadable (a disk fault, a damaged copy), the one before it still resumes the
run.  :meth:`CheckpointDirectory.latest` tries them newest first; a damaged or foreign file is logged (file
and reason), renamed ``<name>.refused`` so it is never tried again, and the next is tried — the run resumes
from the newest good checkpoint or starts from scratch, and never resumes a state that is not its own.
"""
from __future__ import annotations

import logging
import os
import re
import shutil
from pathlib import Path

from reference_engine.checkpoint import DamagedCheckpoint, RunState, decode, encode
from reference_engine.progress import progress_line, rate_and_eta

from .io import atomic_write_bytes

log = logging.getLogger(__name__)

__all__ = ["CheckpointDirectory", "KEEP"]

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

    def save(self, state: RunState) -> Path:
        """Write ``state`` atomically as ``step-<step>.npz``, then remove all but the :data:`KEEP` newest."""
        target = self.path / f"step-{state.step:012d}.npz"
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
        where it is."""
        first_step = resume.step if resume is not None else 0
        first_wall = resume.wall_time if resume is not None else 0.0

        def write(state: RunState) -> None:
            path = self.save(state)
            rate, eta = rate_and_eta(state.step, first_step, state.wall_time - first_wall, n_steps)
            log.info("%s; checkpoint %s", progress_line(label, state.step, n_steps, state.time, rate, eta), path.name)
        return write

    def remove(self) -> None:
        """Remove the directory and everything in it (the run is finished)."""
        shutil.rmtree(self.path, ignore_errors=True)
