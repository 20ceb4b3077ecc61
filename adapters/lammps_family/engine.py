"""The Engine behaviour LIGGGHTS and LAMMPS share: options, MPI launch, version probe, writing the inputs and
reading a finished run.  Each adapter subclasses :class:`FamilyEngine` and names its differences as class
attributes (binary, environment variable, log name, extra command-line flags, its ``inputs`` / ``mapping`` /
``parse`` modules) and adds its own ``execute`` (how a failed run is reported) and engine metadata.
"""
from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from types import ModuleType

import numpy as np

from adapters.base import Engine, EngineInfo, EngineProfile, read_partial_table
from adapters.files import atomic_write_text
from adapters.result import Result
from adapters.scene import Scene

from . import inputs as family_inputs
from . import outputs, parse

__all__ = ["FamilyEngine"]

MPI_HINT = "install with apt-get install -y openmpi-bin"


class FamilyEngine(Engine):
    """A LAMMPS-family engine run as ``[mpirun -np N] <binary> -in in.dragbench -log none -echo screen``.

    Subclasses set: ``name``, ``LABEL`` (the engine's name in messages), ``DEFAULT_BINARY``, ``BINARY_ENV``
    (environment variable naming the executable), ``INSTALL_HINT``, ``LOG_NAME``, ``EXTRA_ARGS`` (command-
    line flags after the common ones), ``inputs`` / ``mapping`` / ``parse`` (the adapter's modules: ``make_plan``
    / ``input_script``; ``check_supported``, ``closest_contact_model``, ``unrealizable``,
    ``realized_contact_model``, ``processor_grid``; ``parse_version``) and implement ``execute`` and
    :meth:`engine_metadata`.
    """

    LABEL: str
    DEFAULT_BINARY: str
    BINARY_ENV: str
    INSTALL_HINT: str
    LOG_NAME: str
    EXTRA_ARGS: tuple[str, ...] = ()
    inputs: ModuleType
    mapping: ModuleType
    parse: ModuleType
    _VERSION_CACHE: dict[str, EngineInfo]      #: per subclass: probed version per binary path

    def __init__(self, mpi_ranks: int = 1, processors: tuple[int, int, int] | None = None,
                 closest: bool = False, timeout: float | None = None, binary: str | None = None,
                 precision: str = "double", progress: bool | None = None):
        """``progress``: a progress bar from the log's thermo rows while the engine runs (None: for long runs;
        False: a log line every 30 s instead)."""
        if precision != "double":
            raise ValueError(f"precision = {precision!r}: allowed: double (the only {self.LABEL} build)")
        if binary is not None and not (isinstance(binary, str) and binary):
            raise ValueError(f"binary = {binary!r}: must be the name or path of a {self.LABEL} executable")
        if int(mpi_ranks) != mpi_ranks or mpi_ranks < 1:
            raise ValueError(f"mpi_ranks = {mpi_ranks!r}: must be an integer >= 1")
        if processors is not None:
            processors = tuple(int(n) for n in processors)
            if len(processors) != 3 or min(processors) < 1 or int(np.prod(processors)) != mpi_ranks:
                raise ValueError(f"processors = {processors!r}: must be 3 positive integers whose product is "
                                 f"mpi_ranks = {mpi_ranks}")
        if timeout is not None and not (isinstance(timeout, (int, float)) and 0 < timeout < float("inf")):
            raise ValueError(f"timeout = {timeout!r}: must be a finite number of seconds > 0, or None")
        self.mpi_ranks = int(mpi_ranks)
        self.progress = None if progress is None else bool(progress)
        self.processors = processors
        self.closest = bool(closest)
        self.timeout = timeout
        binary = binary or os.environ.get(self.BINARY_ENV) or self.DEFAULT_BINARY
        launcher = ("mpirun", "--allow-run-as-root", "-np", str(self.mpi_ranks)) if self.mpi_ranks > 1 else ()
        self.profile = EngineProfile(binary=binary, launcher=launcher)

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(mpi_ranks={self.mpi_ranks}, processors={self.processors}, "
                f"closest={self.closest}, timeout={self.timeout}, binary={self.profile.binary!r})")

    def identity_options(self) -> dict:
        return {"precision": "double", "closest": self.closest, "mpi_ranks": self.mpi_ranks,
                "processors": list(self.processors) if self.processors else None,
                "binary": shutil.which(self.profile.binary) or self.profile.binary}

    def source_paths(self) -> tuple[Path, ...]:
        """The adapter's package and this shared package, whose recipe, writers and parsers it runs."""
        return (Path(sys.modules[type(self).__module__].__file__).parent, Path(__file__).parent)

    # ------------------------------------------------------------------------------------- profile
    def info(self) -> EngineInfo:
        """Availability and version, parsed from the header of a tiny run (cached per binary)."""
        binary = shutil.which(self.profile.binary)
        if binary is None:
            return EngineInfo(self.name, False, reason=f"{self.LABEL} binary {self.profile.binary!r} not found: "
                              f"{self.INSTALL_HINT}")
        if self.mpi_ranks > 1 and shutil.which("mpirun") is None:
            return EngineInfo(self.name, False, reason=f"mpirun not found: {MPI_HINT}")
        if binary not in self._VERSION_CACHE:
            self._VERSION_CACHE[binary] = self._probe(binary)
        return self._VERSION_CACHE[binary]

    def _probe(self, binary: str) -> EngineInfo:
        with tempfile.TemporaryDirectory(prefix=f"dragbench-{self.name}-probe-") as tmp:
            try:
                proc = subprocess.run([binary, "-log", "none", *self.EXTRA_ARGS, "-in", "/dev/null"], cwd=tmp,
                                      capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
            except (OSError, subprocess.TimeoutExpired) as exc:
                return EngineInfo(self.name, False, reason=f"{binary} did not start ({exc}): {self.INSTALL_HINT}")
        version = self.parse.parse_version(proc.stdout + proc.stderr)
        if proc.returncode != 0 or version is None:
            return EngineInfo(self.name, False, reason=f"{binary} printed no {self.LABEL} version header "
                              f"(status {proc.returncode}): {self.INSTALL_HINT}")
        return EngineInfo(self.name, True, version=version, precisions=("double",))

    # ------------------------------------------------------------------------------------- checks
    def check(self, scene: Scene) -> None:
        self.mapping.check_supported(scene)
        self.mapping.closest_contact_model(scene, closest=self.closest)      # UnrealizableOption unless closest
        self.inputs.make_plan(scene, self._grid(scene))

    def _grid(self, scene: Scene) -> tuple[int, int, int] | None:
        if self.mpi_ranks == 1:
            return None
        return self.processors or self.mapping.processor_grid(scene, self.mpi_ranks)

    # ------------------------------------------------------------------------------------- template
    def output_names(self, scene: Scene) -> list[str]:
        """Files the run writes (removed before it starts, so a previous run's output is never read)."""
        return family_inputs.output_names(scene)

    def write_input(self, scene: Scene, workdir: Path) -> list[Path]:
        workdir = Path(workdir)
        plan = self.inputs.make_plan(scene, self._grid(scene))
        data = workdir / self.inputs.DATA_NAME
        script = workdir / self.inputs.INPUT_NAME
        # atomic writes replace a symlink planted at either name, never write through it
        atomic_write_text(data, self.inputs.data_file_text(scene, plan))
        atomic_write_text(script, self.inputs.input_script(scene, plan))
        for name in self.output_names(scene):
            (workdir / name).unlink(missing_ok=True)
        return [script, data]

    def partial_timeseries(self, workdir: str | Path):
        """The ``fix print`` rows of the global output written so far (title ``step kinetic_energy ...``;
        LAMMPS' first row is the setup, step 0)."""
        return read_partial_table(Path(workdir) / self.inputs.GLOBAL_OUTPUT)

    def run_progress(self, scene: Scene):
        """The progress a run of ``scene`` shows, from the thermo rows of its log (:func:`parse.latest_step`)."""
        from adapters.progress import log_progress

        return log_progress(self, scene, parse.latest_step)

    def command(self) -> list[str]:
        return self.profile.command("-in", self.inputs.INPUT_NAME, "-log", "none", "-echo", "screen",
                                    *self.EXTRA_ARGS)

    # ------------------------------------------------------------------------------------- results
    def engine_metadata(self, scene: Scene, plan) -> dict:
        """The engine's own metadata entries (its contact-law arguments)."""
        raise NotImplementedError

    def read_results(self, scene: Scene, workdir: Path, wall_time: float, input_files: list[Path]) -> Result:
        workdir = Path(workdir)
        text = (workdir / self.LOG_NAME).read_text(errors="replace")
        outputs.check_log(scene, workdir, text, self.name)
        frame = outputs.timeseries(scene, workdir, text, self.name)
        snaps = {**outputs.snapshots(scene, workdir, text, self.name),
                 **outputs.final_state(scene, workdir, text, self.name)}
        plan = self.inputs.make_plan(scene, self._grid(scene))
        # the model that ran: run() refused an unrealizable one unless closest, so it is the closest one
        realized, devs = self.mapping.realized_contact_model(scene, closest=True)
        deviations = [d.describe() for d in devs]
        loop = parse.loop_time(text)
        metadata = self.run_metadata(
            scene, wall_time=wall_time, steps=scene.n_steps,
            contact_model=realized, deviations=deviations,
            input_files=[Path(f).name for f in input_files], **self.engine_metadata(scene, plan),
            mpi_ranks=self.mpi_ranks, processors=list(plan.processors or (1, 1, 1)), notes=plan.notes,
            warnings=parse.log_warnings(text), loop_time=loop[0] if loop else None,
            dangerous_builds=parse.dangerous_builds(text), log_version=self.parse.parse_version(text))
        if deviations:
            _warn_closest_once(logging.getLogger(type(self).__module__), self.name, deviations)
        return Result(frame, metadata, snaps)


#: (engine, deviations) already warned about in this process; the lock: branch studies run engines in threads
_WARNED_CLOSEST: set[tuple[str, tuple[str, ...]]] = set()
_WARNED_LOCK = threading.Lock()


def _warn_closest_once(logger: logging.Logger, engine: str, deviations: list[str]) -> None:
    """The closest-model WARNING once per engine and model in a process (a sweep runs the same model on every
    branch: the same line 8 times says nothing new); later runs of it at DEBUG.  Each result's
    ``metadata['deviations']`` keeps the list regardless."""
    key = (engine, tuple(deviations))
    with _WARNED_LOCK:
        level = logging.DEBUG if key in _WARNED_CLOSEST else logging.WARNING
        _WARNED_CLOSEST.add(key)
    logger.log(level, "%s ran the closest contact model: %s", engine, "; ".join(deviations))
