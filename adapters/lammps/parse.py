"""Parsers for LAMMPS output: the screen log and the ``fix print`` tables / ``dump custom`` the adapter asks for.

LAMMPS prints the same ERROR / WARNING / 'Lost atoms' / 'Loop time' / 'Dangerous builds' lines and writes the
same tables as its fork LIGGGHTS, so those parsers are the LIGGGHTS adapter's (one implementation); only the
version header differs.  Each function takes text, and is unit-tested on stored real outputs in
``tests/adapters/data/lammps/``.
"""
from __future__ import annotations

import re

import numpy as np

from adapters.liggghts.parse import (ParseError, atom_count, completed_steps, dangerous_builds, log_errors,
                                     log_warnings, loop_time, parse_dump, parse_print_table)

__all__ = ["ParseError", "parse_version", "log_errors", "log_warnings", "completed_steps", "atom_count",
           "dangerous_builds", "loop_time", "parse_print_table", "parse_dump", "non_finite"]

_VERSION = re.compile(r"^LAMMPS \((\d{1,2} \w{3} \d{4})(?: - Update (\d+))?\)", re.M)


def parse_version(text: str) -> str | None:
    """'29 Sep 2021 update 2' from the header 'LAMMPS (29 Sep 2021 - Update 2)'; None if absent."""
    m = _VERSION.search(text)
    if not m:
        return None
    return m.group(1) + (f" update {m.group(2)}" if m.group(2) else "")


def non_finite(values: np.ndarray, columns: list[str]) -> str | None:
    """'<column> at row <k>' for the first NaN/inf in a (rows, columns) array; None if all finite."""
    bad = ~np.isfinite(np.asarray(values, dtype=float))
    if not bad.any():
        return None
    row, col = (int(x) for x in np.argwhere(bad)[0])
    return f"{columns[col]} at row {row}"
