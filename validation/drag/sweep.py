"""A sweep over engines × R × v × θ as independent, cached, resumable jobs.

Layout under ``out``::

    cache/beds/<bed key>/            settled beds (see bed.py), shared by every engine
    jobs/<job key>/                  one finished job: job.json, measurement.json, result/ (Result.save) and,
                                     with ``snapshot_interval`` > 0, particles/ (:func:`export_particles`)
    failed/<job key>.json            the last failure of a job: error text and the kept work directory
    interrupted/<job key>.json       a job stopped mid-run (Ctrl-C, SIGTERM): the checkpoint a rerun resumes
                                     from (reference engine); removed when the job finishes
    work/<job key>-<host>-<pid>-<n>/ one attempt's engine work directory (inputs, logs), removed after success
    checkpoints/<job key>/           the running job's last two checkpoints (engines that write them: the
                                     reference engine), kept across killed attempts, removed after success
    checkpoints/bed-<bed key>/       the same for a bed's settle (bed.py), removed once the bed is stored
    locks/<job key>.lock             held while a process runs the job (concurrent sweeps never run it twice)

``job.json`` (with the digests of the result files), ``measurement.json`` and failure records carry the
job's key and a checksum: a damaged, edited or misplaced entry is reported, moved aside and recomputed.
Work directories and temporary directories of killed attempts are removed by the next sweep.

A job's key is :func:`adapters.identity.cache_key` of the engine's identity (name, binary version,
result-relevant options and a fingerprint of its adapter's sources), the drag scene's content hash and the
set-up (which fixes the averaging window): editing an adapter or the kernel invalidates its jobs.  A
finished job's directory is written into a temporary sibling and moved into place with ``os.replace``, so
an interrupted sweep leaves either a complete job or none; rerunning the sweep loads finished jobs and runs only missing or failed ones.  A failing job is
recorded and the sweep goes on.  A reference-engine job killed mid-run (the machine rebooted, the process was
killed) resumes from its last checkpoint, written every ``checkpoint_every`` seconds of wall time (default
300), with the bits of the uninterrupted run (adapters/reference.py, reference_engine/checkpoint.py); the
checkpoints live outside the per-attempt work directory, which the next sweep removes as stale.

Executors: ``workers=0`` runs jobs in this process (tests, debugging); ``workers ≥ 1`` a
``concurrent.futures.ProcessPoolExecutor``; ``scheduler="tcp://host:port"`` (or a Dask cluster object, e.g.
a SLURM or PBS cluster of :mod:`validation.drag.cluster`) submits the same jobs to a Dask ``distributed.Client``.  A tqdm bar shows progress; ``on_result(row)`` is called in the calling
process with each job's row as the job finishes (cached jobs first).
"""
from __future__ import annotations

import dataclasses
import itertools
import json
import logging
import os
import shutil
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from adapters import factory
from adapters.identity import EngineIdentity, cache_key
from adapters.scene import ContactModel
from adapters.files import (DamagedArtefact, atomic_directory, atomic_write_json, exclusive_lock, file_digest,
                            is_disk_fault, owner_tag, quarantine, read_sealed_json, remove_stale, seal)

from .adaptive import RunTarget, TargetInterval, stopped_on_target
from .bed import drag_scene, prepare_bed
from .measure import measure_run
from .presets import DragSetup

log = logging.getLogger(__name__)

__all__ = ["Job", "plan", "run_job", "run_sweep", "load_rows", "job_key",
           "SweepOutcome", "export_particles"]


@dataclass(frozen=True)
class Job:
    """One drag run: a set-up on one engine.  ``key`` is filled in by :func:`plan`."""
    engine: str
    setup: DragSetup
    options: dict = field(default_factory=dict)
    identity: EngineIdentity | None = None
    key: str = ""
    bed_key: str = ""
    bed_dir: str = ""         #: the settled bed's directory (in the bed cache, or a named bed)
    contact_model: dict | None = None   #: like-for-like jobs: the drag run's ContactModel fields (bed unchanged)
    label: str = ""                     #: the row's engine label when it differs from ``engine``
    scene_hash: str = ""                #: content hash of the drag run's Scene (bed, intruder, run times)

    def to_dict(self) -> dict:
        d = {"engine": self.engine, "setup": _setup_dict(self.setup), "options": self.options,
             "identity": self.identity.to_dict() if self.identity else None, "key": self.key,
             "bed_key": self.bed_key, "bed_dir": self.bed_dir}
        if self.contact_model is not None:
            d.update(contact_model=self.contact_model, label=self.label)
        return d


def _setup_dict(setup: DragSetup) -> dict:
    d = dataclasses.asdict(setup)
    return d


def setup_from_dict(d: dict) -> DragSetup:
    from adapters.scene import ContactModel

    d = dict(d)
    d["contact_model"] = ContactModel(**d["contact_model"])
    return DragSetup(**d)


def job_key(scene_hash: str, identity: EngineIdentity, setup: DragSetup, contact_model: dict | None = None) -> str:
    """:func:`cache_key` of the engine identity, the drag scene's content hash and the set-up (and, for a
    like-for-like job, the drag run's contact model)."""
    extra = {} if contact_model is None else {"contact_model": contact_model}
    return cache_key("drag-job", identity, scene=scene_hash, setup=_setup_dict(setup), **extra)


