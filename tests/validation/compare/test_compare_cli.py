"""``dragbench compare`` through compare_cli.register on our own parser: files written, exit status."""
from __future__ import annotations

import pandas as pd
import pytest

from validation import compare_cli
from validation.compare import chung_ooi


def parse(argv):
    return compare_cli.build_parser().parse_args(argv)


def run(argv) -> int:
    args = parse(argv)
    return args.func(args)


def test_register_adds_compare_with_both_subcommands():
    a = parse(["compare", "collisions", "--engines", "reference", "--quick", "--out", "x"])
    assert a.func is compare_cli.collisions and a.quick and str(a.out) == "x"
    b = parse(["compare", "contact-law"])
    assert b.func is compare_cli.contact_law and b.engines == "reference,yade,liggghts"
    with pytest.raises(SystemExit):
        parse(["compare"])


def test_bad_engine_names_are_one_line_errors():
    with pytest.raises(ValueError, match="'abaqus' is not an engine; allowed: reference, yade, liggghts"):
        compare_cli.parse_engines("reference,abaqus")
    with pytest.raises(ValueError, match="at most once"):
        compare_cli.parse_engines("reference,reference")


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


def test_contact_law_writes_files_and_its_status_follows_the_checks(tmp_path):
    rc = run(["compare", "contact-law", "--engines", "reference", "--quick", "--out", str(tmp_path)])
    table = pd.read_csv(tmp_path / "contact_law.csv")
    checks = table.dropna(subset=["passed"])
    assert rc == 0 and checks["passed"].astype(bool).all()
    assert {"normal_elastic", "normal_damping", "tangential_stick", "coulomb_cap"} <= set(checks["quantity"])
    for png in ("normal_force_overlap", "tangential_cycle"):
        assert (tmp_path / f"{png}.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "contact_law.md").exists()
