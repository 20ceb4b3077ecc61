"""adapters.files: atomic writes that leave nothing half-written behind and name the file asked for."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from adapters import files


def test_atomic_write_leaves_no_temporary_file_when_writing_fails(tmp_path, monkeypatch):
    target = tmp_path / "a" / "x.json"
    files.atomic_write_json(target, {"a": np.float64(1.5), "b": np.arange(2)})
    assert json.loads(target.read_text()) == {"a": 1.5, "b": [0, 1]}

    def boom(*a):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        files.atomic_write_text(target, "new")
    assert json.loads(target.read_text()) == {"a": 1.5, "b": [0, 1]}
    assert sorted(p.name for p in target.parent.iterdir()) == ["x.json"]


@pytest.mark.parametrize("where", ["fsync", "mkstemp", "replace"])
@pytest.mark.parametrize("code", ["ENOSPC", "EROFS"])
def test_a_disk_fault_in_an_atomic_write_names_the_file_asked_for(tmp_path, monkeypatch, where, code):
    """write()/fsync() raise without a file name and mkstemp()/rename() name the temporary file: the error
    that reaches the user (validation/cli.py prints its path) names the target, and nothing is left behind."""
    import errno
    import tempfile

    target = tmp_path / "report" / "results.csv"
    target.parent.mkdir()
    number = getattr(errno, code)

    def refuse(*args, **kwargs):
        name = {"fsync": None, "mkstemp": str(target.parent / ".results.csv.x.tmp"),
                "replace": str(args[0]) if args else None}[where]
        raise OSError(number, os.strerror(number), name) if name else OSError(number, os.strerror(number))

    monkeypatch.setattr(tempfile if where == "mkstemp" else os, where, refuse)
    with pytest.raises(OSError) as info:
        files.atomic_write_bytes(target, b"data")
    assert (info.value.errno, info.value.filename, info.value.strerror) == (number, str(target), os.strerror(number))
    assert list(target.parent.iterdir()) == []


def test_a_bounded_read_raises_the_callers_error_and_reads_no_further_than_its_limit(tmp_path):
    """adapters.files knows no particle or scene file: the caller's typed error names what went wrong."""
    class Refused(ValueError):
        def __init__(self, path, key, value, allowed):
            super().__init__(f"{path}: {key} = {value}: {allowed}")
            self.key, self.value = key, value

    small = tmp_path / "small.txt"
    small.write_text("héllo\n")
    assert files.read_bounded_text(small, 100, "note", Refused) == "héllo\n"
    big = tmp_path / "big.txt"
    big.write_bytes(b"x" * 101)
    with pytest.raises(Refused, match=r"file = 101 bytes: a note holds at most 100 bytes"):
        files.read_bounded_text(big, 100, "note", Refused)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(Refused, match="file = a FIFO: must be a regular file"):       # refused, never waited on
        files.read_bounded_text(fifo, 100, "note", Refused)
    (tmp_path / "empty").write_bytes(b"")
    with pytest.raises(Refused, match="file = empty"):
        files.read_bounded_text(tmp_path / "empty", 100, "note", Refused)
    (tmp_path / "latin1").write_bytes("é".encode("latin-1"))
    with pytest.raises(Refused, match="file = byte 0: must be a UTF-8 text note"):
        files.read_bounded_text(tmp_path / "latin1", 100, "note", Refused)
