"""The LAMMPS version header; the log, ``fix print`` and ``dump`` parsers are the LAMMPS family's
(:mod:`adapters.lammps_family.parse`, shared with LIGGGHTS)."""
from __future__ import annotations

import re

__all__ = ["parse_version"]

_VERSION = re.compile(r"^LAMMPS \((\d{1,2} \w{3} \d{4})(?: - Update (\d+))?\)", re.M)


def parse_version(text: str) -> str | None:
    """'29 Sep 2021 update 2' from the header 'LAMMPS (29 Sep 2021 - Update 2)'; None if absent."""
    m = _VERSION.search(text)
    if not m:
        return None
    return m.group(1) + (f" update {m.group(2)}" if m.group(2) else "")
