"""The LIGGGHTS 3.8.0 engine: Scene → ``in.dragbench`` + ``particles.data`` → ``liggghts`` → Result.

``LiggghtsEngine(mpi_ranks=1, processors=None, closest=False, timeout=None, binary=None)``:
- binary: the LIGGGHTS executable; default ``$DRAGBENCH_LIGGGHTS`` when set (a source build, say), else
  Debian's ``liggghts``; the version recorded in results is read from this binary's log header;
- profile: binary ``liggghts``; with ``mpi_ranks > 1`` the launcher ``mpirun --allow-run-as-root -np N`` and a
  ``processors`` grid that splits the longest periodic axis (:func:`mapping.processor_grid`), or the given one;
- template: :func:`inputs.input_script` / :func:`inputs.data_file_text` (what the run looks like is in the
  docstring of :mod:`adapters.liggghts.inputs`; the parameter mapping in :mod:`adapters.liggghts.mapping`);
- ``check`` raises UnrealizableOption for contact-model options LIGGGHTS cannot realize (unless
  ``closest``, which runs the closest and lists the differences in ``metadata['deviations']``) and
  SceneNotSupported for scenes it cannot hold (oblique planes, negative ν, e_L outside (0.05, 1]).

Time convention: LIGGGHTS integrates with velocity Verlet; a sample after step s holds positions, velocities
and the contact forces evaluated at t = s·dt.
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
from adapters.errors import EngineDiverged, EngineError
from adapters.result import Result
from adapters.scene import Scene

from . import inputs, mapping, parse

log = logging.getLogger(__name__)

__all__ = ["LiggghtsEngine", "LOG_NAME", "INSTALL_HINT", "BINARY_ENV", "read_final_state"]

LOG_NAME = "liggghts.log"
BINARY_ENV = "DRAGBENCH_LIGGGHTS"     #: environment variable naming the liggghts executable
INSTALL_HINT = "install with apt-get install -y liggghts"
_VERSION_CACHE: dict[str, EngineInfo] = {}


class LiggghtsEngine(Engine):
    """LIGGGHTS-PUBLIC 3.8.0 (Debian) behind the dragbench Engine interface.  Immutable configuration.

    Default timeout: 60 s (start-up, MPI launch) plus the scene's particle-steps at 3e5 particle-steps/s,
    about 20× below the 5.7e6 per CPU second measured on the 5 000-grain benchmark bed (README,
    "Benchmarks"); on timeout the whole process group (mpirun and its ranks) is stopped.
    """

    name = "liggghts"
    TIMEOUT_FLOOR = 60.0
    MIN_SPEED = 3e5
    BYTES_PER_PARTICLE = 1e4       #: per-atom arrays, neighbour lists and contact histories

    def __init__(self, mpi_ranks: int = 1, processors: tuple[int, int, int] | None = None,
                 closest: bool = False, timeout: float | None = None, binary: str | None = None,
                 precision: str = "double"):
        if precision != "double":
            raise ValueError(f"precision = {precision!r}: allowed: double (the only LIGGGHTS-PUBLIC build)")
        if binary is not None and not (isinstance(binary, str) and binary):
            raise ValueError(f"binary = {binary!r}: must be the name or path of a liggghts executable")
        binary = binary or os.environ.get(BINARY_ENV) or "liggghts"
        if int(mpi_ranks) != mpi_ranks or mpi_ranks < 1:
            raise ValueError(f"mpi_ranks = {mpi_ranks!r}: must be an integer >= 1")
        if processors is not None:
            processors = tuple(int(n) for n in processors)
            if len(processors) != 3 or min(processors) < 1 or int(np.prod(processors)) != mpi_ranks:
                raise ValueError(f"processors = {processors!r}: must be 3 positive integers whose product is "
                                 f"mpi_ranks = {mpi_ranks}")
        if timeout is not None and not (isinstance(timeout, (int, float)) and timeout > 0 and timeout < float("inf")):
            raise ValueError(f"timeout = {timeout!r}: must be a finite number of seconds > 0, or None")
        self.mpi_ranks = int(mpi_ranks)
        self.processors = processors
        self.closest = bool(closest)
        self.timeout = timeout
        launcher = ("mpirun", "--allow-run-as-root", "-np", str(self.mpi_ranks)) if self.mpi_ranks > 1 else ()
        self.profile = EngineProfile(binary=binary, launcher=launcher)

    def __repr__(self) -> str:
        return (f"LiggghtsEngine(mpi_ranks={self.mpi_ranks}, processors={self.processors}, "
                f"closest={self.closest}, timeout={self.timeout}, binary={self.profile.binary!r})")

    def identity_options(self) -> dict:
        return {"precision": "double", "closest": self.closest, "mpi_ranks": self.mpi_ranks,
                "processors": list(self.processors) if self.processors else None,
                "binary": shutil.which(self.profile.binary) or self.profile.binary}

    # ------------------------------------------------------------------------------------- profile
    def info(self) -> EngineInfo:
        """Availability and version, parsed from the header of a tiny run (cached per binary)."""
        binary = shutil.which(self.profile.binary)
        if binary is None:
            return EngineInfo(self.name, False, reason=f"liggghts binary not found: {INSTALL_HINT}")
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
        outputs = [inputs.GLOBAL_OUTPUT, inputs.SNAPSHOT_OUTPUT, inputs.FINAL_OUTPUT, inputs.GUARD_OUTPUT] + [inputs.body_output_name(b)
                                                                    for b in scene.recording.bodies]
        for name in outputs:
            (workdir / name).unlink(missing_ok=True)     # never read a previous run's output
        return [script, data]

    def partial_timeseries(self, workdir: str | Path):
        """The ``fix print`` rows of the global output written so far (title ``step kinetic_energy ...``)."""
        return read_partial_table(Path(workdir) / inputs.GLOBAL_OUTPUT)

    def command(self) -> list[str]:
        return self.profile.command("-in", inputs.INPUT_NAME, "-log", "none", "-echo", "screen")

    def execute(self, scene: Scene, workdir: Path) -> float:
        """Run LIGGGHTS; EngineDiverged when its divergence check or a lost-atoms error stopped the run."""
        try:
            return run_logged(self.command(), Path(workdir), LOG_NAME, timeout=self.run_timeout(scene),
                              env=self.profile.env)
        except EngineDiverged:
            raise
        except EngineError as exc:
            if type(exc) is EngineError:
                _raise_if_diverged(scene, Path(workdir), exc)
            raise

    def read_results(self, scene: Scene, workdir: Path, wall_time: float, input_files: list[Path]) -> Result:
        workdir = Path(workdir)
        text = (workdir / LOG_NAME).read_text(errors="replace")
        _check_log(scene, workdir, text)
        frame = _timeseries(scene, workdir, text)
        plan = inputs.make_plan(scene, self._grid(scene))
        deviations = [d.describe() for d in mapping.unrealizable(scene)]
        loop = parse.loop_time(text)
        metadata = self.run_metadata(
            scene, wall_time=wall_time, steps=scene.n_steps, contact_model=mapping.realized_contact_model(scene),
            deviations=deviations, input_files=[Path(f).name for f in input_files],
            liggghts_settings=mapping.model_settings(scene), mpi_ranks=self.mpi_ranks,
            processors=list(plan.processors or (1, 1, 1)), restitution_input=plan.restitution.tolist(),
            notes=plan.notes, warnings=parse.log_warnings(text), loop_time=loop[0] if loop else None,
            dangerous_builds=parse.dangerous_builds(text), log_version=parse.parse_version(text))
        if deviations:
            log.warning("liggghts ran the closest contact model: %s", "; ".join(deviations))
        snapshots = {**_snapshots(scene, workdir, text), **read_final_state(scene, workdir, text, self.name)}
        return Result(frame, metadata, snapshots)


# ----------------------------------------------------------------------------------------- helpers
def _probe(binary: str) -> EngineInfo:
    with tempfile.TemporaryDirectory(prefix="dragbench-liggghts-probe-") as tmp:
        try:
            proc = subprocess.run([binary, "-log", "none", "-in", "/dev/null"], cwd=tmp, capture_output=True,
                                  text=True, timeout=60, stdin=subprocess.DEVNULL)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return EngineInfo("liggghts", False, reason=f"{binary} did not start ({exc}): {INSTALL_HINT}")
    version = parse.parse_version(proc.stdout + proc.stderr)
    if proc.returncode != 0 or version is None:
        return EngineInfo("liggghts", False, reason=f"{binary} printed no LIGGGHTS version header "
                          f"(status {proc.returncode}): {INSTALL_HINT}")
    return EngineInfo("liggghts", True, version=version, precisions=("double",))


def _raise_if_diverged(scene: Scene, workdir: Path, exc: EngineError) -> None:
    log_path = workdir / LOG_NAME
    text = log_path.read_text(errors="replace") if log_path.exists() else ""
    if any(inputs.GUARD_ERROR in e for e in parse.log_errors(text)):
        from adapters.policy import divergence_limits

        limit = divergence_limits(scene).kinetic_energy
        raise EngineDiverged(f"liggghts run diverged: kinetic energy above {limit:.4g} J (the divergence limit)",
                             workdir, tail(text)) from None
    lost = [e for e in parse.log_errors(text) if "lost atoms" in e.lower()]
    if lost:
        raise EngineDiverged(f"liggghts run diverged: {lost[0]}", workdir, tail(text)) from None


def _check_log(scene: Scene, workdir: Path, text: str) -> None:
    errors = parse.log_errors(text)
    if errors:
        raise EngineError(f"liggghts reported: {errors[0]}", workdir, tail(text))
    n = parse.atom_count(text)
    if n != scene.particles.count:
        raise EngineError(f"liggghts read {n} atoms, the scene has {scene.particles.count}", workdir, tail(text))
    done = parse.completed_steps(text, inputs.MARKER)
    if done != scene.n_steps:
        raise EngineError(f"liggghts did not finish: completion marker shows {done} of {scene.n_steps} steps",
                          workdir, tail(text))


def _read_table(workdir: Path, name: str, columns: list[str], expected: np.ndarray, text: str) -> pd.DataFrame:
    path = workdir / name
    if not path.exists():
        raise EngineError(f"liggghts wrote no {name}", workdir, tail(text))
    try:
        frame = parse.parse_print_table(path.read_text(errors="replace"), columns)
    except parse.ParseError as exc:
        raise EngineError(f"{name}: {exc}", workdir, tail(text)) from None
    steps = frame["step"].to_numpy()
    if len(steps) != len(expected) or np.any(steps != expected):
        raise EngineError(f"{name}: {len(steps)} samples at steps {steps[:3].tolist()}..., expected "
                          f"{len(expected)} at {expected[:3].tolist()}...", workdir, tail(text))
    # a diverged run prints nan/inf; coordination is 0/0 when a scene has no free grains
    values = frame.drop(columns=[c for c in ("step", "coordination") if c in frame])
    bad = ~np.isfinite(values.to_numpy(float))
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise EngineDiverged(f"{name}: non-finite {values.columns[col]} = {values.iat[row, col]} at step "
                             f"{int(steps[row])}", workdir, tail(text))
    return frame.set_index("step")


def _timeseries(scene: Scene, workdir: Path, text: str) -> pd.DataFrame:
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


def _snapshots(scene: Scene, workdir: Path, text: str) -> dict[str, np.ndarray]:
    """{"times", "positions", "velocities"} at steps k·snapshot_every (k ≥ 1), as the reference engine."""
    every = inputs.snapshot_every(scene)
    if not every:
        return {}
    path = workdir / inputs.SNAPSHOT_OUTPUT
    if not path.exists():
        raise EngineError(f"liggghts wrote no {inputs.SNAPSHOT_OUTPUT}", workdir, tail(text))
    try:
        frames = parse.parse_dump(path.read_text(errors="replace"), ["id", "xu", "yu", "zu", "vx", "vy", "vz"])
    except parse.ParseError as exc:
        raise EngineError(f"{inputs.SNAPSHOT_OUTPUT}: {exc}", workdir, tail(text)) from None
    frames = [(s, d) for s, d in frames if s > 0]
    expected = list(range(every, scene.n_steps + 1, every))
    n = scene.particles.count
    if [s for s, _ in frames] != expected or any(len(d) != n for _, d in frames):
        raise EngineError(f"{inputs.SNAPSHOT_OUTPUT}: snapshots at steps {[s for s, _ in frames][:3]}..., expected "
                          f"{len(expected)} of {n} atoms at {expected[:3]}...", workdir, tail(text))
    ordered = []
    for _, d in frames:
        if np.any(d[:, 0] != np.arange(1, n + 1)):
            raise EngineError(f"{inputs.SNAPSHOT_OUTPUT}: atom ids not 1..{n} in order", workdir, tail(text))
        ordered.append(d[:, 1:])
    stack = np.asarray(ordered)
    if not np.all(np.isfinite(stack)):
        raise EngineDiverged(f"{inputs.SNAPSHOT_OUTPUT}: non-finite positions or velocities", workdir, tail(text))
    return {"times": np.asarray(expected, float) * scene.dt, "positions": stack[:, :, :3],
            "velocities": stack[:, :, 3:]}


def read_final_state(scene: Scene, workdir: Path, text: str, engine: str = "liggghts") -> dict[str, np.ndarray]:
    """``final_positions`` (unwrapped), ``final_velocities`` and ``final_angular_velocities`` (N, 3) at the last
    step, from the ``dump final`` of :func:`inputs.final_state_lines` — the arrays the reference engine and
    YADE return, so that a run can be exported or continued whichever engine made it.  LAMMPS writes the
    same dump (its adapter calls this with ``engine="lammps"``)."""
    path = workdir / inputs.FINAL_OUTPUT
    if not path.exists():
        raise EngineError(f"{engine} wrote no {inputs.FINAL_OUTPUT}", workdir, tail(text))
    try:
        frames = parse.parse_dump(path.read_text(errors="replace"), inputs.FINAL_COLUMNS)
    except parse.ParseError as exc:
        raise EngineError(f"{inputs.FINAL_OUTPUT}: {exc}", workdir, tail(text)) from None
    last = [d for s, d in frames if s == scene.n_steps]
    n = scene.particles.count
    if len(last) != 1 or len(last[0]) != n or np.any(last[0][:, 0] != np.arange(1, n + 1)):
        raise EngineError(f"{inputs.FINAL_OUTPUT}: no frame of atoms 1..{n} at step {scene.n_steps} "
                          f"(steps {[s for s, _ in frames]})", workdir, tail(text))
    d = last[0][:, 1:]
    if not np.all(np.isfinite(d)):
        raise EngineDiverged(f"{inputs.FINAL_OUTPUT}: non-finite final state", workdir, tail(text))
    return {"final_positions": d[:, 0:3].copy(), "final_velocities": d[:, 3:6].copy(),
            "final_angular_velocities": d[:, 6:9].copy()}
