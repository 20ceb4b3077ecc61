"""The LAMMPS engine (GRANULAR ``pair_style granular``): Scene → ``in.dragbench`` + ``particles.data`` → ``lmp``.

``LammpsEngine(mpi_ranks=1, processors=None, closest=False, timeout=None, binary=None, precision="double")``:
- profile: binary ``lmp`` (Debian package ``lammps``; ``binary``, else ``$DRAGBENCH_LAMMPS``, overrides it); with
  ``mpi_ranks > 1`` the launcher ``mpirun --allow-run-as-root -np N`` and a ``processors`` grid along the
  longest periodic axis, or the given one;
- template: :func:`inputs.input_script` / :func:`inputs.data_file_text` (the run's layout is in the docstring of
  :mod:`adapters.lammps.inputs`, the parameter mapping in :mod:`adapters.lammps.mapping`);
- ``check`` raises UnrealizableOption for contact-model options LAMMPS cannot realize (the elastic-only
  Coulomb cap) unless ``closest``, which runs the closest and lists the differences in
  ``metadata['deviations']``, and SceneNotSupported for scenes it cannot hold.

Time convention: velocity Verlet; a sample after step s holds positions, velocities and the contact forces
evaluated at t = s·dt (as LIGGGHTS and the reference engine).
"""
from __future__ import annotations

import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from adapters.base import Engine, EngineInfo, EngineProfile, read_partial_table, run_logged, tail
from adapters.errors import EngineError, EngineTimeout
from adapters.result import Result
from adapters.scene import Scene

from adapters.liggghts import read_final_state

from . import inputs, mapping, parse

log = logging.getLogger(__name__)

__all__ = ["LammpsEngine", "LOG_NAME", "INSTALL_HINT", "BINARY_ENV"]

LOG_NAME = "lammps.log"
INSTALL_HINT = "install with apt-get install -y lammps (Debian's build includes the GRANULAR package)"
BINARY_ENV = "DRAGBENCH_LAMMPS"
DEFAULT_BINARY = "lmp"
_VERSION_CACHE: dict[str, EngineInfo] = {}


