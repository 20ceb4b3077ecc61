"""File I/O for adapters: atomic writes, and the Scene and Result directory formats.

Every file is written into a temporary sibling and renamed into place (``os.replace``), so a reader never
sees half a file, and a killed writer leaves at most a ``.<name>.*.tmp`` file behind.

Scene directory: ``scene.json`` (the scalar part, :meth:`Scene.to_dict`, plus its ``content_hash``) and
``particles.npz`` (the particle table).  Result directory: ``timeseries.csv``, ``snapshots.npz`` (when there
are snapshots) and ``metadata.json`` (written last: it marks the result complete).
"""
from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_write_json", "jsonable", "npz_bytes",
           "save_scene", "load_scene", "save_result", "load_result", "SCENE_JSON", "PARTICLES_NPZ",
           "DamagedArtefact", "seal", "check_seal", "read_sealed_json", "file_digest", "quarantine",
           "atomic_directory", "exclusive_lock", "owner_tag", "owner_alive", "remove_stale", "write_figure",
           "open_nofollow", "fresh_workdir", "DISK_FAULTS", "is_disk_fault", "WORKDIR_MARK", "WorkdirNotFresh"]

SCENE_JSON = "scene.json"
PARTICLES_NPZ = "particles.npz"


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file and rename, so readers never see half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
        # write() and fsync() name no file, mkstemp() and rename() the temporary one: a full or read-only
        # disk is reported for the file the caller asked for (OSError(errno, ...) keeps the errno's subclass)
        if isinstance(exc, OSError) and exc.errno is not None and (exc.filename is None or _is_temporary(
                exc.filename, path)):
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        raise


def _is_temporary(name, path: Path) -> bool:
    """Whether ``name`` is one of :func:`atomic_write_bytes`'s temporary files for ``path``."""
    name = Path(os.fsdecode(name)) if isinstance(name, (str, bytes, os.PathLike)) else None
    return (name is not None and name.parent == path.parent and name.name.startswith(f".{path.name}.")
            and name.name.endswith(".tmp"))


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """:func:`atomic_write_bytes` of UTF-8 text."""
    atomic_write_bytes(path, text.encode("utf-8"))


#: the errno values of a disk that refuses a write: full, read-only, over quota, a file over the size limit
DISK_FAULTS = frozenset({errno.ENOSPC, errno.EROFS, errno.EDQUOT, errno.EFBIG})


def is_disk_fault(exc: BaseException) -> bool:
    """Whether ``exc`` is a write the disk refused (:data:`DISK_FAULTS`): not the data's or the run's fault,
    and every further write there fails the same way — a command stops with one line naming the path
    (validation/cli.py) instead of failing job after job."""
    return isinstance(exc, OSError) and exc.errno in DISK_FAULTS


def write_figure(fig, path: str | os.PathLike, **savefig_options) -> Path:
    """Save the Matplotlib figure ``fig`` to ``path`` atomically: rendered into memory (``fig.savefig`` of a
    buffer, in the format of the path's suffix unless ``format`` is given), then :func:`atomic_write_bytes` —
    so a symlink planted at ``path`` is replaced, never followed, and a reader never sees half an image."""
    path = Path(path)
    buf = io.BytesIO()
    fmt = savefig_options.pop("format", None) or path.suffix.lstrip(".") or None
    fig.savefig(buf, format=fmt, **savefig_options)
    atomic_write_bytes(path, buf.getvalue())
    return path


def open_nofollow(path: str | os.PathLike, mode: str = "w"):
    """``path`` opened for writing from empty (``mode`` ``"w"`` text or ``"wb"`` binary), never through a
    symlink: a symlink at ``path`` is removed first (the link, not its target), then the file is opened with
    ``O_WRONLY | O_CREAT | O_TRUNC | O_NOFOLLOW`` (a link planted in between makes the open fail with ELOOP)."""
    if mode not in ("w", "wb"):
        raise ValueError(f"mode = {mode!r}: allowed: w, wb")
    path = Path(path)
    if path.is_symlink():
        path.unlink()
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    return os.fdopen(fd, mode)


#: the file :func:`fresh_workdir` leaves in every work directory it prepares: a directory holding it was made for
#: an engine run and may be emptied again; any other non-empty directory (``dragbench collide --out .``, a
#: user's folder) is refused rather than emptied
WORKDIR_MARK = ".dragbench-workdir"


class WorkdirNotFresh(ValueError):
    """A non-empty directory that no engine run prepared was given as a work directory: it is not emptied."""


