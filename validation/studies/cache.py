"""A content-addressed cache of study measurements: one JSON file per key, written atomically.

Keys come from :func:`adapters.identity.cache_key` (the engine's identity — name, version, options and
a fingerprint of its dragbench sources — plus the scene's ``content_hash`` and what is measured), so a
changed scene, engine or adapter never reuses a stale number.
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

from adapters.scene import atomic_write_bytes

log = logging.getLogger(__name__)

__all__ = ["MeasurementCache"]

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
