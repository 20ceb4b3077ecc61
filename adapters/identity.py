"""Engine identity and the one rule that builds every cache key.

An artefact (a drag job, a settled bed, a study measurement) may be reused only when the code that made it
is unchanged.  :class:`EngineIdentity` names that code: the engine, the version its binary reports, the
result-relevant options it was configured with, and a fingerprint of dragbench's own sources that shape
its results (the adapter's package and the shared adapter modules; for the reference engine also
``reference_engine/*.py``).  :func:`cache_key` hashes an identity together with whatever else determines
the artefact, and is the only function that makes cache keys.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["EngineIdentity", "cache_key", "is_cache_key", "source_fingerprint", "COMMON_SOURCES", "ADAPTERS_DIR"]

ADAPTERS_DIR = Path(__file__).resolve().parent
#: adapter modules every engine's results pass through (scene contract, run template, result files, policy)
COMMON_SOURCES: tuple[Path, ...] = tuple(ADAPTERS_DIR / name for name in
                                         ("base.py", "scene.py", "result.py", "errors.py", "formats.py", "files.py",
                                          "policy.py"))
FINGERPRINT_DIGITS = 16
KEY_DIGITS = 24


@dataclass(frozen=True)
class EngineIdentity:
    """What made a result: engine name, binary version, result-relevant options, source fingerprint.

    ``options`` is a JSON-able dict (precision, closest, mpi_ranks, threads, ...); options that cannot
    change a result (timeout, progress bars) are left out so that they never invalidate a cache.
    """
    name: str
    version: str
    options: dict = field(default_factory=dict)
    source_fingerprint: str = ""

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "EngineIdentity":
        return cls(str(d["name"]), str(d["version"]), dict(d.get("options", {})), str(d.get("source_fingerprint", "")))

    def describe(self) -> str:
        opts = ", ".join(f"{k}={v}" for k, v in sorted(self.options.items()))
        return f"{self.name} {self.version} [{opts}] sources {self.source_fingerprint}"


def _files(paths) -> list[Path]:
    out = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            out += sorted(f for f in p.rglob("*.py") if "__pycache__" not in f.parts)
        elif p.exists():
            out.append(p)
    return sorted(set(out))


def source_fingerprint(paths) -> str:
    """First 16 hex digits of SHA-256 over the ``*.py`` files under ``paths`` (files or directories).

    Each file contributes its name relative to the common root and its bytes, so renaming, editing, adding
    or removing a source changes the fingerprint.  Read afresh on every call (a few hundred kB), so an
    edit made while a long-lived process runs is seen.
    """
    files = _files(paths)
    root = ADAPTERS_DIR.parent
    h = hashlib.sha256()
    for f in files:
        try:
            name = str(f.resolve().relative_to(root))
        except ValueError:
            name = f.name
        h.update(name.encode())
        h.update(b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:FINGERPRINT_DIGITS]


def _default(obj):
    import numpy as np

    if isinstance(obj, EngineIdentity):
        return obj.to_dict()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return dataclasses.asdict(obj)
    if isinstance(obj, (set, frozenset)):
        return sorted(obj, key=str)
    return str(obj)


def cache_key(kind: str, identity: EngineIdentity | None, **parts) -> str:
    """SHA-256 (24 hex digits) of ``kind``, the engine ``identity`` (or None) and ``parts``.

    The one way every cache key in dragbench is made (drag jobs, settled beds, study measurements).
    ``parts`` are serialised as sorted-key JSON (NumPy scalars and arrays as numbers, dataclasses as
    dicts, anything else by ``str``), so equal inputs give equal keys in every process.
    """
    if not kind or not isinstance(kind, str):
        raise ValueError(f"kind = {kind!r}: must be a non-empty string naming the artefact")
    if identity is not None and not isinstance(identity, EngineIdentity):
        raise TypeError(f"identity = {identity!r}: must be an EngineIdentity or None")
    payload = {"kind": kind, "identity": identity.to_dict() if identity else None, "parts": parts}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), default=_default)
    return hashlib.sha256(text.encode()).hexdigest()[:KEY_DIGITS]


def is_cache_key(text) -> bool:
    """Whether ``text`` is a key as :func:`cache_key` makes them: exactly KEY_DIGITS lowercase hexadecimal
    digits.  A key read back from a file names a directory (``jobs/<key>``, ``beds/<key>``), so anything
    else — ``"../../x"``, a slash, an empty string — must be refused before it is joined to a path."""
    return isinstance(text, str) and len(text) == KEY_DIGITS and all(c in "0123456789abcdef" for c in text)
