"""``dragbench hard-cases`` through validation.cli.main: one JSON line per engine and case, the table, the status."""
from __future__ import annotations

import json

import pandas as pd
import pytest

from validation.cli import main
from validation.studies import hard_cases as hc


def run(capsys, *argv):
    rc = main(["hard-cases", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_hard_cases_json_one_line_per_check_and_a_table(capsys, tmp_path):
    rc, out, err = run(capsys, "--engines", "reference", "--cases", "zero_overlap,stiff", "--json",
                       "--out", str(tmp_path))
    records = [json.loads(line) for line in out.splitlines()]
    assert rc == 0, err
    assert {r["case"] for r in records} == {"zero_overlap", "stiff"} and {r["engine"] for r in records} == {"reference"}
    assert all(r["passed"] is True for r in records)
    assert {"peak_force", "max_overlap", "contact_time", "restitution"} <= {r["quantity"] for r in records
                                                                           if r["case"] == "stiff"}
    table = pd.read_csv(tmp_path / "hard_cases.csv")
    assert [(r["case"], r["quantity"]) for r in records] == list(zip(table["case"], table["quantity"]))
    assert (tmp_path / "runs" / "reference" / "stiff").is_dir()


def test_a_failed_case_is_reported_and_exits_1(capsys, tmp_path, monkeypatch):
    """The stiff impact judged against 1e9 Pa theory (200 × too soft) must fail its checks."""
    def wrong():
        soft = hc.CollisionSpec(young=1e9, speed=0.5, steps_per_contact=100)
        case = hc.collision_case("stiff", soft, "judged against the wrong modulus", e_target=1.0)
        return hc.HardCase(case.name, hc.stiff().scene, case.hard_because, case.check)

    monkeypatch.setitem(hc.HARD_CASES, "stiff", wrong)
    rc, out, _ = run(capsys, "--engines", "reference", "--cases", "stiff", "--out", str(tmp_path))
    assert rc == 1
    line = " ".join(out.splitlines()[0].split())
    assert line.startswith("reference stiff FAILED") and "peak_force" in line
    assert "0 of 1 passed, 1 failed" in out


def test_unknown_case_is_a_one_line_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["hard-cases", "--cases", "stiff,wobbly"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and len(err.strip().splitlines()) == 1 and "wobbly" in err


@pytest.mark.liggghts
def test_a_scene_the_engine_refuses_is_not_realizable_not_failed(capsys, tmp_path):
    """LIGGGHTS refuses e = 0.05 (coefficientRestitution must lie in (0.05, 1]) before running."""
    rc, out, err = run(capsys, "--engines", "liggghts", "--cases", "low_restitution", "--json",
                       "--out", str(tmp_path))
    (record,) = [json.loads(line) for line in out.splitlines()]
    assert rc == 0, err
    assert record["quantity"] == "run" and record["passed"] is None
    assert record["note"].startswith("not realizable: ") and "restitution" in record["note"].lower()
