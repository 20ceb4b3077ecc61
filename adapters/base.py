"""One interface for every engine, split ASE-style into a stateless template and a profile.

- :class:`EngineProfile` knows the machine: which binary, which launcher, which version.
- :class:`Engine` is the template: ``write_input`` → ``execute`` → ``read_results`` over a work directory,
  glued by :meth:`Engine.run`.  The reference engine runs in-process but offers the same ``run``.
"""
from __future__ import annotations

import abc
import dataclasses
import logging
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from .errors import EngineError, EngineTimeout, EngineUnavailable
from .identity import COMMON_SOURCES, EngineIdentity, source_fingerprint
from .files import fresh_workdir, open_nofollow
from .progress import LogProgress, follow_log
from .result import Result
from .scene import Scene

log = logging.getLogger(__name__)

#: the metadata keys every engine's Result carries (Engine.run_metadata)
METADATA_KEYS = ("engine", "version", "precision", "options", "source_fingerprint", "wall_time", "steps",
                 "particle_count", "scene_hash", "scene_name", "contact_model", "effects", "deviations",
                 "complete", "input_files")

__all__ = ["METADATA_KEYS", "EngineInfo", "EngineConventions", "engine_conventions", "assumed_conventions",
           "EngineProfile", "Engine", "EngineIdentity", "Deviation", "run_logged",
           "tail", "read_partial_table", "stop_process_group", "stop_live_engines", "die_with_parent",
           "available_memory", "cpu_seconds"]


@dataclass(frozen=True)
class Deviation:
    """One ContactModel option an engine cannot realize exactly: what was asked, what it runs instead, why."""
    option: str
    requested: object
    closest: object
    reason: str
    engine: str = ""          #: named in the description when given ("LIGGGHTS ran ...")

    @property
    def realized(self):
        """What the engine runs instead (the same as ``closest``)."""
        return self.closest

    def describe(self) -> str:
        who = f"{self.engine} ran" if self.engine else "ran"
        return f"contact_model.{self.option}: requested {self.requested!r}, {who} {self.closest!r} ({self.reason})"

    __str__ = describe


@dataclass(frozen=True)
class EngineInfo:
    name: str
    available: bool
    version: str = ""
    reason: str = ""                               #: why it is unavailable, with the install command
    precisions: tuple[str, ...] = ()               #: precision builds found (e.g. double, longdouble)


