"""A sweep over engines × R × v × θ as independent, cached, resumable jobs.

Layout under ``out``::

    cache/beds/<bed key>/            settled beds (see bed.py), shared by every engine
    jobs/<job key>/                  one finished job: job.json, measurement.json, result/ (Result.save)
    failed/<job key>.json            the last failure of a job: error text and the kept work directory
    work/<job key>-<host>-<pid>-<n>/ one attempt's engine work directory (inputs, logs), removed after success

A job's key is :func:`adapters.identity.cache_key` of the engine's identity (name, binary version,
result-relevant options and a fingerprint of its adapter's sources), the drag scene's content hash and the
set-up (which fixes the averaging window): editing an adapter or the kernel invalidates its jobs.  A finished job's directory is written into a temporary
sibling and moved into place with ``os.replace``, so an interrupted sweep leaves either a complete job or
none; rerunning the sweep loads finished jobs and runs only missing or failed ones.  A failing job is
recorded and the sweep goes on.

Executors: ``workers=0`` runs jobs in this process (tests, debugging); ``workers ≥ 1`` a
``concurrent.futures.ProcessPoolExecutor``; ``scheduler="tcp://host:port"`` submits the same jobs to a
Dask ``distributed.Client``.  A tqdm bar shows progress; ``on_result(row)`` is called in the calling
process with each job's row as the job finishes (cached jobs first).
"""
from __future__ import annotations

import dataclasses
import itertools
import json
import logging
import os
import shutil
import socket
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from adapters.identity import EngineIdentity, cache_key
from adapters.scene import atomic_write_bytes

from .bed import atomic_directory, drag_scene, prepare_bed
from .measure import measure_run
from .presets import DragSetup

log = logging.getLogger(__name__)

__all__ = ["Job", "engine_options", "make_engine", "plan", "run_job", "run_sweep", "load_rows", "job_key",
           "SweepOutcome"]


def engine_options(engine: str, mpi: int | None = None) -> dict:
    """Factory options (:func:`adapters.get_engine`) for drag runs on ``engine``.

    Every engine runs the closest realizable contact-model option (YADE and LIGGGHTS cannot realize every
    option of the reference, e.g. C_t = C_n or an incremental spring) and records the differences in
    ``metadata['deviations']``; ``mpi`` sets ``mpi_ranks`` for the engines that take it (it is ignored by
    the others, so one sweep can run LIGGGHTS under MPI beside the reference engine).
    """
    from adapters.factory import accepted_options

    takes = accepted_options(engine)
    opts: dict = {"closest": True}
    if "progress" in takes:
        opts["progress"] = False
    if mpi is not None and mpi > 1 and "mpi_ranks" in takes:
        opts["mpi_ranks"] = int(mpi)
    return opts


def make_engine(name: str, options: dict):
    """The Engine for a job (module-level so that tests can substitute it)."""
    from adapters import get_engine

    return get_engine(name, **options)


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

    def to_dict(self) -> dict:
        return {"engine": self.engine, "setup": _setup_dict(self.setup), "options": self.options,
                "identity": self.identity.to_dict() if self.identity else None, "key": self.key,
                "bed_key": self.bed_key, "bed_dir": self.bed_dir}


def _setup_dict(setup: DragSetup) -> dict:
    d = dataclasses.asdict(setup)
    return d


def setup_from_dict(d: dict) -> DragSetup:
    from adapters.scene import ContactModel

    d = dict(d)
    d["contact_model"] = ContactModel(**d["contact_model"])
    return DragSetup(**d)


def job_key(scene_hash: str, identity: EngineIdentity, setup: DragSetup) -> str:
    """:func:`cache_key` of the engine identity, the drag scene's content hash and the set-up."""
    return cache_key("drag-job", identity, scene=scene_hash, setup=_setup_dict(setup))


def grid(base: DragSetup, radii, speeds, frictions) -> list[DragSetup]:
    """Set-ups for every (R, v, θ) combination (validated)."""
    return [base.with_(intruder_radius=float(r), speed=float(v), friction_angle=float(t)).validate()
            for t, r, v in itertools.product(frictions, radii, speeds)]


def _bed_job(setup_dict: dict, cache_dir: str) -> str:
    bed = prepare_bed(setup_from_dict(setup_dict), cache_dir)
    return bed.key


