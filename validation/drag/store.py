"""The campaign's results store: finished drag jobs kept in the repository, small, verifiable, report-ready.

A store (``results/campaign`` in the repository) has the layout of a sweep output (validation/drag/sweep.py),
so :func:`validation.drag.report.build_report` builds its report as it builds a sweep's, without rerunning::

    store.json                      {"format": STORE_FORMAT}
    jobs/<job key>/job.json         the job (engine, set-up, identity, bed key), the digests of its files and
                                    its provenance; sealed for the key (adapters.io.seal)
    jobs/<job key>/measurement.json the sweep's measured row, byte for byte (sealed by the sweep)
    jobs/<job key>/result/timeseries.csv   the drag series: time, the intruder's x-force and contacts, the
                                    coordination (what the report's figures, paired intervals and spectra
                                    read), 7 significant digits; block-averaged only past MAX_SAMPLES rows
    jobs/<job key>/result/metadata.json    the engine's run metadata
    beds/<bed key>/bed.json         the settled bed's description (no particle state)
    branches/<key>/branches.json    a paired-branch study (validation/drag/branches.py): its branch means
                                    and comparisons, ``"key"`` its directory's name

Nothing else is copied: no snapshots, checkpoints or settled particle states, so a paper-scale run costs a
few hundred kB.  :func:`add_jobs` copies the finished jobs of a sweep output after checking their seals
and digests (:func:`validation.drag.sweep.load_row`); each job directory is written atomically
(:func:`adapters.io.atomic_directory`), and a job already in the store is left as it is.
"""
from __future__ import annotations

import datetime as _dt
import json
import logging
import os
import platform
import shlex
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from adapters.io import (DamagedArtefact, atomic_directory, atomic_write_bytes, atomic_write_json, file_digest,
                         read_sealed_json, seal)

from .sweep import finished_job_dirs, job_complete, load_row

log = logging.getLogger(__name__)

__all__ = ["STORE_FORMAT", "MAX_SAMPLES", "StoreOutcome", "add_jobs", "reduced_series", "provenance",
           "store_rows", "check_store", "check_store_format", "size_of", "DEFAULT_STORE"]

STORE_FORMAT = 1
DEFAULT_STORE = Path("results") / "campaign"     #: relative to the repository root (the working directory)
#: the paper's 10 s at the 1 ms sampling is 10 000 rows; longer series are averaged down in blocks to at most this
MAX_SAMPLES = 20_000


@dataclass
class StoreOutcome:
    added: list[str] = field(default_factory=list)      #: keys copied now
    present: list[str] = field(default_factory=list)    #: keys already in the store (left as they are)
    damaged: list[str] = field(default_factory=list)    #: job directories of the sweep that failed their check
    branches_added: list[str] = field(default_factory=list)    #: branch studies copied now
    branches_damaged: list[str] = field(default_factory=list)  #: branch study directories that failed their check


