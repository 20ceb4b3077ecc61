"""The campaign's results store: finished drag jobs kept in the repository, small, verifiable, report-ready.

A store (``results/campaign`` in the repository) has the layout of a sweep output (validation/drag/sweep.py),
so :func:`validation.drag.report.build_report` builds its report as it builds a sweep's, without rerunning::

    store.json                      {"format": STORE_FORMAT}
    jobs/<job key>/job.json         the job (engine, set-up, identity, bed key), the digests of its files and
                                    its provenance; sealed for the key (adapters.files.seal)
    jobs/<job key>/measurement.json the sweep's measured row, byte for byte (sealed by the sweep)
    jobs/<job key>/result/timeseries.csv   the drag series: time, the intruder's x-force and contacts, the
                                    coordination (what the report's figures, paired intervals and spectra
                                    read), 7 significant digits; block-averaged only past MAX_SAMPLES rows
    jobs/<job key>/result/metadata.json    the engine's run metadata
    jobs/<job key>/bed.json         the description of the job's settled bed (no particle state), sealed for the
                                    job's bed key by validation/drag/bed.py: the job is whole on its own
    beds/<bed key>/bed.json         the same description once per bed (an index: what a job lacks is mended
                                    from here, and this from the jobs)
    beds/<bed key>/scene/           the settled bed's particles, where the sweep's bed cache still held them:
                                    scene.json (the Scene's fields and content hash) and particles.npz
                                    (positions, radii, materials, roles, velocities and spins, compressed),
                                    the bed cache's own layout (validation/drag/bed.py), so
                                    :func:`validation.drag.bed.load_bed` reads it and checks it against the
                                    ``scene_hash`` that bed.json seals; a bed without it is "description only"
    branches/<key>/branches.json    a paired-branch study (validation/drag/branches.py): its branch means
                                    and comparisons, ``"key"`` its directory's name

Nothing else is copied: no snapshots or checkpoints, so a paper-scale run costs a few hundred kB and its
bed a few MB once.  A stored bed with particles lets anyone rerun a stored job (:func:`rerun_job`,
``dragbench store verify --rerun``) or run new engines and points on it (``dragbench drag --bed-from-store``,
:func:`stored_bed_dir`): a settle is chaotic, so a bed settled again elsewhere is another bed.
:func:`add_jobs` copies the finished jobs of a sweep output after checking their seals and digests
(:func:`validation.drag.sweep.load_row`), and their beds' particles from its bed cache (:func:`add_bed_particles`);
each job directory, its bed description included, is written atomically (:func:`adapters.files.atomic_directory`),
and a job already in the store is left as it is except that every add ends with :func:`repair_store`, which
gives a stored job that lacks a sound bed description one (an add killed by an older dragbench between a job
and its bed, a store from before the job's copy).  The store is self-contained: its report (validation/drag/report/, :func:`bed_description`)
and :func:`check_store` read nothing outside it — never the absolute ``bed_dir`` a job records of the
machine that ran it — and every key read from a file is checked to be a cache key
(:func:`adapters.identity.is_cache_key`) before it names a path.
"""
from __future__ import annotations

import datetime as _dt
import io
import json
import logging
import os
import platform
import shlex
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from adapters.identity import is_cache_key
from adapters.files import (DamagedArtefact, atomic_directory, atomic_write_bytes, atomic_write_json, check_seal,
                            file_digest, npz_bytes, read_sealed_json, remove_stale, seal)

from .sweep import finished_job_dirs, job_complete, load_row

log = logging.getLogger(__name__)

__all__ = ["STORE_FORMAT", "MAX_SAMPLES", "StoreOutcome", "add_jobs", "reduced_series", "provenance",
           "store_rows", "check_store", "check_store_format", "size_of", "DEFAULT_STORE", "repair_store",
           "bed_description", "STORE_ENTRIES", "JOB_FILES", "BED_SCENE", "SCENE_FILES",
           "stored_bed", "stored_bed_dir", "bed_kinds", "add_bed_particles", "rerun_job", "series_csv",
           "DEFAULT_RERUN_STEPS", "CSV_PRECISION"]

STORE_FORMAT = 1
DEFAULT_STORE = Path("results") / "campaign"     #: relative to the repository root (the working directory)
#: the paper's 10 s at the 1 ms sampling is 10 000 rows; longer series are averaged down in blocks to at most this
MAX_SAMPLES = 20_000
#: what a store's top level holds (the layout above; README.md and finite-size/, the drag-size study's table, are
#: the campaign's notes): anything else is a stray entry for :func:`check_store`
STORE_ENTRIES = frozenset({"store.json", "README.md", ".gitignore", "jobs", "beds", "branches", "report",
                           "finite-size"})
