"""The YADE 2023.02a adapter: a Scene run through Debian's ``yade`` (or its higher-precision builds).

Layers (ASE-style): :class:`YadeEngine` is the stateless template (``write_input`` → ``execute`` →
``read_results``); the profile is the precision build's binary.  The work directory holds

- ``particles.npz``  the scene's exact particle table (float64; read by the driver with numpy),
- ``params.json``    everything else the driver needs (materials, per-pair β_n, β_s, friction, walls, cell),
- ``driver.py``      the static driver shipped with this package (runs in YADE's own Python),
- ``history.npz``    only for :meth:`YadeEngine.run_from`: a reference-engine state's contact springs and forces
                     (``params.history_arrays``; SHA-256 in ``params.json``), preset before the first step;
- ``yade.log``, ``timeseries.csv``, ``contacts.json`` and the ``DONE <steps>`` marker after a run.

Physics (see :mod:`adapters.yade.mapping`): Hertz–Mindlin with ``betan = α/√6`` (α the clamped Tsuji
constant of e) and ``betas`` for the requested C_t/C_n; NewtonIntegrator damping 0; Ig2
``avoidGranularRatcheting=False`` (contact-point arms r − δ/2); frozen and kinematic bodies have all DOFs
blocked (non-dynamic, so their contacts use m̄ = the free body's mass); planes are axis-aligned YADE walls
whose own material compensates YADE's R = r/2; periodic scenes use YADE's periodic cell (periodic in all
three axes: a non-periodic axis gets a cell much longer than the bed).

Time and velocity conventions: YADE is leap-frog — ``state.vel`` is v(t + dt/2) after a step.  The
driver starts from the scene's v(0) (it sets v(−dt/2) = v(0) − a(0) dt/2 after a force-only pre-step),
samples x_s and F(x_s) between YADE's InteractionLoop and NewtonIntegrator, and reports velocities
synchronised to t = s·dt (v_s = v(s dt − dt/2) + a_s dt/2).  The damping force at step s uses YADE's
v(s dt − dt/2).  Positions (body states, snapshots, final state) are unwrapped on periodic axes, as every
engine reports them.  ``Result.snapshots`` holds ``times``,
``positions`` and ``velocities`` every ``round(snapshot_interval/dt)`` steps when asked, and always the
``final_positions``, ``final_velocities`` and ``final_angular_velocities``.
"""
from __future__ import annotations

import functools
import json
import logging
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

from ..base import Engine, EngineConventions, EngineInfo, EngineProfile, read_partial_table, run_logged, tail
from ..errors import EngineDiverged, EngineError, EngineUnavailable
from ..result import Result
from ..files import atomic_write_bytes
from ..progress import log_progress
from ..scene import Scene
from . import mapping, parse
from .mapping import CAPABILITIES, PRECISIONS, Deviation, unrealizable
from .params import FILES, build_params, encode_history, history_arrays, history_entry, snapshot_every

log = logging.getLogger(__name__)

__all__ = ["YadeEngine", "CAPABILITIES", "PRECISIONS", "Deviation", "unrealizable", "yade_version",
           "driver_environment", "partner_contact_model"]

DRIVER = Path(__file__).with_name("driver.py")


def driver_environment(environ, workdir: Path) -> dict:
    """The ``PYTHONPATH`` YADE's Python gets: ``environ``'s without the entries that would put the work
    directory on ``sys.path`` — empty or relative ones (Python resolves them against the working directory,
    which is the work directory; ``PYTHONPATH=.`` or a trailing ``:`` is common) and absolute ones inside it —
    so that no module left in a work directory (a ``traceback.py``, say) is imported by YADE's start-up or the
    driver (Python documentation, "The initialization of the sys.path module search path").  {} when
    ``environ`` has no ``PYTHONPATH``; the driver strips the same entries from ``sys.path`` at its top."""
    raw = environ.get("PYTHONPATH")
    if raw is None:
        return {}
    root = os.path.realpath(workdir)
    kept, dropped = [], []
    for entry in raw.split(os.pathsep):
        real = os.path.realpath(entry) if entry and os.path.isabs(entry) else None
        if real is None or real == root or real.startswith(root + os.sep):
            dropped.append(entry)
        else:
            kept.append(entry)
    if dropped:
        log.info("yade: PYTHONPATH entries %s left out (they would put the work directory on sys.path)", dropped)
    return {"PYTHONPATH": os.pathsep.join(kept)}


@functools.lru_cache(maxsize=8)
def yade_version(binary: str) -> str:
    """Version reported by ``<binary> --version`` (cached per binary); '' if it cannot be read."""
    path = shutil.which(binary)
    if path is None:
        return ""
    try:
        out = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=60,
                             stdin=subprocess.DEVNULL)
        return parse.parse_version(out.stdout + out.stderr)
    except (OSError, subprocess.TimeoutExpired, parse.ParseError) as exc:
        log.warning("could not read the version of %s: %s", binary, exc)
        return ""