@dataclass(frozen=True)
class EngineConventions:
    """The conventions where DEM codes differ, as an engine states them (``Engine.conventions``); every check
    reads them through :func:`engine_conventions`, never a table keyed by engine names.

    A field left None is not stated: the checks assume its default (:data:`EngineConventions.DEFAULTS`) and
    :func:`engine_conventions` logs one notice per assumed field, once per engine per process.

    - ``tangential_springs``: the tangential spring families it realizes (``ContactModel.tangential_spring``):
      'incremental' (ΔF_t = −k_t Δξ) and/or 'total' (F_t = −k_t ξ).  Its frictional checks run in these
      families only, each against its own family's closed form or the reference engine's run of that family;
      ``()``: no tangential force at all, every frictional check is not realizable.  Default: both.
    - ``coulomb_caps``: the Coulomb caps it realizes (``ContactModel.coulomb_cap``): 'elastic'
      (|F_el| ≤ μF_n) and/or 'total' (|F_el − C_t v_t| ≤ μF_n, Eq. 4 as printed); they differ only with a
      viscous tangential force, where a cap not stated is not realizable (``()``: none, a frictionless
      engine).  Default: both.
    - ``twist``: whether its incremental spring turns the stored force about the normal by ½Δt n·(ω_i + ω_j)
      each step (YADE's ScGeom::rotate; ``ContactModel.twist_rotation``): ``(True,)`` always, ``(False,)``
      never, ``(False, True)`` as the scene asks.  The spinning contact-law cycle is compared with the closed
      form of each value stated.  Default: ``(False,)``.
    - ``velocity_arm``: the arm its frictional contacts take the contact-point velocity with
      (``ContactModel.velocity_arm``): 'deformed' (r − δ/2, the ContactModel default) or 'radius' (the full
      radii, LAMMPS' pair_granular.cpp).  Its frictional checks run with it, and the reference engine runs
      the same cases with it for the cross-engine rows.  Default: 'deformed'.
    - ``precisions``: the precision builds its ``precision`` option names, the default build first (the
      cost study's ``precision`` knob compares them).  Default: ``('double',)``.
    """
    tangential_springs: tuple[str, ...] | None = None
    coulomb_caps: tuple[str, ...] | None = None
    twist: tuple[bool, ...] | None = None
    velocity_arm: str | None = None
    precisions: tuple[str, ...] | None = None

    #: what an engine that states nothing is assumed to realize (the ContactModel defaults, both families)
    DEFAULTS = {"tangential_springs": ("incremental", "total"), "coulomb_caps": ("elastic", "total"),
                "twist": (False,), "velocity_arm": "deformed", "precisions": ("double",)}

    def __post_init__(self):
        from .scene import COULOMB_CAPS, TANGENTIAL_SPRINGS, VELOCITY_ARMS

        for name, allowed, empty_ok in (("tangential_springs", TANGENTIAL_SPRINGS, True),
                                        ("coulomb_caps", COULOMB_CAPS, True), ("twist", (False, True), False)):
            value = getattr(self, name)
            if value is None:
                continue
            if (isinstance(value, (str, bool)) or not isinstance(value, (tuple, list))
                    or any(v not in allowed or (name == "twist") != isinstance(v, bool) for v in value)
                    or len(set(value)) != len(value) or not (value or empty_ok)):
                raise ValueError(f"conventions.{name} = {value!r}: allowed: a tuple of distinct values from "
                                 f"{', '.join(map(str, allowed))}{' (or empty)' if empty_ok else ''}")
            object.__setattr__(self, name, tuple(value))
        if self.velocity_arm is not None and self.velocity_arm not in VELOCITY_ARMS:
            raise ValueError(f"conventions.velocity_arm = {self.velocity_arm!r}: allowed: {', '.join(VELOCITY_ARMS)}")
        if self.precisions is not None:
            p = self.precisions
            if (isinstance(p, str) or not isinstance(p, (tuple, list)) or not p
                    or not all(isinstance(v, str) and v for v in p) or len(set(p)) != len(p)):
                raise ValueError(f"conventions.precisions = {p!r}: allowed: a non-empty tuple of distinct "
                                 "precision names")
            object.__setattr__(self, "precisions", tuple(p))

    @classmethod
    def from_capabilities(cls, capabilities: dict, **stated) -> "EngineConventions":
        """The conventions an adapter's ``CAPABILITIES`` table (adapters.policy) already holds — its realizable
        ``tangential_spring``, ``coulomb_cap``, ``twist_rotation`` and (first) ``velocity_arm`` values where
        they are a fixed tuple — with ``stated`` fields (what the table does not hold) on top; so each fact
        is written once, in the table the engine's own option resolution reads."""
        from_table = {"tangential_springs": "tangential_spring", "coulomb_caps": "coulomb_cap",
                      "twist": "twist_rotation", "velocity_arm": "velocity_arm"}
        fields = {}
        for name, option in from_table.items():
            cap = capabilities.get(option)
            if cap is not None and isinstance(cap.realizable, tuple):
                fields[name] = cap.realizable[0] if name == "velocity_arm" else cap.realizable
        return cls(**{**fields, **stated})

    def unstated(self) -> tuple[str, ...]:
        """The fields left None, in declaration order."""
        return tuple(f for f in self.DEFAULTS if getattr(self, f) is None)

    def with_defaults(self) -> "EngineConventions":
        """Every unstated field replaced by its default."""
        return dataclasses.replace(self, **{f: self.DEFAULTS[f] for f in self.unstated()})


#: (engine name, field) of the defaults already noticed in this process
_NOTICED: set = set()


