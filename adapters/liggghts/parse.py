"""The LIGGGHTS 3.8.0 version header; the log, ``fix print`` and ``dump`` parsers are the LAMMPS family's
(:mod:`adapters.lammps_family.parse`)."""
from __future__ import annotations

import re

__all__ = ["parse_version"]

_VERSION = re.compile(r"^LIGGGHTS \(Version LIGGGHTS-(\w+) ([0-9][0-9.]*)", re.M)


def parse_version(text: str) -> str | None:
    """'3.8.0' from the header line 'LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled ...)'; None if absent."""
    m = _VERSION.search(text)
    return m.group(2).rstrip(".") if m else None
