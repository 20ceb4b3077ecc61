"""Typed errors shared by every engine adapter."""
from __future__ import annotations

from pathlib import Path


class SceneError(ValueError):
    """Invalid scene input (adapters/scene.py, a saved scene's files); the message names the field, the value and
    what is allowed."""

    def __init__(self, field_name: str, value, allowed: str):
        self.field_name, self.value, self.allowed = field_name, value, allowed
        super().__init__(f"{field_name} = {_short(value)}: {allowed}")

    def __reduce__(self):
        # rebuilt from its fields when it crosses a process boundary (a worker's error reaches the sweep)
        return type(self), (self.field_name, self.value, self.allowed)


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class EngineUnavailable(RuntimeError):
    """The engine's binary is missing or unusable; the message says how to install it."""


class EngineError(RuntimeError):
    """The engine ran but failed: non-zero exit, crash, or output that shows an unfinished run.

    The work directory with the inputs and the log is kept; ``log_tail`` holds the last lines.
    """

    def __init__(self, message: str, workdir: str | Path | None = None, log_tail: str = ""):
        self.workdir = Path(workdir) if workdir is not None else None
        self.log_tail = log_tail
        self.message = message
        where = f" (inputs and log kept in {self.workdir})" if self.workdir else ""
        tail = f"\n--- log tail ---\n{log_tail}" if log_tail else ""
        super().__init__(f"{message}{where}{tail}")

    def __reduce__(self):
        # typed errors cross process pools intact (a worker's failure is the same error in the sweep)
        return type(self), (self.message, self.workdir, self.log_tail)


class EngineTimeout(EngineError):
    """The engine ran past its timeout and was killed (with its whole process group)."""

    def __init__(self, message: str, workdir: str | Path | None = None, log_tail: str = "",
                 timeout: float | None = None):
        self.timeout = timeout
        super().__init__(message, workdir, log_tail)

    def __reduce__(self):
        return type(self), (self.message, self.workdir, self.log_tail, self.timeout)


class EngineDiverged(EngineError):
    """The run blew up: non-finite values in the engine's output, or the engine's own divergence check
    (kinetic-energy growth, overlaps beyond a fraction of a radius, lost atoms) stopped it."""


class GrainsLeftDomain(EngineError):
    """Free grains left the domain through a face that is neither periodic nor closed by a plane, and
    fell on beyond it (the reference engine's kinetic-energy check, which would otherwise read the fall as a
    blow-up; LAMMPS and LIGGGHTS stop on the same scene with "Lost atoms").  The scene, not the numerics, is
    at fault: close the face or make the axis periodic."""


class EngineInputMismatch(EngineError):
    """The engine's log shows it set up something other than the scene it was given: a triclinic (tilted) box,
    or box bounds that differ from the scene's domain (e.g. a data file whose header was altered).  The run
    is refused, never returned as a Result; its inputs and log are kept."""


class UnrealizableOption(ValueError):
    """The engine cannot realize a scene option exactly (and closest-option fallback was not requested)."""

    def __init__(self, engine: str, option: str, requested, realizable: str):
        self.engine, self.option, self.requested, self.realizable = engine, option, requested, realizable
        super().__init__(f"{engine} cannot realize {option} = {requested!r}: {realizable} "
                         "(pass closest=True / --closest to run the closest option and record the difference)")

    def __reduce__(self):
        return type(self), (self.engine, self.option, self.requested, self.realizable)


class SceneNotSupported(ValueError):
    """A valid scene this particular engine cannot hold (e.g. a body wider than half YADE's periodic cell)."""
