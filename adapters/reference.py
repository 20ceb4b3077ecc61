"""The reference engine behind the common Engine interface: translates a Scene into plain arrays.

Runs in-process; ``precision`` is ``float64`` (default) or ``float32``.  Only the scene's effects are
compiled in (see ``reference_engine.forces``).
"""
from __future__ import annotations

import logging
import math
import platform
import time
from pathlib import Path

import numpy as np

from reference_engine import contact
from reference_engine.damping import alpha_from_restitution
from reference_engine.simulation import BlowUp, LeftDomain, make_system, simulate

from .base import Engine, EngineConventions, EngineInfo
from .errors import EngineDiverged, GrainsLeftDomain
from .result import Result, body_columns
from .scene import Effect, Scene

log = logging.getLogger(__name__)

PRECISIONS = {"float64": np.float64, "float32": np.float32}


def material_tables(scene: Scene) -> dict[str, np.ndarray]:
    """(nmat, nmat) tables of E*, G*, α (exact for the scene's end rule) and μ."""
    mats = scene.materials
    k = len(mats)
    e_star, g_star, alpha, mu = (np.zeros((k, k)) for _ in range(4))
    for a, ma in enumerate(mats):
        for b, mb in enumerate(mats):
            e_star[a, b] = contact.effective_young(ma.young, ma.poisson, mb.young, mb.poisson)
            g_star[a, b] = contact.effective_shear(ma.young, ma.poisson, mb.young, mb.poisson)
            alpha[a, b] = alpha_from_restitution(contact.pair_restitution(ma.restitution, mb.restitution),
                                                 scene.contact_model.damping_end)
            mu[a, b] = contact.pair_friction(ma.friction, mb.friction)
    return {"e_star": e_star, "g_star": g_star, "alpha": alpha, "mu": mu}


def system_from_scene(scene: Scene, dtype=np.float64, skin: float | None = None, effects=None):
    """The reference-engine System for ``scene`` with only the scene's effects switched on (or only
    ``effects``, a subset of them, e.g. to time the cost of one effect)."""
    effects = scene.effects if effects is None else frozenset(effects)
    tables = material_tables(scene)
    p = scene.particles
    cm = scene.contact_model
    planes = scene.planes
    return make_system(
        p.positions, p.radii, p.velocities, p.angular_velocities, p.role, p.material,
        [m.density for m in scene.materials], tables["e_star"], tables["g_star"],
        tables["alpha"] if Effect.NORMAL_DAMPING in effects else None,
        tables["mu"] if Effect.FRICTION in effects else np.zeros_like(tables["mu"]),
        gravity=scene.gravity if Effect.GRAVITY in effects else None,
        ct_ratio=cm.tangential_damping_ratio if Effect.TANGENTIAL_DAMPING in effects else None,
        lower=scene.domain.lower, upper=scene.domain.upper, periodic=scene.domain.periodic,
        plane_point=[pl.point for pl in planes] if planes else None,
        plane_normal=[pl.normal for pl in planes] if planes else None,
        plane_material=[pl.material for pl in planes] if planes else None,
        clamp=cm.damping_end == "clamped", spring_total=cm.tangential_spring == "total",
        cap_total=cm.coulomb_cap == "total", radius_arm=cm.velocity_arm == "radius",
        twist=cm.twist_rotation, dt=scene.dt, skin=skin,
        rotation=Effect.ROTATION in effects, dtype=dtype)


def _callable_name(f) -> str | None:
    """``module.qualname`` of a function or of a callable object's class (never an address)."""
    if f is None:
        return None
    named = f if hasattr(f, "__qualname__") else type(f)
    return f"{getattr(named, '__module__', '?')}.{named.__qualname__}"


def timeseries_columns(scene: Scene) -> list[str]:
    """The Result columns ``scene.recording`` asks for, in order (so an empty run still has them)."""
    rec = scene.recording
    cols = ["time"] + (["kinetic_energy"] if rec.kinetic_energy else []) + (["coordination"] if rec.coordination else [])
    for b in rec.bodies:
        cols += body_columns(b, rec.body_states)
    return cols


