"""Real YADE and LIGGGHTS runs of a quick subset of the collision suite and the contact-law curves, each engine
beside the reference engine (skipped by tests/conftest.py, with the engine's own reason, when it is unavailable)."""
from __future__ import annotations

import pytest

from adapters import get_engine
from validation.compare.contact_law import ContactLawSpec, LawCase, run_contact_law
from validation.compare.suite import run_suite, suite_cases

SPEC = ContactLawSpec(steps=1000, samples=100)


def subset(*names):
    cases = {c.name: c for c in suite_cases(quick=False)}
    return [cases[n] for n in names]


def failed(table):
    return table[table["passed"].eq(False)]


@pytest.mark.yade
def test_yade_quick_suite_agrees_and_refuses_the_free_rule(tmp_path):
    cases = subset("headon-damped/clamped", "headon-damped/free", "frozen-layer/clamped",
                   "co-t3/al_oxide/e=0.5/clamped", "co-t4/theta=20")
    out = run_suite({"reference": get_engine("reference"), "yade": get_engine("yade")}, tmp_path, cases=cases)
    t = out.table
    assert failed(t).empty, failed(t).to_string()
    yade = t[t.engine == "yade"]
    refused = yade[yade.quantity == "run"]
    assert list(refused["case"]) == ["headon-damped/free"]
    assert "not realizable: yade cannot realize contact_model.damping_end" in refused["note"].iloc[0]
    cross = yade[yade.quantity.str.endswith("(vs reference)")]
    assert len(cross) == 4 + 4 + 2 and cross["passed"].all()   # head-on and layer (4 each), T4 at 20 deg (2)


@pytest.mark.yade
def test_yade_contact_law_terms(tmp_path):
    cases = (LawCase("normal-damped", "clamped"), LawCase("normal-damped", "free"),
             LawCase("tangential-cycle", tangential_spring="incremental"))
    out = run_contact_law({"yade": get_engine("yade")}, SPEC, tmp_path, cases=cases)
    t = out.table[out.table.engine == "yade"]
    checks = t[t.quantity.isin(["normal_damping", "tangential_stick", "coulomb_cap", "trajectory"])]
    assert len(checks) == 5 and checks["passed"].all(), checks.to_string()
    assert (t[t.case == "normal-damped/free"]["quantity"] == "run").all()


@pytest.mark.yade
def test_yade_starts_a_contact_present_at_t0_with_an_empty_history(tmp_path):
    out = run_contact_law({"yade": get_engine("yade")}, SPEC, tmp_path,
                          cases=(LawCase("tangential-cycle", tangential_spring="incremental"),))
    t = out.table.set_index("quantity")
    assert t.loc["initial_stick", "passed"]


@pytest.mark.liggghts
def test_liggghts_quick_suite_agrees_and_refuses_an_out_of_range_restitution(tmp_path):
    cases = subset("headon-damped/free", "frozen-layer/free", "co-t3/al_oxide/e=0.1/clamped",
                   "co-t3/al_oxide/e=0.1/free", "co-t4/theta=60")
    out = run_suite({"reference": get_engine("reference"), "liggghts": get_engine("liggghts")}, tmp_path,
                    cases=cases)
    t = out.table
    assert failed(t).empty, failed(t).to_string()
    lig = t[t.engine == "liggghts"]
    refused = lig[lig.quantity == "run"]
    assert list(refused["case"]) == ["co-t3/al_oxide/e=0.1/clamped"]
    assert "coefficientRestitution" in refused["note"].iloc[0]
    assert bool(lig.set_index("quantity").loc["angular_velocity", "passed"])


@pytest.mark.liggghts
def test_liggghts_contact_law_terms_including_the_start_of_a_present_contact(tmp_path):
    cases = (LawCase("normal-damped", "free"), LawCase("tangential-cycle", tangential_spring="total"),
             LawCase("tangential-cycle", tangential_spring="incremental"))
    out = run_contact_law({"liggghts": get_engine("liggghts")}, SPEC, tmp_path, cases=cases)
    t = out.table[out.table.engine == "liggghts"]
    assert set(t["case"]) == {"normal-damped/free", "tangential-cycle/total"}   # incremental: not its family
    assert len(t) == 2 + 4 and t["passed"].all(), t.to_string()