#: the files of a stored job, relative to its directory
JOB_FILES = frozenset({"job.json", "measurement.json", "bed.json", "result/timeseries.csv", "result/metadata.json"})
#: the provenance fields :func:`provenance` writes, which a job copied by ``dragbench store add`` has
PROVENANCE_FIELDS = ("engine", "version", "source_fingerprint", "command", "finished", "machine")
#: the files of a stored branch study: the study, its per-branch traces (validation/drag/branches.py TRACES) and
#: the campaign's note of where and how it was run (results/campaign/README.md)
BRANCH_FILES = frozenset({"branches.json", "traces.npz", "provenance.json"})
#: a stored bed's particle directory and its files (the bed cache's layout, adapters.formats.write_scene)
BED_SCENE = "scene"
SCENE_FILES = frozenset({"scene.json", "particles.npz"})
#: the stored series' printed precision (:func:`series_csv`): a rerun is compared at this precision
CSV_PRECISION = "%.7g"
#: steps a ``store verify --rerun`` runs by default: 0.02 s at the presets' 10 µs step (20 samples of ``paper``)
DEFAULT_RERUN_STEPS = 2000


@dataclass
class StoreOutcome:
    added: list[str] = field(default_factory=list)      #: keys copied now
    present: list[str] = field(default_factory=list)    #: keys already in the store (left as they are)
    damaged: list[str] = field(default_factory=list)    #: job directories of the sweep that failed their check
    branches_added: list[str] = field(default_factory=list)    #: branch studies copied now
    branches_damaged: list[str] = field(default_factory=list)  #: branch study directories that failed their check
    repaired: list[str] = field(default_factory=list)   #: stored jobs given back their bed description
    bedless: list[str] = field(default_factory=list)    #: stored jobs whose bed description was found nowhere
    beds_added: list[str] = field(default_factory=list)  #: bed keys whose particles were copied now