def _submitter(workers: int, scheduler: str | None):
    """(submit(fn, *args) -> future, as_completed(futures), close()) for the chosen executor."""
    if scheduler:
        from distributed import Client, as_completed

        client = Client(scheduler)
        return (lambda fn, *a: client.submit(fn, *a, pure=False)), as_completed, client.close
    if workers and workers > 0:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        pool = ProcessPoolExecutor(max_workers=workers)
        return pool.submit, as_completed, lambda: pool.shutdown(wait=True)

    class _Lazy:
        """Runs ``fn(*args)`` in this process when its result is asked for, so results arrive one by one."""

        def __init__(self, fn, args):
            self._call, self._done, self._value = (fn, args), False, None

        def result(self):
            if not self._done:
                fn, args = self._call
                self._value, self._done = fn(*args), True
            return self._value

    return (lambda fn, *a: _Lazy(fn, a)), (lambda fs: list(fs)), (lambda: None)


def plan(setups: list[DragSetup], engines: list[str], out: Path, cache_dir: Path, *, mpi: int | None = None,
         workers: int = 0, scheduler: str | None = None, bed: str | os.PathLike | None = None) -> list[Job]:
    """Settle the distinct beds (through the executor) and return the keyed jobs.

    ``bed``: a settled bed's directory to use for every set-up instead of the bed cache (e.g. a bed
    settled by an older kernel, kept as a named input); its bed-defining fields must match each set-up's.
    """
    from .bed import bed_cache_key, bed_is_current, load_bed

    if bed is not None:
        named = load_bed(Path(bed))
        for s in setups:
            _check_named_bed(named, s, bed)
        if not bed_is_current(named):
            who = named.settled_by.describe() if named.settled_by else "an unrecorded engine"
            log.warning("bed %s was settled by %s, not by today's kernel", bed, who)
        bed_dirs = {id(s): (named.key, str(Path(bed))) for s in setups}
    else:
        distinct = {}
        for s in setups:
            distinct.setdefault(bed_cache_key(s), s)
        missing = {k: s for k, s in distinct.items() if not (cache_dir / "beds" / k / "bed.json").exists()}
        if missing:
            submit, as_completed, close = _submitter(workers, scheduler)
            try:
                futures = [submit(_bed_job, _setup_dict(s), str(cache_dir)) for s in missing.values()]
                for fut in _progress(as_completed(futures), len(futures), "beds"):
                    fut.result()
            finally:
                close()
        key_of = {k: k for k in distinct}
        bed_dirs = {id(s): (key_of[k], str(cache_dir / "beds" / k)) for s in setups for k in [bed_cache_key(s)]}
    engines_made = {e: make_engine(e, engine_options(e, mpi)) for e in engines}
    identities = {e: eng.identity() for e, eng in engines_made.items()}
    jobs = []
    for s in setups:
        bk, bdir = bed_dirs[id(s)]
        scene = drag_scene(load_bed(Path(bdir)), s)
        for e in engines:
            jobs.append(Job(e, s, engine_options(e, mpi), identities[e], job_key(scene.content_hash, identities[e], s),
                            bk, bdir))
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
    """Raise EngineError unless the Result has every sample (n_steps // sample_every rows)."""
    from adapters.errors import EngineError

    expected = scene.n_steps // scene.sample_every
    got = len(result.timeseries)
    if got != expected or result.metadata.get("complete") is False:
        raise EngineError(f"{result.engine}: run incomplete: {got} of {expected} samples")