def grid(base: DragSetup, radii, speeds, frictions) -> list[DragSetup]:
    """Set-ups for every (R, v, θ) combination (validated)."""
    return [base.with_(intruder_radius=float(r), speed=float(v), friction_angle=float(t)).validate()
            for t, r, v in itertools.product(frictions, radii, speeds)]


def _bed_job(setup_dict: dict, cache_dir: str, checkpoints: str | None = None,
             checkpoint_every: float | None = None) -> str:
    bed = prepare_bed(setup_from_dict(setup_dict), cache_dir, checkpoints, checkpoint_every)
    return bed.key


def _worker_init() -> None:
    """In each pool worker: on SIGTERM (the sweep stopping, or this worker's parent dying — PR_SET_PDEATHSIG)
    stop at once.  A reference-engine run stepping in this worker is asked to stop
    (:func:`adapters.checkpoints.request_stop`): at its next step boundary (milliseconds to a second) it writes
    its checkpoint and raises RunInterrupted, :func:`run_job` records the job as interrupted and
    :func:`_in_worker` exits (a further SIGTERM meanwhile is ignored); otherwise (an external engine running)
    the engine process groups this worker started are stopped and it exits now.  SIGINT is ignored: a Ctrl-C
    reaches the whole process group, and the parent, which takes it, stops its workers this way.  The parent
    kills a worker that is still alive :data:`STOP_GRACE` seconds after its SIGTERM."""
    import signal

    from adapters.base import die_with_parent, stop_live_engines
    from adapters.checkpoints import request_stop, stop_pending

    def stop(signum, frame):
        # a repeated SIGTERM (the pool's own clean-up terminates every worker once another one has exited)
        # must not cut short the checkpoint of a run that is already stopping
        if request_stop() or stop_pending():
            return
        stop_live_engines()
        os._exit(128 + signum)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl-C is the parent's to handle; it then stops us
    die_with_parent()
    _STOP_HANDLER["installed"] = True


#: whether :func:`_worker_init` set this process's SIGTERM handler (a pool worker, a batch job's Dask worker)
_STOP_HANDLER = {"installed": False}


#: seconds a stopping sweep gives its pool workers, after their SIGTERM, to checkpoint and exit before SIGKILL
STOP_GRACE = 5.0


def _in_worker(fn, *args):
    """``fn(*args)`` in a pool worker; the worker exits (status 128 + SIGTERM) once ``fn`` ends on a stop
    request (:func:`_worker_init`) instead of taking the next queued call of a sweep that is stopping.  In a
    process without that handler (an in-process Dask worker, a ``--scheduler`` worker) a plain call."""
    import signal

    from adapters.base import stop_live_engines
    from adapters.checkpoints import RunInterrupted, stop_requested

    if not _STOP_HANDLER["installed"]:
        return fn(*args)
    try:
        return fn(*args)
    except RunInterrupted:
        stop_live_engines()
        os._exit(128 + signal.SIGTERM)
    finally:
        if stop_requested():               # asked while the run was on its last steps: it finished, stop now
            stop_live_engines()
            os._exit(128 + signal.SIGTERM)


class _Executor:
    """Runs calls in this process (workers=0, lazily, one at a time as results are asked for), a process
    pool, or a Dask scheduler; ``stop()`` cancels what has not started and terminates what runs."""

    def __init__(self, workers: int, scheduler: str | None):
        if workers is None or int(workers) != workers or workers < 0:
            raise ValueError(f"workers = {workers!r}: must be an integer >= 0 (0: run in this process)")
        self.client = self.pool = None
        if scheduler:
            self.client = dask_client(scheduler)
        elif workers > 0:
            from concurrent.futures import ProcessPoolExecutor

            self.pool = ProcessPoolExecutor(max_workers=int(workers), initializer=_worker_init)

    def submit(self, fn, *args):
        if self.client is not None:
            # a batch job's worker stopped by SIGTERM exits like a pool worker (validation/drag/cluster.py,
            # dask_setup), so the scheduler hands its interrupted job to the next worker, which resumes it
            return self.client.submit(_in_worker, fn, *args, pure=False)
        if self.pool is not None:
            return self.pool.submit(_in_worker, fn, *args)
        return _Lazy(fn, args)

    def as_completed(self, futures):
        if self.client is not None:
            from distributed import as_completed
            return as_completed(futures)
        if self.pool is not None:
            from concurrent.futures import as_completed
            return as_completed(futures)
        return list(futures)

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        if self.pool is not None:
            self.pool.shutdown(wait=True)

    def stop(self, futures=()) -> None:
        """Cancel queued calls and stop running ones now: terminate the pool's workers (their SIGTERM handler
        stops their engines, or checkpoints their reference-engine run: :func:`_worker_init`), SIGKILL those
        still alive :data:`STOP_GRACE` seconds later, stop this process's own engines, close the scheduler
        connection."""
        from adapters.base import stop_live_engines

        if self.client is not None:
            self.client.cancel(list(futures), force=True)
            self.client.close()
        if self.pool is not None:
            processes = list(getattr(self.pool, "_processes", {}).values())
            self.pool.shutdown(wait=False, cancel_futures=True)
            for proc in processes:
                proc.terminate()
            deadline = time.monotonic() + STOP_GRACE
            for proc in processes:
                proc.join(timeout=max(0.0, deadline - time.monotonic()))
            for proc in processes:
                if proc.is_alive():
                    log.warning("worker %s did not stop within %g s of SIGTERM: killed", proc.pid, STOP_GRACE)
                    proc.kill()
                    proc.join(timeout=5)
        stop_live_engines()


