"""The whole state of a reference-engine run between two steps, and its file format.

A run resumed from a :class:`RunState` continues bit for bit as if it had never stopped: the record holds
everything :func:`reference_engine.simulation.simulate` carries from one step to the next — positions,
velocities, spins and periodic image counters; the pair list exactly as ordered (i, j and the slab blocks of
a threaded run, see ``neighbours.slab_order``) with its tangential history; the plane history; the positions
at the last list build; the force/torque/contact accumulators of the current state (the next step's opening
half kick uses them); the step counter (sample, snapshot and check phases follow from it); the rebuild
count; the rows and snapshots recorded so far; and the blow-up check's kinetic-energy limit, computed once
at the start of the run.  There is no random state: the kernel draws no random numbers.

What a state may be resumed into is checked twice: :func:`mismatch` compares the run options (step count,
cadences, recorded quantities, thread count, precision) and a fingerprint of the system's fixed parameters
(:func:`system_fingerprint`: radii, masses, roles, material tables, planes, box, contact-law switches, Δt,
skin); the file format (:func:`encode` / :func:`decode`) carries the caller's identity (scene hash, engine
identity, ...) and a SHA-256 digest of every array and of the metadata, so a damaged or foreign file is
refused with :class:`DamagedCheckpoint` instead of being resumed.

File format: one uncompressed ``.npz``; arrays under their field names (absent effects — no spins, no
friction, no planes — are absent entries, and come back as None), the recorded rows column by column as
``row.<column>``, snapshots stacked as ``snapshot.<name>``, and ``meta`` (UTF-8 JSON: format version,
scalars, column types, identity, digest).  Writing it atomically is the caller's job (adapters/checkpoints.py).
"""
from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import zipfile
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

__all__ = ["RunState", "Checkpointing", "DamagedCheckpoint", "CheckpointMismatch", "encode", "decode",
           "mismatch", "system_fingerprint", "FORMAT_VERSION"]

FORMAT_VERSION = 1

#: System fields that change during a run (restored from the state); every other field is fixed and enters
#: :func:`system_fingerprint`
DYNAMIC_FIELDS = ("pos", "vel", "omega", "images")

#: RunState array fields, each optional (None when the run has no such term)
ARRAYS = ("pos", "vel", "omega", "images", "force", "torque", "contacts", "pair_i", "pair_j", "blocks",
          "history", "built_at", "plane_history")
#: RunState scalar fields
SCALARS = ("step", "rebuilds", "limit_ke", "wall_time", "sampling_time")


class DamagedCheckpoint(Exception):
    """A checkpoint that must not be resumed: unreadable, truncated, edited (digest mismatch), of another
    format version, or made for another identity (``why`` says which)."""

    def __init__(self, name: str, why: str):
        self.name, self.why = str(name), why
        super().__init__(f"{name}: {why}")

    def __reduce__(self):
        return type(self), (self.name, self.why)


class CheckpointMismatch(ValueError):
    """A run state offered to a run it does not belong to (another system, step count, cadence, thread
    count or precision); raised by ``simulate`` before anything runs."""


@dataclass
class RunState:
    """Everything a run carries from one step to the next (see the module doc); arrays in the run's dtype."""
    pos: np.ndarray
    vel: np.ndarray
    omega: np.ndarray | None
    images: np.ndarray
    force: np.ndarray
    torque: np.ndarray | None
    contacts: np.ndarray
    pair_i: np.ndarray
    pair_j: np.ndarray
    blocks: np.ndarray
    history: np.ndarray | None
    built_at: np.ndarray
    plane_history: np.ndarray | None
    step: int                       #: steps done
    rebuilds: int
    limit_ke: float                 #: the blow-up check's kinetic-energy limit [J] (inf: check off)
    wall_time: float                #: wall seconds of the run so far, every attempt together
    sampling_time: float            #: of those, the seconds since the first chunk of steps (what a timeout counts)
    rows: list = field(default_factory=list)
    snapshots: dict = field(default_factory=lambda: {"times": [], "positions": [], "velocities": []})
    options: dict = field(default_factory=dict)    #: the run options it belongs to (see ``simulate``)
    system: str = ""                                #: :func:`system_fingerprint` of the system it belongs to

    @property
    def time(self) -> float:
        """Simulated time reached [s]: steps done × Δt."""
        return float(self.step * self.options.get("dt", math.nan))