def fresh_workdir(workdir: str | os.PathLike, keep=()) -> Path:
    """Make ``workdir`` an empty real directory for a new engine run (but for :data:`WORKDIR_MARK` and ``keep``),
    and return it.

    A run must see only the files it writes itself: a reused ``--out`` may hold a previous run's outputs,
    modules an engine's Python would import (a ``traceback.py``), or symlinks to files elsewhere that a write
    would go through.  So the entries of a directory a previous run prepared (it holds :data:`WORKDIR_MARK`)
    are removed, never following a symlink: a symlink (to a file or a directory) is unlinked, a real
    subdirectory removed with ``shutil.rmtree`` (which does not follow the symlinks inside it); a symlink at
    ``workdir`` itself is replaced by a new directory (its target left alone).  Entries that are, or contain, a
    path of ``keep`` (e.g. a checkpoint directory inside the work directory) are left.  A non-empty directory
    without the mark was not made for a run (a user's folder given as ``--out``): WorkdirNotFresh, one line,
    and nothing is removed.
    """
    import logging
    import shutil

    workdir = Path(workdir)
    if workdir.is_symlink():
        logging.getLogger(__name__).info("work directory %s is a symlink: replaced by a directory (its target is "
                                         "left alone)", workdir)
        workdir.unlink()
    workdir.mkdir(parents=True, exist_ok=True)
    kept = [Path(os.path.abspath(k)) for k in keep]
    mark = workdir / WORKDIR_MARK
    with os.scandir(workdir) as entries:
        stale = [e for e in entries if e.name != WORKDIR_MARK
                 and not any(k == Path(os.path.abspath(e.path)) or Path(os.path.abspath(e.path)) in k.parents
                             for k in kept)]
    ours = mark.is_file() and not mark.is_symlink()
    if stale and not ours:
        raise WorkdirNotFresh(f"work directory {workdir} holds {len(stale)} entries and was not prepared by an engine "
                              f"run (no {WORKDIR_MARK}): allowed: a new or empty directory, or one a previous run "
                              "used (nothing was removed)")
    for entry in stale:
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(entry.path)
        else:
            os.unlink(entry.path)
    if not ours:
        if mark.is_symlink() or mark.is_dir():
            shutil.rmtree(mark) if mark.is_dir() and not mark.is_symlink() else mark.unlink()
        atomic_write_text(mark, "a dragbench engine work directory: emptied before each run\n")
    if stale:
        logging.getLogger(__name__).info("cleared %d entries left in the work directory %s", len(stale), workdir)
    return workdir