class YadeEngine(Engine):
    """Run a Scene in YADE.

    precision: ``double`` (``yade``), ``longdouble``, ``float128`` or ``mpfr150`` (``yade-<precision>``).
    closest: run the closest realizable contact-model options instead of raising UnrealizableOption,
        and record every difference in ``metadata["deviations"]``.
    timeout: seconds before the YADE process group is killed (EngineTimeout, work directory kept); default
        :meth:`default_timeout` of the scene.
    threads: OpenMP threads (``-j``).
    progress: a progress bar from the driver's progress lines while YADE runs (None: for long runs; False: a
        log line every 30 s instead).
    binary: the YADE executable to run; default: ``$DRAGBENCH_YADE`` for the double build
        (``$DRAGBENCH_YADE_LONGDOUBLE`` etc. for the others) when set, else Debian's ``yade[-<precision>]``.
        The version recorded in results is read from this binary (``<binary> --version``).
    """

    name = "yade"
    #: CAPABILITIES' spring, cap and arm; twist always (ScGeom::rotate turns the shear force about the normal,
    #: which CAPABILITIES leaves out: known_differences names it)
    conventions = EngineConventions.from_capabilities(CAPABILITIES, twist=(True,), precisions=tuple(PRECISIONS))
    #: default timeout: 60 s (YADE's start-up imports) plus the scene's particle-steps at 5e4 per second, a
    #: generous bound below what YADE's Python-driven loop sustains on a drag bed (per-sample recording in
    #: the driver included)
    TIMEOUT_FLOOR = 60.0
    MIN_SPEED = 5e4
    BYTES_PER_PARTICLE = 2e4       #: C++ Body, State, Shape and interactions of about 6 contacts each

    def __init__(self, precision: str = "double", closest: bool = False, timeout: float | None = None,
                 threads: int = 1, binary: str | None = None, progress: bool | None = None):
        if binary is not None and not (isinstance(binary, str) and binary):
            raise ValueError(f"binary = {binary!r}: must be the name or path of a yade executable")
        default = mapping.binary_for(precision)
        binary = binary or default
        if not isinstance(threads, int) or threads < 1:
            raise ValueError(f"threads = {threads!r}: must be an integer >= 1")
        if timeout is not None and not (isinstance(timeout, (int, float)) and timeout > 0 and timeout < float("inf")):
            raise ValueError(f"timeout = {timeout!r}: must be a finite number of seconds > 0, or None")
        self.precision = precision
        self.closest = bool(closest)
        self.timeout = timeout
        self.threads = threads
        self.progress = None if progress is None else bool(progress)
        self.profile = EngineProfile(binary=binary, env={"OMP_NUM_THREADS": str(threads)})

    def __repr__(self) -> str:
        return (f"YadeEngine(precision={self.precision!r}, closest={self.closest}, "
                f"timeout={self.timeout}, threads={self.threads}, binary={self.profile.binary!r})")

    def identity_options(self) -> dict:
        return {"precision": self.precision, "closest": self.closest, "threads": self.threads,
                "binary": shutil.which(self.profile.binary) or self.profile.binary}

    # ------------------------------------------------------------------------------------ profile
    def info(self) -> EngineInfo:
        found = tuple(p for p, b in PRECISIONS.items() if shutil.which(b))
        if not self.profile.found():
            return EngineInfo(self.name, False, reason=f"yade binary not found ({self.profile.binary}): install with "
                              f"apt-get install -y yade", precisions=found)
        version = yade_version(self.profile.binary)
        if not version:
            return EngineInfo(self.name, False, reason=f"{self.profile.binary} --version printed no version; "
                              "reinstall with apt-get install -y yade", precisions=found)
        return EngineInfo(self.name, True, version=version, precisions=found)

    # ------------------------------------------------------------------------------------ template
    def check(self, scene: Scene) -> None:
        """UnrealizableOption / SceneNotSupported before anything runs."""
        build_params(scene, self.closest)

    def write_input(self, scene: Scene, workdir: Path) -> list[Path]:
        workdir = Path(workdir)
        params, realized, devs = build_params(scene, self.closest)
        params["engine"] = {"realized_contact_model": realized, "deviations": [str(d) for d in devs],
                            "precision": self.precision}
        import io
        buf = io.BytesIO()
        np.savez(buf, **scene.particle_arrays())
        files = [workdir / FILES["particles"], workdir / FILES["params"], workdir / FILES["driver"]]
        (workdir / FILES["history"]).unlink(missing_ok=True)
        start = getattr(self, "_start", None)           # run_from: the reference engine's state with its springs
        params["history"] = None
        if start is not None:
            arrays = history_arrays(scene, start)
            data = encode_history(arrays)
            params["history"] = history_entry(data, arrays)
            files.append(workdir / FILES["history"])
            atomic_write_bytes(files[-1], data)
        atomic_write_bytes(files[0], buf.getvalue())
        atomic_write_bytes(files[1], json.dumps(params, indent=1).encode())
        atomic_write_bytes(files[2], DRIVER.read_bytes())
        for stale in (FILES["done"], FILES["timeseries"], FILES["contacts"], FILES["snapshots"], FILES["diverged"]):
            (workdir / stale).unlink(missing_ok=True)
        return files

    def run_from(self, scene: Scene, workdir: str | Path, start=None, keep_steps=()) -> tuple[Result, dict]:
        """(Result, {}): :meth:`run` of ``scene`` begun from a reference-engine ``start`` state
        (``reference_engine.checkpoint.RunState``, e.g. a branch point of validation/drag/branches.py) with its
        contact springs: ``scene`` holds that state's particles (``adapters.reference.scene_at``) and the law
        that made it; the driver presets every live spring as its contact's ``shearElastic`` and starts the
        leap-frog from the state's forces (:func:`adapters.yade.params.history_arrays`, driver.py
        ``preset_history``).  None: as :meth:`run`.  YADE hands out no states: ``keep_steps`` must be empty."""
        import copy

        if tuple(keep_steps):
            raise ValueError(f"keep_steps = {tuple(keep_steps)!r}: YADE runs hand out no states (allowed: none)")
        engine = copy.copy(self)
        engine._start = start
        return engine.run(scene, workdir), {}

    def partial_timeseries(self, workdir: str | Path):
        """The driver's ``timeseries.csv`` rows written so far (CSV, header ``step,kinetic_energy,...``)."""
        return read_partial_table(Path(workdir) / FILES["timeseries"], sep=",")

    def command(self) -> list[str]:
        return self.profile.command("-j", str(self.threads), "-n", "-x", FILES["driver"], FILES["params"])

    def execute(self, scene: Scene, workdir: Path) -> float:
        """Run YADE; EngineDiverged when the driver's divergence guard stopped the run (``DIVERGED``)."""
        if not self.profile.found():
            raise EngineUnavailable(f"yade binary not found ({self.profile.binary}): install with apt-get install -y yade")
        workdir = Path(workdir)
        env = {**self.profile.env, **driver_environment(os.environ, workdir)}
        try:
            return run_logged(self.command(), workdir, FILES["log"], timeout=self.run_timeout(scene),
                              env=env, progress=log_progress(self, scene, parse.latest_step))
        except EngineError as exc:
            marker = workdir / FILES["diverged"]
            if type(exc) is EngineError and marker.exists():
                raise EngineDiverged(f"yade run diverged at step {marker.read_text().strip()}", workdir,
                                     exc.log_tail) from None
            raise

    def read_results(self, scene: Scene, workdir: Path, wall_time: float, input_files: list[Path]) -> Result:
        workdir = Path(workdir)
        log_text = (workdir / FILES["log"]).read_text(errors="replace") if (workdir / FILES["log"]).exists() else ""
        try:
            steps = parse.parse_done(parse.read_text(workdir / FILES["done"]))
            if steps != scene.n_steps:
                raise parse.ParseError(f"DONE marker says {steps} steps, the scene has {scene.n_steps}")
            ts = parse.parse_timeseries(parse.read_text(workdir / FILES["timeseries"]), scene.dt, scene.n_steps,
                                        scene.sample_every)
            contacts = parse.parse_contacts(parse.read_text(workdir / FILES["contacts"]))
            params = json.loads(parse.read_text(workdir / FILES["params"]))
            snapshots = parse.parse_snapshots(workdir / FILES["snapshots"], scene.particles.count, scene.n_steps,
                                              snapshot_every(scene), scene.dt)
        except parse.ParseError as exc:
            raise EngineError(f"yade run did not finish: {exc}", workdir, tail(log_text)) from None
        except parse.NonFinite as exc:
            raise EngineDiverged(f"yade run diverged: {exc}", workdir, tail(log_text)) from None
        engine_meta = params.get("engine", {})
        metadata = self.run_metadata(
            scene, wall_time=wall_time, steps=steps, contact_model=engine_meta.get("realized_contact_model", {}),
            deviations=engine_meta.get("deviations", []), input_files=input_files, realized_contacts=contacts,
            known_differences=mapping.known_differences(scene), threads=self.threads)
        return Result(ts, metadata, snapshots)


def partner_contact_model(scene: Scene) -> dict:
    """The ContactModel fields the reference engine runs as YADE's like-for-like partner on ``scene``: the
    model YADE realizes (``mapping.realized_contact_model``, closest), with ``twist_rotation = true`` where
    the scene has friction — YADE's ScGeom::rotate always turns the stored shear force about the contact
    normal by ½Δt n·(ω₁ + ω₂) (``mapping.known_differences``), which the reference engine does only with
    that option."""
    from ..scene import Effect

    model = dict(mapping.realized_contact_model(scene, closest=True)[0])
    if Effect.FRICTION in scene.effects:
        model["twist_rotation"] = True
    return model