class _Deadline:
    """The stop condition of a timed run: the timeout reason once ``limit`` seconds have passed since the
    clock's first look, else the user's own ``stop_if`` (checked at every sample).  The clock is looked at
    at every sample and, through :meth:`clock` (``simulate``'s ``deadline``), at least every
    ``reference_engine.simulation.DEADLINE_EVERY`` steps whatever the sampling; its first look comes after
    the first chunk of steps, which leaves out the kernels' compilation on a cold cache (minutes, once),
    which is not the run's.  A resumed run has already used ``spent`` of those seconds (its checkpoint's
    ``sampling_time``), so a run killed and resumed times out where the uninterrupted run would have."""

    REASON = "timeout"

    def __init__(self, limit: float, inner=None, spent: float = 0.0):
        self.limit, self.inner, self.deadline, self.spent = limit, inner, None, spent

    def clock(self) -> str:
        """The timeout reason once the limit has passed, else ''."""
        now = time.monotonic()
        if self.deadline is None:
            self.deadline = now + self.limit - self.spent
        return self.REASON if now > self.deadline else ""

    def __call__(self, system, samples) -> str:
        if self.clock():
            return self.REASON
        return (self.inner(system, samples) or "") if self.inner is not None else ""


class ReferenceEngine(Engine):
    """dragbench's own Hertz–Mindlin engine (NumPy/Numba), in-process.

    Default timeout: 600 s plus the scene's particle-steps at 3e5 particle-steps/s, 20× below the 6.5e6 per
    CPU second measured on the 5 000-grain benchmark bed (benchmarks/README.md).  The timeout counts from
    the end of the first chunk of steps (after any kernel compilation) and is checked at every sample and
    at least every ``reference_engine.simulation.DEADLINE_EVERY`` steps whatever the sampling; a run past it
    raises EngineTimeout.

    Checkpoints: with ``checkpoint_dir``, the run's whole state is written there every ``checkpoint_every``
    wall seconds (adapters/checkpoints.py; the last two kept), and a run that finds a sound checkpoint of its
    own (same scene, engine identity, precision and threads) there resumes from it — with the bits of the
    uninterrupted run, so neither option is part of the engine's identity.  The caller removes the directory
    once the result is kept (the drag sweep does, see validation/drag/sweep.py).
    """

    name = "reference"
    #: it realizes every ContactModel option, so it runs every family, cap and twist the checks compare
    conventions = EngineConventions(tangential_springs=("incremental", "total"), coulomb_caps=("elastic", "total"),
                                    twist=(False, True), velocity_arm="deformed", precisions=tuple(PRECISIONS))
    TIMEOUT_FLOOR = 600.0
    MIN_SPEED = 3e5

    def __init__(self, precision: str = "float64", threads: int = 1, closest: bool = False,
                 timeout: float | None = None, skin: float | None = None, progress: bool | None = None,
                 stop_if=None, checkpoint_dir: str | Path | None = None, checkpoint_every: float = 300.0):
        """``closest`` is accepted for a uniform factory and ignored: this engine realizes every option.
        ``stop_if(system, samples) -> str`` (samples: the rows recorded so far) ends a run early with that reason (recorded as ``metadata['stopped']``).
        ``checkpoint_dir``: where to keep the run's checkpoints (None: none); ``checkpoint_every``: seconds of
        wall time between two (0: none written, an existing one is still resumed)."""
        if precision not in PRECISIONS:
            raise ValueError(f"precision = {precision!r}: allowed: {', '.join(PRECISIONS)}")
        if skin is not None and not (np.isfinite(skin) and skin >= 0):
            raise ValueError(f"skin = {skin!r}: must be a finite length >= 0 [m]")
        if int(threads) != threads or threads < 1:
            raise ValueError(f"threads = {threads!r}: must be an integer >= 1")
        self.precision, self.skin, self.progress, self.stop_if = precision, skin, progress, stop_if
        self.threads = int(threads)
        if timeout is not None and not (isinstance(timeout, (int, float)) and math.isfinite(timeout) and timeout > 0):
            raise ValueError(f"timeout = {timeout!r}: must be a finite number of seconds > 0, or None")
        self.closest, self.timeout = bool(closest), timeout
        if isinstance(checkpoint_every, bool) or not (isinstance(checkpoint_every, (int, float))
                                                      and math.isfinite(checkpoint_every) and checkpoint_every >= 0):
            raise ValueError(f"checkpoint_every = {checkpoint_every!r}: must be a finite number of seconds >= 0 "
                             "(0: no checkpoints)")
        self.checkpoint_dir = None if checkpoint_dir is None else Path(checkpoint_dir)
        self.checkpoint_every = float(checkpoint_every)

    def identity_options(self) -> dict:
        stop = self.stop_if.inner if isinstance(self.stop_if, _Deadline) else self.stop_if
        return {"precision": self.precision, "threads": self.threads, "skin": self.skin,
                "stop_if": _callable_name(stop)}

    def run(self, scene: Scene, workdir: str | Path) -> Result:
        """Engine.run with the timeout as a stop condition: EngineTimeout when the run passed it, and
        EngineDiverged when the kernel's divergence check stopped it."""
        import copy

        from .errors import EngineTimeout

        from reference_engine import simulation

        from .errors import EngineDiverged, EngineError

        limit = self.run_timeout(scene)
        timed = copy.copy(self)
        timed.stop_if = _Deadline(limit, self.stop_if)
        blow_up = getattr(simulation, "BlowUp", None)        # the kernel's own divergence check, where it has one
        try:
            result = Engine.run(timed, scene, workdir)
        except EngineError as exc:
            if type(exc) is EngineError and blow_up is not None and isinstance(exc.__cause__, blow_up):
                raise EngineDiverged(exc.message, exc.workdir, exc.log_tail) from exc.__cause__
            raise
        if result.metadata.get("stopped") == _Deadline.REASON:
            raise EngineTimeout(f"reference engine timed out after {limit:g} s at step {result.metadata['steps']} "
                                f"of {scene.n_steps}", workdir, timeout=limit)
        return result

    def source_paths(self) -> tuple[Path, ...]:
        import reference_engine

        return (Path(__file__), Path(reference_engine.__file__).parent)

    def info(self) -> EngineInfo:
        import numba
        from importlib.metadata import PackageNotFoundError, version
        try:
            own = version("dragbench")
        except PackageNotFoundError:
            own = "source"
        return EngineInfo("reference", True, f"dragbench {own} (numba {numba.__version__}, python "
                          f"{platform.python_version()})", precisions=tuple(PRECISIONS))

    def write_input(self, scene: Scene, workdir: Path) -> list[Path]:
        return [workdir / "scene" / "scene.json", workdir / "scene" / "particles.npz"]

    def checkpoints(self, scene: Scene) -> "CheckpointDirectory | None":
        """The checkpoint directory of a run of ``scene`` (None without ``checkpoint_dir``), for the owner
        identity that makes a checkpoint resumable: the scene, this engine's identity (kernel sources,
        version, result-relevant options), precision and threads."""
        from .checkpoints import CheckpointDirectory

        if self.checkpoint_dir is None:
            return None
        identity = {"scene_hash": scene.content_hash, "engine": self.identity().to_dict(),
                    "precision": self.precision, "threads": self.threads}
        start = getattr(self, "_start", None)
        if start is not None:     # run_from: the scene's hash does not cover the springs it starts from
            identity["start"] = state_digest(start)
        return CheckpointDirectory(self.checkpoint_dir, identity)

    def run_from(self, scene: Scene, workdir: str | Path, start=None, keep_steps=()) -> tuple[Result, dict]:
        """(Result, {step: RunState}): :meth:`run` of ``scene``, begun from ``start`` and handing out states.

        ``start`` (a ``reference_engine.checkpoint.RunState``, e.g. one this method kept from another run):
        the run begins at step 0 from its positions, velocities, spins, image counters, pair list with its
        tangential history, plane history and neighbour-list origin (:func:`started_state`), so contacts
        carry their springs.  ``scene`` must hold the same particles (radii, roles, materials) — moved to
        that state by :func:`scene_at` — and may change the contact model, precision or duration.  With the
        same system as the run that saved it (same contact model, precision, Δt and skin), the run continues
        bit for bit as that run did.  ``keep_steps``: the steps (1 … n_steps − 1) whose whole state is kept,
        through the checkpoint hook at every multiple of their greatest common divisor (a state at the run's
        last step is never handed out: run one sample longer).

        Without ``checkpoint_dir`` the states are kept in memory only and no disk checkpoint is written.
        With it, the run also writes its periodic checkpoints there (``checkpoint_every``) and each kept state
        as a sealed file ``kept/step-<step>.npz`` (:func:`reference_engine.checkpoint.encode`, atomic) as it
        passes it, and the owner identity of both includes a digest of ``start`` (:func:`state_digest`).  A
        rerun of the same call after a kill reads the kept states back from disk, bit for bit, and resumes
        from the newest sound state (periodic checkpoint or kept state) before the first kept step that has
        no sound file; a kept file that fails its check (:func:`~reference_engine.checkpoint.decode`) is
        renamed ``<name>.refused`` and its state recomputed from before it, never used.
        """
        import copy

        from reference_engine.checkpoint import Checkpointing

        wanted = sorted({int(s) for s in keep_steps})
        if wanted and not 1 <= wanted[0] <= wanted[-1] < scene.n_steps:
            raise ValueError(f"keep_steps = {wanted[0]} … {wanted[-1]}: must lie in 1 … {scene.n_steps - 1} "
                             f"(the scene's n_steps - 1)")
        kept: dict = {}
        engine = copy.copy(self)
        engine._start = start
        store = engine.checkpoints(scene)
        if wanted and store is None:
            chosen = set(wanted)
            engine._keep = Checkpointing(lambda state: kept.update({state.step: state}) if state.step in chosen
                                         else None, every_steps=math.gcd(*wanted))
        elif wanted:
            resume = _kept_on_disk(store, wanted, kept)
            engine._resume = resume
            engine._keep = Checkpointing(_keeping_writer(store, wanted, kept, resume, scene.n_steps,
                                                         self.checkpoint_every),
                                         every_steps=math.gcd(*wanted), every_seconds=self.checkpoint_every)
        result = engine.run(scene, workdir)
        return result, {s: kept[s] for s in wanted if s in kept}

    def execute(self, scene: Scene, workdir: Path) -> float:
        # imported here, not at the top, so that this file's import block stays as it is
        from reference_engine.checkpoint import CheckpointMismatch, Checkpointing

        rec = scene.recording
        snapshot_every = int(round(rec.snapshot_interval / scene.dt)) if rec.snapshot_interval else 0
        store = self.checkpoints(scene)
        resume = getattr(self, "_resume", _LATEST)      # run_from with kept states on disk chose it
        if resume is _LATEST:
            resume = store.latest() if store is not None else None
        label = store.path.name if store is not None else scene.name
        if resume is not None:
            store.log_resume(label, resume, scene.n_steps)
            if isinstance(self.stop_if, _Deadline):
                self.stop_if.spent = resume.sampling_time
        checkpoint = None
        if store is not None and self.checkpoint_every > 0:
            checkpoint = Checkpointing(store.writer(label, scene.n_steps, resume), every_seconds=self.checkpoint_every)
        start = getattr(self, "_start", None)           # run_from: a state (with contact history) to begin from
        if getattr(self, "_keep", None) is not None:     # run_from: its writer keeps states (and checkpoints)
            checkpoint = self._keep
        # a stop request (a pool worker's SIGTERM, adapters/checkpoints.py) writes a checkpoint at the next
        # step boundary and raises RunInterrupted, so a stopped sweep resumes the run from there
        from .checkpoints import StoppableCheckpointing, stoppable_run
        checkpoint = StoppableCheckpointing.around(checkpoint, label, store)

        def run(resume):
            system = system_from_scene(scene, PRECISIONS[self.precision], self.skin)
            if resume is None and start is not None:
                resume = started_state(system, start, simulate_options(scene, system, self.threads))
            with stoppable_run():
                return system, simulate(system, scene.n_steps, sample_every=scene.sample_every,
                                        bodies=rec.bodies, body_states=rec.body_states, record_ke=rec.kinetic_energy,
                                        record_coordination=rec.coordination, snapshot_every=snapshot_every,
                                        progress=self.progress, stop_if=self.stop_if, threads=self.threads,
                                        checkpoint=checkpoint, resume=resume,
                                        deadline=self.stop_if.clock if isinstance(self.stop_if, _Deadline) else None)
        try:
            try:
                system, (rows, snaps, stats) = run(resume)
            except CheckpointMismatch as exc:        # raised before any step: nothing is lost by starting over
                if start is not None and resume is None:    # the given start state itself: never dropped silently
                    raise
                log.warning("checkpoint of %s refused: %s; starting from scratch", label, exc)
                if isinstance(self.stop_if, _Deadline):
                    self.stop_if.spent = 0.0
                system, (rows, snaps, stats) = run(None)
        except LeftDomain as exc:
            raise GrainsLeftDomain(f"{scene.name or 'scene'}: {exc}", workdir) from exc
        except BlowUp as exc:
            raise EngineDiverged(f"{scene.name or 'scene'}: {exc}", workdir) from exc
        # the final state travels with the result, so a run can be continued (e.g. a settled bed)
        snaps = dict(snaps)
        snaps["final_positions"] = system.unwrapped_positions()
        snaps["final_velocities"] = system.vel.astype(np.float64)
        snaps["final_angular_velocities"] = (system.omega.astype(np.float64) if system.omega is not None
                                             else np.array(scene.particles.angular_velocities))
        self._last = (rows, snaps, stats)
        return stats["wall_time"]

    def read_results(self, scene: Scene, workdir: Path, wall_time: float, input_files: list[Path]) -> Result:
        rows, snaps, stats = self._last
        del self._last
        metadata = self.run_metadata(
            scene, wall_time=wall_time, steps=stats["steps"], contact_model=scene.contact_model, deviations=[],
            input_files=input_files, threads=self.threads, neighbour_rebuilds=stats["rebuilds"], resumed_from=stats["resumed_from"],
            stopped=stats["stopped"], pairs=stats.get("pairs"))
        return Result.from_rows(rows, timeseries_columns(scene), metadata, snaps)