def jsonable(obj):
    """``obj`` with NumPy scalars/arrays as numbers/lists, paths as strings, tuples as lists (recursively)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    return obj


def atomic_write_json(path: str | os.PathLike, value, indent: int | None = 2) -> None:
    """:func:`atomic_write_bytes` of ``value`` as JSON (through :func:`jsonable`; other objects by ``str``)."""
    atomic_write_text(path, json.dumps(jsonable(value), indent=indent, default=str))


def npz_bytes(arrays: dict[str, np.ndarray], compressed: bool = False) -> bytes:
    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **arrays)
    return buf.getvalue()


# ----------------------------------------------------------------------------------------------- sealed artefacts
class DamagedArtefact(Exception):
    """A cached artefact failed its check (unreadable, truncated, edited, or made for another key)."""

    def __init__(self, path: str | os.PathLike, why: str):
        self.path, self.why = Path(path), why
        super().__init__(f"{path}: {why}")

    def __reduce__(self):
        return type(self), (str(self.path), self.why)


def _checksum(record: dict) -> str:
    body = {k: v for k, v in record.items() if k != "checksum"}
    return hashlib.sha256(json.dumps(jsonable(body), sort_keys=True, separators=(",", ":"),
                                     default=str).encode()).hexdigest()


def seal(record: dict, key: str) -> dict:
    """``record`` with the ``key`` it was made for and a ``checksum`` (SHA-256 of the rest, canonical JSON)."""
    body = json.loads(json.dumps(jsonable({**record, "key": key}), default=str))   # as it will read back
    body.pop("checksum", None)
    return {**body, "checksum": _checksum(body)}


def check_seal(record, key: str | None, path: str | os.PathLike) -> dict:
    """``record`` if it is a sealed object for ``key`` (any key when None); DamagedArtefact otherwise."""
    if not isinstance(record, dict):
        raise DamagedArtefact(path, f"holds {type(record).__name__}, not a JSON object")
    if "checksum" not in record:
        raise DamagedArtefact(path, "has no checksum (written by an older dragbench, or edited)")
    if record["checksum"] != _checksum(record):
        raise DamagedArtefact(path, "checksum mismatch (edited or damaged)")
    if key is not None and record.get("key") != key:
        raise DamagedArtefact(path, f"made for key {record.get('key')!r}, expected {key!r} (misplaced)")
    return record


def read_sealed_json(path: str | os.PathLike, key: str | None) -> dict:
    """The sealed JSON object in ``path`` (see :func:`check_seal`); DamagedArtefact when missing or bad."""
    path = Path(path)
    try:
        record = json.loads(path.read_text())
    except FileNotFoundError:
        raise DamagedArtefact(path, "missing") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DamagedArtefact(path, f"unreadable ({type(exc).__name__}: {exc})") from None
    return check_seal(record, key, path)


def file_digest(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def quarantine(path: str | os.PathLike, why: str, then: str = "recomputed") -> Path | None:
    """Move a damaged artefact (file or directory) aside to ``<path>.damaged-<UTC time>-<pid>`` and log one
    line naming it, why, and ``then``: what becomes of the entry (the caller knows); return the new path
    (None when it vanished meanwhile)."""
    import logging
    import time

    path = Path(path)
    aside = path.with_name(f"{path.name}.damaged-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}-{os.getpid()}")
    try:
        os.replace(path, aside)
    except FileNotFoundError:
        return None
    logging.getLogger(__name__).warning("damaged cache entry %s: %s; moved to %s and %s", path, why, aside.name,
                                        then)
    return aside


# ----------------------------------------------------------------------------------------------- directories
def owner_tag() -> str:
    """``<host>-<pid>``: names temporary and work directories so a later run can tell whether the process
    that made one is still alive (:func:`owner_alive`)."""
    import socket

    return f"{socket.gethostname()}-{os.getpid()}"


def owner_alive(name: str) -> bool:
    """Whether the ``<host>-<pid>`` tag inside ``name`` names a live process; True when it names another
    host (its liveness cannot be checked from here) or no tag is found."""
    import re
    import socket

    host = socket.gethostname()
    m = re.search(re.escape(host) + r"-(\d+)", name)
    if m is None:
        return True
    pid = int(m.group(1))
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(directory: str | os.PathLike, pattern: str, keep=()) -> list[Path]:
    """Remove the entries of ``directory`` matching ``pattern`` whose owner (see :func:`owner_tag`) is dead,
    except the paths in ``keep``; return what was removed.  Used for the temporary and work directories
    that killed attempts leave behind."""
    import logging
    import shutil

    directory = Path(directory)
    if not directory.is_dir():
        return []
    keep = {Path(k).resolve() for k in keep}
    removed = []
    for path in directory.glob(pattern):
        if path.resolve() in keep or owner_alive(path.name):
            continue
        shutil.rmtree(path, ignore_errors=True) if path.is_dir() else path.unlink(missing_ok=True)
        removed.append(path)
    if removed:
        logging.getLogger(__name__).info("removed %d leftovers of killed runs in %s", len(removed), directory)
    return removed


def atomic_directory(final: str | os.PathLike, fill, complete=None) -> Path:
    """Create ``final`` atomically: ``fill(tmp)`` writes into a sibling ``.<name>.<owner>.*.tmp`` directory,
    which is then renamed to ``final``.

    When ``final`` already exists and ``complete(final)`` says it is finished (another writer won), the new
    copy is discarded; an existing ``final`` that is not complete (damaged, half-deleted) is moved aside with
    :func:`quarantine` and replaced.  A rename that still fails raises: the result is never silently lost.
    """
    import shutil

    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".{final.name}.{owner_tag()}.", suffix=".tmp"))
    try:
        fill(tmp)
        for attempt in range(3):
            try:
                os.replace(tmp, final)
                break
            except OSError:
                if not final.exists():
                    raise
                if complete is None or complete(final):
                    break                        # another writer finished it first: keep theirs
                quarantine(final, "incomplete directory in the way of a finished one")
        else:
            raise OSError(f"could not move {tmp} to {final}")
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return final


class exclusive_lock:
    """``with exclusive_lock(path):`` holds an exclusive advisory lock (``flock``) on ``path`` (created),
    waiting for it; released on exit, and by the kernel if the holder dies."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._fd = None

    def __enter__(self):
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        fcntl.flock(self._fd, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        import fcntl

        fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)
        self._fd = None
        return False


