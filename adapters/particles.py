"""Particles in and out of dragbench: the files DEM users already have, and files ParaView and OVITO open.

Import (each gives a :class:`ParticleTable`; :meth:`ParticleTable.to_particles` turns it into the Scene's
:class:`~adapters.scene.Particles` with roles and materials chosen per file type by a type map):

- :func:`read_lammps_data`: a LAMMPS or LIGGGHTS ``read_data`` file of ``atom_style granular`` or ``sphere``
  (Atoms ``id type diameter density x y z [ix iy iz]``, optional Velocities ``id vx vy vz wx wy wz``), as
  ``write_data`` writes it; image flags unwrap the positions, the box becomes the table's box;
- :func:`read_yade_text`: YADE's ``yade.export.textExt`` file (``#format x_y_z_r`` or ``x_y_z_r_matId``,
  the matId column becoming the type);
- :func:`read_csv`: a CSV with a header, a stated column map (field → column name) and a length unit.

Lengths are converted to metres with ``length_unit`` (m, cm, mm, um); velocities are taken in length_unit/s
and angular velocities in rad/s.

Export (:func:`export_frames`, or :func:`export_result` for an engine's Result): VTK XML unstructured grids
(one ``.vtu`` per frame, inline binary float64, with point arrays radius, velocity, angular_velocity, role, material, contacts, id,
and the step and time as field data) tied together by a ``.pvd`` time series, and LAMMPS dump text
(``ITEM: ATOMS id type x y z radius vx vy vz omegax omegay omegaz contacts role``), the format OVITO reads.
Every file is written atomically (:mod:`adapters.files`).

A bad file or argument is a one-line :class:`ParticleFileError` naming the file, the key (a line or column),
the value and what is allowed.

What a reader accepts (:func:`read_text_file`): a regular file (never a FIFO, a device or a /proc or /sys
pseudo-file, which reports no size), of 1 byte to :data:`MAX_PARTICLE_FILE_BYTES`, read at most that far;
particle types and matIds finite whole numbers in range (LAMMPS types 1..the header's ``atom types``, YADE
matIds and CSV types 0..2³¹−1), atom ids whole and > 0, image flags whole with |i| ≤ :data:`MAX_IMAGE`,
each data-file section once.  Values quoted in errors are cut to 40 printable characters.
"""
from __future__ import annotations

import contextlib
import contextvars
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np

from .files import atomic_write_text, read_bounded_text
from .scene import Domain, Particles, Plane, Role, SceneError, near_pairs

log = logging.getLogger(__name__)

__all__ = ["ParticleFileError", "ParticleTable", "LENGTH_UNITS", "MAX_PARTICLE_FILE_BYTES", "MAX_IMAGE", "MAX_TYPE",
           "read_text_file", "unquoted", "NOT_QUOTED", "read_lammps_data", "read_yade_text", "read_csv",
           "read_particles", "FORMATS", "Frame", "contact_counts", "frames_of_result", "write_vtu", "write_pvd",
           "write_lammps_dump", "export_frames", "export_result", "EXPORT_FORMATS"]

#: length unit name → metres
LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6}
#: the largest particle file read: 5·10⁶ grains at ~100 bytes each (a 10-number Atoms row and a 7-number
#: Velocities row at full precision), 100× the largest bed dragbench runs (52k grains, benchmarks/README.md)
MAX_PARTICLE_FILE_BYTES = 512 * 2**20
#: image flags as LAMMPS stores them: 10 bits per axis in its default ``imageint`` (``IMGMAX = 512`` in
#: LAMMPS' src/lmptype.h), so a write_data file holds |i| <= 512
MAX_IMAGE = 512
#: the largest particle type or matId taken (a C int, what LAMMPS and YADE keep them in)
MAX_TYPE = 2**31 - 1
ROLE_NAMES = {r.name.lower(): r for r in Role}


class ParticleFileError(SceneError):
    """A bad particle file or import argument: ``<file>: <key> = <value>: <allowed>`` on one line."""

    def __init__(self, path, key: str, value, allowed: str):
        self.path, self.key = str(path), key
        super().__init__(f"{path}: {key}", value, allowed)

    def __reduce__(self):
        return type(self), (self.path, self.key, self.value, self.allowed)


