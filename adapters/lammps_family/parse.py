"""Parsers for LAMMPS-style output, shared by the LIGGGHTS and LAMMPS adapters: the screen log and the
``fix print`` tables / ``dump custom`` files their input scripts ask for.

LIGGGHTS is a fork of LAMMPS and both print the same ERROR / WARNING / 'Lost atoms' / 'Loop time' /
'Dangerous builds' lines and write the same tables, so one implementation reads both; only the version
header differs (each adapter's ``parse.parse_version``).  Each function takes text (not a path), so it is
unit-tested on small stored outputs in ``tests/adapters/data/liggghts/`` and ``tests/adapters/data/lammps/``.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["ParseError", "log_errors", "log_warnings", "completed_steps", "atom_count", "dangerous_builds",
           "loop_time", "latest_step", "Box", "boxes", "parse_print_table", "parse_dump", "first_non_finite"]

_ERROR = re.compile(r"^(ERROR.*)$", re.M)
_LOST = re.compile(r"^(.*Lost atoms.*)$", re.M)
_WARNING = re.compile(r"^(WARNING.*)$", re.M)
_ATOMS = re.compile(r"^\s+(\d+) atoms\s*$", re.M)
_DANGEROUS = re.compile(r"^Dangerous builds = (\d+)", re.M)
#: a row of ``thermo_style custom step atoms v_ke``: two integers and a number (nan/inf when the run blows
#: up), nothing else on the line
_THERMO_ROW = re.compile(r"^[ \t]*(\d+)[ \t]+\d+[ \t]+[-+]?(?:\d+\.?\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?"
                         r"|nan|inf)[ \t]*$", re.M)
_LOOP = re.compile(r"^Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps", re.M)


class ParseError(ValueError):
    """An output file is malformed (wrong column count, non-numeric value, missing header)."""


def log_errors(text: str) -> list[str]:
    """Lines that show a failed run: 'ERROR...' lines and any 'Lost atoms' message."""
    found = _ERROR.findall(text) + [line for line in _LOST.findall(text) if not line.startswith("ERROR")]
    return [line.strip() for line in found]


def log_warnings(text: str) -> list[str]:
    """'WARNING...' lines, de-duplicated in order."""
    return list(dict.fromkeys(line.strip() for line in _WARNING.findall(text)))


def completed_steps(text: str, marker: str) -> int | None:
    """The step count printed after ``marker`` ('<marker> steps <n>' on its own line); None if absent.

    The echoed input line (``print "<marker> steps ${st}"``) does not match: only a line that is exactly
    the marker followed by an integer counts.
    """
    m = re.findall(rf"^{re.escape(marker)} steps (\d+)\s*$", text, re.M)
    return int(m[-1]) if m else None


def atom_count(text: str) -> int | None:
    """Atoms read by read_data (the first '  N atoms' line); None if absent."""
    m = _ATOMS.search(text)
    return int(m.group(1)) if m else None


_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_TRIPLE = rf"\(\s*({_NUM})\s+({_NUM})\s+({_NUM})\s*\)"
#: read_data's box line: ``  orthogonal box = (xlo ylo zlo) to (xhi yhi zhi)`` or ``  triclinic box = (...) to
#: (...) with tilt (xy xz yz)`` (LAMMPS and LIGGGHTS print the same words, LAMMPS with %.7f, LIGGGHTS with %g;
#: tests/adapters/data/lammps_family/ holds real logs of both)
_BOX = re.compile(rf"^\s*(?:Created )?(orthogonal|triclinic) box = {_TRIPLE} to {_TRIPLE}(?: with tilt {_TRIPLE})?", re.M)


@dataclass(frozen=True)
class Box:
    """One simulation box the engine reported creating (``read_data`` / ``create_box``)."""
    kind: str                                   #: "orthogonal" or "triclinic"
    lower: tuple[float, float, float]
    upper: tuple[float, float, float]
    tilt: tuple[float, float, float] | None     #: (xy, xz, yz) of a triclinic box

    @property
    def triclinic(self) -> bool:
        return self.kind == "triclinic" or self.tilt is not None


def boxes(text: str) -> list[Box]:
    """Every box line in the log ``text``, in order (see ``_BOX``); empty when there is none."""
    out = []
    for m in _BOX.finditer(text):
        g = [float(x) if x is not None else None for x in m.groups()[1:]]
        tilt = None if g[6] is None else (g[6], g[7], g[8])
        out.append(Box(m.group(1), (g[0], g[1], g[2]), (g[3], g[4], g[5]), tilt))
    return out


def dangerous_builds(text: str) -> int:
    """Sum of 'Dangerous builds = n' over all runs (should be 0)."""
    return sum(int(n) for n in _DANGEROUS.findall(text))


def loop_time(text: str) -> tuple[float, int, int] | None:
    """(seconds, procs, steps) summed over the 'Loop time of ... on P procs for S steps' lines (a run in
    chunks prints one per chunk)."""
    m = _LOOP.findall(text)
    if not m:
        return None
    return sum(float(t) for t, _, _ in m), int(m[-1][1]), sum(int(s) for _, _, s in m)


def latest_step(text: str) -> int | None:
    """The step of the last thermo row (``thermo_style custom step atoms v_ke``: 'step atoms ke', as both
    engines print it under their 'Step Atoms ...' header) in ``text``; None when it has none.  Reads any
    run of complete log lines (a running engine's latest output), so it needs no header: no other line the
    input script makes the engines print is two integers and a number."""
    rows = _THERMO_ROW.findall(text)
    return int(rows[-1]) if rows else None


def parse_print_table(text: str, columns: list[str]) -> pd.DataFrame:
    """A ``fix print ... title "..."`` file: a title line naming ``columns``, then one row of numbers per print.

    Raises ParseError if the title differs from ``columns`` or a row has the wrong number of fields or a
    non-numeric value.  'nan'/'inf' are kept as floats.
    """
    lines = [line for line in text.splitlines() if line.strip()]
    if not lines:
        raise ParseError("empty output table (no title line)")
    title = lines[0].split()
    if title != columns:
        raise ParseError(f"table title {title} does not match the expected columns {columns}")
    rows = []
    for k, line in enumerate(lines[1:], start=2):
        fields = line.split()
        if len(fields) != len(columns):
            raise ParseError(f"line {k}: {len(fields)} fields, expected {len(columns)}: {line[:80]!r}")
        try:
            rows.append([float(x) for x in fields])
        except ValueError:
            raise ParseError(f"line {k}: non-numeric field in {line[:80]!r}") from None
    data = np.array(rows, dtype=float).reshape(len(rows), len(columns))
    frame = pd.DataFrame(data, columns=columns)
    frame["step"] = frame["step"].astype(np.int64)
    return frame


def parse_dump(text: str, columns: list[str]) -> list[tuple[int, np.ndarray]]:
    """A ``dump custom`` file: [(step, (N, len(columns)) array)] in file order, rows as written.

    Raises ParseError when the ATOMS header differs from ``columns`` or a frame is short.
    """
    lines = text.splitlines()
    frames = []
    k = 0
    while k < len(lines):
        if not lines[k].startswith("ITEM: TIMESTEP"):
            if lines[k].strip():
                raise ParseError(f"line {k + 1}: expected 'ITEM: TIMESTEP', got {lines[k][:60]!r}")
            k += 1
            continue
        try:
            step = int(lines[k + 1])
            count = int(lines[k + 3])
            header = lines[k + 8].split()
        except (IndexError, ValueError):
            raise ParseError(f"line {k + 1}: truncated or malformed dump frame header") from None
        if header[:2] != ["ITEM:", "ATOMS"] or header[2:] != columns:
            raise ParseError(f"line {k + 9}: dump columns {header[2:]} do not match {columns}")
        body = lines[k + 9:k + 9 + count]
        if len(body) != count:
            raise ParseError(f"frame at step {step}: {len(body)} atom lines, expected {count}")
        try:
            data = np.array([[float(x) for x in row.split()] for row in body], dtype=float)
        except ValueError:
            raise ParseError(f"frame at step {step}: non-numeric value") from None
        if data.shape != (count, len(columns)):
            raise ParseError(f"frame at step {step}: rows must have {len(columns)} fields")
        frames.append((step, data))
        k += 9 + count
    return frames


def first_non_finite(values: np.ndarray) -> tuple[int, int] | None:
    """(row, column) of the first NaN/inf in a (rows, columns) array, in row order; None if all finite."""
    bad = ~np.isfinite(np.asarray(values, dtype=float))
    if not bad.any():
        return None
    row, col = np.argwhere(bad)[0]
    return int(row), int(col)
