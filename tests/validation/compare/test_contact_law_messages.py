"""How a failed contact-law term reads: the largest difference of the term's scale, then the ratio against the
tolerance ("max |Δ| 5.18 N of scale 51.8 N (0.10 > 1e-4)"), not "5.18 vs 51.8", which reads as a 10× error."""
from __future__ import annotations

import re

from validation.checks import Check
from validation.cli import main
from validation.compare.contact_law import TOLERANCES, failure_line


def test_a_failed_term_reads_as_a_difference_of_its_scale():
    check = Check.of("yade", "normal-elastic", "normal_elastic", 5.18027, 51.8027, 1e-4, rel_error=0.1)
    assert failure_line(check) == "max |Δ| 5.18 N of scale 51.8 N (0.10 > 1e-4)"
    assert failure_line(check.to_row()) == failure_line(check)
    trajectory = Check.of("yade", "normal-elastic", "trajectory", 3.2e-9, 1e-4, 1e-5, rel_error=3.2e-5)
    assert failure_line(trajectory) == "max |Δ| 3.2e-09 m of scale 0.0001 m (3.2e-5 > 1e-5)"
    odd = Check.of("yade", "x", "coulomb_cap", 1.0, 100.0, 2.5e-3, rel_error=0.01)
    assert failure_line(odd).endswith("(0.010 > 2.5e-3)")


def test_compare_contact_law_prints_failures_in_that_form(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(TOLERANCES, "normal_elastic", 1e-300)      # no engine meets this: the term must fail
    rc = main(["compare", "contact-law", "--engines", "reference", "--quick", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 1
    lines = [line for line in out.splitlines() if "FAILED reference normal-elastic normal_elastic" in line]
    assert lines and all(re.search(r": max \|Δ\| \S+ N of scale \S+ N \(\S+ > 1e-300\)$", line) for line in lines), out
    assert " vs " not in "\n".join(lines)