#: False inside :func:`unquoted`: errors then quote nothing of a file's content
_QUOTE = contextvars.ContextVar("dragbench_quote_file_content", default=True)
NOT_QUOTED = "(not quoted: a file outside the scene file's directory)"


@contextlib.contextmanager
def unquoted():
    """Read a file whose content no error may echo (one outside the scene file's directory, e.g. a
    ``/etc`` file a scene names with ``particles.allow_outside_dir = true``): a ParticleFileError raised
    inside keeps its file, key and rule, but its value, and any file text in its rule, read
    :data:`NOT_QUOTED` (what the reader found wrong about the file itself, key ``file`` — a FIFO, its size,
    a byte that is not UTF-8 — is not content and is kept)."""
    token = _QUOTE.set(False)
    try:
        yield
    except ParticleFileError as exc:
        if exc.key == "file":
            raise
        raise type(exc)(exc.path, exc.key, NOT_QUOTED, exc.allowed) from None
    finally:
        _QUOTE.reset(token)


def _snippet(text) -> str:
    """At most 40 characters of file content for an error, non-printable ones as ``?`` (none inside
    :func:`unquoted`)."""
    if not _QUOTE.get():
        return NOT_QUOTED
    text = str(text)
    return "".join(c if c.isprintable() else "?" for c in text[:40]) + ("..." if len(text) > 40 else "")


def read_text_file(path: str | os.PathLike, limit: int | None = None, what: str = "particle file",
                   error=None) -> str:
    """The text of ``path`` read boundedly (:func:`adapters.files.read_bounded_text`), with the particle readers'
    defaults: at most ``limit`` bytes (default :data:`MAX_PARTICLE_FILE_BYTES`), anything else a one-line
    ``error`` (default :class:`ParticleFileError`) on key ``file``."""
    return read_bounded_text(path, MAX_PARTICLE_FILE_BYTES if limit is None else limit, what,
                             error or ParticleFileError)


def _whole(path, key: str, values, lo: int, hi: int, what: str) -> np.ndarray:
    """``values`` as int64 when every one is a finite whole number in [lo, hi]; else a ParticleFileError
    naming the first bad one (NaN, inf, 1.7, −3 and 1e30 never reach the int cast)."""
    values = np.asarray(values, float)
    bad = ~(np.isfinite(values) & (values == np.round(values)) & (values >= lo) & (values <= hi))
    if bad.any():
        k = int(np.argmax(bad))
        raise ParticleFileError(path, f"particle {k + 1} {key}", float(values[k]), f"{what} are whole numbers {lo}..{hi}")
    return values.astype(np.int64)


def _scale(path, length_unit: str) -> float:
    if length_unit not in LENGTH_UNITS:
        raise ParticleFileError(path, "length_unit", length_unit, f"allowed: {', '.join(LENGTH_UNITS)}")
    return LENGTH_UNITS[length_unit]


@dataclass(frozen=True, eq=False)
class ParticleTable:
    """Particles read from a file, in SI units, before roles and materials are chosen.

    ``types`` holds the file's own particle type (LAMMPS atom type, YADE matId, a CSV column; 1 when the file
    has none); ``density`` the file's per-particle density when it has one (LAMMPS/LIGGGHTS data files);
    ``box`` the file's (lower, upper) box when it has one.
    """
    positions: np.ndarray
    radii: np.ndarray
    types: np.ndarray
    velocities: np.ndarray
    angular_velocities: np.ndarray
    source: str
    density: np.ndarray | None = None
    box: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None

    def __len__(self) -> int:
        return len(self.radii)

    def to_particles(self, roles: Mapping[int, str | Role] | None = None,
                     materials: Mapping[int, int] | None = None) -> Particles:
        """The Scene's Particles: ``roles`` maps a file type to free/frozen/kinematic (default free) and
        ``materials`` a file type to an index into the scene's materials (default 0).  A map naming a type
        the file does not hold is an error (a typo would silently leave every particle free)."""
        present = set(np.unique(self.types).tolist())
        role = np.full(len(self), int(Role.FREE), np.int64)
        material = np.zeros(len(self), np.int64)
        for key, mapping, convert in (("roles", roles, self._role), ("materials", materials, self._material)):
            for t, value in (mapping or {}).items():
                if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or int(t) not in present:
                    raise ParticleFileError(self.source, f"{key}[{t!r}]", value,
                                            f"types in the file are {sorted(present)}")
                (role if key == "roles" else material)[self.types == int(t)] = convert(t, value)
        return Particles(self.positions, self.radii, material=material, role=role, velocities=self.velocities,
                         angular_velocities=self.angular_velocities)

    def _role(self, t, value) -> int:
        if isinstance(value, Role):
            return int(value)
        if value not in ROLE_NAMES:
            raise ParticleFileError(self.source, f"roles[{t}]", value, f"allowed: {', '.join(ROLE_NAMES)}")
        return int(ROLE_NAMES[value])

    def _material(self, t, value) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ParticleFileError(self.source, f"materials[{t}]", value, "must be a material index >= 0")
        return int(value)


