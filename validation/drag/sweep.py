"""A sweep over engines × R × v × θ as independent, cached, resumable jobs.

Layout under ``out``::

    cache/beds/<bed key>/            settled beds (see bed.py), shared by every engine
    jobs/<job key>/                  one finished job: job.json, measurement.json, result/ (Result.save)
    failed/<job key>.json            the last failure of a job: error text and the kept work directory
    work/<job key>-<host>-<pid>-<n>/ one attempt's engine work directory (inputs, logs), removed after success

A job's key hashes the drag scene's content hash, the engine's name, version and options, and the
set-up (which fixes the averaging window).  A finished job's directory is written into a temporary
sibling and moved into place with ``os.replace``, so an interrupted sweep leaves either a complete job or
none; rerunning the sweep loads finished jobs and runs only missing or failed ones.  A failing job is
recorded and the sweep goes on.

Executors: ``workers=0`` runs jobs in this process (tests, debugging); ``workers ≥ 1`` a
``concurrent.futures.ProcessPoolExecutor``; ``scheduler="tcp://host:port"`` submits the same jobs to a
Dask ``distributed.Client``.  A tqdm bar shows progress.
"""
from __future__ import annotations

import dataclasses
import hashlib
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

from adapters.scene import atomic_write_bytes

from .bed import atomic_directory, drag_scene, prepare_bed
from .measure import measure_run
from .presets import DragSetup

log = logging.getLogger(__name__)

__all__ = ["Job", "engine_options", "make_engine", "plan", "run_job", "run_sweep", "load_rows", "job_key",
           "SweepOutcome"]


def engine_options(engine: str, mpi: int | None = None) -> dict:
    """Constructor options per engine for drag runs.

    YADE and LIGGGHTS cannot realize every contact-model option of the reference (e.g. C_t = C_n,
    incremental vs total tangential spring), so they run the closest option and record the differences in
    ``metadata['deviations']``; ``mpi`` sets LIGGGHTS's ``mpi_ranks``.
    """
    if engine == "reference":
        return {"progress": False}
    if engine == "yade":
        return {"closest": True}
    if engine in ("liggghts", "lammps"):
        opts = {"closest": True}
        if mpi and mpi > 1:
            opts["mpi_ranks"] = int(mpi)
        return opts
    raise ValueError(f"engine = {engine!r}: allowed: reference, yade, liggghts, lammps")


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
    version: str = ""
    key: str = ""
    bed_key: str = ""

    def to_dict(self) -> dict:
        return {"engine": self.engine, "setup": _setup_dict(self.setup), "options": self.options,
                "version": self.version, "key": self.key, "bed_key": self.bed_key}


def _setup_dict(setup: DragSetup) -> dict:
    d = dataclasses.asdict(setup)
    return d


def setup_from_dict(d: dict) -> DragSetup:
    from adapters.scene import ContactModel

    d = dict(d)
    d["contact_model"] = ContactModel(**d["contact_model"])
    return DragSetup(**d)


def job_key(scene_hash: str, engine: str, version: str, options: dict, setup: DragSetup) -> str:
    """SHA-256 (24 hex digits) of scene hash, engine name, version, options and the set-up."""
    payload = {"scene": scene_hash, "engine": engine, "version": version, "options": options,
               "setup": _setup_dict(setup)}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:24]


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

    class _Done:
        def __init__(self, fn, args):
            try:
                self._value, self._exc = fn(*args), None
            except BaseException as exc:  # noqa: BLE001 - re-raised by result()
                self._value, self._exc = None, exc

        def result(self):
            if self._exc is not None:
                raise self._exc
            return self._value

    return (lambda fn, *a: _Done(fn, a)), (lambda fs: list(fs)), (lambda: None)


def plan(setups: list[DragSetup], engines: list[str], out: Path, cache_dir: Path, *, mpi: int | None = None,
         workers: int = 0, scheduler: str | None = None) -> list[Job]:
    """Settle the distinct beds (through the executor) and return the keyed jobs."""
    from .bed import bed_cache_key, load_bed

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
    versions = {e: make_engine(e, engine_options(e, mpi)).info().version for e in engines}
    jobs = []
    for s in setups:
        bk = bed_cache_key(s)
        bed = load_bed(cache_dir / "beds" / bk)
        scene = drag_scene(bed, s)
        for e in engines:
            opts = engine_options(e, mpi)
            jobs.append(Job(e, s, opts, versions[e], job_key(scene.content_hash, e, versions[e], opts, s), bk))
    return jobs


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
        bed = load_bed(cache_dir / "beds" / job_dict["bed_key"])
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
              cache_dir: str | os.PathLike | None = None) -> SweepOutcome:
    """Run every (set-up, engine) job not finished yet; return rows, failures and what ran."""
    out = Path(out)
    cache_dir = Path(cache_dir) if cache_dir else out / "cache"
    jobs = plan(setups, engines, out, cache_dir, mpi=mpi, workers=workers, scheduler=scheduler)
    done = {j.key for j in jobs if (out / "jobs" / j.key / "measurement.json").exists()}
    todo = [j for j in jobs if j.key not in done]
    log.info("sweep: %d jobs, %d cached, %d to run", len(jobs), len(done), len(todo))
    results: list[dict] = []
    if todo:
        submit, as_completed, close = _submitter(workers, scheduler)
        try:
            futures = [submit(run_job, j.to_dict(), str(out), str(cache_dir)) for j in todo]
            for fut in _progress(as_completed(futures), len(futures), "drag"):
                results.append(fut.result())
        finally:
            close()
    rows = [load_row(out / "jobs" / j.key) for j in jobs if (out / "jobs" / j.key / "measurement.json").exists()]
    failed = [r for r in results if r.get("status") == "failed"]
    return SweepOutcome(rows, failed, [j.key for j in todo], sorted(done))
