"""A content-addressed cache of study measurements: one JSON file per key, written atomically.

Keys come from :func:`adapters.identity.cache_key` (the engine's identity — name, version, options and
a fingerprint of its dragbench sources — plus the scene's ``content_hash`` and what is measured), so a
changed scene, engine or adapter never reuses a stale number.
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

from adapters.files import DamagedArtefact, atomic_write_json, quarantine, read_sealed_json, seal

log = logging.getLogger(__name__)

__all__ = ["MeasurementCache"]

class MeasurementCache:
    """``<root>/<key[:2]>/<key>.json``; ``root = None`` disables caching (every lookup misses).

    Each entry holds ``{"value": ..., "key": ..., "checksum": ...}``: an unreadable, edited or misplaced
    entry is reported (one line with its path), moved aside and recomputed.
    """

    def __init__(self, root: str | Path | None):
        self.root = Path(root) if root is not None else None

    def path(self, key: str) -> Path | None:
        return None if self.root is None else self.root / key[:2] / f"{key}.json"

    def get(self, key: str) -> dict | None:
        path = self.path(key)
        if path is None or not path.exists():
            return None
        try:
            return read_sealed_json(path, key)["value"]
        except (DamagedArtefact, KeyError) as exc:
            quarantine(path, getattr(exc, "why", "no value"))
            return None

    def put(self, key: str, value: dict) -> dict:
        path = self.path(key)
        if path is not None:
            atomic_write_json(path, seal({"value": json.loads(json.dumps(value, default=_jsonable))}, key), indent=1)
        return value


def _jsonable(obj):
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)