def _table(path, positions, radii, types, velocities=None, omega=None, density=None, box=None) -> ParticleTable:
    n = len(radii)
    zeros = np.zeros((n, 3))
    table = ParticleTable(np.asarray(positions, float), np.asarray(radii, float), np.asarray(types, np.int64),
                          zeros if velocities is None else np.asarray(velocities, float),
                          zeros.copy() if omega is None else np.asarray(omega, float), str(path),
                          None if density is None else np.asarray(density, float), box)
    if n == 0:
        raise ParticleFileError(path, "particles", 0, "the file holds no particles")
    bad = ~(np.isfinite(table.radii) & (table.radii > 0))
    if bad.any():
        k = int(np.argmax(bad))
        raise ParticleFileError(path, f"particle {k + 1} radius", float(table.radii[k]), "must be finite and > 0")
    for name in ("positions", "velocities", "angular_velocities"):
        arr = getattr(table, name)
        if not np.all(np.isfinite(arr)):
            k = int(np.argwhere(~np.isfinite(arr))[0][0])
            raise ParticleFileError(path, f"particle {k + 1} {name}", arr[k].tolist(), "must be finite")
    return table


# ----------------------------------------------------------------------------------------------- LAMMPS data
def read_lammps_data(path: str | os.PathLike, length_unit: str = "m") -> ParticleTable:
    """A LAMMPS/LIGGGHTS data file of atom_style granular or sphere (``write_data`` output).

    Atoms rows are ``id type diameter density x y z [ix iy iz]`` (a trailing ``# comment`` ignored); the
    radius is diameter/2; image flags unwrap x by ix·(xhi − xlo); rows are returned in id order.  The
    Velocities section (``id vx vy vz wx wy wz``) is optional.  Other sections (Masses, Pair Coeffs, ...)
    are skipped.  Units: LAMMPS ``units si`` when ``length_unit`` is m (velocities scale with it)."""
    path = Path(path)
    scale = _scale(path, length_unit)
    lines = read_text_file(path, what="LAMMPS data file").splitlines()
    count = n_types = None
    bounds = {}
    k = 1                                                     # line 1 is the title
    while k < len(lines):
        text = lines[k].split("#")[0].strip()
        if not text:
            k += 1
            continue
        if text[0].isalpha():                                 # the first section name ends the header
            break
        words = text.split()
        if text.endswith("atoms"):
            count = _int(path, k, words[0])
        elif text.endswith("atom types"):
            n_types = _int(path, k, words[0])
        elif text.endswith("xy xz yz"):
            raise ParticleFileError(path, f"line {k + 1}", _snippet(text), "a triclinic box is not supported (orthogonal only)")
        elif text[-7:] in ("xlo xhi", "ylo yhi", "zlo zhi"):
            bounds[text[-7]] = (_float(path, k, words[0]), _float(path, k, words[1]))
        k += 1
    if count is None:
        raise ParticleFileError(path, "header", "no 'N atoms' line", "a read_data file states its atom count")
    missing = [a for a in "xyz" if a not in bounds]
    if missing:
        raise ParticleFileError(path, "header", f"no {missing[0]}lo {missing[0]}hi line", "the box needs all three axes")
    sections = _sections(path, lines, k)
    if "Atoms" not in sections:
        raise ParticleFileError(path, "Atoms", "missing", "a read_data file needs an Atoms section")
    style, start, rows = sections["Atoms"]
    if style not in ("", "granular", "sphere"):
        raise ParticleFileError(path, "Atoms", _snippet(f"# {style}"), "allowed atom styles: granular, sphere")
    atoms = _rows(path, start, rows, count, (7, 10), "Atoms")
    lo = np.array([bounds[a][0] for a in "xyz"])
    hi = np.array([bounds[a][1] for a in "xyz"])
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
        raise ParticleFileError(path, "header", f"box {lo.tolist()} .. {hi.tolist()}", "needs finite lo < hi on every axis")
    order = np.argsort(atoms[:, 0], kind="stable")
    atoms = atoms[order]
    ids = atoms[:, 0]
    _whole(path, "id", ids, 1, 2**63 - 1024, "atom ids")
    if len(np.unique(ids)) != len(ids):
        raise ParticleFileError(path, "Atoms", "repeated atom id", "each id once")
    types = _whole(path, "type", atoms[:, 1], 1, n_types if n_types is not None else MAX_TYPE,
                   "atom types (1..the header's atom types)" if n_types is not None else "atom types")
    density = atoms[:, 3]
    if not np.all(np.isfinite(density) & (density > 0)):
        k = int(np.argmax(~(np.isfinite(density) & (density > 0))))
        raise ParticleFileError(path, f"particle {k + 1} density", float(density[k]), "must be finite and > 0")
    stored = atoms[:, 4:7]
    # write_data writes each centre inside the box (the image flags carry the rest); LAMMPS' read_data maps
    # a centre back across a periodic face, so up to a box length beyond it is taken, anything farther is
    # another file's (or another unit's) coordinates
    far = ~np.isfinite(stored) | (stored < lo - (hi - lo)) | (stored > hi + (hi - lo))
    if far.any():
        k = int(np.argwhere(far)[0][0])
        raise ParticleFileError(path, f"particle {k + 1} position", stored[k].tolist(),
                                f"lies more than a box length outside the file's box {lo.tolist()} .. {hi.tolist()}")
    positions = stored.copy()
    if atoms.shape[1] == 10:
        images = atoms[:, 7:10]
        bad = ~(np.isfinite(images) & (images == np.round(images)) & (np.abs(images) <= MAX_IMAGE))
        if bad.any():
            k = int(np.argwhere(bad)[0][0])
            raise ParticleFileError(path, f"particle {k + 1} image flags", images[k].tolist(),
                                    f"are whole numbers with |i| <= {MAX_IMAGE} (LAMMPS' imageint)")
        positions += images * (hi - lo)
    velocities = omega = None
    if "Velocities" in sections:
        _, vstart, vrows = sections["Velocities"]
        vel = _rows(path, vstart, vrows, count, (7,), "Velocities")
        vel = vel[np.argsort(vel[:, 0], kind="stable")]
        if np.any(vel[:, 0] != ids):
            raise ParticleFileError(path, "Velocities", "ids", "must list the same atom ids as Atoms")
        velocities, omega = vel[:, 1:4] * scale, vel[:, 4:7]
    return _table(path, positions * scale, atoms[:, 2] * 0.5 * scale, types, velocities, omega,
                  density=density / scale ** 3,
                  box=(tuple(float(x) for x in lo * scale), tuple(float(x) for x in hi * scale)))


