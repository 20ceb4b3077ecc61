"""A content-addressed cache of study measurements: one JSON file per key, written atomically.

A key hashes everything that determines a measurement (the scene's ``content_hash``, the engine's name,
version and options, and what is measured), so a changed scene or engine never reuses a stale number.
"""
from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path

from adapters.scene import atomic_write_bytes

log = logging.getLogger(__name__)

__all__ = ["cache_key", "MeasurementCache", "code_fingerprint"]

_SOURCES = {"reference": ("reference_engine", "adapters/reference.py"), "yade": ("adapters/yade",),
            "liggghts": ("adapters/liggghts",)}


def code_fingerprint(engine: str) -> str:
    """SHA-256 (16 hex digits) of the dragbench sources that shape an engine's results: the reference engine
    and its adapter, or the YADE / LIGGGHTS adapter (input writers, drivers, parsers).  Part of every cache
    key, so that a changed kernel or adapter is measured afresh although its version string did not change."""
    root = Path(__file__).resolve().parents[2]
    h = hashlib.sha256()
    for rel in _SOURCES.get(engine, ()) + ("adapters/scene.py", "adapters/base.py"):
        path = root / rel
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        for f in files:
            if f.exists():
                h.update(str(f.relative_to(root)).encode())
                h.update(f.read_bytes())
    return h.hexdigest()[:16]


def cache_key(**parts) -> str:
    """SHA-256 (24 hex digits) of the JSON of ``parts`` (keys sorted; non-JSON values by ``str``)."""
    text = json.dumps(parts, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


class MeasurementCache:
    """``<root>/<key[:2]>/<key>.json``; ``root = None`` disables caching (every lookup misses)."""

    def __init__(self, root: str | Path | None):
        self.root = Path(root) if root is not None else None

    def path(self, key: str) -> Path | None:
        return None if self.root is None else self.root / key[:2] / f"{key}.json"

    def get(self, key: str) -> dict | None:
        path = self.path(key)
        if path is None or not path.exists():
            return None
        try:
            return json.loads(path.read_text())
        except json.JSONDecodeError:
            log.warning("cache entry %s is unreadable; recomputing", path)
            return None

    def put(self, key: str, value: dict) -> dict:
        path = self.path(key)
        if path is not None:
            atomic_write_bytes(path, json.dumps(value, indent=1, default=_jsonable).encode())
        return value


def _jsonable(obj):
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)
