"""Damaging a file on disk the two ways the resume tests use: cut short, or 16 bytes flipped in the middle."""
from __future__ import annotations

from pathlib import Path

DAMAGES = ("truncated", "flipped")


def damage(path: Path, how: str) -> None:
    """``truncated``: keep the first two thirds; ``flipped``: XOR 16 bytes from the middle with 0x5A."""
    data = bytearray(path.read_bytes())
    if how == "truncated":
        data = data[: len(data) * 2 // 3]
    elif how == "flipped":
        for k in range(len(data) // 2, len(data) // 2 + 16):
            data[k] ^= 0x5A
    else:
        raise ValueError(f"how = {how!r}: allowed: {', '.join(DAMAGES)}")
    path.write_bytes(bytes(data))