def _int(path, k, word) -> int:
    try:
        return int(word)
    except ValueError:
        raise ParticleFileError(path, f"line {k + 1}", _snippet(word), "must be a whole number") from None


def _float(path, k, word) -> float:
    try:
        return float(word)
    except ValueError:
        raise ParticleFileError(path, f"line {k + 1}", _snippet(word), "must be a number") from None


def _sections(path, lines, k) -> dict[str, tuple[str, int, list[tuple[int, str]]]]:
    """name → (style comment, header line index, [(line index, text)]) for each body section."""
    out = {}
    name = None
    while k < len(lines):
        raw = lines[k]
        text = raw.split("#")[0].strip()
        if text and text[0].isalpha():
            name = text
            if name in out:
                raise ParticleFileError(path, f"line {k + 1}", _snippet(name),
                                        f"a second {_snippet(name)} section (the first is at line {out[name][1] + 1}); "
                                        "each section once")
            style = raw.split("#", 1)[1].strip() if "#" in raw else ""
            out[name] = (style, k, [])
        elif text:
            if name is None:
                raise ParticleFileError(path, f"line {k + 1}", _snippet(text), "expected a section name (Atoms, Velocities)")
            out[name][2].append((k, text))
        k += 1
    return out


def _rows(path, start, rows, count, widths, section) -> np.ndarray:
    if len(rows) != count:
        raise ParticleFileError(path, section, f"{len(rows)} rows", f"the header states {count} atoms")
    width = len(rows[0][1].split())
    if width not in widths:
        raise ParticleFileError(path, f"line {rows[0][0] + 1}", _snippet(rows[0][1]),
                                f"{section} rows have {' or '.join(map(str, widths))} columns (atom_style granular/sphere)")
    data = np.empty((count, width))
    for r, (k, text) in enumerate(rows):
        words = text.split()
        if len(words) != width:
            raise ParticleFileError(path, f"line {k + 1}", _snippet(text), f"every {section} row has {width} columns")
        data[r] = [_float(path, k, w) for w in words]
    return data