def _declared(engine) -> EngineConventions:
    declared = getattr(engine, "conventions", None)
    if declared is None:
        return EngineConventions()
    if not isinstance(declared, EngineConventions):
        raise TypeError(f"{getattr(engine, 'name', engine)}.conventions = {declared!r}: must be an "
                        "adapters.base.EngineConventions (or None)")
    return declared


def engine_conventions(engine) -> EngineConventions:
    """The conventions of ``engine`` (an Engine, its class, or anything with ``name`` and ``conventions``)
    with every field filled: what it states, the default for the rest — each default assumed logged once per
    engine per process (a warning naming the field and the value assumed)."""
    declared = _declared(engine)
    name = getattr(engine, "name", type(engine).__name__)
    for f in declared.unstated():
        if (name, f) not in _NOTICED:
            _NOTICED.add((name, f))
            log.warning("%s states no conventions.%s: assuming %r (adapters.base.EngineConventions)", name, f,
                        EngineConventions.DEFAULTS[f])
    return declared.with_defaults()


def assumed_conventions(engine) -> list[str]:
    """``field = default`` for each convention ``engine`` leaves unstated (nothing logged)."""
    return [f"{f} = {_show(EngineConventions.DEFAULTS[f])}" for f in _declared(engine).unstated()]


def _show(value) -> str:
    return " | ".join(map(str, value)) if isinstance(value, tuple) else str(value)


@dataclass(frozen=True)
class EngineProfile:
    """Machine-specific facts: the binary (argv prefix), an optional MPI launcher, environment additions."""
    binary: str
    launcher: tuple[str, ...] = ()
    env: dict = field(default_factory=dict)

    def command(self, *args: str) -> list[str]:
        return [*self.launcher, self.binary, *args]

    def found(self) -> bool:
        return shutil.which(self.binary) is not None


def cpu_seconds() -> float:
    """CPU seconds used so far by this process (user + system, every thread) and by its terminated, waited-for
    children (user + system: an engine run as a subprocess is one).  The difference over a run is that run's
    CPU cost when nothing else runs in this process at the same time.  ``getrusage(2)``: a child's times are
    added to ``RUSAGE_CHILDREN`` once it has been waited for."""
    import resource

    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


def tail(text: str, lines: int = 40) -> str:
    return "\n".join(text.splitlines()[-lines:])


def read_partial_table(path: Path, sep: str | None = None):
    """The rows an engine had written to a table file before it stopped: a header line naming the columns,
    then rows split on ``sep`` (whitespace when None).  Rows with the wrong number of fields (an incomplete
    last line) are dropped; unparsable fields become NaN.  None when the file is missing or has no rows.
    """
    import math

    import pandas as pd

    path = Path(path)
    if not path.exists():
        return None
    lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    if len(lines) < 2:
        return None
    header = lines[0].split(sep)
    rows = []
    for line in lines[1:]:
        fields = line.split(sep)
        if len(fields) != len(header):
            continue
        row = []
        for f in fields:
            try:
                row.append(float(f))
            except ValueError:
                row.append(math.nan)
        rows.append(row)
    return pd.DataFrame(rows, columns=header) if rows else None


#: seconds between SIGTERM and SIGKILL when an engine's process group is stopped
KILL_GRACE = 2.0


def die_with_parent() -> None:
    """Receive SIGTERM when the process (thread) that started this one dies (Linux prctl PR_SET_PDEATHSIG;
    a no-op elsewhere): run in an engine child and in pool workers, so a killed sweep or worker never
    leaves an engine or a worker running."""
    try:
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)   # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