@dataclass(frozen=True)
class Checkpointing:
    """How ``simulate`` hands out its state: ``write(state)`` is called at a step boundary (after the
    samples, snapshots and checks due there) once ``every_steps`` steps or ``every_seconds`` wall seconds have
    passed since the start or the last write (0: that rule off), never at the run's last step.  A step
    cadence puts a chunk boundary at each multiple of ``every_steps``; that does not change the result (a
    split step sequence gives the same bits, see ``integrate.run_steps``)."""
    write: Callable[[RunState], None]
    every_steps: int = 0
    every_seconds: float = 0.0

    def __post_init__(self):
        if not callable(self.write):
            raise ValueError(f"write = {self.write!r}: must be a callable taking a RunState")
        if isinstance(self.every_steps, bool) or int(self.every_steps) != self.every_steps or self.every_steps < 0:
            raise ValueError(f"every_steps = {self.every_steps!r}: must be a whole number of steps >= 0 (0: off)")
        if not (isinstance(self.every_seconds, (int, float)) and math.isfinite(self.every_seconds)
                and self.every_seconds >= 0):
            raise ValueError(f"every_seconds = {self.every_seconds!r}: must be a finite number of seconds >= 0 "
                             "(0: off)")

    def due(self, steps: int, seconds: float) -> bool:
        """Whether a write is due ``steps`` steps and ``seconds`` wall seconds after the last one."""
        return bool((self.every_steps and steps >= self.every_steps)
                    or (self.every_seconds and seconds >= self.every_seconds))


def system_fingerprint(system) -> str:
    """SHA-256 of a System's fixed fields (every dataclass field but :data:`DYNAMIC_FIELDS`, in declaration
    order), plus whether it has spins: two systems with equal fingerprints run the same physics."""
    h = hashlib.sha256()
    for f in dataclasses.fields(system):
        if f.name in DYNAMIC_FIELDS:
            continue
        value = getattr(system, f.name)
        h.update(f.name.encode() + b"\0")
        if isinstance(value, np.ndarray):
            h.update(f"{value.dtype.str}{value.shape}".encode())
            h.update(np.ascontiguousarray(value).tobytes())
        else:
            h.update(repr(value).encode())
        h.update(b"\0")
    h.update(b"omega" if system.omega is not None else b"no omega")
    return h.hexdigest()


def _plain(value):
    """``value`` as it reads back from JSON (tuples as lists, NumPy scalars as numbers)."""
    return json.loads(json.dumps(_jsonable(value)))


def mismatch(state: RunState, system, options: dict) -> str:
    """Why ``state`` cannot be resumed by a run of ``system`` with ``options`` ('' when it can)."""
    ours, theirs = _plain(options), _plain(state.options)
    for name in sorted(set(ours) | set(theirs)):
        if ours.get(name) != theirs.get(name):
            return (f"the state was saved by a run with {name} = {theirs.get(name)!r}, this run has "
                    f"{name} = {ours.get(name)!r}")
    if state.system != system_fingerprint(system):
        return "the state belongs to another system (radii, masses, materials, box, planes or contact law differ)"
    if state.step > options.get("n_steps", state.step):
        return f"the state is at step {state.step}, past the run's {options['n_steps']} steps"
    return ""