# ----------------------------------------------------------------------------------------------- YADE textExt
_YADE_FORMATS = {"x_y_z_r": 4, "x_y_z_r_matId": 5}


def read_yade_text(path: str | os.PathLike, length_unit: str = "m") -> ParticleTable:
    """A ``yade.export.textExt`` file: first line ``#format x_y_z_r`` (or ``x_y_z_r_matId``), then one sphere
    per line.  YADE prints 6 significant digits, so centres and radii carry that precision.  matId becomes
    the type (1 when absent); textExt stores no velocities, so they are zero."""
    path = Path(path)
    scale = _scale(path, length_unit)
    lines = read_text_file(path, what="YADE textExt file").splitlines()
    head = lines[0].strip() if lines else ""
    fmt = head[len("#format"):].strip() if head.startswith("#format") else None
    if fmt not in _YADE_FORMATS:
        raise ParticleFileError(path, "line 1", _snippet(head), "must be '#format x_y_z_r' or '#format x_y_z_r_matId'")
    width = _YADE_FORMATS[fmt]
    rows = []
    for k, line in enumerate(lines[1:], start=1):
        text = line.split("#")[0].strip()
        if not text:
            continue
        words = text.split()
        if len(words) != width:
            raise ParticleFileError(path, f"line {k + 1}", _snippet(text), f"format {fmt} has {width} columns")
        rows.append([_float(path, k, w) for w in words])
    data = np.asarray(rows, float).reshape(-1, width)
    types = _whole(path, "matId", data[:, 4], 0, MAX_TYPE, "matIds") if width == 5 else np.ones(len(data), np.int64)
    return _table(path, data[:, :3] * scale, data[:, 3] * scale, types)


# ----------------------------------------------------------------------------------------------- CSV
CSV_FIELDS = ("x", "y", "z", "r", "d", "vx", "vy", "vz", "wx", "wy", "wz", "type")