def reduced_series(timeseries: pd.DataFrame, intruder: int, max_samples: int = MAX_SAMPLES,
                   block: int | None = None) -> pd.DataFrame:
    """The columns of a drag run's timeseries that the report reads (time, fx_i, contacts_i, coordination for
    intruder i), averaged over blocks of ⌈rows / max_samples⌉ consecutive samples when longer than that
    (``block``: that many samples per block instead, e.g. a stored series' own, :func:`rerun_job`)."""
    cols = ["time", f"fx_{intruder}", f"contacts_{intruder}", "coordination"]
    missing = [c for c in cols if c not in timeseries.columns]
    if missing:
        raise ValueError(f"timeseries: no column {missing[0]!r} (has {', '.join(timeseries.columns)})")
    ts = timeseries[cols]
    if block is None:
        block = -(-len(ts) // max_samples) if max_samples > 0 else 1
    if block > 1:
        n = len(ts) // block * block
        ts = pd.DataFrame(ts.to_numpy(float)[:n].reshape(-1, block, len(cols)).mean(axis=1), columns=cols)
        ts["time"] = timeseries["time"].to_numpy(float)[block - 1:n:block]     # a block stands at its last sample
    return ts


def series_csv(series: pd.DataFrame) -> bytes:
    """A reduced series as the store writes it: CSV at :data:`CSV_PRECISION` (7 significant digits)."""
    return series.to_csv(index=False, float_format=CSV_PRECISION).encode()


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


def _fill_job(src: Path, key: str, row: dict, job: dict, bed: bytes | None):
    """``fill(tmp)`` for :func:`adapters.files.atomic_directory`: the stored job's files (module doc), its bed
    description ``bed`` (bytes sealed for the job's bed key) among them when found."""
    metadata = json.loads((src / "result" / "metadata.json").read_text())
    ts = pd.read_csv(src / "result" / "timeseries.csv")

    def fill(tmp: Path) -> None:
        (tmp / "result").mkdir()
        series = reduced_series(ts, int(row["intruder"]))
        atomic_write_bytes(tmp / "result" / "timeseries.csv", series_csv(series))
        atomic_write_bytes(tmp / "result" / "metadata.json", (src / "result" / "metadata.json").read_bytes())
        atomic_write_bytes(tmp / "measurement.json", (src / "measurement.json").read_bytes())
        if bed is not None:
            atomic_write_bytes(tmp / "bed.json", bed)
        files = {str(f.relative_to(tmp)): file_digest(f) for f in sorted((tmp / "result").iterdir())}
        body = {k: v for k, v in job.items() if k not in ("files", "checksum", "key")}
        atomic_write_json(tmp / "job.json", seal({**body, "files": files,
                                                  "provenance": provenance(job, metadata,
                                                                           (src / "measurement.json").stat().st_mtime)},
                                                 key))
    return fill


#: a bed description is a few kB; a file past this is not one (and is not read)
MAX_BED_BYTES = 1 << 20


def _job_bed_key(job: dict, path: Path) -> str:
    """The job's ``bed_key`` when it is a cache key; DamagedArtefact naming ``path`` otherwise (a crafted
    ``"../../x"`` would name a directory outside the store)."""
    bed_key = job.get("bed_key")
    if not is_cache_key(bed_key):
        raise DamagedArtefact(path, f"bed_key = {bed_key!r} is not a cache key (24 lowercase hex digits)")
    return bed_key


def _bed_fault(path: Path, bed_key: str) -> str | None:
    """None when ``path`` is a plain file (no link, no FIFO) of at most MAX_BED_BYTES holding a JSON object
    sealed for ``bed_key`` (adapters.files.check_seal); else what is wrong with it."""
    try:
        if path.is_symlink():
            return "a link (a store holds plain files only)"
        if not path.exists():
            return "missing"
        if not path.is_file():
            return "not a regular file"
        if path.stat().st_size > MAX_BED_BYTES:
            return f"{path.stat().st_size} bytes, more than a bed description's {MAX_BED_BYTES}"
        record = json.loads(path.read_bytes())
    except (OSError, ValueError) as exc:
        return f"unreadable ({type(exc).__name__})"
    try:
        check_seal(record, bed_key, path)
    except DamagedArtefact as exc:
        return exc.why
    return None


def _first_sound_bed(paths, bed_key: str) -> tuple[Path, dict] | None:
    """The first of ``paths`` that is a sound bed description for ``bed_key`` (:func:`_bed_fault`) and its
    record; a damaged copy on the way is logged (a missing one is not: most candidates are absent)."""
    for path in dict.fromkeys(Path(p) for p in paths):
        why = _bed_fault(path, bed_key)
        if why is None:
            return path, json.loads(path.read_bytes())
        if why != "missing":
            log.warning("bed description %s left out: %s", path, why)
    return None


def bed_description(out: str | os.PathLike, bed_key, job_keys=(), cache_dir: str | os.PathLike | None = None,
                    bed_dir: str | os.PathLike | None = None) -> tuple[dict | None, str]:
    """The settled bed's description (``bed.json``, sealed for ``bed_key``) for a report of ``out``, and ``""``;
    or None and why there is none.

    Looked for in the jobs' own copies (``out/jobs/<job key>/bed.json`` for ``job_keys``), then in
    ``out/beds/<bed key>``.  A results store (``out/store.json``) is self-contained: nothing else is read, never
    a ``bed_dir`` a job recorded (an absolute path of the machine that ran it).  A sweep output also has its
    bed cache: ``cache_dir/beds/<bed key>``, ``out/cache/beds/<bed key>``, and ``bed_dir`` (a named bed).
    A copy that is damaged, edited or sealed for another bed is logged and passed over."""
    if not is_cache_key(bed_key):
        return None, f"bed key {bed_key!r} is not a cache key"
    out = Path(out)
    paths = [out / "jobs" / k / "bed.json" for k in job_keys if is_cache_key(k)] + [out / "beds" / bed_key / "bed.json"]
    if not (out / "store.json").exists():
        paths += [Path(d) / "beds" / bed_key / "bed.json" for d in (cache_dir, out / "cache") if d is not None]
        paths += [Path(bed_dir) / "bed.json"] if bed_dir else []
    found = _first_sound_bed(paths, bed_key)
    if found is None:
        return None, f"no sound description of bed {bed_key} in {out}"
    return found[1], ""


def _add_branch_studies(out: Path, store: Path, outcome: StoreOutcome) -> None:
    """Copy the finished branch studies under ``out/branches`` (their ``branches.json`` and, where it records
    them, the per-branch ``traces.npz``, checked against its SHA-256: the engines' work directories stay
    behind) into ``store/branches``; a study already there is left as it is, one whose traces are missing or
    damaged is left out."""
    from .branches import TRACES, load_branch_study, load_branch_traces

    root = out / "branches"
    for src in sorted(root.iterdir()) if root.is_dir() else []:
        if not src.is_dir() or src.name.startswith("."):
            continue
        key = src.name
        study = load_branch_study(src, key)
        if study is None:
            log.warning("store: %s left out: no readable branches.json with key %r", src, key)
            outcome.branches_damaged.append(key)
            continue
        if study.get("traces"):
            try:
                load_branch_traces(src, study)
            except ValueError as exc:
                log.warning("store: %s left out: %s", src, exc)
                outcome.branches_damaged.append(key)
                continue
        final = store / "branches" / key
        if (final / "branches.json").is_file():
            continue
        source = (out / "branches" / key / "branches.json").read_bytes()
        traces = (src / TRACES).read_bytes() if study.get("traces") else None

        def fill(tmp, source=source, traces=traces):
            if traces is not None:
                atomic_write_bytes(tmp / TRACES, traces)
            atomic_write_bytes(tmp / "branches.json", source)
        atomic_directory(final, fill, complete=lambda d: (d / "branches.json").is_file())
        outcome.branches_added.append(key)


def add_jobs(out: str | os.PathLike, store: str | os.PathLike) -> StoreOutcome:
    """Copy every finished, intact job of the sweep output ``out`` into ``store`` (see the module doc), and
    its finished paired-branch studies (``out/branches/<key>/branches.json``: a sweep's ``--branches`` or
    ``scripts/paper_branches.py``); then :func:`repair_store`.

    A job is left out (``damaged``) when its directory is not named by a cache key, fails its seals or
    digests, or records a ``bed_key`` that is not a cache key.  Its bed description comes from the store, the
    job's own copy, ``out/cache/beds/<bed key>`` (where the sweep's cache is, wherever ``out`` was moved) or
    the ``bed_dir`` its job recorded, each checked by its seal for the bed key."""
    out, store = Path(out), Path(store)
    if not (out / "jobs").is_dir() and not (out / "branches").is_dir():
        raise ValueError(f"out = {str(out)!r}: no jobs/ or branches/ directory (not a drag sweep or branch "
                         f"study output)")
    _init_store(store)
    outcome = StoreOutcome()
    _add_branch_studies(out, store, outcome)
    sources: dict[str, list[Path]] = {}
    bed_dirs: dict[str, list[Path]] = {}     # bed key -> where the sweep's settled bed may still be
    for src in finished_job_dirs(out) if (out / "jobs").is_dir() else []:
        key = src.name
        try:
            if not is_cache_key(key):
                raise DamagedArtefact(src, "not named by a job key (24 lowercase hex digits)")
            row = load_row(src, key)
            job = read_sealed_json(src / "job.json", key)
            bed_key = _job_bed_key(job, src / "job.json")
        except DamagedArtefact as exc:
            log.warning("store: %s left out: %s %s", src, exc.path.name, exc.why)
            outcome.damaged.append(key)
            continue
        mine = sources.setdefault(bed_key, [])
        mine += [src / "bed.json", out / "cache" / "beds" / bed_key / "bed.json"]
        mine += [Path(job["bed_dir"]) / "bed.json"] if job.get("bed_dir") else []
        dirs = bed_dirs.setdefault(bed_key, [])
        dirs += [out / "cache" / "beds" / bed_key] + ([Path(job["bed_dir"])] if job.get("bed_dir") else [])
        final = store / "jobs" / key
        if final.exists() and job_complete(key)(final):
            outcome.present.append(key)
            continue
        found = _first_sound_bed([store / "beds" / bed_key / "bed.json", *mine], bed_key)
        bed = found[0].read_bytes() if found else None
        atomic_directory(final, _fill_job(src, key, row, job, bed), complete=job_complete(key))
        outcome.added.append(key)
    outcome.repaired, outcome.bedless = repair_store(store, sources)
    for bed_key, dirs in sorted(bed_dirs.items()):
        index = store / "beds" / bed_key / "bed.json"
        if _bed_fault(index, bed_key) is None and add_bed_particles(store, bed_key, dirs):
            outcome.beds_added.append(bed_key)
    log.info("store %s: %d added, %d already there, %d damaged, %d given back their bed description, %d beds' "
             "particles copied", store, len(outcome.added), len(outcome.present), len(outcome.damaged),
             len(outcome.repaired), len(outcome.beds_added))
    return outcome


def _scene_fault(directory: Path) -> str | None:
    """None when ``directory`` (a stored bed's scene/) holds exactly :data:`SCENE_FILES`, plain files; else
    what is wrong (a store holds no links and nothing it does not know)."""
    if directory.is_symlink() or not directory.is_dir():
        return "not a directory (a stored bed's particles are scene/scene.json and scene/particles.npz)"
    names = {f.name for f in directory.iterdir() if _leftover(f.name) is None}
    if names != SCENE_FILES:
        return f"holds {', '.join(sorted(names)) or 'nothing'}; allowed: {', '.join(sorted(SCENE_FILES))}"
    for name in sorted(SCENE_FILES):
        if (directory / name).is_symlink() or not (directory / name).is_file():
            return f"{name}: not a plain file (a store holds plain files only)"
    return None


def stored_bed(store: str | os.PathLike, bed_key: str):
    """The stored bed ``bed_key`` with its particles (a :class:`validation.drag.bed.Bed`, checked by
    :func:`validation.drag.bed.load_bed`: bed.json sealed for the key, the scene's content hash the one it
    seals), or None when the store keeps its description only.  DamagedArtefact when its particles are
    damaged, edited or stray; ValueError when the key is not a cache key."""
    from .bed import load_bed

    if not is_cache_key(bed_key):
        raise ValueError(f"bed key {bed_key!r}: not a cache key (24 lowercase hex digits)")
    directory = Path(store) / "beds" / bed_key
    if not (directory / BED_SCENE).exists() and not (directory / BED_SCENE).is_symlink():
        return None
    why = _scene_fault(directory / BED_SCENE)
    if why is not None:
        raise DamagedArtefact(directory / BED_SCENE, why)
    return load_bed(directory, bed_key)


def bed_kinds(store: str | os.PathLike) -> dict[str, str]:
    """Each stored bed's key → ``"particles"`` (its scene is kept and sound), ``"description only"`` (its
    grains were never kept: the campaign's beds before issue 27's item 1; not a fault) or ``"damaged"``."""
    kinds = {}
    beds = Path(store) / "beds"
    for p in sorted(beds.iterdir()) if beds.is_dir() else []:
        if not is_cache_key(p.name) or p.is_symlink() or not p.is_dir():
            continue
        try:
            kinds[p.name] = "description only" if stored_bed(store, p.name) is None else "particles"
        except DamagedArtefact:
            kinds[p.name] = "damaged"
    return kinds


def add_bed_particles(store: str | os.PathLike, bed_key: str, candidates) -> bool:
    """Copy the settled bed ``bed_key`` into ``store/beds/<bed key>/scene`` from the first of ``candidates``
    (bed cache directories: a sweep's ``cache/beds/<key>``, a job's ``bed_dir``) that :func:`load_bed` accepts
    for the key and whose bed.json seals the store's ``scene_hash``; return whether it was copied now.

    The scene's fields are copied byte for byte and its particle arrays written compressed (a few MB for a
    paper-scale bed), into a temporary directory moved into place (:func:`adapters.files.atomic_directory`) and
    accepted only when the store's bed then loads.  A store bed already holding particles is left as it is."""
    from .bed import load_bed

    store = Path(store)
    final = store / "beds" / bed_key / BED_SCENE
    index = read_sealed_json(store / "beds" / bed_key / "bed.json", bed_key)

    def sound(d: Path) -> bool:
        try:
            return _scene_fault(d) is None and load_bed(d.parent, bed_key) is not None
        except DamagedArtefact:
            return False

    if final.exists() and sound(final):
        return False
    for src in dict.fromkeys(Path(c) for c in candidates):
        if not (src / BED_SCENE).is_dir():
            continue
        try:
            bed = load_bed(src, bed_key)
        except DamagedArtefact as exc:
            log.warning("store: bed %s at %s left out: %s %s", bed_key, src, exc.path.name, exc.why)
            continue
        if bed.info.get("scene_hash") != index.get("scene_hash"):
            log.warning("store: bed %s at %s holds scene %s, the store's bed.json seals %s; left out", bed_key, src,
                        bed.info.get("scene_hash"), index.get("scene_hash"))
            continue
        meta = (src / BED_SCENE / "scene.json").read_bytes()

        def fill(tmp: Path, meta=meta, arrays=bed.scene.particle_arrays()) -> None:
            atomic_write_bytes(tmp / "particles.npz", npz_bytes(arrays, compressed=True))
            atomic_write_bytes(tmp / "scene.json", meta)
        atomic_directory(final, fill, complete=sound)     # an unsound scene/ in the way is moved aside
        log.info("store: bed %s: particles copied from %s (%.2f MB)", bed_key, src,
                 (final / "particles.npz").stat().st_size / 1e6)
        return True
    return False


def stored_bed_dir(store: str | os.PathLike, setup) -> Path:
    """The directory of the stored bed with particles that ``setup`` runs on (``dragbench drag
    --bed-from-store``): the one whose recorded bed-defining fields are ``setup.bed_key()``; of several (beds
    of other settling kernels), the one today's kernel would settle (:func:`validation.drag.bed.bed_cache_key`),
    else ValueError naming them.  ValueError naming the set-up when the store keeps none with particles."""
    from .bed import bed_cache_key

    check_store_format(store)
    want = json.loads(json.dumps(setup.bed_key(), default=str))
    found, bare = [], []
    for key, kind in bed_kinds(store).items():
        info, _ = bed_description(store, key)
        if info is not None and info.get("setup") == want:
            (found if kind == "particles" else bare).append(f"{key}" if kind == "particles" else f"{key} ({kind})")
    if not found:
        why = f" (the store has {', '.join(bare)}: its grains were never kept)" if bare else ""
        raise ValueError(f"bed_from_store = {str(store)!r}: no stored bed with particles for set-up {setup.name!r} "
                         f"(R = {setup.intruder_radius:g} m, θ = {setup.friction_angle:g}°){why}; allowed: a store "
                         "whose beds/<key>/scene/ holds that set-up's bed (dragbench store add of the sweep that "
                         "settled it)")
    current = bed_cache_key(setup)
    if current in found:
        return Path(store) / "beds" / current
    if len(found) > 1:
        raise ValueError(f"bed_from_store = {str(store)!r}: {len(found)} stored beds fit set-up {setup.name!r} "
                         f"({', '.join(found)}), none settled by today's kernel; allowed: name one with --bed")
    return Path(store) / "beds" / found[0]


def repair_store(store: str | os.PathLike, sources: dict[str, list[Path]] | None = None) -> tuple[list[str], list[str]]:
    """Mend what an interrupted or older ``store add`` left; return (job keys mended, job keys whose bed was
    found nowhere).

    Every sound stored job (its seals and digests checked) gets a bed description of its own,
    ``jobs/<key>/bed.json``, and every bed key a ``beds/<bed key>/bed.json``: a missing or damaged one is
    replaced, byte for byte, by a copy sealed for that bed key — a stored job's of the same bed, the store's
    ``beds/`` or ``sources`` (bed key → more files: the sweep output's, when :func:`add_jobs` calls it).
    Temporary directories of killed adds (``.<key>.<host>-<pid>.*.tmp``, and ``beds/<bed key>/.scene.*.tmp``
    of a killed copy of a bed's particles; their owner dead) are removed.
    A job failing its own check is left for :func:`check_store` to report."""
    store = Path(store)
    sources = sources or {}
    for sub in ("jobs", "beds", "branches"):
        remove_stale(store / sub, ".*.tmp")
    for d in sorted((store / "beds").iterdir()) if (store / "beds").is_dir() else []:
        if is_cache_key(d.name) and d.is_dir() and not d.is_symlink():
            remove_stale(d, ".*.tmp")                        # a killed copy of a bed's particles (scene/)
    by_bed: dict[str, list[str]] = {}
    for d in finished_job_dirs(store):
        try:
            if not is_cache_key(d.name):
                continue
            load_row(d, d.name)
            bed_key = _job_bed_key(read_sealed_json(d / "job.json", d.name), d / "job.json")
        except DamagedArtefact:
            continue
        by_bed.setdefault(bed_key, []).append(d.name)
    repaired, bedless = [], []
    for bed_key, keys in sorted(by_bed.items()):
        index = store / "beds" / bed_key / "bed.json"
        own = [store / "jobs" / k / "bed.json" for k in keys]
        found = _first_sound_bed([*own, index, *sources.get(bed_key, [])], bed_key)
        if found is None:
            log.warning("store: bed %s of %d stored jobs (%s) found nowhere: the report lists it without its "
                        "description; `dragbench store add OUT` of the sweep that settled it gives it back",
                        bed_key, len(keys), ", ".join(keys))
            bedless += keys
            continue
        data = found[0].read_bytes()
        for k, path in zip(keys, own):
            if _bed_fault(path, bed_key) is not None:
                atomic_write_bytes(path, data)
                repaired.append(k)
        if _bed_fault(index, bed_key) is not None:
            atomic_write_bytes(index, data)
    if repaired:
        log.info("store %s: %d jobs given back their bed description", store, len(repaired))
    return repaired, bedless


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


def _leftover(name: str) -> str | None:
    """What a name left by an interrupted write is (adapters.files: ``.<name>.*.tmp``, ``*.damaged-*``), or None."""
    if name.startswith(".") and name.endswith(".tmp"):
        return "temporary file of an interrupted write (remove it)"
    if ".damaged-" in name:
        return "damaged copy moved aside (look at it, then remove it)"
    return None


def _job_faults(d: Path) -> list[str]:
    """What is wrong with the stored job in ``d`` (see :func:`check_store`)."""
    try:
        load_row(d, d.name)
        job = read_sealed_json(d / "job.json", d.name)
    except DamagedArtefact as exc:
        return [f"{exc.path.name}: {exc.why}"]
    faults = []
    prov = job.get("provenance")
    if not isinstance(prov, dict) or any(f not in prov for f in PROVENANCE_FIELDS):
        faults.append("job.json: no provenance (not copied by dragbench store add: a sweep's --out was the store?)")
    try:
        bed_key = _job_bed_key(job, d / "job.json")
        why = _bed_fault(d / "bed.json", bed_key)
        if why is not None:
            faults.append(f"bed.json: {why}" + (" (dragbench store repair copies it from beds/)" if why == "missing"
                                                else ""))
    except DamagedArtefact as exc:
        faults.append(f"job.json: {exc.why}")
    for f in sorted(d.rglob("*")):
        rel = f.relative_to(d)
        if any(_leftover(part) for part in rel.parts):
            continue                                         # reported as a leftover
        if f.is_symlink():
            faults.append(f"{rel.as_posix()}: a link (a store holds plain files only)")
        elif f.is_dir() and rel.as_posix() != "result" or f.is_file() and rel.as_posix() not in JOB_FILES:
            faults.append(f"{rel.as_posix()}: stray entry (a stored job holds {', '.join(sorted(JOB_FILES))})")
    return faults


def check_store(store: str | os.PathLike) -> list[tuple[str, str]]:
    """(entry, what is wrong) for everything in ``store`` that is not a whole, sound part of it (the module
    doc's layout); empty when all is.  Nothing outside the store is read.

    The entry is a stored job's key for that job's faults: job.json or measurement.json not sealed for the key,
    a result file failing its digest, no provenance (a job a sweep wrote straight into the store), a bed key
    that is not a cache key, its own bed.json missing or not sealed for its bed key, a stray file.  Otherwise it
    is the path relative to the store: a stray entry (not in :data:`STORE_ENTRIES`, or under jobs/ a name that
    is not a job key), a temporary file or a quarantined copy anywhere, a damaged ``beds/<bed key>/bed.json``,
    a ``beds/<bed key>/scene`` that does not load as the bed its bed.json seals (:func:`stored_bed`; a bed
    without one is a description only, no fault),
    a branch study whose branches.json is unreadable or names another key, whose traces fail their SHA-256,
    or which holds a file not in :data:`BRANCH_FILES`."""
    from .branches import TRACES, load_branch_study, load_branch_traces

    store = Path(store)
    bad: list[tuple[str, str]] = []
    for root, dirs, files in os.walk(store):
        for name in sorted(dirs + files):
            why = _leftover(name)
            if why is not None:
                bad.append(((Path(root) / name).relative_to(store).as_posix(), why))
        dirs[:] = [d for d in dirs if _leftover(d) is None]
    stray = "stray entry (not part of a results store: jobs enter one only by dragbench store add)"
    for p in sorted(store.iterdir()):
        if p.name not in STORE_ENTRIES and _leftover(p.name) is None:
            bad.append((p.name, stray))
    for p in sorted((store / "jobs").iterdir()) if (store / "jobs").is_dir() else []:
        if _leftover(p.name) is not None:
            continue
        if p.is_symlink() or not p.is_dir() or not is_cache_key(p.name):
            bad.append((f"jobs/{p.name}", f"{stray}; jobs/ holds directories named by a job key"))
            continue
        bad += [(p.name, why) for why in _job_faults(p)]
    for p in sorted((store / "beds").iterdir()) if (store / "beds").is_dir() else []:
        if _leftover(p.name) is not None:
            continue
        if p.is_symlink() or not p.is_dir() or not is_cache_key(p.name):
            bad.append((f"beds/{p.name}", f"{stray}; beds/ holds directories named by a bed key"))
            continue
        why = _bed_fault(p / "bed.json", p.name)
        if why is not None:
            bad.append((f"beds/{p.name}/bed.json", why))
        bad += [(f"beds/{p.name}/{f.name}", stray) for f in sorted(p.iterdir())
                if f.name not in ("bed.json", BED_SCENE) and _leftover(f.name) is None]
        if why is None and ((p / BED_SCENE).exists() or (p / BED_SCENE).is_symlink()):
            try:
                stored_bed(store, p.name)
            except DamagedArtefact as exc:
                bad.append((f"beds/{p.name}/{BED_SCENE}", f"{exc.path.name}: {exc.why}"))
    for p in sorted((store / "branches").iterdir()) if (store / "branches").is_dir() else []:
        if _leftover(p.name) is not None:
            continue
        study = None if p.is_symlink() or not p.is_dir() or (p / "branches.json").is_symlink() else \
            load_branch_study(p, p.name)
        if study is None:
            bad.append((f"branches/{p.name}", "no readable branches.json with this key"))
            continue
        if study.get("traces"):
            try:
                load_branch_traces(p, study)
            except (ValueError, OSError, KeyError) as exc:
                bad.append((f"branches/{p.name}/{TRACES}", str(exc).split(": ", 1)[-1]))
        bad += [(f"branches/{p.name}/{f.name}", stray) for f in sorted(p.iterdir())
                if (f.name not in BRANCH_FILES or f.is_symlink() or not f.is_file()) and _leftover(f.name) is None]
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



def _stored_block(times: np.ndarray, sample_time: float) -> int:
    """Samples per row of a stored series (:func:`reduced_series`): its rows' time step over the run's sample
    time, 1 for a series of one row."""
    if len(times) < 2:
        return 1
    return max(1, int(round(float(times[1] - times[0]) / sample_time)))


def rerun_job(store: str | os.PathLike, key: str, steps: int = DEFAULT_RERUN_STEPS) -> dict:
    """Rerun the first ``steps`` steps of stored job ``key`` from its stored bed, with its engine, options and
    set-up (validation/drag/bed.py ``drag_scene``, the like-for-like contact model where it ran one), and compare
    the samples with its stored series; return a record (JSON-ready).

    The stored series holds 7 significant digits (:func:`series_csv`), so the rerun is reduced the same way
    (the stored series' own block, :func:`reduced_series`), printed at the same precision and compared as
    text: ``identical`` means every compared sample prints the same — what the same arithmetic gives bit for
    bit.  Otherwise ``first_divergence`` names the first sample, its step and column, and both values.
    ``same_arithmetic`` says whether the engine's identity (kernel or binary version, adapter sources,
    options) is the stored job's: where it is not, a divergence is the arithmetic's, not the store's.

    ValueError (one line naming the key) when the job is not in the store, fails its check, its bed is kept as
    a description only (no particles to start from) or the stored bed does not give the job's drag scene."""
    import tempfile

    from adapters.scene import ContactModel

    from .bed import drag_scene
    from adapters.factory import batch_engine

    from .sweep import setup_from_dict

    store = Path(store)
    if not is_cache_key(key):
        raise ValueError(f"key = {key!r}: not a job key (24 lowercase hex digits)")
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps = {steps!r}: must be a whole number of steps >= 1")
    d = store / "jobs" / key
    if not d.is_dir():
        raise ValueError(f"key = {key!r}: no stored job of that key in {store}")
    try:
        row = load_row(d, key)
        job = read_sealed_json(d / "job.json", key)
        bed_key = _job_bed_key(job, d / "job.json")
        bed = stored_bed(store, bed_key)
    except DamagedArtefact as exc:
        raise ValueError(f"key = {key!r}: {exc.path.relative_to(store) if exc.path.is_relative_to(store) else exc.path}"
                         f": {exc.why} (dragbench store check lists what is damaged)") from None
    if bed is None:
        raise ValueError(f"key = {key!r}: refused: its bed {bed_key} is kept as a description only in {store} (its "
                         "grains were never stored), so there is nothing to rerun it from")
    setup = setup_from_dict(job["setup"])
    scene = drag_scene(bed, setup)
    if job.get("contact_model") is not None:           # a like-for-like job (validation/drag/sweep.py)
        scene = scene.with_changes(contact_model=ContactModel(**job["contact_model"]))
    if scene.content_hash != row.get("scene_hash"):
        raise ValueError(f"key = {key!r}: the stored bed {bed_key} gives drag scene {scene.content_hash[:12]}..., the "
                         f"job ran {str(row.get('scene_hash'))[:12]}... (the bed is not the one the job used)")
    n = min(steps, scene.n_steps)
    short = scene.with_changes(duration=n * scene.dt)
    options = {k: v for k, v in (job.get("options") or {}).items() if k != "checkpoint_dir"}
    engine = batch_engine(job["engine"], **options)
    same = engine.identity().to_dict() == job.get("identity")
    with tempfile.TemporaryDirectory(prefix="dragbench-rerun-") as tmp:
        result = engine.run(short, Path(tmp) / "work")
    stored = pd.read_csv(d / "result" / "timeseries.csv", dtype=str, keep_default_na=False)
    sample_time = scene.sample_every * scene.dt
    block = _stored_block(stored["time"].astype(float).to_numpy(), sample_time)
    rerun = reduced_series(result.timeseries, int(row["intruder"]), block=block)
    rerun = pd.read_csv(io.BytesIO(series_csv(rerun)), dtype=str, keep_default_na=False)
    count = min(len(rerun), len(stored))
    divergence = None
    for i in range(count):
        for col in stored.columns:
            if col not in rerun.columns or rerun[col].iat[i] != stored[col].iat[i]:
                divergence = {"sample": i, "step": int(round(float(stored["time"].iat[i]) / scene.dt)),
                              "time": float(stored["time"].iat[i]), "column": col, "stored": stored[col].iat[i],
                              "rerun": rerun[col].iat[i] if col in rerun.columns else None}
                break
        if divergence is not None:
            break
    return {"record": "rerun", "key": key, "engine": row.get("engine", job["engine"]), "bed_key": bed_key,
            "radius": setup.intruder_radius, "speed": setup.speed, "friction_angle": setup.friction_angle,
            "steps": n, "samples": count, "block": block, "precision": "7 significant digits (the stored CSV)",
            "identical": divergence is None and count > 0, "same_arithmetic": same, "first_divergence": divergence}
