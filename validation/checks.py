"""The check record every validation produces: one measured quantity against its reference and tolerance.

The collision suite, the contact-law curves, the Chung & Ooi benchmarks and the hard cases all emit
:class:`Check` records; :func:`checks_frame` turns a sequence of them into the tidy table (one row per check,
columns :data:`TIDY_COLUMNS`) that the reports write, and :func:`all_passed` is the one verdict on such a table.

``passed`` is True/False for a check and None for a row that is informative only or that an engine could not
realize (quantity ``run``, the engine's reason in ``note``).  ``rel_error`` is |value − reference|/|reference|
for quantities checked relatively and |value − reference| for those checked absolutely (the note says which).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Callable, Iterable

import numpy as np
import pandas as pd

__all__ = ["TIDY_COLUMNS", "Check", "Expectation", "checks_frame", "all_passed", "failure_lines", "CheckedOutcome",
           "RecordSink", "emit"]

TIDY_COLUMNS = ["engine", "case", "quantity", "value", "reference", "rel_error", "tolerance", "passed", "model",
                "note"]

#: a callback that receives each Check as soon as it is made (e.g. to stream JSON Lines)
RecordSink = Callable[["Check"], None]


@dataclass(frozen=True)
class Check:
    """One row of the tidy table: ``value`` of ``quantity`` measured by ``engine`` in ``case`` against
    ``reference`` within ``tolerance`` (None: informative), with the verdict ``passed``."""
    engine: str
    case: str
    quantity: str
    value: float
    reference: float
    rel_error: float
    tolerance: float | None
    passed: bool | None
    model: str = ""
    note: str = ""

    @classmethod
    def of(cls, engine: str, case: str, quantity: str, value: float, reference: float, tolerance: float | None,
           model: str = "", note: str = "", rel_error: float | None = None, absolute: bool = False) -> "Check":
        """A check whose error is computed here: |Δ| (``absolute`` or reference 0) or |Δ|/|reference| unless
        ``rel_error`` is given; passed = error ≤ tolerance (finite), None when there is no tolerance."""
        value, reference = float(value), float(reference)
        if rel_error is None:
            diff = abs(value - reference)
            rel_error = diff if absolute or reference == 0.0 else diff / abs(reference)
        rel_error = float(rel_error)
        passed = None
        if tolerance is not None and math.isfinite(tolerance):
            passed = bool(np.isfinite(rel_error) and rel_error <= tolerance)
        return cls(engine, case, quantity, value, reference, rel_error,
                   None if tolerance is None else float(tolerance), passed, model, note)

    @classmethod
    def not_realizable(cls, engine: str, case: str, model: str, reason: str) -> "Check":
        """The row of a combination ``engine`` cannot realize: quantity ``run``, passed None, the reason."""
        nan = float("nan")
        return cls(engine, case, "run", nan, nan, nan, None, None, model, f"not realizable: {reason}")

    @classmethod
    def engine_failed(cls, engine: str, case: str, exc: BaseException, model: str = "") -> "Check":
        """The failed row of a run that crashed, timed out, diverged or whose engine is unavailable: quantity
        ``run``, passed False, the error's type and first line in ``note``."""
        first = (str(exc).strip().splitlines() or [""])[0]
        return cls.requirement(engine, case, "run", False, f"engine error: {type(exc).__name__}: {first}", model)

    @classmethod
    def requirement(cls, engine: str, case: str, quantity: str, holds: bool, note: str, model: str = "") -> "Check":
        """A yes/no expectation (value 1 when it holds, reference 1, tolerance 0); ``note`` says what."""
        v = 1.0 if holds else 0.0
        return cls(engine, case, quantity, v, 1.0, 1.0 - v, 0.0, bool(holds), model, note)

    @property
    def failed(self) -> bool:
        """True for a check that did not pass (informative rows never fail)."""
        return self.passed is False

    def to_row(self) -> dict:
        """The tidy row (a dict keyed by :data:`TIDY_COLUMNS`; tolerance NaN when informative)."""
        out = asdict(self)
        if out["tolerance"] is None:
            out["tolerance"] = float("nan")
        return out

    def to_json(self) -> dict:
        """The row for JSON output (one JSON Lines object per check): NaN and infinities become None."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in self.to_row().items()}

    def message(self) -> str:
        """One line for a failure report: engine, case, quantity, value against reference and tolerance."""
        if self.tolerance == 0.0 and self.reference == 1.0 and self.value in (0.0, 1.0):
            return f"{self.engine} {self.case} {self.quantity}: {self.note}"
        return (f"{self.engine} {self.case} {self.quantity} = {self.value:.6g}, expected {self.reference:.6g} "
                f"(error {self.rel_error:.3g} > {self.tolerance if self.tolerance is not None else float('nan'):g}"
                f"{'; ' + self.note if self.note else ''})")


@dataclass(frozen=True)
class Expectation:
    """What a case expects of one quantity: ``reference`` within ``tolerance``, relative (|Δ|/|ref|) or
    ``absolute`` (|Δ|), and the ``basis`` of the reference (closed form, data file, symmetry, ...)."""
    reference: float
    tolerance: float
    absolute: bool = False
    basis: str = ""

    def check(self, engine: str, case: str, quantity: str, value: float, model: str = "") -> Check:
        """The Check of a measured ``value`` against this expectation."""
        note = f"{self.basis}; {'absolute' if self.absolute else 'relative'} error"
        return Check.of(engine, case, quantity, value, self.reference, self.tolerance, model, note,
                        absolute=self.absolute)


def checks_frame(checks: Iterable[Check]) -> pd.DataFrame:
    """The tidy table of ``checks`` (columns :data:`TIDY_COLUMNS`, one row per check, in order)."""
    return pd.DataFrame([c.to_row() for c in checks], columns=TIDY_COLUMNS)


def all_passed(checks: pd.DataFrame | Iterable[Check]) -> bool:
    """True when there is at least one check (passed not None) and every check passed."""
    if isinstance(checks, pd.DataFrame):
        verdicts = [bool(v) for v in checks["passed"].dropna()]
    else:
        verdicts = [c.passed for c in checks if c.passed is not None]
    return bool(verdicts) and all(verdicts)


def failure_lines(checks: Iterable[Check]) -> list[str]:
    """One message per failed check."""
    return [c.message() for c in checks if c.failed]


def emit(check: Check, into: list, on_record: RecordSink | None) -> Check:
    """Append ``check`` to ``into`` and hand it to ``on_record`` (when given) as it is made."""
    into.append(check)
    if on_record is not None:
        on_record(check)
    return check


@dataclass
class CheckedOutcome:
    """The outcome of a validation run: its records and, as a property, the verdict (:func:`all_passed`)."""
    records: list

    @property
    def table(self) -> pd.DataFrame:
        """The tidy table of the records (:func:`checks_frame`)."""
        return checks_frame(self.records)

    @property
    def passed(self) -> bool:
        """At least one check and all passed."""
        return all_passed(self.records)
