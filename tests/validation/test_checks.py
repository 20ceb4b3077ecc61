"""The shared check record: errors, verdicts, the tidy table and streaming."""
from __future__ import annotations

import math

import pytest

from validation.checks import (TIDY_COLUMNS, Check, CheckedOutcome, Expectation, all_passed, checks_frame, emit,
                               failure_lines)


def test_relative_and_absolute_errors_and_verdicts():
    rel = Check.of("e", "c", "peak_force", 100.2, 100.0, 1e-3)
    assert rel.rel_error == pytest.approx(2e-3) and rel.passed is False and rel.failed
    ab = Check.of("e", "c", "restitution", 0.502, 0.5, 3e-3, absolute=True)
    assert ab.rel_error == pytest.approx(2e-3) and ab.passed is True
    zero = Check.of("e", "c", "v_t", 1e-7, 0.0, 1e-6)        # a zero reference is checked absolutely
    assert zero.rel_error == pytest.approx(1e-7) and zero.passed
    nan = Check.of("e", "c", "x", math.nan, 1.0, 1.0)
    assert nan.passed is False                               # a NaN never passes
    info = Check.of("e", "c", "x", 2.0, 1.0, None)
    assert info.passed is None and not info.failed


def test_expectation_makes_the_check_and_says_its_basis():
    c = Expectation(0.5, 3e-3, absolute=True, basis="e_out = e_in").check("yade", "case", "restitution", 0.51)
    assert c.passed is False and c.reference == 0.5 and c.note == "e_out = e_in; absolute error"


def test_table_verdict_and_failure_lines():
    good = Check.of("e", "c", "a", 1.0, 1.0, 1e-3)
    bad = Check.of("e", "c", "b", 2.0, 1.0, 1e-3, note="why")
    skip = Check.not_realizable("e", "c", "clamped", "no planes")
    table = checks_frame([good, skip])
    assert list(table.columns) == TIDY_COLUMNS and math.isnan(table["tolerance"].iloc[1])
    assert all_passed(table) and all_passed([good, skip])
    assert not all_passed([skip]) and not all_passed(checks_frame([skip]))      # no check at all is no pass
    assert not all_passed([good, bad]) and not all_passed(checks_frame([good, bad]))
    assert failure_lines([good, bad, skip]) == ["e c b = 2, expected 1 (error 1 > 0.001; why)"]
    req = Check.requirement("e", "c", "touched", False, "the pair must touch")
    assert failure_lines([req]) == ["e c touched: the pair must touch"] and skip.note == "not realizable: no planes"


def test_emit_streams_each_record_and_the_outcome_judges_them():
    seen, into = [], []
    for c in (Check.of("e", "c", "a", 1.0, 1.0, 1e-3), Check.of("e", "c", "b", 1.1, 1.0, 1e-3)):
        emit(c, into, seen.append)
    assert seen == into and len(into) == 2
    out = CheckedOutcome(into)
    assert not out.passed and len(out.table) == 2
    assert CheckedOutcome(into[:1]).passed


def test_json_rows_have_no_nan():
    import json
    row = Check.not_realizable("e", "c", "clamped", "no planes").to_json()
    assert json.loads(json.dumps(row, allow_nan=False)) == row and row["value"] is None and row["passed"] is None