def dask_client(scheduler):
    """A ``distributed.Client`` for ``scheduler``: a scheduler address (``tcp://host:port``, ``--scheduler``) or
    a started Dask cluster object (a batch-job or local cluster of :mod:`validation.drag.cluster`,
    ``--cluster``); closing the client leaves the cluster running for the sweep's next pass."""
    from distributed import Client

    if not isinstance(scheduler, str) and not hasattr(scheduler, "scheduler_address"):
        raise ValueError(f"scheduler = {scheduler!r}: must be an address tcp://host:port or a Dask cluster")
    return Client(scheduler)


class _Lazy:
    """Runs ``fn(*args)`` in this process when its result is asked for, so results arrive one by one."""

    def __init__(self, fn, args):
        self._call, self._done, self._value = (fn, args), False, None

    def result(self):
        if not self._done:
            fn, args = self._call
            self._value, self._done = fn(*args), True
        return self._value


class _SigtermAsInterrupt:
    """Inside ``with``: SIGTERM raises KeyboardInterrupt in the main thread, so a terminated sweep stops
    exactly like a Ctrl-C (outside the main thread, signals cannot be handled: a no-op)."""

    def __enter__(self):
        import signal
        import threading

        self._old = None
        if threading.current_thread() is threading.main_thread():
            def interrupt(signum, frame):
                raise KeyboardInterrupt(f"signal {signum}")
            self._old = signal.signal(signal.SIGTERM, interrupt)
        return self

    def __exit__(self, *exc):
        import signal

        if self._old is not None:
            signal.signal(signal.SIGTERM, self._old)
        return False


def _run_all(executor: _Executor, fn, argsets, desc: str, on_each=None) -> list:
    """Submit ``fn(*args)`` for each args, collect the results as they finish; on any interruption
    (Ctrl-C, SIGTERM, an error) stop the executor at once, then re-raise."""
    results = []
    futures = []
    try:
        with _SigtermAsInterrupt():
            futures = [executor.submit(fn, *args) for args in argsets]
            for fut in _progress(executor.as_completed(futures), len(futures), desc):
                value = fut.result()
                results.append(value)
                if on_each is not None:
                    on_each(value)
    except BaseException as exc:
        why = "interrupted" if isinstance(exc, KeyboardInterrupt) else f"stopped by {type(exc).__name__}: {exc}"
        log.warning("%s: %s; cancelling queued jobs and stopping running engines", desc, why)
        executor.stop(futures)
        raise
    executor.close()
    return results


def plan(setups: list[DragSetup], engines: list[str], out: Path, cache_dir: Path, *, mpi: int | None = None,
         workers: int = 0, scheduler: str | None = None, bed: str | os.PathLike | None = None,
         timeout: float | None = None, checkpoint_every: float | None = None,
         stored_bed: Callable[[DragSetup], Path] | None = None) -> list[Job]:
    """Settle the distinct beds (through the executor) and return the keyed jobs.

    ``bed``: a settled bed's directory to use for every set-up instead of the bed cache (e.g. a bed
    settled by an older kernel, kept as a named input); its bed-defining fields must match each set-up's.
    ``stored_bed``: set-up → the directory of the stored bed it runs on instead of settling (``dragbench drag
    --bed-from-store``: :func:`validation.drag.store.stored_bed_dir` of a results store, which raises
    ValueError naming a set-up the store holds no such bed for, before anything runs).  It is handed in, not
    looked up here: the store builds on the sweep's jobs, so the sweep does not import it.
    """
    from .bed import bed_cache_key, bed_is_current, load_bed

    if bed is not None and stored_bed is not None:
        raise ValueError(f"bed = {str(bed)!r} and a stored bed (bed_from_store): give one of them")
    if stored_bed is not None:
        dirs = {id(s): Path(stored_bed(s)) for s in setups}
        loaded = {d.name: load_bed(d, d.name) for d in set(dirs.values())}
        bed_dirs = {i: (d.name, str(d)) for i, d in dirs.items()}
    elif bed is not None:
        named = load_bed(Path(bed))
        for s in setups:
            _check_named_bed(named, s, bed)
        if not bed_is_current(named):
            who = named.settled_by.describe() if named.settled_by else "an unrecorded engine"
            log.warning("bed %s was settled by %s, not by today's kernel", bed, who)
        bed_dirs = {id(s): (named.key, str(Path(bed))) for s in setups}
        loaded = {named.key: named}
    else:
        distinct = {}
        for s in setups:
            distinct.setdefault(bed_cache_key(s), s)
        loaded = {}
        for k in distinct:
            try:
                loaded[k] = load_bed(cache_dir / "beds" / k, k)
            except DamagedArtefact:
                pass        # absent, or damaged: the bed job moves a damaged one aside and settles it again
        missing = {k: s for k, s in distinct.items() if k not in loaded}
        if missing:
            # a bed's settle is checkpointed beside the drag jobs (out/checkpoints/bed-<key>), at their cadence
            _run_all(_Executor(workers, scheduler), _bed_job,
                     [(_setup_dict(s), str(cache_dir), str(out / CHECKPOINTS_DIR), checkpoint_every)
                      for s in missing.values()], "beds")
            loaded.update({k: load_bed(cache_dir / "beds" / k, k) for k in missing})
        bed_dirs = {id(s): (k, str(cache_dir / "beds" / k)) for s in setups for k in [bed_cache_key(s)]}
    # every drag run: the closest model, no bar, ranks where taken (adapters.factory.batch_options)
    options = {e: factory.batch_options(e, mpi_ranks=mpi, timeout=timeout, checkpoint_every=checkpoint_every)
               for e in engines}
    engines_made = {e: factory.batch_engine(e, **options[e]) for e in engines}
    identities = {e: eng.identity() for e, eng in engines_made.items()}
    jobs = []
    for s in setups:
        bk, bdir = bed_dirs[id(s)]
        scene = drag_scene(loaded[bk], s)
        for e in engines:
            jobs.append(Job(e, s, dict(options[e]), identities[e],
                            job_key(scene.content_hash, identities[e], s), bk, bdir, scene_hash=scene.content_hash))
    return jobs