def read_csv(path: str | os.PathLike, columns: Mapping[str, str] | None = None, length_unit: str = "m") -> ParticleTable:
    """A CSV with a header row.  ``columns`` maps a field (x y z, r or d, optional vx vy vz wx wy wz type) to
    its column name; a field left out is looked up under its own name.  Lengths in ``length_unit``,
    velocities in length_unit/s, angular velocities in rad/s."""
    import io

    import pandas as pd

    path = Path(path)
    scale = _scale(path, length_unit)
    columns = dict(columns or {})
    for field in columns:
        if field not in CSV_FIELDS:
            raise ParticleFileError(path, f"columns.{field}", columns[field], f"fields: {', '.join(CSV_FIELDS)}")
    text = read_text_file(path, what="CSV file")
    try:
        frame = pd.read_csv(io.StringIO(text), skipinitialspace=True)
    except (ValueError, pd.errors.ParserError) as exc:
        raise ParticleFileError(path, "file", "unreadable", f"must be a CSV file with a header "
                                f"({_snippet(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)})") from None
    frame.columns = [str(c).strip() for c in frame.columns]
    header = _snippet(", ".join(frame.columns))

    def column(field: str, required: bool):
        name = columns.get(field, field)
        if name not in frame.columns:
            if required or field in columns:
                raise ParticleFileError(path, f"columns.{field}", name, f"the header has {header}")
            return None
        values = pd.to_numeric(frame[name], errors="coerce").to_numpy(float)
        if np.any(np.isnan(values)):
            k = int(np.argmax(np.isnan(values)))
            raise ParticleFileError(path, f"row {k + 2} column {name}", _snippet(frame[name].iloc[k]), "must be a number")
        return values

    xyz = np.column_stack([column(a, True) for a in "xyz"])
    if "r" in columns or ("d" not in columns and "r" in frame.columns):
        radii = column("r", True)
    elif "d" in columns or "d" in frame.columns:
        radii = 0.5 * column("d", True)
    else:
        raise ParticleFileError(path, "columns.r", "missing", f"give r or d; the header has {header}")

    def triple(names):
        got = [column(a, False) for a in names]
        if all(g is None for g in got):
            return None
        if any(g is None for g in got):
            raise ParticleFileError(path, "columns", f"{'/'.join(names)} partly given", "give all three or none")
        return np.column_stack(got)

    vel, omega = triple(("vx", "vy", "vz")), triple(("wx", "wy", "wz"))
    types = column("type", False)
    if types is not None:
        types = _whole(path, f"column {columns.get('type', 'type')}", types, 0, MAX_TYPE, "types")
    return _table(path, xyz * scale, radii * scale, np.ones(len(xyz), np.int64) if types is None else types,
                  None if vel is None else vel * scale, omega)


#: format name → reader
FORMATS = {"lammps-data": read_lammps_data, "yade-text": read_yade_text, "csv": read_csv}


def read_particles(path: str | os.PathLike, format: str, length_unit: str = "m",
                   columns: Mapping[str, str] | None = None) -> ParticleTable:
    """The reader of ``format`` (lammps-data, yade-text, csv) applied to ``path``."""
    if format not in FORMATS:
        raise ParticleFileError(path, "format", format, f"allowed: {', '.join(FORMATS)}")
    if columns and format != "csv":
        raise ParticleFileError(path, "columns", dict(columns), "a column map applies to csv files only")
    if format == "csv":
        return read_csv(path, columns, length_unit)
    return FORMATS[format](path, length_unit)


# ----------------------------------------------------------------------------------------------- export
@dataclass(frozen=True, eq=False)
class Frame:
    """One instant of the particle state: step, time [s], positions (unwrapped) and velocities (N, 3);
    angular velocities (N, 3) when the engine recorded them at that instant (the initial and final state),
    else None (exported as NaN)."""
    step: int
    time: float
    positions: np.ndarray
    velocities: np.ndarray
    angular_velocities: np.ndarray | None = None


def contact_counts(positions: np.ndarray, radii: np.ndarray, role: np.ndarray, domain: Domain,
                   planes: Iterable[Plane] = ()) -> np.ndarray:
    """Contacts per particle as the engines count them: the spheres j with overlap
    δ = r_i + r_j − |x_i − x_j| > 0 (the paper's Eq. 1, minimum image on periodic axes), pairs of two
    non-free bodies excluded (they exert no force on each other), plus for a free grain the planes with
    r_i − (x_i − p)·n > 0 (planes act on free grains only)."""
    n = len(radii)
    role = np.asarray(role)
    counts = np.zeros(n, np.int64)
    i, j, dist = near_pairs(positions, radii, domain)
    touching = (radii[i] + radii[j] - dist > 0) & ((role[i] == Role.FREE) | (role[j] == Role.FREE))
    np.add.at(counts, i[touching], 1)
    np.add.at(counts, j[touching], 1)
    free = role == Role.FREE
    for plane in planes:
        gap = (positions - np.asarray(plane.point)) @ np.asarray(plane.normal)
        counts += ((radii - gap > 0) & free).astype(np.int64)
    return counts


