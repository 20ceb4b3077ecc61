"""Durable files: atomic writes, sealed records, quarantine, locks, owner-tagged directories, bounded reads.

Every file is written into a temporary sibling and renamed into place (``os.replace``), so a reader never
sees half a file, and a killed writer leaves at most a ``.<name>.*.tmp`` file behind.  A cached record is
sealed (:func:`seal`: the key it was made for and a SHA-256 of its canonical JSON) and checked on reading;
one that fails is a :class:`DamagedArtefact`, moved aside by :func:`quarantine`.

Nothing here knows a Scene or a Result: this is the bottom of the adapters layer (the file formats,
adapters/formats.py, the caches and the reports build on it; tests/test_architecture.py holds it to that).
"""
from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import stat
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_write_json", "jsonable", "npz_bytes",
           "DamagedArtefact", "seal", "check_seal", "read_sealed_json", "file_digest", "quarantine",
           "atomic_directory", "exclusive_lock", "owner_tag", "owner_alive", "remove_stale", "write_figure",
           "open_nofollow", "read_bounded_text", "fresh_workdir", "DISK_FAULTS", "is_disk_fault", "WORKDIR_MARK", "WorkdirNotFresh"]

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


def read_bounded_text(path: str | os.PathLike, limit: int, what: str, error) -> str:
    """The text of ``path``, read boundedly: it must be a regular file (opened without blocking, so a FIFO is
    refused rather than waited on; devices refused) holding 1 to ``limit`` bytes by its size (a /proc or /sys
    pseudo-file reports size 0 and is refused), decoded as UTF-8; no more than ``limit`` bytes are ever read.
    Anything else raises ``error(path, "file", value, allowed)``, the caller's one-line typed error (a
    particle file's ParticleFileError, a scene file's SceneFileError); ``what`` names the file in it."""
    limit = int(limit)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise error(path, "file", "unreadable", f"must be a readable {what} ({exc.strerror})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = ("a FIFO" if stat.S_ISFIFO(info.st_mode) else "a directory" if stat.S_ISDIR(info.st_mode)
                    else "a device" if stat.S_ISCHR(info.st_mode) or stat.S_ISBLK(info.st_mode) else "not a file")
            raise error(path, "file", kind, f"must be a regular file ({what})")
        if info.st_size == 0:
            raise error(path, "file", "empty", f"must be a regular {what} with data (a /proc or /sys pseudo-file "
                        "reports no size)")
        if info.st_size > limit:
            raise error(path, "file", f"{info.st_size} bytes", f"a {what} holds at most {limit} bytes")
        chunks, left = [], min(info.st_size, limit)
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 24))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
    except OSError as exc:
        raise error(path, "file", "unreadable", f"must be a readable {what} ({exc.strerror})") from None
    finally:
        os.close(fd)
    try:
        return b"".join(chunks).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(path, "file", f"byte {exc.start}", f"must be a UTF-8 text {what}") from None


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