def _check_named_bed(named, setup: DragSetup, where) -> None:
    """ValueError naming the first bed-defining field in which a named bed differs from ``setup``."""
    want = json.loads(json.dumps(setup.bed_key(), default=str))
    have = named.info.get("setup", {})
    for field_name, value in want.items():
        if have.get(field_name) != value:
            raise ValueError(f"bed = {str(where)!r}: settled with {field_name} = {have.get(field_name)!r}, the "
                             f"set-up {setup.name!r} asks {field_name} = {value!r}")


def _progress(iterable, total: int, desc: str):
    from tqdm.auto import tqdm

    return tqdm(iterable, total=total, desc=desc, unit="job", leave=False)


def check_complete(result, scene) -> None:
    """Raise EngineError unless the Result has every sample (n_steps // sample_every rows), and
    EngineDiverged when a recorded force or the kinetic energy is not finite."""
    import numpy as np

    from adapters.errors import EngineDiverged, EngineError

    expected = scene.n_steps // scene.sample_every
    got = len(result.timeseries)
    if stopped_on_target(result.metadata):          # ended early by --target-ci: complete up to its last step
        expected = int(result.metadata.get("steps", 0)) // scene.sample_every
    elif result.metadata.get("complete") is False:
        expected = -1
    if got != expected:
        raise EngineError(f"{result.engine}: run incomplete: {got} of {scene.n_steps // scene.sample_every} samples")
    ts = result.timeseries
    checked = [c for c in ts.columns if c.startswith(("fx_", "fy_", "fz_")) or c == "kinetic_energy"]
    bad = ~np.isfinite(ts[checked].to_numpy(float))
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise EngineDiverged(f"{result.engine}: non-finite {checked[col]} at sample {row}")


def target_options(engine: str, setup: DragSetup, intruder: int) -> dict:
    """Extra factory options that make ``engine`` stop once the mean drag reaches ``setup.target_ci``:
    a ``stop_if`` checked every ``setup.target_check`` seconds after the transient, for engines that take
    one (the reference engine); {} when the target is off or the engine cannot check its samples while it
    runs (YADE, LIGGGHTS and LAMMPS then run to the set-up's duration)."""
    from adapters.factory import accepted_options

    if setup.target_ci <= 0 or "stop_if" not in accepted_options(engine):
        return {}
    cadence = max(1, int(round(setup.target_check / setup.sample_interval)))
    return {"stop_if": RunTarget(TargetInterval(intruder, setup.transient, setup.target_ci, cadence=cadence))}


def target_fields(engine: str, setup: DragSetup, result, m) -> dict:
    """Row keys of the adaptive run length: the target, whether this engine honoured it and reached it, the
    achieved relative half-width and the simulated time the run took."""
    from adapters.factory import accepted_options

    ts = result.timeseries
    return {"target_ci": float(setup.target_ci),
            "target_applied": bool(setup.target_ci > 0 and "stop_if" in accepted_options(engine)),
            "target_reached": stopped_on_target(result.metadata),
            "achieved_ci": float(m.mean_force_ci / abs(m.mean_force)) if m.mean_force else float("inf"),
            "simulated_time": float(ts["time"].iloc[-1]) if len(ts) else 0.0,
            "planned_time": float(setup.duration)}


JOB_FILES = ("job.json", "measurement.json")
CHECKPOINTS_DIR = "checkpoints"  #: under the sweep's output directory: one directory of checkpoints per job key
INTERRUPTED_DIR = "interrupted"  #: under the sweep's output directory: the record of each job stopped mid-run
PARTICLES_DIR = "particles"      #: a job's exported snapshots, inside its directory
PARTICLES_PREFIX = "drag"        #: their file names: drag.pvd, drag_<step>.vtu, drag.dump


def export_particles(result, scene, setup: DragSetup, job_dir: Path) -> list[Path]:
    """The drag run's particles as ParaView and OVITO files in ``job_dir/particles`` (:func:`adapters.particles.
    export_result`: the initial state, every ``setup.snapshot_interval`` and the final state as
    ``drag_<step>.vtu`` + ``drag.pvd`` and ``drag.dump``); nothing when ``setup.snapshot_interval`` is 0."""
    from adapters.particles import export_result

    if setup.snapshot_interval <= 0:
        return []
    return export_result(result, scene, job_dir / PARTICLES_DIR, PARTICLES_PREFIX)


def job_complete(key: str):
    """``complete(directory)`` for :func:`atomic_directory`: whether it holds a sound job sealed for ``key``."""
    def complete(directory: Path) -> bool:
        try:
            load_row(directory, key)
            return True
        except DamagedArtefact:
            return False
    return complete


def _workdir(out: Path, key: str) -> Path:
    # one work directory per attempt, named by its owner, so two sweeps sharing ``out`` never write into
    # each other's runs and a later run can remove the directories of killed attempts
    return out / "work" / f"{key}-{owner_tag()}-{time.time_ns() % 10**9}"