def stop_process_group(proc: subprocess.Popen, grace: float = KILL_GRACE) -> None:
    """SIGTERM the whole process group ``proc`` leads (MPI ranks, shells, the engine), SIGKILL after ``grace``."""
    import os
    import signal

    for sig, wait in ((signal.SIGTERM, grace), (signal.SIGKILL, None)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(timeout=wait)
            if sig == signal.SIGTERM:
                # the leader is gone; make sure nothing it started lingers in the group
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            break
        except subprocess.TimeoutExpired:
            continue
    proc.wait()


class _HeldSignals:
    """Inside ``with``: SIGINT and SIGTERM are recorded instead of handled, until :meth:`release` restores
    the handlers and re-raises what was recorded — so an interruption can never fall between starting an
    engine and being able to stop it (signal handlers can only be set in the main thread; elsewhere a
    no-op)."""

    SIGNALS = ("SIGINT", "SIGTERM")

    def __enter__(self):
        import signal
        import threading

        self.pending, self.saved = [], {}
        if threading.current_thread() is threading.main_thread():
            for name in self.SIGNALS:
                sig = getattr(signal, name)
                self.saved[sig] = signal.signal(sig, lambda signum, frame: self.pending.append(signum))
        return self

    def release(self) -> None:
        import signal

        saved, self.saved = self.saved, {}
        for sig, handler in saved.items():
            # None: the previous handler was not set from Python; the default is the closest Python can restore
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        for signum in self.pending:
            signal.raise_signal(signum)
        self.pending = []

    def __exit__(self, *exc):
        self.release()
        return False


def run_logged(argv: list[str], workdir: Path, log_name: str, timeout: float | None = None,
               env: dict | None = None, progress: LogProgress | None = None) -> float:
    """Run ``argv`` in ``workdir`` with stdout+stderr to ``log_name``; return wall time.

    The engine runs in its own session (process group), so that a timeout, Ctrl-C, SIGTERM or any other
    interruption stops the whole group — MPI ranks included — and it gets SIGTERM if this process dies.
    Raises EngineTimeout after ``timeout`` seconds, EngineError (keeping the directory) on a non-zero exit,
    EngineUnavailable when the binary cannot be started.  With ``progress`` (:class:`LogProgress`) the log is
    polled while the engine runs and its step counts are presented (:func:`follow_log`).
    """
    import os

    logfile = workdir / log_name
    start = time.perf_counter()
    full_env = {**os.environ, **(env or {})}
    # never through a symlink planted at the log's name (adapters.files.open_nofollow)
    with open_nofollow(logfile) as fh, _HeldSignals() as held:
        try:
            proc = subprocess.Popen(argv, cwd=workdir, stdout=fh, stderr=subprocess.STDOUT, env=full_env,
                                    stdin=subprocess.DEVNULL, start_new_session=True, preexec_fn=die_with_parent)
        except FileNotFoundError as exc:
            raise EngineUnavailable(f"{argv[0]} not found: {exc}") from None
        except PermissionError as exc:
            raise EngineUnavailable(f"{argv[0]} cannot be run: {exc}") from None
        _LIVE.add(proc)
        try:
            held.release()                     # a Ctrl-C or SIGTERM that came meanwhile takes effect here
            if progress is None:
                proc.wait(timeout=timeout)
            else:
                follow_log(proc, logfile, progress, timeout, start)
        except subprocess.TimeoutExpired:
            stop_process_group(proc)
            raise EngineTimeout(f"{argv[0]} timed out after {timeout:g} s", workdir,
                                tail(logfile.read_text(errors="replace")), timeout=timeout) from None
        except BaseException:
            stop_process_group(proc)           # Ctrl-C, SIGTERM turned into an exception, pool shutdown
            raise
        finally:
            _LIVE.discard(proc)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise EngineError(f"{' '.join(argv[:3])} exited with status {proc.returncode}", workdir,
                          tail(logfile.read_text(errors="replace")))
    return wall


#: engine processes running now (this process), so a signal handler can stop them
_LIVE: set = set()


def stop_live_engines() -> None:
    """Stop every engine process group this process started and that is still running."""
    for proc in list(_LIVE):
        stop_process_group(proc)
        _LIVE.discard(proc)


def available_memory() -> float | None:
    """Bytes of memory available to a new run now; None when unknown."""
    import os

    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


class Engine(abc.ABC):
    """Template for one engine.  Subclasses are immutable configurations (precision, closest-option policy).

    Every run has a timeout: the engine's ``timeout`` option, or :meth:`default_timeout` of the scene.
    """

    name: str = "engine"
    #: the conventions it realizes, read by every check (:class:`EngineConventions`; None or a field left
    #: None: the default, with a notice — :func:`engine_conventions`)
    conventions: EngineConventions | None = None
    timeout: float | None = None
    #: a progress bar while a run goes (None: for runs longer than a few seconds; False: a log line every
    #: 30 s; adapters/progress.py)
    progress: bool | None = None
    #: default timeout: TIMEOUT_FLOOR seconds plus the scene's particle-steps at MIN_SPEED particle-steps per
    #: second — a generous lower bound on the engine's speed; subclasses state theirs
    TIMEOUT_FLOOR: float = 120.0
    MIN_SPEED: float = 1e5

    #: memory estimate: bytes per particle (engine state, neighbour/contact lists), per recorded value
    #: (a sample's column in the engine's and the Result's tables), per snapshot value
    BYTES_PER_PARTICLE: float = 4e3
    BYTES_PER_SAMPLE_VALUE: float = 100.0
    BYTES_PER_SNAPSHOT_VALUE: float = 16.0

    def memory_estimate(self, scene: Scene) -> float:
        """Bytes a run of ``scene`` needs, about: N·BYTES_PER_PARTICLE + samples·(columns + 1)·
        BYTES_PER_SAMPLE_VALUE + frames·N·6·BYTES_PER_SNAPSHOT_VALUE."""
        from .result import body_columns

        rec = scene.recording
        columns = 1 + rec.kinetic_energy + rec.coordination + sum(len(body_columns(b, rec.body_states))
                                                                  for b in rec.bodies)
        samples = scene.n_steps // scene.sample_every
        every = int(round(rec.snapshot_interval / scene.dt)) if rec.snapshot_interval else 0
        frames = scene.n_steps // every if every else 0
        n = scene.particles.count
        return (n * self.BYTES_PER_PARTICLE + samples * (columns + 1) * self.BYTES_PER_SAMPLE_VALUE
                + frames * n * 6 * self.BYTES_PER_SNAPSHOT_VALUE)

    def check_memory(self, scene: Scene, available: float | None = None) -> None:
        """SceneNotSupported, with the estimate, when a run of ``scene`` cannot fit in the memory available
        now (``MemAvailable`` of /proc/meminfo, else free physical pages), before anything is allocated."""
        need = self.memory_estimate(scene)
        have = available_memory() if available is None else available
        if have is not None and need > have:
            from .errors import SceneNotSupported

            raise SceneNotSupported(f"scene {scene.name!r} needs about {need / 1e9:.3g} GB on the {self.name} engine "
                                    f"({scene.particles.count} particles, {scene.n_steps} steps, "
                                    f"{scene.n_steps // scene.sample_every} samples); {have / 1e9:.3g} GB are "
                                    "available")

    def default_timeout(self, scene: Scene) -> float:
        """TIMEOUT_FLOOR + n_steps × particle_count / MIN_SPEED [s]."""
        return self.TIMEOUT_FLOOR + scene.n_steps * scene.particles.count / self.MIN_SPEED

    def run_timeout(self, scene: Scene) -> float:
        """The timeout a run of ``scene`` gets: the ``timeout`` option, else :meth:`default_timeout`."""
        return float(self.timeout) if self.timeout is not None else self.default_timeout(scene)

    @abc.abstractmethod
    def info(self) -> EngineInfo:
        """Availability, version and precision builds."""

    def identity_options(self) -> dict:
        """The JSON-able options that can change this engine's results (not timeouts or progress bars)."""
        return {}

    def source_paths(self) -> tuple[Path, ...]:
        """dragbench sources that shape this engine's results: the adapter's own module or package."""
        import sys

        module = Path(sys.modules[type(self).__module__].__file__)
        return (module.parent if module.name == "__init__.py" else module,)

    def run_metadata(self, scene: Scene, *, wall_time: float, steps: int, contact_model, deviations,
                     input_files, complete: bool | None = None, **extra) -> dict:
        """The metadata keys every engine's Result carries (see :class:`~adapters.result.Result`), plus
        ``extra`` engine-specific keys: engine, version, precision, options and source_fingerprint (the
        engine's identity), wall_time, steps, particle_count, scene_hash, scene_name, contact_model (the
        realized one: a ContactModel or its dict), effects, deviations (strings), complete (default: all
        of the scene's steps ran), input_files."""
        import dataclasses

        ident = self.identity()
        if dataclasses.is_dataclass(contact_model):
            contact_model = contact_model.to_dict()     # later options only where set (ContactModel.to_dict)
        meta = {
            "engine": self.name, "version": ident.version, "precision": ident.options.get("precision", "double"),
            "options": ident.options, "source_fingerprint": ident.source_fingerprint,
            "wall_time": float(wall_time), "steps": int(steps), "particle_count": scene.particles.count,
            "scene_hash": scene.content_hash, "scene_name": scene.name, "contact_model": dict(contact_model),
            "effects": sorted(e.value for e in scene.effects), "deviations": [str(d) for d in deviations],
            "complete": bool(int(steps) == scene.n_steps if complete is None else complete),
            "input_files": [str(p) for p in input_files],
        }
        meta.update(extra)
        return meta

    def identity(self) -> EngineIdentity:
        """Name, binary version, result-relevant options and source fingerprint (see adapters.identity)."""
        return EngineIdentity(self.name, self.info().version, self.identity_options(),
                              source_fingerprint(tuple(self.source_paths()) + COMMON_SOURCES))

    def partial_timeseries(self, workdir: str | Path):
        """The samples a run had written in ``workdir`` before it ended (killed by its timeout, say), as a
        DataFrame with the engine's own column names (``step`` and the recorded quantities, e.g.
        ``kinetic_energy``), or None when the engine leaves no readable partial output."""
        return None

    def check(self, scene: Scene) -> None:
        """Raise before anything runs if this engine cannot hold or realize the scene."""

    @abc.abstractmethod
    def write_input(self, scene: Scene, workdir: Path) -> list[Path]:
        """Write everything the engine needs into ``workdir``; return the files written."""

    @abc.abstractmethod
    def execute(self, scene: Scene, workdir: Path) -> float:
        """Run the engine in ``workdir``; return wall time in seconds."""

    @abc.abstractmethod
    def read_results(self, scene: Scene, workdir: Path, wall_time: float, input_files: list[Path]) -> Result:
        """Parse the engine's outputs into a Result; raise EngineError for an unfinished run."""

    def run(self, scene: Scene, workdir: str | Path) -> Result:
        """Run ``scene`` in ``workdir`` (created, or emptied: :func:`adapters.files.fresh_workdir`; inputs, log and
        outputs stay there) and return its Result.

        Raises EngineUnavailable (binary missing), UnrealizableOption or SceneNotSupported (before running),
        EngineTimeout, EngineDiverged or EngineError (a failed run; its inputs and log are kept)."""
        info = self.info()
        if not info.available:
            raise EngineUnavailable(f"{self.name} is not available: {info.reason}")
        self.check(scene)
        self.check_memory(scene)
        # a fresh directory: what a previous run (a reused --out) or anyone else left there is removed, never
        # following a symlink; a checkpoint directory inside it is kept (adapters.files.fresh_workdir)
        checkpoints = getattr(self, "checkpoint_dir", None)
        workdir = fresh_workdir(workdir, keep=[checkpoints] if checkpoints is not None else [])
        scene.save(workdir / "scene")
        files = self.write_input(scene, workdir)
        log.info("%s: running %s (%d particles, %d steps) in %s", self.name, scene.name,
                 scene.particles.count, scene.n_steps, workdir)
        wall = self.execute(scene, workdir)
        return self.read_results(scene, workdir, wall, files)