def frames_of_result(result, scene) -> list[Frame]:
    """The frames a Result holds: the scene's initial state (step 0), each snapshot (``times``, ``positions``,
    ``velocities``) and the final state (``final_*``; merged into the last snapshot when that is the last
    step)."""
    p = scene.particles
    frames = [Frame(0, 0.0, np.asarray(p.positions), np.asarray(p.velocities), np.asarray(p.angular_velocities))]
    snaps = result.snapshots
    if "times" in snaps:
        for t, x, v in zip(snaps["times"], snaps["positions"], snaps["velocities"]):
            frames.append(Frame(int(round(float(t) / scene.dt)), float(t), np.asarray(x), np.asarray(v)))
    steps = int(result.metadata.get("steps", scene.n_steps))
    if "final_positions" in snaps:
        final = Frame(steps, steps * scene.dt, np.asarray(snaps["final_positions"]),
                      np.asarray(snaps["final_velocities"]), np.asarray(snaps["final_angular_velocities"]))
        if frames[-1].step == steps:
            frames[-1] = final
        else:
            frames.append(final)
    return frames


_VTK_TYPES = {"Float64": "<f8", "Int32": "<i4", "Int64": "<i8", "UInt8": "u1"}


def _binary(values, vtk_type: str) -> str:
    """A DataArray body in VTK's inline ``binary`` encoding: base64 of a UInt64 byte count followed by the
    little-endian values (exact, and NaN-safe where VTK's ASCII parser is not)."""
    import base64
    import struct

    raw = np.ascontiguousarray(np.asarray(values).ravel(), dtype=_VTK_TYPES[vtk_type]).tobytes()
    return base64.b64encode(struct.pack("<Q", len(raw)) + raw).decode("ascii")


def _data_array(vtk_type: str, values, name: str | None = None, components: int | None = None,
                tuples: int | None = None) -> str:
    attrs = f'type="{vtk_type}"' + (f' Name="{name}"' if name else "")
    attrs += f' NumberOfComponents="{components}"' if components else ""
    attrs += f' NumberOfTuples="{tuples}"' if tuples else ""
    return f'<DataArray {attrs} format="binary">{_binary(values, vtk_type)}</DataArray>'


def write_vtu(path: str | os.PathLike, frame: Frame, radii, role, material, contacts) -> Path:
    """One frame as a VTK XML UnstructuredGrid (inline binary, float64): a vertex cell per particle, point
    arrays radius, velocity, angular_velocity (NaN where not recorded), role (0 free, 1 frozen,
    2 kinematic), material, contacts and id (0-based scene index); field data TimeValue [s] and step."""
    n = len(radii)
    omega = np.full((n, 3), np.nan) if frame.angular_velocities is None else np.asarray(frame.angular_velocities)
    arrays = [("radius", "Float64", 1, radii), ("velocity", "Float64", 3, frame.velocities),
              ("angular_velocity", "Float64", 3, omega), ("role", "Int32", 1, role),
              ("material", "Int32", 1, material), ("contacts", "Int32", 1, contacts), ("id", "Int64", 1, np.arange(n))]
    point_data = "\n".join("        " + _data_array(t, a, name, c) for name, t, c, a in arrays)
    text = f"""<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64">
  <UnstructuredGrid>
    <FieldData>
      {_data_array("Float64", [frame.time], "TimeValue", tuples=1)}
      {_data_array("Int64", [frame.step], "step", tuples=1)}
    </FieldData>
    <Piece NumberOfPoints="{n}" NumberOfCells="{n}">
      <PointData Scalars="radius" Vectors="velocity">
{point_data}
      </PointData>
      <Points>
        {_data_array("Float64", frame.positions, components=3)}
      </Points>
      <Cells>
        {_data_array("Int64", np.arange(n), "connectivity")}
        {_data_array("Int64", np.arange(1, n + 1), "offsets")}
        {_data_array("UInt8", np.ones(n), "types")}
      </Cells>
    </Piece>
  </UnstructuredGrid>
</VTKFile>
"""
    atomic_write_text(path, text)
    return Path(path)