def checkpoint_options(engine: str, out: Path, key: str) -> dict:
    """The factory option that keeps a job's checkpoints in ``out/checkpoints/<key>`` for the engines that
    write them ({} for the others)."""
    from adapters.factory import accepted_options

    return {"checkpoint_dir": str(out / CHECKPOINTS_DIR / key)} if "checkpoint_dir" in accepted_options(engine) else {}


def run_job(job_dict: dict, out: str, cache_dir: str) -> dict:
    """Run one job (in any process); return its tidy row, or a failure record.

    Never raises for a failed run (it is recorded in ``out/failed/<key>.json``; a record the disk refuses is
    one warning, the row still says why the job failed); Ctrl-C and SIGTERM propagate (the job is recorded in
    ``out/interrupted/<key>.json``), and so does a write the disk refuses (``adapters.files.is_disk_fault``),
    which stops the sweep.  One process runs a given job at a time (a lock per key in ``out/locks``); a job another
    sweep finished meanwhile is loaded, not rerun; a damaged finished job is moved aside and rerun.  A run
    killed before it finished resumes from the checkpoints in ``out/checkpoints/<key>``, which are removed
    once the job is kept (a failed run keeps them: a rerun with a longer ``--timeout`` goes on from there).
    """
    from .bed import grain_radii, load_bed
    from .coordination import run_coordination

    out, cache_dir = Path(out), Path(cache_dir)
    key = job_dict["key"]
    final = out / "jobs" / key
    with exclusive_lock(out / "locks" / f"{key}.lock"):
        remove_stale(out / "jobs", f".{key}.*.tmp")
        if final.exists():
            try:
                return {**load_row(final, key), "status": "done"}
            except DamagedArtefact as exc:
                quarantine(final, exc.why)
        workdir = _workdir(out, key)
        setup = setup_from_dict(job_dict["setup"])
        try:
            bed_dir = Path(job_dict.get("bed_dir") or cache_dir / "beds" / job_dict["bed_key"])
            bed = load_bed(bed_dir, None if job_dict.get("bed_dir") and not _in_cache(bed_dir, cache_dir)
                           else job_dict["bed_key"])
            scene = drag_scene(bed, setup)
            if job_dict.get("contact_model") is not None:       # a like-for-like job (like_for_like_jobs)
                scene = scene.with_changes(contact_model=ContactModel(**job_dict["contact_model"]))
            name = job_dict["engine"]
            options = {**job_dict["options"], **target_options(name, setup, bed.intruder),
                       **checkpoint_options(name, out, key)}
            engine = factory.batch_engine(name, **options)
            start = time.perf_counter()
            result = engine.run(scene, workdir)
            elapsed = time.perf_counter() - start
            check_complete(result, scene)
            m = measure_run(result.timeseries, bed.intruder, t_start=setup.transient,
                            intruder_radius=setup.intruder_radius, speed=setup.speed,
                            grain_radius=setup.grain_radius, density=setup.density, gravity=setup.gravity,
                            grain_radii=grain_radii(bed))
            row = {
                "key": key, "engine": job_dict.get("label") or job_dict["engine"], "code": job_dict["engine"],
                "realized_model": json.dumps(result.metadata.get("contact_model", {}), sort_keys=True),
                "version": result.metadata.get("version", ""),
                "preset": setup.name, "radius": setup.intruder_radius, "speed": setup.speed,
                "friction_angle": setup.friction_angle, **m.to_dict(),
                "wall_time": float(result.metadata.get("wall_time", elapsed)), "job_time": elapsed,
                "particle_count": scene.particles.count,
                # the steps run (an adaptive run stops early) and the steps its scene allowed
                "steps": int(result.metadata.get("steps", scene.n_steps)), "planned_steps": scene.n_steps, "bed_key": job_dict["bed_key"],
                "scene_hash": scene.content_hash, "deviations": "; ".join(result.metadata.get("deviations", [])),
                "intruder": bed.intruder,
                "source_fingerprint": (job_dict.get("identity") or {}).get("source_fingerprint", ""),
                "bed_settled_by": bed.settled_by.describe() if bed.settled_by else "unrecorded",
                **target_fields(job_dict["engine"], setup, result, m),
                # Z in shells around the intruder and in the bulk at start, end (and over snapshots)
                **run_coordination(scene, bed.intruder, result, setup.transient),
                "restitution_map": setup.restitution_map, "drag_restitution": scene.materials[0].restitution,
                "snapshot_interval": setup.snapshot_interval,
                # relative to the sweep's output directory, so the row stays true when that directory moves
                "particles_dir": f"jobs/{key}/{PARTICLES_DIR}" if setup.snapshot_interval > 0 else "",
            }

            def fill(tmp: Path):
                result.save(tmp / "result")
                # inside the temporary job directory: the exports appear with the job or not at all, and
                # their digests let load_row detect an edited or damaged frame
                exported = export_particles(result, scene, setup, tmp)
                files = {str(f.relative_to(tmp)): file_digest(f)
                         for f in sorted([*(tmp / "result").iterdir(), *exported])}
                atomic_write_json(tmp / "job.json", seal({**job_dict, "files": files}, key))
                atomic_write_json(tmp / "measurement.json", seal(row, key))

            atomic_directory(final, fill, complete=job_complete(key))
            shutil.rmtree(workdir, ignore_errors=True)
            shutil.rmtree(out / CHECKPOINTS_DIR / key, ignore_errors=True)    # the job is kept: not needed
            (out / "failed" / f"{key}.json").unlink(missing_ok=True)
            (out / INTERRUPTED_DIR / f"{key}.json").unlink(missing_ok=True)
            return {**load_row(final, key), "status": "done"}
        except KeyboardInterrupt as exc:        # Ctrl-C in this process, or a stop request (RunInterrupted)
            checkpoint = getattr(exc, "checkpoint", None)
            if checkpoint is None:      # a plain KeyboardInterrupt mid-run: the newest periodic one, if any
                found = sorted((out / CHECKPOINTS_DIR / key).glob("step-*.npz"))   # zero-padded: by step
                checkpoint = found[-1] if found else None
            record = {"key": key, "status": "interrupted", "engine": job_dict["engine"],
                      "checkpoint": str(checkpoint) if checkpoint is not None else "",
                      "step": getattr(exc, "step", None), "workdir": str(workdir),
                      "radius": setup.intruder_radius, "speed": setup.speed, "friction_angle": setup.friction_angle,
                      "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
            log.warning("job %s (%s R=%g v=%g θ=%g) interrupted%s; a rerun of the sweep %s", key,
                        job_dict["engine"], setup.intruder_radius, setup.speed, setup.friction_angle,
                        f" at step {record['step']}" if record["step"] is not None else "",
                        f"resumes it from {checkpoint.name}" if checkpoint is not None else "runs it again")
            _write_record(out / INTERRUPTED_DIR / f"{key}.json", record, key)
            raise
        except Exception as exc:  # noqa: BLE001 - a failed job is recorded, the sweep goes on
            if is_disk_fault(exc):      # the disk, not the job: every further job would fail the same way
                log.warning("job %s: the disk refused a write (%s: %s); the sweep stops, a rerun goes on from "
                            "the job's checkpoints, if any", key, exc.filename, exc.strerror)
                raise
            text = f"{type(exc).__name__}: {exc}"
            record = {"key": key, "status": "failed", "engine": job_dict["engine"], "error": text,
                      "error_type": type(exc).__name__, "traceback": traceback.format_exc(),
                      "workdir": str(workdir), "radius": setup.intruder_radius, "speed": setup.speed,
                      "friction_angle": setup.friction_angle,
                      "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
            log.warning("job %s (%s R=%g v=%g θ=%g) failed: %s", key, job_dict["engine"], setup.intruder_radius,
                        setup.speed, setup.friction_angle, text.splitlines()[0])
            _write_record(out / "failed" / f"{key}.json", record, key)
            (out / INTERRUPTED_DIR / f"{key}.json").unlink(missing_ok=True)     # superseded by the failure
            return record


def _write_record(path: Path, record: dict, key: str) -> bool:
    """Write a job's sealed failure or interruption record; a disk fault (ENOSPC, EROFS, ...) is logged in one
    line naming the path and skipped — the job's status travels on in its returned row, and the sweep goes on."""
    try:
        atomic_write_json(path, seal(record, key))
        return True
    except OSError as exc:
        log.warning("job %s: its %s record %s could not be written (%s); the sweep goes on", key,
                    record.get("status", ""), exc.filename or path, exc.strerror or exc)
        return False


def _in_cache(path: Path, cache_dir: Path) -> bool:
    try:
        Path(path).resolve().relative_to(Path(cache_dir).resolve())
        return True
    except ValueError:
        return False


def load_row(job_dir: Path, key: str | None = None) -> dict:
    """The row of a finished job, checked: ``measurement.json`` and ``job.json`` sealed for the job's key
    (the directory's name unless ``key`` is given) and every result file matching its recorded digest.
    DamagedArtefact otherwise."""
    job_dir = Path(job_dir)
    key = key or job_dir.name
    row = read_sealed_json(job_dir / "measurement.json", key)
    job = read_sealed_json(job_dir / "job.json", key)
    for name, digest in job.get("files", {}).items():
        path = job_dir / name
        if not path.exists():
            raise DamagedArtefact(path, "missing")
        if file_digest(path) != digest:
            raise DamagedArtefact(path, "checksum mismatch (edited or damaged)")
    row = {k: v for k, v in row.items() if k != "checksum"}
    return {**row, "status": "done"}


def finished_job_dirs(out: str | os.PathLike) -> list[Path]:
    """The directories under ``out/jobs`` that may hold finished jobs: named like a key, never a temporary
    (``.<key>.*.tmp``) or quarantined (``*.damaged-*``) one."""
    jobs = Path(out) / "jobs"
    if not jobs.exists():
        return []
    return [d for d in sorted(jobs.iterdir()) if d.is_dir() and not d.name.startswith(".") and "." not in d.name]


def load_rows(out: str | os.PathLike) -> list[dict]:
    """Every finished job's row under ``out/jobs`` (a sweep's output or a results store); a damaged job is
    reported (one line with its path), moved aside and left out: the next sweep into ``out`` recomputes it,
    a store gets it back from its sweep's output (``dragbench store add``) or from version control."""
    rows = []
    for d in finished_job_dirs(out):
        try:
            rows.append(load_row(d))
        except DamagedArtefact as exc:
            quarantine(d, f"{exc.path.name}: {exc.why}",
                       then="left out (a sweep into this directory recomputes it; a store gets it back by "
                            "`dragbench store add` or from version control)")
    return rows


def clean_leftovers(out: Path) -> None:
    """Remove what killed attempts left: temporary job directories and work directories whose owning
    process is dead (work directories a failure record points to are kept for inspection)."""
    kept = []
    for rec in (out / "failed").glob("*.json") if (out / "failed").exists() else ():
        try:
            kept.append(read_sealed_json(rec, rec.stem)["workdir"])
        except (DamagedArtefact, KeyError):
            continue
    remove_stale(out / "work", "*", keep=kept)
    remove_stale(out / "jobs", ".*.tmp")


@dataclass
class SweepOutcome:
    rows: list[dict]          #: finished jobs (from this run or cached)
    failed: list[dict]        #: failure records from this run
    ran: list[str]            #: keys of jobs actually executed now
    cached: list[str]         #: keys loaded from earlier runs


def like_for_like_jobs(jobs: list[Job], out: Path, where: dict[str, Path] | None = None) -> list[Job]:
    """Reference-engine jobs that run another engine's *realized* contact model on the same bed.

    For every finished job of an engine that ran a closest model (``deviations`` in its Result metadata),
    when the reference engine is in the sweep: a reference job on the same bed and set-up whose drag run
    uses that engine's realized ContactModel (metadata['contact_model']), labelled
    ``reference (<engine> model)``.  Pairing it with the engine separates "same model, two codes" from
    "same code, two models" (the reference job with the requested model); see validation/drag/analysis.py.
    ``where``: the directory of a finished job that is not ``out/jobs/<key>`` (one taken from a store).
    """
    where = where or {}
    refs = {(j.bed_key, _setup_json(j.setup)): j for j in jobs if j.engine == "reference" and j.contact_model is None}
    extra = {}
    for j in jobs:
        ref = refs.get((j.bed_key, _setup_json(j.setup)))
        if j.engine == "reference" or j.contact_model is not None or ref is None:
            continue
        try:
            row = load_row(where.get(j.key, out / "jobs" / j.key))
            ref_row = load_row(where.get(ref.key, out / "jobs" / ref.key))
        except DamagedArtefact:
            continue                         # not finished (failed or damaged): nothing to match yet
        model = json.loads(row.get("realized_model") or "{}")
        if not row.get("deviations") or not model:
            continue
        key = job_key(ref_row["scene_hash"], ref.identity, ref.setup, model)
        extra[key] = dataclasses.replace(ref, contact_model=model, label=f"reference ({j.engine} model)", key=key,
                                         scene_hash=ref_row["scene_hash"])
    return list(extra.values())


#: engine options that change how a run is carried out, not what it computes
RUN_ONLY_OPTIONS = ("progress", "timeout", "checkpoint_every", "checkpoint_dir")


def measured_point(engine: str, scene_hash: str, setup: dict, contact_model: dict | None, options: dict) -> str:
    """What a drag job measures, whatever kernel or binary version ran it: the engine, its drag Scene's content
    hash (the settled bed bit for bit, the intruder, the run times), the set-up, the contact model of a
    like-for-like job and the engine options that change the computation (``mpi_ranks``, ``closest``)."""
    kept = {k: v for k, v in (options or {}).items() if k not in RUN_ONLY_OPTIONS}
    return json.dumps([engine, scene_hash, setup, contact_model, kept], sort_keys=True, default=str)


def stored_points(store: str | os.PathLike) -> dict[str, Path]:
    """The finished jobs of a results store (or another sweep's output) by :func:`measured_point`; a damaged
    one is logged and left out."""
    index = {}
    for d in finished_job_dirs(store):
        try:
            row = load_row(d)
            job = read_sealed_json(d / "job.json", d.name)
        except DamagedArtefact as exc:
            log.warning("sweep: stored job %s left out: %s %s", d, exc.path.name, exc.why)
            continue
        index[measured_point(job["engine"], row.get("scene_hash", ""), job["setup"], job.get("contact_model"),
                             job.get("options", {}))] = d
    return index


def take_stored(j: Job, done: dict, where: dict, out: Path, index: dict[str, Path]) -> bool:
    """Whether a store measured job ``j`` already (``index``: :func:`stored_points`): its job is then copied into
    ``out/jobs`` under its own key (atomically), its row stands for ``j`` in ``done`` and its directory in
    ``where``."""
    src = index.get(measured_point(j.engine, j.scene_hash, _setup_dict(j.setup), j.contact_model, j.options)) \
        if j.scene_hash else None
    if src is None:
        return False
    dst = out / "jobs" / src.name
    if not job_complete(src.name)(dst):
        atomic_directory(dst, lambda tmp: shutil.copytree(src, tmp, dirs_exist_ok=True),
                         complete=job_complete(src.name))
    try:
        done[j.key] = load_row(dst)
    except DamagedArtefact as exc:
        quarantine(dst, f"{exc.path.name}: {exc.why}")
        return False
    where[j.key] = dst
    log.info("sweep: %s %s taken from %s (job %s)", j.engine, j.setup.name, src.parent.parent, src.name)
    return True


def finished(j: Job, done: dict, where: dict, out: Path, index: dict[str, Path]) -> bool:
    """Whether job ``j`` is finished — in ``out`` (a damaged copy is moved aside) or else in the store
    (:func:`take_stored`) — with its row put in ``done``."""
    path = out / "jobs" / j.key
    if path.exists():
        try:
            done[j.key] = load_row(path, j.key)
            return True
        except DamagedArtefact as exc:
            quarantine(path, f"{exc.path.name}: {exc.why}")
    return take_stored(j, done, where, out, index)


def _setup_json(setup: DragSetup) -> str:
    return json.dumps(_setup_dict(setup), sort_keys=True, default=str)


def refuse_store_as_out(out: str | os.PathLike, field: str = "out") -> None:
    """ValueError (one line naming ``field``) when ``out`` holds ``store.json`` (the mark of a results store,
    validation/drag/store.py): a sweep writes its cache, locks, work directories and jobs without provenance
    into its output, which would pollute a results store (jobs enter a store only through
    :func:`validation.drag.store.add_jobs`)."""
    if (Path(out) / "store.json").exists():
        raise ValueError(f"{field} = {str(out)!r}: is a results store (it holds store.json); give a sweep its own "
                         "output directory and copy the finished jobs in with dragbench store add")


def run_sweep(setups: list[DragSetup], engines: list[str], out: str | os.PathLike, *, workers: int = 1,
              scheduler: str | None = None, mpi: int | None = None,
              cache_dir: str | os.PathLike | None = None, bed: str | os.PathLike | None = None,
              timeout: float | None = None, on_result=None, like_for_like: bool = True,
              checkpoint_every: float | None = None, stored: str | os.PathLike | None = None,
              stored_bed: Callable[[DragSetup], Path] | None = None) -> SweepOutcome:
    """Run every (set-up, engine) job not finished yet; return rows, failures and what ran.

    With ``like_for_like`` (default) a second pass runs the :func:`like_for_like_jobs` of the first.

    ``on_result(row)``, when given, is called in this process with each job's row dict: first for every
    job finished earlier (``row["cached"]`` True), then for each job as it finishes (a failure record
    has ``status == "failed"``).  ``bed``: a named settled-bed directory (see :func:`plan`).  ``timeout``
    [s] per engine run (None: each engine's default for the scene); a run past it is a failed job
    (EngineTimeout) and the sweep goes on.  ``checkpoint_every`` [s] of wall time between two checkpoints of
    a reference-engine run (None: the engine's default, 300 s; 0: none), which a killed job resumes from.
    ``stored``: a results store (or another sweep's output) whose finished jobs measured what a job would
    (:func:`measured_point`: same engine, drag Scene bit for bit, set-up and options — any kernel version) are
    copied into ``out`` and stand for it instead of running it again: a campaign resumes on a new machine
    from its store, once its beds are settled again.  ``stored_bed``: run on a store's beds instead of
    settling (see :func:`plan`): new engines or points on a stored bed, bit for bit the bed its jobs used.

    Ctrl-C (KeyboardInterrupt) or SIGTERM stops the sweep at once: queued jobs are cancelled, running
    engines and worker processes are stopped, and KeyboardInterrupt propagates; finished jobs stay cached
    and a rerun goes on from there.
    """
    out = Path(out)
    refuse_store_as_out(out)          # a results store takes jobs only through dragbench store add
    cache_dir = Path(cache_dir) if cache_dir else out / "cache"
    _Executor(workers, None)          # check the executor options before anything runs
    clean_leftovers(out)
    if timeout is not None and not (isinstance(timeout, (int, float)) and 0 < timeout < float("inf")):
        raise ValueError(f"timeout = {timeout!r}: must be a finite number of seconds > 0, or None")
    if checkpoint_every is not None and not (isinstance(checkpoint_every, (int, float))
                                             and 0 <= checkpoint_every < float("inf")):
        raise ValueError(f"checkpoint_every = {checkpoint_every!r}: must be a finite number of seconds >= 0 "
                         "(0: no checkpoints), or None")
    jobs = plan(setups, engines, out, cache_dir, mpi=mpi, workers=workers, scheduler=scheduler, bed=bed,
                timeout=timeout, checkpoint_every=checkpoint_every, stored_bed=stored_bed)
    done: dict[str, dict] = {}
    where: dict[str, Path] = {}          # jobs taken from the store: their directories
    index = stored_points(stored) if stored is not None else {}
    for j in jobs:
        finished(j, done, where, out, index)
    todo = [j for j in jobs if j.key not in done]
    log.info("sweep: %d jobs, %d cached (%d from %s), %d to run", len(jobs), len(done), len(where),
             stored or "no store", len(todo))
    if on_result is not None:
        for j in jobs:
            if j.key in done:
                on_result({**done[j.key], "cached": True})
    results: list[dict] = []
    each = (lambda row: on_result({**row, "cached": False})) if on_result is not None else None
    if todo:
        results = _run_all(_Executor(workers, scheduler), run_job,
                           [(j.to_dict(), str(out), str(cache_dir)) for j in todo], "drag", each)
    if like_for_like:
        extra, more = like_for_like_jobs(jobs, out, where), []
        for j in extra:
            if not finished(j, done, where, out, index):
                more.append(j)
            elif on_result is not None:
                on_result({**done[j.key], "cached": True})
        if more:
            log.info("sweep: %d like-for-like reference jobs", len(more))
            results += _run_all(_Executor(workers, scheduler), run_job,
                                [(j.to_dict(), str(out), str(cache_dir)) for j in more], "like-for-like", each)
        jobs, todo = jobs + extra, todo + more
    rows = []
    for j in jobs:
        try:
            rows.append(load_row(where.get(j.key, out / "jobs" / j.key)))
        except DamagedArtefact:
            continue
    failed = [r for r in results if r.get("status") == "failed"]
    return SweepOutcome(rows, failed, [j.key for j in todo], sorted(done))
