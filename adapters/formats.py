"""The Scene and Result directory formats, written through adapters/files.py.

Scene directory: ``scene.json`` (the scalar part, :meth:`Scene.to_dict`, plus its ``content_hash``) and
``particles.npz`` (the particle table).  Result directory: ``timeseries.csv``, ``snapshots.npz`` (when there
are snapshots) and ``metadata.json`` (written last: it marks the result complete).

This module holds the files and their encodings, not the types: :meth:`Scene.save`/:meth:`Scene.load`
(adapters/scene.py) and :meth:`Result.save`/:meth:`Result.load` (adapters/result.py) hand it plain dicts,
arrays and text, so the imports run scene → formats → files and result → formats → files, never back.
A saved scene's fields are read through :class:`Fields`: typed, a wrong or missing one a one-line
SceneError naming the file and the field.
"""
from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np

from .errors import SceneError
from .files import atomic_write_bytes, atomic_write_json, atomic_write_text, npz_bytes

__all__ = ["SCENE_JSON", "PARTICLES_NPZ", "TIMESERIES_CSV", "SNAPSHOTS_NPZ", "METADATA_JSON", "write_scene",
           "read_scene", "Fields", "write_result", "read_result"]

SCENE_JSON = "scene.json"
PARTICLES_NPZ = "particles.npz"
TIMESERIES_CSV = "timeseries.csv"
SNAPSHOTS_NPZ = "snapshots.npz"
METADATA_JSON = "metadata.json"


# ----------------------------------------------------------------------------------------------- Scene
def write_scene(directory: str | os.PathLike, record: dict, arrays: dict[str, np.ndarray]) -> Path:
    """Write ``record`` (the scene's dict with its content hash) as ``scene.json`` and ``arrays`` as
    ``particles.npz`` into ``directory``, each atomically (particles first, so a reader that finds scene.json
    finds its particles)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(directory / PARTICLES_NPZ, npz_bytes(arrays))
    atomic_write_json(directory / SCENE_JSON, record)
    return directory


def read_scene(directory: str | os.PathLike) -> tuple[dict, dict[str, np.ndarray]]:
    """The JSON object of ``directory/scene.json`` and the arrays of ``particles.npz`` (positions and radii
    at least), as :func:`write_scene` wrote them; the fields are the caller's to check (:class:`Fields`).

    A missing or unreadable file, truncated or non-object JSON, or a particle file that is not one, is a
    one-line SceneError naming the file.
    """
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
    try:
        with np.load(directory / PARTICLES_NPZ) as arrays:
            raw = {k: arrays[k] for k in arrays.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise SceneError(str(directory / PARTICLES_NPZ), "unreadable", f"must be the scene's particle file ({exc})") \
            from None
    missing = {"positions", "radii"} - set(raw)
    if missing:
        raise SceneError(str(directory / PARTICLES_NPZ), sorted(raw), f"lacks {', '.join(sorted(missing))}")
    return meta, raw


class Fields:
    """Typed access to one JSON object of a saved scene; a wrong or missing field is a SceneError naming it."""

    def __init__(self, obj, path: Path, prefix: str = ""):
        self.path, self.prefix = path, prefix
        if not isinstance(obj, dict):
            raise SceneError(self._name(""), obj, f"must be a JSON object (in {path})")
        self._data = obj

    def _name(self, key: str) -> str:
        return ".".join(x for x in (self.prefix, key) if x) or str(self.path)

    def _get(self, key: str):
        if key not in self._data:
            raise SceneError(self._name(key), "missing", f"is required in {self.path}")
        return self._data[key]

    def number(self, key: str) -> float:
        v = self._get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise SceneError(self._name(key), v, f"must be a number (in {self.path})")
        return float(v)

    def integer(self, key: str) -> int:
        v = self._get(key)
        if isinstance(v, bool) or not isinstance(v, int):
            raise SceneError(self._name(key), v, f"must be a whole number (in {self.path})")
        return v

    def boolean(self, key: str) -> bool:
        v = self._get(key)
        if not isinstance(v, bool):
            raise SceneError(self._name(key), v, f"must be true or false (in {self.path})")
        return v

    def string(self, key: str) -> str:
        v = self._get(key)
        if not isinstance(v, str):
            raise SceneError(self._name(key), v, f"must be a string (in {self.path})")
        return v

    def list(self, key: str) -> list:
        v = self._get(key)
        if not isinstance(v, list):
            raise SceneError(self._name(key), v, f"must be a list (in {self.path})")
        return v

    def obj(self, key: str) -> dict:
        v = self._get(key)
        if not isinstance(v, dict):
            raise SceneError(self._name(key), v, f"must be a JSON object (in {self.path})")
        return v

    def _items(self, key: str, n: int | None, check, one: str, many: str) -> list:
        v = self.list(key)
        if n is not None and len(v) != n:
            raise SceneError(self._name(key), v, f"must be {n} {many} (in {self.path})")
        for i, x in enumerate(v):
            if not check(x):
                raise SceneError(f"{self._name(key)}[{i}]", x, f"must be {one} (in {self.path})")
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
        """The named fields, type-checked; all are required, as :meth:`Scene.to_dict` writes them all, unless
        ``optional`` (fields written only away from their defaults): then the absent ones are left out."""
        def present(keys):
            return [k for k in keys if not optional or k in self._data]
        out = {k: self.number(k) for k in present(float_fields)}
        out.update({k: self.string(k) for k in present(str_fields)})
        out.update({k: self.boolean(k) for k in present(bool_fields)})
        return out


# ----------------------------------------------------------------------------------------------- Result
def write_result(directory: str | os.PathLike, timeseries_csv: str, metadata: dict,
                 snapshots: dict[str, np.ndarray]) -> Path:
    """Write ``timeseries.csv``, ``snapshots.npz`` (when there are snapshots) and ``metadata.json``, each
    atomically; metadata last marks completion."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    atomic_write_text(directory / TIMESERIES_CSV, timeseries_csv)
    if snapshots:
        atomic_write_bytes(directory / SNAPSHOTS_NPZ, npz_bytes(snapshots, compressed=True))
    atomic_write_json(directory / METADATA_JSON, metadata)
    return directory


def read_result(directory: str | os.PathLike):
    """``(timeseries, metadata, snapshots)`` as :func:`write_result` wrote them: a pandas DataFrame, the
    metadata dict and the snapshot arrays (empty when none were written)."""
    import pandas as pd

    directory = Path(directory)
    metadata = json.loads((directory / METADATA_JSON).read_text())
    timeseries = pd.read_csv(directory / TIMESERIES_CSV)
    snapshots = {}
    if (directory / SNAPSHOTS_NPZ).exists():
        with np.load(directory / SNAPSHOTS_NPZ) as z:
            snapshots = {k: z[k] for k in z.files}
    return timeseries, metadata, snapshots