# ----------------------------------------------------------------------------------------------- Scene
def save_scene(scene, directory: str | os.PathLike) -> Path:
    """Write ``scene.json`` (with the content hash) and ``particles.npz`` into ``directory``, each atomically
    (particles first, so a reader that finds scene.json finds its particles)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(directory / PARTICLES_NPZ, npz_bytes(scene.particle_arrays()))
    atomic_write_json(directory / SCENE_JSON, {**scene.to_dict(), "content_hash": scene.content_hash})
    return directory


def load_scene(directory: str | os.PathLike):
    """The Scene saved in ``directory`` (see :func:`save_scene`), validated like the constructor.

    Every problem is a one-line SceneError naming the file and the field: a missing or unreadable file,
    truncated or non-object JSON, missing or mistyped fields (strings for numbers, numbers for booleans), a
    particle count that disagrees with the particle file, and a stored content hash that disagrees with
    the loaded scene (an edited or damaged file).
    """
    from .scene import (SCENE_FORMAT_VERSION, ContactModel, Domain, Material, Particles, Plane, Recording,
                        Scene, SceneError)

    directory = Path(directory)
    path = directory / SCENE_JSON
    try:
        text = path.read_text()
    except OSError as exc:
        raise SceneError(str(path), "unreadable", f"a saved scene needs {SCENE_JSON} ({exc.strerror})") from None
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SceneError(str(path), f"invalid JSON at line {exc.lineno}", "must be a complete JSON object "
                         "(truncated or damaged file?)") from None
    if not isinstance(meta, dict):
        raise SceneError(str(path), type(meta).__name__, "must hold a JSON object")
    if meta.get("format_version") != SCENE_FORMAT_VERSION:
        raise SceneError("format_version", meta.get("format_version"), f"this dragbench reads {SCENE_FORMAT_VERSION}")
    f = _Fields(meta, path)
    try:
        with np.load(directory / PARTICLES_NPZ) as arrays:
            raw = {k: arrays[k] for k in arrays.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise SceneError(str(directory / PARTICLES_NPZ), "unreadable", f"must be the scene's particle file ({exc})") \
            from None
    missing = {"positions", "radii"} - set(raw)
    if missing:
        raise SceneError(str(directory / PARTICLES_NPZ), sorted(raw), f"lacks {', '.join(sorted(missing))}")
    count = f.integer("particle_count")
    if len(raw["radii"]) != count:
        raise SceneError("particle_count", count, f"{directory / PARTICLES_NPZ} holds {len(raw['radii'])} particles")
    particles = Particles(**{k: raw[k] for k in ("positions", "radii", "material", "role", "velocities",
                                                 "angular_velocities") if k in raw})
    domain = f.obj("domain")
    recording = f.obj("recording")
    scene = Scene(
        name=f.string("name"),
        materials=tuple(Material(**_Fields(m, path, f"materials[{i}]").take(
            float_fields=("young", "poisson", "density", "restitution", "friction_angle"), str_fields=("name",)))
            for i, m in enumerate(f.list("materials"))),
        particles=particles,
        domain=Domain(tuple(_Fields(domain, path, "domain").numbers("lower", 3)),
                      tuple(_Fields(domain, path, "domain").numbers("upper", 3)),
                      tuple(_Fields(domain, path, "domain").booleans("periodic", 3))),
        dt=f.number("dt"), duration=f.number("duration"), gravity=tuple(f.numbers("gravity", 3)),
        planes=tuple(Plane(tuple(_Fields(pl, path, f"planes[{i}]").numbers("point", 3)),
                           tuple(_Fields(pl, path, f"planes[{i}]").numbers("normal", 3)),
                           _Fields(pl, path, f"planes[{i}]").integer("material"))
                     for i, pl in enumerate(f.list("planes"))),
        contact_model=ContactModel(
            **_Fields(f.obj("contact_model"), path, "contact_model").take(
                float_fields=("tangential_damping_ratio",), str_fields=("damping_end", "tangential_spring", "coulomb_cap")),
            # written only away from their defaults (ContactModel.LATER_OPTIONS)
            **_Fields(f.obj("contact_model"), path, "contact_model").take(
                str_fields=("velocity_arm",), bool_fields=("twist_rotation",), optional=True)),
        recording=Recording(**{**_Fields(recording, path, "recording").take(
            float_fields=("sample_interval", "snapshot_interval"),
            bool_fields=("body_states", "kinetic_energy", "coordination")),
            "bodies": tuple(_Fields(recording, path, "recording").integers("bodies"))}),
        allow_unstable_dt=f.boolean("allow_unstable_dt"), max_initial_overlap=f.number("max_initial_overlap"),
        **f.take(bool_fields=("allow_long_run",), optional=True),      # written only when set (Scene.to_dict)
    )
    stored = meta.get("content_hash")
    if stored is not None and stored != scene.content_hash:
        raise SceneError("content_hash", stored, f"does not match the scene in {directory} ({scene.content_hash[:12]}...):"
                         " an edited or damaged file")
    return scene


class _Fields:
    """Typed access to one JSON object of a saved scene; a wrong or missing field is a SceneError naming it."""

    def __init__(self, obj, path: Path, prefix: str = ""):
        from .scene import SceneError

        self._error = SceneError
        self.path, self.prefix = path, prefix
        if not isinstance(obj, dict):
            raise SceneError(self._name(""), obj, f"must be a JSON object (in {path})")
        self._data = obj

    def _name(self, key: str) -> str:
        return ".".join(x for x in (self.prefix, key) if x) or str(self.path)

    def _get(self, key: str):
        if key not in self._data:
            raise self._error(self._name(key), "missing", f"is required in {self.path}")
        return self._data[key]

    def number(self, key: str) -> float:
        v = self._get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self._error(self._name(key), v, f"must be a number (in {self.path})")
        return float(v)

    def integer(self, key: str) -> int:
        v = self._get(key)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self._error(self._name(key), v, f"must be a whole number (in {self.path})")
        return v

    def boolean(self, key: str) -> bool:
        v = self._get(key)
        if not isinstance(v, bool):
            raise self._error(self._name(key), v, f"must be true or false (in {self.path})")
        return v

    def string(self, key: str) -> str:
        v = self._get(key)
        if not isinstance(v, str):
            raise self._error(self._name(key), v, f"must be a string (in {self.path})")
        return v

    def list(self, key: str) -> list:
        v = self._get(key)
        if not isinstance(v, list):
            raise self._error(self._name(key), v, f"must be a list (in {self.path})")
        return v

    def obj(self, key: str) -> dict:
        v = self._get(key)
        if not isinstance(v, dict):
            raise self._error(self._name(key), v, f"must be a JSON object (in {self.path})")
        return v

    def _items(self, key: str, n: int | None, check, one: str, many: str) -> list:
        v = self.list(key)
        if n is not None and len(v) != n:
            raise self._error(self._name(key), v, f"must be {n} {many} (in {self.path})")
        for i, x in enumerate(v):
            if not check(x):
                raise self._error(f"{self._name(key)}[{i}]", x, f"must be {one} (in {self.path})")
        return v

    def numbers(self, key: str, n: int | None = None) -> list[float]:
        return [float(x) for x in self._items(key, n, lambda x: isinstance(x, (int, float)) and not isinstance(x, bool),
                                                  "a number", "numbers")]

    def integers(self, key: str, n: int | None = None) -> list[int]:
        return self._items(key, n, lambda x: isinstance(x, int) and not isinstance(x, bool), "a whole number",
                           "whole numbers")

    def booleans(self, key: str, n: int | None = None) -> list[bool]:
        return self._items(key, n, lambda x: isinstance(x, bool), "a boolean", "booleans")

    def take(self, float_fields=(), str_fields=(), bool_fields=(), optional: bool = False) -> dict:
        """The named fields, type-checked; all are required, as :func:`save_scene` writes them all, unless
        ``optional`` (fields written only away from their defaults): then the absent ones are left out."""
        def present(keys):
            return [k for k in keys if not optional or k in self._data]
        out = {k: self.number(k) for k in present(float_fields)}
        out.update({k: self.string(k) for k in present(str_fields)})
        out.update({k: self.boolean(k) for k in present(bool_fields)})
        return out


# ----------------------------------------------------------------------------------------------- Result
def save_result(result, directory: str | os.PathLike) -> Path:
    """Write timeseries.csv, snapshots.npz and metadata.json atomically; metadata last marks completion."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    atomic_write_text(directory / "timeseries.csv", result.timeseries.to_csv(index=False))
    if result.snapshots:
        atomic_write_bytes(directory / "snapshots.npz", npz_bytes(result.snapshots, compressed=True))
    atomic_write_json(directory / "metadata.json", result.metadata)
    return directory


def load_result(directory: str | os.PathLike):
    """The Result saved in ``directory`` (see :func:`save_result`)."""
    import pandas as pd

    from .result import Result

    directory = Path(directory)
    metadata = json.loads((directory / "metadata.json").read_text())
    timeseries = pd.read_csv(directory / "timeseries.csv")
    snapshots = {}
    if (directory / "snapshots.npz").exists():
        with np.load(directory / "snapshots.npz") as z:
            snapshots = {k: z[k] for k in z.files}
    return Result(timeseries, metadata, snapshots)
