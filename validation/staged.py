"""Reports built whole or not at all: every file is written into a temporary directory beside its target
first, and only a complete build is moved into place.

A build that fails midway (the disk full, a read-only file system, an error in a figure, Ctrl-C) leaves the
previous report exactly as it was and no temporary directory behind: nothing is written to a final name
until every file of the new report exists.  Moving the built files in costs no disk space (``rename(2)``
within one file system, which is why the temporary directory is a sibling of the target).

* :func:`replace_directory` swaps a whole directory (``dragbench report``'s ``out/report``): the old one is
  renamed aside, the new one renamed in, then the old one removed; if the second rename fails, the old one
  is put back.
* :func:`commit_files` moves a set of built files into a directory that holds other things too (the
  ``--out`` of ``dragbench compare`` and ``dragbench cost``, beside their ``runs/``), the Markdown summaries
  last, so a summary never names a table or figure that is not in place.

Temporary directories are named ``.<name>.<host>-<pid>.*.tmp`` (:func:`adapters.files.owner_tag`); those whose
process died are removed by the next build (:func:`adapters.files.remove_stale`).
"""
from __future__ import annotations

import logging
import os
import shutil
import tempfile
import time
from pathlib import Path

from adapters.files import owner_tag, remove_stale

log = logging.getLogger(__name__)

__all__ = ["replace_directory", "commit_files"]


def _staging(parent: Path, name: str) -> Path:
    """A fresh temporary directory ``parent/.<name>.<owner>.*.tmp`` with the permissions a plain ``mkdir``
    gives (``mkdtemp`` makes it 0700, which the report directory would keep after the swap)."""
    parent.mkdir(parents=True, exist_ok=True)
    remove_stale(parent, f".{name}.*.tmp")
    remove_stale(parent, f".{name}.*.old")           # a build killed between its two renames
    tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{name}.{owner_tag()}.", suffix=".tmp"))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)
    return tmp


def _named_for(exc: OSError, tmp: Path, final: Path) -> OSError:
    """``exc`` naming the file of the finished report (``final/<rel>``) where it names ``tmp/<rel>``: a full
    disk is reported for the file the user will look for, not for a temporary directory that is gone."""
    name = exc.filename
    if exc.errno is None or not isinstance(name, str) or not Path(name).is_relative_to(tmp):
        return exc
    return OSError(exc.errno, exc.strerror, str(final / Path(name).relative_to(tmp)))


def replace_directory(final: str | os.PathLike, build) -> Path:
    """Build the directory ``final`` anew: ``build(tmp)`` writes every file into a temporary sibling, which
    then replaces ``final`` whole; return ``final``.

    Whatever ``build`` raises propagates after the temporary directory is removed, with ``final`` untouched
    (an OSError naming a file in the temporary directory names it under ``final`` instead).
    The swap is two renames (old aside to ``.<name>.<owner>.*.old``, new in); between them ``final`` is absent
    for a moment, never mixed."""
    final = Path(final)
    tmp = _staging(final.parent, final.name)
    try:
        try:
            build(tmp)
        except OSError as exc:
            named = _named_for(exc, tmp, final)
            if named is exc:
                raise
            raise named from None
        old = None
        if final.exists() or final.is_symlink():
            old = final.with_name(f".{final.name}.{owner_tag()}.{time.time_ns()}.old")
            os.rename(final, old)
        try:
            os.rename(tmp, final)
        except BaseException:
            if old is not None:
                os.rename(old, final)
            raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True) if old.is_dir() and not old.is_symlink() else old.unlink()
    return final


def commit_files(directory: str | os.PathLike, build) -> list[Path]:
    """Write a report's files into ``directory`` all together: ``build(tmp)`` writes them into a temporary
    directory inside ``directory`` and returns their paths (under ``tmp``); every file written there is then
    renamed to the same relative path under ``directory`` (``*.md`` last) and the final paths of those
    ``build`` returned are returned in its order.

    Whatever ``build`` raises propagates after the temporary directory is removed, with every file of
    ``directory`` untouched (an OSError naming a file in the temporary directory names it under
    ``directory``).  Files of an earlier report that this one does not write are left as they were."""
    directory = Path(directory)
    tmp = _staging(directory, "report")
    try:
        try:
            rel = [Path(p).relative_to(tmp) for p in build(tmp)]
        except OSError as exc:
            named = _named_for(exc, tmp, directory)
            if named is exc:
                raise
            raise named from None
        written = [p.relative_to(tmp) for p in tmp.rglob("*") if p.is_file() and not p.name.startswith(".")]
        for r in sorted(written, key=lambda r: (r.suffix == ".md", str(r))):
            target = directory / r
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(tmp / r, target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return [directory / r for r in rel]
