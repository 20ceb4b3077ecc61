"""``dragbench compare`` through the main parser: files written, JSON Lines, exit status."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from adapters import ENGINE_NAMES

from validation import compare_cli
from validation.cli import build_parser, main
from validation.compare import chung_ooi


def parse(argv):
    return build_parser().parse_args(argv)


def run(argv) -> int:
    args = parse(argv)
    return args.func(args)


def test_register_adds_compare_with_both_subcommands():
    a = parse(["compare", "collisions", "--engines", "reference", "--quick", "--out", "x"])
    assert a.func is compare_cli.collisions and a.quick and str(a.out) == "x" and a.engines == ["reference"]
    b = parse(["compare", "contact-law"])
    assert b.func is compare_cli.contact_law and b.engines == list(ENGINE_NAMES)
    assert b.out == Path("dragbench-out") / "compare" / "contact-law"
    with pytest.raises(SystemExit):
        parse(["compare"])


@pytest.mark.parametrize("engines,message", [
    ("reference,abaqus", "'abaqus' is not an engine; allowed: reference, yade, liggghts"),
    ("reference,reference", "'reference' given twice; each at most once"),
])
def test_bad_engine_names_are_one_line_errors(capsys, engines, message):
    with pytest.raises(SystemExit) as info:
        main(["compare", "collisions", "--engines", engines])
    err = capsys.readouterr().err
    assert info.value.code == 2 and len(err.strip().splitlines()) == 1 and message in err


def test_collisions_json_prints_one_check_per_line(tmp_path, capsys):
    rc = run(["compare", "collisions", "--engines", "reference", "--quick", "--out", str(tmp_path), "--json"])
    out = capsys.readouterr().out
    records = [json.loads(line) for line in out.splitlines()]
    table = pd.read_csv(tmp_path / "collisions.csv")
    assert rc == 0 and len(records) == len(table)
    assert [(r["case"], r["quantity"]) for r in records] == list(zip(table["case"], table["quantity"]))
    assert all(r["engine"] == "reference" and r["passed"] is not False for r in records)


def test_collisions_writes_csv_markdown_and_figures_and_exits_zero(tmp_path, capsys):
    rc = run(["compare", "collisions", "--engines", "reference", "--quick", "--out", str(tmp_path)])
    assert rc == 0
    table = pd.read_csv(tmp_path / "collisions.csv")
    assert list(table.columns[:8]) == ["engine", "case", "quantity", "value", "reference", "rel_error",
                                       "tolerance", "passed"]
    assert table["passed"].dropna().astype(bool).all() and len(table) > 20
    md = (tmp_path / "collisions.md").read_text()
    assert md.startswith("# dragbench compare collisions") and "| headon-elastic |" in md
    for png in ("force_time", "force_overlap", "restitution", "oblique"):
        data = (tmp_path / f"{png}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert "checks passed, 0 failed" in capsys.readouterr().out


def test_collisions_exits_non_zero_when_a_check_fails(tmp_path, monkeypatch, capsys):
    data = chung_ooi.load_data()
    data["tolerances"]["hertz"] = 1e-9                       # no engine meets this: the Hertz checks must fail
    monkeypatch.setattr(chung_ooi, "load_data", lambda path=None: data)
    rc = run(["compare", "collisions", "--engines", "reference", "--quick", "--out", str(tmp_path)])
    assert rc == 1
    assert "FAILED reference headon-elastic peak_force" in capsys.readouterr().out
    assert "## Failed checks" in (tmp_path / "collisions.md").read_text()


def test_contact_law_writes_files_and_its_status_follows_the_checks(tmp_path, capsys):
    rc = run(["compare", "contact-law", "--engines", "reference", "--quick", "--out", str(tmp_path), "--json"])
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    table = pd.read_csv(tmp_path / "contact_law.csv")
    checks = table.dropna(subset=["passed"])
    assert rc == 0 and checks["passed"].astype(bool).all()
    assert len(records) == len(table) and {r["quantity"] for r in records} == set(table["quantity"])
    assert {"normal_elastic", "normal_damping", "tangential_stick", "coulomb_cap"} <= set(checks["quantity"])
    for png in ("normal_force_overlap", "tangential_cycle"):
        assert (tmp_path / f"{png}.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "contact_law.md").exists()