def reduced_series(timeseries: pd.DataFrame, intruder: int, max_samples: int = MAX_SAMPLES) -> pd.DataFrame:
    """The columns of a drag run's timeseries that the report reads (time, fx_i, contacts_i, coordination for
    intruder i), averaged over blocks of ⌈rows / max_samples⌉ consecutive samples when longer than that."""
    cols = ["time", f"fx_{intruder}", f"contacts_{intruder}", "coordination"]
    missing = [c for c in cols if c not in timeseries.columns]
    if missing:
        raise ValueError(f"timeseries: no column {missing[0]!r} (has {', '.join(timeseries.columns)})")
    ts = timeseries[cols]
    block = -(-len(ts) // max_samples) if max_samples > 0 else 1
    if block > 1:
        n = len(ts) // block * block
        ts = pd.DataFrame(ts.to_numpy(float)[:n].reshape(-1, block, len(cols)).mean(axis=1), columns=cols)
        ts["time"] = timeseries["time"].to_numpy(float)[block - 1:n:block]     # a block stands at its last sample
    return ts


def command_of(job: dict) -> str:
    """The ``dragbench drag`` command that runs this job (its engine, preset and point)."""
    s = job["setup"]
    parts = ["dragbench", "drag", "--preset", s["name"], "--engines", job["engine"], "--radii",
             f"{s['intruder_radius']:g}", "--speeds", f"{s['speed']:.6g}", "--friction", f"{s['friction_angle']:g}"]
    if job.get("options", {}).get("mpi_ranks"):
        parts += ["--mpi-ranks", str(job["options"]["mpi_ranks"])]
    return shlex.join(parts)


def provenance(job: dict, metadata: dict, finished: float) -> dict:
    """Where a stored job comes from: engine, version, kernel/adapter fingerprint, the command that runs it,
    the UTC time it finished (its measurement file's mtime) and the machine that adds it to the store (the
    sweep runs and adds on one machine; a sweep's job does not record its host)."""
    identity = job.get("identity") or {}
    return {
        "engine": job["engine"], "version": metadata.get("version") or identity.get("version", ""),
        "source_fingerprint": identity.get("source_fingerprint", metadata.get("source_fingerprint", "")),
        "options": job.get("options", {}), "command": command_of(job),
        "finished": _dt.datetime.fromtimestamp(finished, _dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "machine": {"host": platform.node(), "arch": platform.machine(), "cpus": os.cpu_count(),
                    "system": f"{platform.system()} {platform.release()}", "python": platform.python_version()},
        "wall_time": metadata.get("wall_time"),
    }


def _fill_job(src: Path, key: str, row: dict):
    job = read_sealed_json(src / "job.json", key)
    metadata = json.loads((src / "result" / "metadata.json").read_text())
    ts = pd.read_csv(src / "result" / "timeseries.csv")

    def fill(tmp: Path) -> None:
        (tmp / "result").mkdir()
        series = reduced_series(ts, int(row["intruder"]))
        atomic_write_bytes(tmp / "result" / "timeseries.csv", series.to_csv(index=False, float_format="%.7g").encode())
        atomic_write_bytes(tmp / "result" / "metadata.json", (src / "result" / "metadata.json").read_bytes())
        atomic_write_bytes(tmp / "measurement.json", (src / "measurement.json").read_bytes())
        files = {str(f.relative_to(tmp)): file_digest(f) for f in sorted((tmp / "result").iterdir())}
        body = {k: v for k, v in job.items() if k not in ("files", "checksum", "key")}
        atomic_write_json(tmp / "job.json", seal({**body, "files": files,
                                                  "provenance": provenance(job, metadata,
                                                                           (src / "measurement.json").stat().st_mtime)},
                                                 key))
    return fill, job


def _add_branch_studies(out: Path, store: Path, outcome: StoreOutcome) -> None:
    """Copy the finished branch studies under ``out/branches`` (their ``branches.json`` only: the engines' work
    directories stay behind) into ``store/branches``; a study already there is left as it is."""
    from .branches import load_branch_study

    root = out / "branches"
    for src in sorted(root.iterdir()) if root.is_dir() else []:
        if not src.is_dir() or src.name.startswith("."):
            continue
        key = src.name
        if load_branch_study(src, key) is None:
            log.warning("store: %s left out: no readable branches.json with key %r", src, key)
            outcome.branches_damaged.append(key)
            continue
        final = store / "branches" / key
        if (final / "branches.json").is_file():
            continue
        source = (out / "branches" / key / "branches.json").read_bytes()
        atomic_directory(final, lambda tmp: atomic_write_bytes(tmp / "branches.json", source),
                         complete=lambda d: (d / "branches.json").is_file())
        outcome.branches_added.append(key)


def add_jobs(out: str | os.PathLike, store: str | os.PathLike) -> StoreOutcome:
    """Copy every finished, intact job of the sweep output ``out`` into ``store`` (see the module doc), and
    its finished paired-branch studies (``out/branches/<key>/branches.json``: a sweep's ``--branches`` or
    ``scripts/paper_branches.py``)."""
    out, store = Path(out), Path(store)
    if not (out / "jobs").is_dir() and not (out / "branches").is_dir():
        raise ValueError(f"out = {str(out)!r}: no jobs/ or branches/ directory (not a drag sweep or branch "
                         f"study output)")
    _init_store(store)
    outcome = StoreOutcome()
    _add_branch_studies(out, store, outcome)
    if not (out / "jobs").is_dir():
        return outcome
    for src in finished_job_dirs(out):
        key = src.name
        try:
            row = load_row(src, key)
        except DamagedArtefact as exc:
            log.warning("store: %s left out: %s %s", src, exc.path.name, exc.why)
            outcome.damaged.append(key)
            continue
        final = store / "jobs" / key
        if final.exists() and job_complete(key)(final):
            outcome.present.append(key)
            continue
        fill, job = _fill_job(src, key, row)
        atomic_directory(final, fill, complete=job_complete(key))
        _copy_bed(job, store)
        outcome.added.append(key)
    log.info("store %s: %d added, %d already there, %d damaged", store, len(outcome.added), len(outcome.present),
             len(outcome.damaged))
    return outcome


def check_store_format(store: str | os.PathLike) -> None:
    """ValueError (one line) unless ``store/store.json`` says this is a results store of :data:`STORE_FORMAT`."""
    meta = Path(store) / "store.json"
    try:
        fmt = json.loads(meta.read_text()).get("format")
    except FileNotFoundError:
        raise ValueError(f"store = {str(store)!r}: no store.json (not a results store; dragbench store add "
                         "creates one)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError) as exc:
        raise ValueError(f"store = {str(store)!r}: store.json unreadable ({type(exc).__name__}); it should hold "
                         f'{{"format": {STORE_FORMAT}}} (restore it from version control)') from None
    if fmt != STORE_FORMAT:
        raise ValueError(f"store = {str(store)!r}: format {fmt!r}, this dragbench reads format {STORE_FORMAT}")


def _init_store(store: Path) -> None:
    if (store / "store.json").exists():
        check_store_format(store)
        return
    atomic_write_json(store / "store.json", {"format": STORE_FORMAT})


def _copy_bed(job: dict, store: Path) -> None:
    """The bed's description (bed.json), for the report's bed table; the particle state stays out."""
    src = Path(job.get("bed_dir") or "") / "bed.json"
    dst = store / "beds" / job["bed_key"] / "bed.json"
    if dst.exists():
        return
    if not src.is_file():
        log.warning("store: bed %s not found at %s; the report lists it without its description", job["bed_key"], src)
        return
    dst.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(dst, src.read_bytes())


def check_store(store: str | os.PathLike) -> list[tuple[str, str]]:
    """(job key, what is wrong) for every stored job failing its seals or digests; empty when all are intact."""
    bad = []
    for d in finished_job_dirs(store):
        try:
            load_row(d, d.name)
        except DamagedArtefact as exc:
            bad.append((d.name, f"{exc.path.name}: {exc.why}"))
    return bad


def store_rows(store: str | os.PathLike) -> list[dict]:
    """The rows of every intact stored job (checked as :func:`check_store` does)."""
    rows = []
    for d in finished_job_dirs(store):
        try:
            rows.append(load_row(d, d.name))
        except DamagedArtefact as exc:
            log.warning("store: %s left out: %s %s", d, exc.path.name, exc.why)
    return rows


def size_of(store: str | os.PathLike) -> int:
    """Bytes under ``store`` (what it adds to the repository)."""
    return int(sum(f.stat().st_size for f in Path(store).rglob("*") if f.is_file()))

