"""How the drag report writes a number: two significant figures for wall times, a value with its 95 %
half-width for a measurement."""
from __future__ import annotations

import math

__all__ = ["two_sig", "fmt"]


def two_sig(x) -> str:
    """A positive quantity to two significant figures without exponent notation (wall times: 0.031, 1.5, 120)."""
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{float(f'{x:.2g}'):g}" if abs(x) >= 1e-4 or x == 0 else f"{x:.2g}"


def fmt(x, ci=None, digits=3) -> str:
    """``x`` to ``digits`` significant figures, with ``± ci`` (two figures) when a half-width is given; "n/a"
    for a missing or non-finite value, "(± ∞, 2 points)" for a two-point fit's infinite half-width."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if ci is None:
        return f"{x:.{digits}g}"
    return f"{x:.{digits}g} ± {ci:.2g}" if math.isfinite(ci) else f"{x:.{digits}g} (± ∞, 2 points)"
