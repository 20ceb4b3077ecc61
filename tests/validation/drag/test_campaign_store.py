"""The results store on main (results/campaign): whole, and its committed report is the one today's code
builds from it — every verdict word for word, each with the rule that decided it."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

STORE = Path(__file__).resolve().parents[3] / "results" / "campaign"

pytestmark = pytest.mark.skipif(not (STORE / "store.json").exists(), reason="no results/campaign store")


@pytest.fixture(scope="module")
def rebuilt(tmp_path_factory) -> Path:
    """A copy of the store with its report rebuilt by today's code (the store itself is left alone)."""
    from validation.drag.report import build_report

    copy = tmp_path_factory.mktemp("campaign") / "campaign"
    shutil.copytree(STORE, copy, symlinks=True)
    build_report(copy)
    return copy


def test_the_store_is_whole():
    from validation.drag.store import check_store

    assert check_store(STORE) == []


def test_the_committed_claims_are_what_todays_code_derives(rebuilt):
    committed = json.loads((STORE / "report" / "claims.json").read_text())
    today = json.loads((rebuilt / "report" / "claims.json").read_text())
    assert set(committed) == set(today)
    for bed, claims in today.items():
        assert [(c["claim"], c["verdict"]) for c in committed[bed]] == [(c["claim"], c["verdict"]) for c in claims], bed


def test_every_decided_verdict_names_its_rule(rebuilt):
    today = json.loads((rebuilt / "report" / "claims.json").read_text())
    for bed, claims in today.items():
        for c in claims:
            if not c["claim"].startswith("(method)") and not c["verdict"].startswith("not tested"):
                assert c["rule"], (bed, c["claim"])


def test_the_report_lists_what_todays_window_rule_moved_and_left_out(rebuilt):
    text = (rebuilt / "report" / "report.md").read_text()
    assert "## Averaging windows moved by today's steady-state rule" in text
    # the superseded branch studies are shown as such, never as today's verdicts
    assert "**superseded**" in text