#: execute's default: resume from the checkpoint directory's newest sound checkpoint
_LATEST = object()
#: run_from's kept states, in this subdirectory of the checkpoint directory
KEPT = "kept"


def state_digest(state) -> str:
    """SHA-256 of a RunState's arrays (name, dtype, shape, bytes; absent ones named absent) and its step: what
    a run started from it depends on, whatever the wall times it recorded."""
    import hashlib

    from reference_engine.checkpoint import ARRAYS

    h = hashlib.sha256(f"step {int(state.step)}\0".encode())
    for name in ARRAYS:
        a = getattr(state, name)
        if a is None:
            h.update(f"{name}\0absent\0".encode())
            continue
        a = np.ascontiguousarray(a)
        h.update(f"{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _kept_file(store, step: int) -> Path:
    """The sealed file of run_from's kept state at ``step`` (beside the periodic checkpoints)."""
    return store.path / KEPT / f"step-{step:012d}.npz"


def _kept_on_disk(store, wanted: list[int], kept: dict):
    """Fill ``kept`` with the sound kept states of ``wanted`` on disk, in order up to the first one without a
    sound file, and return the RunState to resume from (None: from the start): the newest of those and of the
    periodic checkpoints that lies before that first missing step.  A kept file that fails its check is
    logged and renamed ``<name>.refused``; periodic checkpoints at or past the first missing step are
    removed, so the run goes back before it and recomputes it."""
    import os

    from reference_engine.checkpoint import DamagedCheckpoint, decode

    folder = store.path / KEPT
    if folder.is_dir():                     # what a writer killed mid-write left (atomic_write_bytes)
        for tmp in folder.glob(".*.tmp"):
            tmp.unlink(missing_ok=True)
    missing = None
    for step in wanted:
        path = _kept_file(store, step)
        if not path.exists():
            missing = step
            break
        try:
            state = decode(path.read_bytes(), store.identity, str(path))
            why = "" if state.step == step else f"holds step {state.step}, not {step}"
        except OSError as exc:
            why = f"unreadable ({exc.strerror or exc})"
        except DamagedCheckpoint as exc:
            why = exc.why
        if why:
            log.warning("kept state %s refused: %s; recomputing it", path, why)
            try:
                os.replace(path, path.with_name(path.name + ".refused"))
            except OSError:
                pass
            missing = step
            break
        kept[step] = state
    if missing is not None:
        for path in store.files():
            if int(path.name[5:-4]) >= missing:
                log.info("checkpoint %s is past the kept state at step %d that must be recomputed: removed",
                         path, missing)
                path.unlink(missing_ok=True)
    periodic = store.latest()
    newest = kept[max(kept)] if kept else None
    if periodic is None or (newest is not None and newest.step >= periodic.step):
        return newest
    return periodic


def _keeping_writer(store, wanted: list[int], kept: dict, resume, n_steps: int, every: float):
    """``write(state)`` for run_from's Checkpointing with a checkpoint directory: a state at a kept step goes
    into ``kept`` and, sealed and atomic, into its file (a write the disk refuses is logged and skipped: a
    rerun recomputes it); a periodic checkpoint (:meth:`CheckpointDirectory.writer`) is written once
    ``every`` wall seconds have passed since the last (0: never), and on a stop request."""
    from reference_engine.checkpoint import encode

    from .checkpoints import stop_requested
    from .files import atomic_write_bytes

    chosen = set(wanted)
    periodic = store.writer(store.path.name, n_steps, resume)
    last = [resume.wall_time if resume is not None else 0.0]

    def write(state) -> None:
        if state.step in chosen:
            kept[state.step] = state
            target = _kept_file(store, state.step)
            try:
                atomic_write_bytes(target, encode(state, store.identity))
            except OSError as exc:
                log.warning("kept state at step %d not written to %s: %s; kept in memory (a rerun recomputes it)",
                            state.step, exc.filename or target, exc.strerror or exc)
        # the hook also runs at every kept-step multiple, so the time since the last checkpoint is its own
        if stop_requested() or (every > 0 and state.wall_time - last[0] >= every):
            periodic(state)
            last[0] = state.wall_time
    return write


def continued_scene(scene: Scene, result: Result, **changes) -> Scene:
    """``scene`` with its particles moved to the final state of a reference-engine ``result``.

    Kinematic bodies keep their imposed velocities; ``changes`` replace other Scene fields.  The scene's
    ``max_initial_overlap`` is raised to the state's largest overlap where that is larger (below a radius).
    """
    return _moved(scene, result.snapshots["final_positions"], result.snapshots["final_velocities"],
                  result.snapshots["final_angular_velocities"], changes)


def _moved(scene: Scene, positions, velocities, angular_velocities, changes: dict) -> Scene:
    """``scene`` with its particles at ``positions`` with these velocities and spins (None: the scene's),
    kinematic bodies keeping their imposed ones, the overlap tolerance raised as :func:`continued_scene` says."""
    from .scene import Particles, Role, largest_overlap

    p = scene.particles
    vel = np.array(velocities, np.float64)
    omega = np.array(p.angular_velocities if angular_velocities is None else angular_velocities, np.float64)
    kin = p.role == Role.KINEMATIC
    vel[kin] = p.velocities[kin]
    omega[kin] = p.angular_velocities[kin]
    particles = Particles(np.array(positions, np.float64), p.radii, p.material, p.role, vel, omega)
    # a state a run reached carries the overlaps of its contacts under load, which the insertion tolerance
    # (max_initial_overlap, meant for placed grains) need not cover; an overlap of a radius or more is a
    # blown-up state and is still refused
    worst = largest_overlap(particles, scene.domain, scene.planes)
    if scene.max_initial_overlap < worst < 1.0:
        changes = {"max_initial_overlap": worst, **changes}
    return scene.with_changes(particles=particles, **changes)


def scene_at(scene: Scene, state, **changes) -> Scene:
    """``scene`` with its particles moved to a reference-engine ``RunState`` (positions unwrapped with the
    state's image counters, velocities, spins); kinematic bodies keep their imposed velocities, and the rest
    is as :func:`continued_scene`."""
    lengths = np.asarray(scene.domain.upper, float) - np.asarray(scene.domain.lower, float)
    pos = np.asarray(state.pos, np.float64) + np.asarray(state.images, np.float64) * lengths
    omega = None if state.omega is None else np.asarray(state.omega, np.float64)
    return _moved(scene, pos, np.asarray(state.vel, np.float64), omega, changes)


def simulate_options(scene: Scene, system, threads: int) -> dict:
    """The run options ``simulate`` records for a run of ``scene`` by :meth:`ReferenceEngine.execute` (the
    ``options`` of its states, ``reference_engine.checkpoint.mismatch``): the scene's step count, cadences
    and recorded quantities, the kernel's default checks (read from ``simulate``'s signature), the thread
    count ``simulate`` runs (at most Numba's), the precision and Δt."""
    import inspect

    defaults = {k: p.default for k, p in inspect.signature(simulate).parameters.items()}
    rec = scene.recording
    if threads > 1:
        import numba
        threads = min(int(threads), numba.config.NUMBA_NUM_THREADS)
    return {"n_steps": int(scene.n_steps), "sample_every": max(1, int(scene.sample_every)),
            "snapshot_every": int(round(rec.snapshot_interval / scene.dt)) if rec.snapshot_interval else 0,
            "check_every": int(defaults["check_every"]), "bodies": [int(b) for b in rec.bodies],
            "body_states": bool(rec.body_states), "record_ke": bool(rec.kinetic_energy),
            "record_coordination": bool(rec.coordination), "energy_growth": float(defaults["energy_growth"]),
            "max_overlap": float(defaults["max_overlap"]), "threads": int(threads), "dtype": system.dtype.str,
            "dt": float(system.dt)}


def started_state(system, start, options: dict):
    """The RunState at step 0 of a new run of ``system`` (with ``options``) that begins from ``start``'s
    dynamic state: positions, velocities, spins, images, the pair list in its order and slab blocks with
    its tangential history, the plane history, the list's origin ``built_at`` and the force accumulators;
    no rows, snapshots or time spent; the blow-up limit of the run that saved it.

    The first half kick uses the forces the saving run computed at that state from those springs (the
    velocity-Verlet step's F(x_n), ``reference_engine.integrate.run_steps``).  With the same system
    (``reference_engine.checkpoint.system_fingerprint``: contact law, precision, Δt, skin) the run therefore
    continues bit for bit as the saved one.  Under another law they are still that state's forces wherever
    the law maps a spring to a force the same way (a twist of the springs, a precision): evaluating them
    again is no better, since the kernel's force pass always advances the springs by one k_t v_t Δt first.
    A thread count other than the one the saved pair list's slab blocks are ordered for is refused
    (CheckpointMismatch)."""
    import dataclasses

    from reference_engine.checkpoint import CheckpointMismatch, system_fingerprint

    saved_threads = len(start.blocks) - 2            # slab blocks 0 … T−1, then the pairs across slabs
    if saved_threads != max(1, int(options["threads"])):
        raise CheckpointMismatch(f"the start state's pair list is ordered for {saved_threads} threads, this run "
                                 f"has {options['threads']}")
    return dataclasses.replace(start, step=0, rebuilds=0, wall_time=0.0, sampling_time=0.0, rows=[],
                               snapshots={"times": [], "positions": [], "velocities": []}, options=dict(options),
                               system=system_fingerprint(system))