# ----------------------------------------------------------------------------------------------- file format
def _digest(arrays: dict[str, np.ndarray], meta: dict) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = arrays[name]
        h.update(f"{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(json.dumps(meta, sort_keys=True, separators=(",", ":")).encode())
    return h.hexdigest()


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def encode(state: RunState, identity: dict) -> bytes:
    """The ``.npz`` bytes of ``state`` for the owner ``identity`` (a JSON-able dict), digest included."""
    arrays = {name: np.asarray(getattr(state, name)) for name in ARRAYS if getattr(state, name) is not None}
    columns = list(state.rows[0]) if state.rows else []
    kinds = {}
    for c in columns:
        sample = state.rows[0][c]
        kinds[c] = "int" if isinstance(sample, (int, np.integer)) and not isinstance(sample, bool) else "float"
        arrays[f"row.{c}"] = np.array([r[c] for r in state.rows], np.int64 if kinds[c] == "int" else np.float64)
    snaps = state.snapshots or {}
    if snaps.get("times"):
        for name, values in snaps.items():
            arrays[f"snapshot.{name}"] = np.asarray(values)
    limit = state.limit_ke
    meta = {"format_version": FORMAT_VERSION, "identity": _jsonable(identity),
            **{s: getattr(state, s) for s in SCALARS if s != "limit_ke"},
            "limit_ke": "inf" if limit == math.inf else float(limit),    # JSON has no infinity
            "columns": columns, "column_kinds": kinds, "options": _jsonable(state.options), "system": state.system,
            "snapshot_names": sorted(snaps) if snaps.get("times") else []}
    meta["digest"] = _digest(arrays, meta)
    buf = io.BytesIO()
    np.savez(buf, meta=np.frombuffer(json.dumps(meta).encode(), np.uint8), **arrays)
    return buf.getvalue()


def decode(data: bytes, identity: dict | None, name: str = "checkpoint") -> RunState:
    """The RunState in ``data`` (bytes of :func:`encode`); DamagedCheckpoint naming ``name`` and why when the
    bytes are unreadable or truncated, the digest disagrees, the format version is another, or (unless
    ``identity`` is None) it was made for another identity."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zipfile.LargeZipFile) as exc:
        raise DamagedCheckpoint(name, f"unreadable ({type(exc).__name__}: {exc})") from None
    if "meta" not in arrays:
        raise DamagedCheckpoint(name, "has no metadata (not a reference-engine checkpoint)")
    try:
        meta = json.loads(arrays.pop("meta").tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DamagedCheckpoint(name, f"unreadable metadata ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format_version") != FORMAT_VERSION:
        version = meta.get("format_version") if isinstance(meta, dict) else None
        raise DamagedCheckpoint(name, f"format version {version!r}, this dragbench reads {FORMAT_VERSION}")
    digest = meta.pop("digest", None)
    if digest != _digest(arrays, meta):
        raise DamagedCheckpoint(name, "digest mismatch (edited or damaged)")
    if identity is not None and meta["identity"] != _jsonable(identity):
        theirs, ours = meta["identity"], _jsonable(identity)
        differ = sorted(k for k in set(theirs) | set(ours) if theirs.get(k) != ours.get(k))
        raise DamagedCheckpoint(name, f"made for another run ({', '.join(differ)} differ)")
    try:
        columns, kinds = meta["columns"], meta["column_kinds"]
        count = len(arrays[f"row.{columns[0]}"]) if columns else 0
        cast = {c: (int if kinds[c] == "int" else float) for c in columns}
        values = {c: arrays[f"row.{c}"].tolist() for c in columns}      # Python ints and floats, exactly
        rows = [{c: cast[c](values[c][k]) for c in columns} for k in range(count)]
        snapshots = {"times": [], "positions": [], "velocities": []}
        for s in meta["snapshot_names"]:
            stacked = arrays[f"snapshot.{s}"]
            snapshots[s] = stacked.tolist() if s == "times" else list(stacked)
        limit = math.inf if meta["limit_ke"] == "inf" else float(meta["limit_ke"])
        return RunState(**{a: arrays.get(a) for a in ARRAYS},
                        step=int(meta["step"]), rebuilds=int(meta["rebuilds"]), limit_ke=limit,
                        wall_time=float(meta["wall_time"]), sampling_time=float(meta["sampling_time"]),
                        rows=rows, snapshots=snapshots, options=meta["options"], system=meta["system"])
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise DamagedCheckpoint(name, f"incomplete ({type(exc).__name__}: {exc})") from None