class LammpsEngine(Engine):
    """LAMMPS ``pair_style granular`` behind the dragbench Engine interface.  Immutable configuration."""

    name = "lammps"

    def __init__(self, mpi_ranks: int = 1, processors: tuple[int, int, int] | None = None,
                 closest: bool = False, timeout: float | None = None, binary: str | None = None,
                 precision: str = "double"):
        if precision != "double":
            raise ValueError(f"precision = {precision!r}: allowed: double (the only Debian LAMMPS build)")
        if binary is not None and not (isinstance(binary, str) and binary):
            raise ValueError(f"binary = {binary!r}: must be the name or path of a LAMMPS executable")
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
        self.processors = processors
        self.closest = bool(closest)
        self.timeout = timeout
        binary = binary or os.environ.get(BINARY_ENV) or DEFAULT_BINARY
        launcher = ("mpirun", "--allow-run-as-root", "-np", str(self.mpi_ranks)) if self.mpi_ranks > 1 else ()
        self.profile = EngineProfile(binary=binary, launcher=launcher)

    def __repr__(self) -> str:
        return (f"LammpsEngine(mpi_ranks={self.mpi_ranks}, processors={self.processors}, "
                f"closest={self.closest}, timeout={self.timeout}, binary={self.profile.binary!r})")

    def identity_options(self) -> dict:
        return {"precision": "double", "closest": self.closest, "mpi_ranks": self.mpi_ranks,
                "processors": list(self.processors) if self.processors else None,
                "binary": shutil.which(self.profile.binary) or self.profile.binary}

    def source_paths(self) -> tuple[Path, ...]:
        """This package and the LIGGGHTS adapter package, whose data writer and parsers it shares."""
        here = Path(__file__).parent
        return (here, here.parent / "liggghts")

    # ------------------------------------------------------------------------------------- profile
    def info(self) -> EngineInfo:
        """Availability and version, parsed from the header of a tiny run (cached per binary)."""
        binary = shutil.which(self.profile.binary)
        if binary is None:
            return EngineInfo(self.name, False, reason=f"LAMMPS binary {self.profile.binary!r} not found: "
                              f"{INSTALL_HINT}")
        if self.mpi_ranks > 1 and shutil.which("mpirun") is None:
            return EngineInfo(self.name, False, reason="mpirun not found: install with apt-get install -y openmpi-bin")
        if binary not in _VERSION_CACHE:
            _VERSION_CACHE[binary] = _probe(binary)
        return _VERSION_CACHE[binary]

    # ------------------------------------------------------------------------------------- checks
    def check(self, scene: Scene) -> None:
        mapping.check_supported(scene)
        mapping.closest_contact_model(scene, closest=self.closest)      # UnrealizableOption unless closest
        inputs.make_plan(scene, self._grid(scene))

    def _grid(self, scene: Scene) -> tuple[int, int, int] | None:
        if self.mpi_ranks == 1:
            return None
        return self.processors or mapping.processor_grid(scene, self.mpi_ranks)

    # ------------------------------------------------------------------------------------- template
    def write_input(self, scene: Scene, workdir: Path) -> list[Path]:
        workdir = Path(workdir)
        plan = inputs.make_plan(scene, self._grid(scene))
        data = workdir / inputs.DATA_NAME
        script = workdir / inputs.INPUT_NAME
        data.write_text(inputs.data_file_text(scene, plan))
        script.write_text(inputs.input_script(scene, plan))
        outputs = [inputs.GLOBAL_OUTPUT, inputs.SNAPSHOT_OUTPUT, inputs.FINAL_OUTPUT] + [inputs.body_output_name(b)
                                                                    for b in scene.recording.bodies]
        for name in outputs:
            (workdir / name).unlink(missing_ok=True)     # never read a previous run's output
        return [script, data]

    def partial_timeseries(self, workdir: str | Path):
        """The ``fix print`` rows of the global output written so far (title ``step kinetic_energy ...``;
        LAMMPS' first row is the setup, step 0)."""
        return read_partial_table(Path(workdir) / inputs.GLOBAL_OUTPUT)

    def command(self) -> list[str]:
        return self.profile.command("-in", inputs.INPUT_NAME, "-log", "none", "-echo", "screen", "-nocite")

    def execute(self, scene: Scene, workdir: Path) -> float:
        workdir = Path(workdir)
        try:
            return run_logged(self.command(), workdir, LOG_NAME, timeout=self.timeout, env=self.profile.env)
        except EngineTimeout:
            raise
        except EngineError:
            # LAMMPS exits non-zero on ERROR; name the ERROR line rather than only the status
            text = (workdir / LOG_NAME).read_text(errors="replace") if (workdir / LOG_NAME).exists() else ""
            errors = parse.log_errors(text)
            if errors:
                raise EngineError(f"lammps reported: {errors[0]}", workdir, tail(text)) from None
            raise

    def read_results(self, scene: Scene, workdir: Path, wall_time: float, input_files: list[Path]) -> Result:
        workdir = Path(workdir)
        text = (workdir / LOG_NAME).read_text(errors="replace")
        check_log(scene, workdir, text)
        frame = timeseries(scene, workdir, text)
        snaps = {**snapshots(scene, workdir, text), **read_final_state(scene, workdir, text, self.name)}
        plan = inputs.make_plan(scene, self._grid(scene))
        deviations = [d.describe() for d in mapping.unrealizable(scene)]
        loop = parse.loop_time(text)
        metadata = self.run_metadata(
            scene, wall_time=wall_time, steps=scene.n_steps, contact_model=mapping.realized_contact_model(scene),
            deviations=deviations, input_files=[Path(f).name for f in input_files],
            lammps_pair_coeff={f"{a} {b}": c.as_dict() for (a, b), c in sorted(plan.coeffs.items())},
            known_differences=mapping.known_differences(scene), mpi_ranks=self.mpi_ranks,
            processors=list(plan.processors or (1, 1, 1)), notes=plan.notes, warnings=parse.log_warnings(text),
            loop_time=loop[0] if loop else None, dangerous_builds=parse.dangerous_builds(text),
            log_version=parse.parse_version(text))
        if deviations:
            log.warning("lammps ran the closest contact model: %s", "; ".join(deviations))
        return Result(frame, metadata, snaps)