def write_pvd(path: str | os.PathLike, entries: Iterable[tuple[float, str]]) -> Path:
    """A ParaView ``.pvd`` collection: one DataSet (timestep, file relative to the .pvd) per frame."""
    rows = "\n".join(f'    <DataSet timestep="{float(t)!r}" group="" part="0" file="{name}"/>' for t, name in entries)
    atomic_write_text(path, f'<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                            f"{rows}\n  </Collection>\n</VTKFile>\n")
    return Path(path)


def write_lammps_dump(path: str | os.PathLike, frames: list[Frame], radii, role, material, contacts: list,
                      domain: Domain) -> Path:
    """LAMMPS dump text, one block per frame (``ITEM: TIMESTEP`` ...), 17 significant digits; type is the
    material index + 1; positions unwrapped; omegax..z NaN where the frame has no angular velocities."""
    lo, hi = np.asarray(domain.lower), np.asarray(domain.upper)
    bounds = " ".join("pp" if per else "ff" for per in domain.periodic)
    n = len(radii)
    out = []
    for frame, counts in zip(frames, contacts):
        omega = np.full((n, 3), np.nan) if frame.angular_velocities is None else frame.angular_velocities
        out += ["ITEM: TIMESTEP", str(int(frame.step)), "ITEM: NUMBER OF ATOMS", str(n), f"ITEM: BOX BOUNDS {bounds}"]
        out += [f"{float(lo[a])!r} {float(hi[a])!r}" for a in range(3)]
        out.append("ITEM: ATOMS id type x y z radius vx vy vz omegax omegay omegaz contacts role")
        for i in range(n):
            values = [*frame.positions[i], radii[i], *frame.velocities[i], *omega[i]]
            out.append(f"{i + 1} {int(material[i]) + 1} " + " ".join(repr(float(v)) for v in values)
                       + f" {int(counts[i])} {int(role[i])}")
    atomic_write_text(path, "\n".join(out) + "\n")
    return Path(path)


EXPORT_FORMATS = ("vtk", "dump")


def export_frames(frames: list[Frame], scene, directory: str | os.PathLike, prefix: str = "particles",
                  formats: Iterable[str] = EXPORT_FORMATS) -> list[Path]:
    """Write ``frames`` of ``scene``'s particles into ``directory``: ``<prefix>_<step>.vtu`` + ``<prefix>.pvd``
    (format vtk) and ``<prefix>.dump`` (format dump).  Returns the files written."""
    formats = tuple(formats)
    for f in formats:
        if f not in EXPORT_FORMATS:
            raise ParticleFileError(directory, "formats", f, f"allowed: {', '.join(EXPORT_FORMATS)}")
    frames = list(frames)
    if not frames:
        raise ParticleFileError(directory, "frames", "[]", "give at least one Frame to export")
    directory = Path(directory)
    p = scene.particles
    contacts = [contact_counts(fr.positions, p.radii, p.role, scene.domain, scene.planes) for fr in frames]
    written = []
    if "vtk" in formats:
        width = max(6, len(str(max(fr.step for fr in frames))))
        entries = []
        for fr, counts in zip(frames, contacts):
            name = f"{prefix}_{fr.step:0{width}d}.vtu"
            written.append(write_vtu(directory / name, fr, p.radii, p.role, p.material, counts))
            entries.append((fr.time, name))
        written.append(write_pvd(directory / f"{prefix}.pvd", entries))
    if "dump" in formats:
        written.append(write_lammps_dump(directory / f"{prefix}.dump", frames, p.radii, p.role, p.material, contacts,
                                         scene.domain))
    log.info("exported %d frames of %d particles to %s", len(frames), p.count, directory)
    return written


def export_result(result, scene, directory: str | os.PathLike, prefix: str | None = None,
                  formats: Iterable[str] = EXPORT_FORMATS) -> list[Path]:
    """:func:`export_frames` of :func:`frames_of_result`; the prefix defaults to the engine's name."""
    return export_frames(frames_of_result(result, scene), scene, directory, prefix or result.engine, formats)