def run_job(job_dict: dict, out: str, cache_dir: str) -> dict:
    """Run one job (in any process); return its tidy row, or a failure record.  Never raises."""
    from adapters.result import Result
    from .bed import load_bed

    out, cache_dir = Path(out), Path(cache_dir)
    key = job_dict["key"]
    final = out / "jobs" / key
    if (final / "measurement.json").exists():
        return load_row(final)
    # one work directory per attempt, so two sweeps sharing ``out`` never write into each other's runs
    workdir = out / "work" / f"{key}-{socket.gethostname()}-{os.getpid()}-{time.time_ns() % 10**9}"
    setup = setup_from_dict(job_dict["setup"])
    try:
        bed = load_bed(Path(job_dict.get("bed_dir") or cache_dir / "beds" / job_dict["bed_key"]))
        scene = drag_scene(bed, setup)
        engine = make_engine(job_dict["engine"], job_dict["options"])
        start = time.perf_counter()
        result = engine.run(scene, workdir)
        elapsed = time.perf_counter() - start
        check_complete(result, scene)
        m = measure_run(result.timeseries, bed.intruder, t_start=setup.settle_time,
                        intruder_radius=setup.intruder_radius, speed=setup.speed,
                        grain_radius=setup.grain_radius, density=setup.density, gravity=setup.gravity)
        row = {
            "key": key, "engine": job_dict["engine"], "version": result.metadata.get("version", ""),
            "preset": setup.name, "radius": setup.intruder_radius, "speed": setup.speed,
            "friction_angle": setup.friction_angle, **m.to_dict(),
            "wall_time": float(result.metadata.get("wall_time", elapsed)), "job_time": elapsed,
            "particle_count": scene.particles.count, "steps": scene.n_steps, "bed_key": job_dict["bed_key"],
            "scene_hash": scene.content_hash, "deviations": "; ".join(result.metadata.get("deviations", [])),
            "intruder": bed.intruder,
            "source_fingerprint": (job_dict.get("identity") or {}).get("source_fingerprint", ""),
            "bed_settled_by": bed.settled_by.describe() if bed.settled_by else "unrecorded",
        }

        def fill(tmp: Path):
            result.save(tmp / "result")
            (tmp / "job.json").write_text(json.dumps(job_dict, indent=2, default=str))
            (tmp / "measurement.json").write_text(json.dumps(row, indent=2, default=str))

        atomic_directory(final, fill)
        shutil.rmtree(workdir, ignore_errors=True)
        failed = out / "failed" / f"{key}.json"
        if failed.exists():
            failed.unlink()
        return {**row, "status": "done"}
    except Exception as exc:  # noqa: BLE001 - a failed job is recorded, the sweep goes on
        text = f"{type(exc).__name__}: {exc}"
        record = {"key": key, "status": "failed", "engine": job_dict["engine"], "error": text,
                  "traceback": traceback.format_exc(), "workdir": str(workdir),
                  "radius": setup.intruder_radius, "speed": setup.speed, "friction_angle": setup.friction_angle,
                  "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        atomic_write_bytes(out / "failed" / f"{key}.json", json.dumps(record, indent=2).encode())
        log.warning("job %s (%s R=%g v=%g θ=%g) failed: %s", key, job_dict["engine"], setup.intruder_radius,
                    setup.speed, setup.friction_angle, text.splitlines()[0])
        return record


def load_row(job_dir: Path) -> dict:
    return {**json.loads((Path(job_dir) / "measurement.json").read_text()), "status": "done"}


def load_rows(out: str | os.PathLike) -> list[dict]:
    """Every finished job's row under ``out/jobs``."""
    jobs = Path(out) / "jobs"
    if not jobs.exists():
        return []
    return [load_row(d) for d in sorted(jobs.iterdir()) if (d / "measurement.json").exists()]


@dataclass
class SweepOutcome:
    rows: list[dict]          #: finished jobs (from this run or cached)
    failed: list[dict]        #: failure records from this run
    ran: list[str]            #: keys of jobs actually executed now
    cached: list[str]         #: keys loaded from earlier runs


def run_sweep(setups: list[DragSetup], engines: list[str], out: str | os.PathLike, *, workers: int = 1,
              scheduler: str | None = None, mpi: int | None = None,
              cache_dir: str | os.PathLike | None = None, bed: str | os.PathLike | None = None,
              on_result=None) -> SweepOutcome:
    """Run every (set-up, engine) job not finished yet; return rows, failures and what ran.

    ``on_result(row)``, when given, is called in this process with each job's row dict: first for every
    job finished earlier (``row["cached"]`` True), then for each job as it finishes (a failure record
    has ``status == "failed"``).  ``bed``: a named settled-bed directory (see :func:`plan`).
    """
    out = Path(out)
    cache_dir = Path(cache_dir) if cache_dir else out / "cache"
    jobs = plan(setups, engines, out, cache_dir, mpi=mpi, workers=workers, scheduler=scheduler, bed=bed)
    done = {j.key for j in jobs if (out / "jobs" / j.key / "measurement.json").exists()}
    todo = [j for j in jobs if j.key not in done]
    log.info("sweep: %d jobs, %d cached, %d to run", len(jobs), len(done), len(todo))
    if on_result is not None:
        for j in jobs:
            if j.key in done:
                on_result({**load_row(out / "jobs" / j.key), "cached": True})
    results: list[dict] = []
    if todo:
        submit, as_completed, close = _submitter(workers, scheduler)
        try:
            futures = [submit(run_job, j.to_dict(), str(out), str(cache_dir)) for j in todo]
            for fut in _progress(as_completed(futures), len(futures), "drag"):
                row = fut.result()
                results.append(row)
                if on_result is not None:
                    on_result({**row, "cached": False})
        finally:
            close()
    rows = [load_row(out / "jobs" / j.key) for j in jobs if (out / "jobs" / j.key / "measurement.json").exists()]
    failed = [r for r in results if r.get("status") == "failed"]
    return SweepOutcome(rows, failed, [j.key for j in todo], sorted(done))