# ----------------------------------------------------------------------------------------- helpers
def _probe(binary: str) -> EngineInfo:
    with tempfile.TemporaryDirectory(prefix="dragbench-lammps-probe-") as tmp:
        try:
            proc = subprocess.run([binary, "-log", "none", "-nocite", "-in", "/dev/null"], cwd=tmp,
                                  capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return EngineInfo("lammps", False, reason=f"{binary} did not start ({exc}): {INSTALL_HINT}")
    version = parse.parse_version(proc.stdout + proc.stderr)
    if proc.returncode != 0 or version is None:
        return EngineInfo("lammps", False, reason=f"{binary} printed no LAMMPS version header "
                          f"(status {proc.returncode}): {INSTALL_HINT}")
    return EngineInfo("lammps", True, version=version, precisions=("double",))


def check_log(scene: Scene, workdir: Path, text: str) -> None:
    """EngineError for an ERROR / lost-atoms line, a wrong atom count or a missing completion marker."""
    errors = parse.log_errors(text)
    if errors:
        raise EngineError(f"lammps reported: {errors[0]}", workdir, tail(text))
    n = parse.atom_count(text)
    if n != scene.particles.count:
        raise EngineError(f"lammps read {n} atoms, the scene has {scene.particles.count}", workdir, tail(text))
    done = parse.completed_steps(text, inputs.MARKER)
    if done != scene.n_steps:
        raise EngineError(f"lammps did not finish: completion marker shows {done} of {scene.n_steps} steps",
                          workdir, tail(text))


def _read_table(workdir: Path, name: str, columns: list[str], expected: np.ndarray, text: str) -> pd.DataFrame:
    path = workdir / name
    if not path.exists():
        raise EngineError(f"lammps wrote no {name}", workdir, tail(text))
    try:
        frame = parse.parse_print_table(path.read_text(errors="replace"), columns)
    except parse.ParseError as exc:
        raise EngineError(f"{name}: {exc}", workdir, tail(text)) from None
    frame = frame[frame["step"] > 0]            # LAMMPS' fix print also prints at setup (step 0)
    steps = frame["step"].to_numpy()
    if len(steps) != len(expected) or np.any(steps != expected):
        raise EngineError(f"{name}: {len(steps)} samples at steps {steps[:3].tolist()}..., expected "
                          f"{len(expected)} at {expected[:3].tolist()}...", workdir, tail(text))
    bad = parse.non_finite(frame.to_numpy(dtype=float), list(frame.columns))
    if bad:
        raise EngineError(f"{name}: non-finite value ({bad}): the run blew up", workdir, tail(text))
    return frame.set_index("step")


def timeseries(scene: Scene, workdir: Path, text: str) -> pd.DataFrame:
    """The Result time series from the ``fix print`` tables (EngineError if short, malformed or non-finite)."""
    m = scene.sample_every
    expected = np.arange(m, scene.n_steps + 1, m, dtype=np.int64)
    parts = [_read_table(workdir, inputs.GLOBAL_OUTPUT, inputs.global_columns(scene), expected, text)]
    for b in scene.recording.bodies:
        parts.append(_read_table(workdir, inputs.body_output_name(b), inputs.body_file_columns(scene, b),
                                 expected, text))
    frame = pd.concat(parts, axis=1)
    for b in scene.recording.bodies:
        frame[f"contacts_{b}"] = frame[f"contacts_{b}"].round().astype(np.int64)
    frame.insert(0, "time", expected * scene.dt)
    return frame.reset_index(drop=True)


def snapshots(scene: Scene, workdir: Path, text: str) -> dict[str, np.ndarray]:
    """{"times", "positions", "velocities"} at steps k·snapshot_every (k ≥ 1), as the reference engine."""
    every = inputs.snapshot_every(scene)
    if not every:
        return {}
    path = workdir / inputs.SNAPSHOT_OUTPUT
    if not path.exists():
        raise EngineError(f"lammps wrote no {inputs.SNAPSHOT_OUTPUT}", workdir, tail(text))
    columns = ["id", "xu", "yu", "zu", "vx", "vy", "vz"]
    try:
        frames = parse.parse_dump(path.read_text(errors="replace"), columns)
    except parse.ParseError as exc:
        raise EngineError(f"{inputs.SNAPSHOT_OUTPUT}: {exc}", workdir, tail(text)) from None
    frames = [(s, d) for s, d in frames if s > 0]
    expected = list(range(every, scene.n_steps + 1, every))
    n = scene.particles.count
    if [s for s, _ in frames] != expected or any(len(d) != n for _, d in frames):
        raise EngineError(f"{inputs.SNAPSHOT_OUTPUT}: snapshots at steps {[s for s, _ in frames][:3]}..., expected "
                          f"{len(expected)} of {n} atoms at {expected[:3]}...", workdir, tail(text))
    ordered = []
    for step, d in frames:
        if np.any(d[:, 0] != np.arange(1, n + 1)):
            raise EngineError(f"{inputs.SNAPSHOT_OUTPUT}: atom ids not 1..{n} in order", workdir, tail(text))
        bad = parse.non_finite(d, columns)
        if bad:
            raise EngineError(f"{inputs.SNAPSHOT_OUTPUT}: non-finite value at step {step} ({bad})", workdir,
                              tail(text))
        ordered.append(d[:, 1:])
    stack = np.asarray(ordered)
    return {"times": np.asarray(expected, float) * scene.dt, "positions": stack[:, :, :3],
            "velocities": stack[:, :, 3:]}
