"""Real YADE, LIGGGHTS and LAMMPS runs of a quick subset of the collision suite and the contact-law curves, each engine
beside the reference engine (skipped by tests/conftest.py, with the engine's own reason, when it is unavailable)."""
from __future__ import annotations

import pytest

from adapters import get_engine
from validation.compare.contact_law import ContactLawSpec, LawCase, run_contact_law
from validation.compare.chung_ooi import chung_ooi_cases, load_data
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
    out = run_suite({"reference": get_engine("reference"), "yade": get_engine("yade")}, tmp_path, cases=cases,
                    precisions=False)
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


@pytest.mark.yade
@pytest.mark.yade(precision="mpfr150")
def test_yade_mpfr150_differs_from_double_only_where_first_touch_falls_on_a_step(tmp_path):
    """The ~1e-6 double/mpfr150 difference in damped e comes from δ = 0 exactly at a step (the round-off
    overlap's δ^{1/4} damping impulse); with first touch mid-step the builds agree to round-off."""
    from adapters.yade import YadeEngine
    from validation.compare.suite import precision_engines
    assert "yade-mpfr150" in precision_engines({"yade": get_engine("yade")})
    from validation.compare.suite import precision_cases
    cases = precision_cases(subset("headon-damped/clamped"))[:1]          # at t_c/200, first touch on a step
    out = run_suite({"yade": get_engine("yade"), "yade-mpfr150": YadeEngine(precision="mpfr150")}, tmp_path,
                    cases=cases, precisions=False)
    e = {k[0]: r.values["restitution"] for k, r in out.runs.items()}
    assert 1e-8 < abs(e["yade"] - e["yade-mpfr150"]) < 1e-5
    from validation.compare.suite import midstep_scene
    mid = [__import__("dataclasses").replace(cases[0], name="mid", build=midstep_scene)]
    out = run_suite({"yade": get_engine("yade"), "yade-mpfr150": YadeEngine(precision="mpfr150")}, tmp_path / "mid",
                    cases=mid, precisions=False)
    e = {k[0]: r.values["restitution"] for k, r in out.runs.items()}
    assert abs(e["yade"] - e["yade-mpfr150"]) < 1e-12


@pytest.mark.lammps
def test_lammps_quick_suite_with_chung_ooi_5_6_8_agrees(tmp_path):
    cases = subset("headon-damped/free", "co-t4/theta=20") + [
        c for c in chung_ooi_cases(load_data(), quick=True) if c.group in ("t5", "t6", "t8")]
    out = run_suite({"reference": get_engine("reference"), "lammps": get_engine("lammps")}, tmp_path, cases=cases)
    t = out.table
    assert failed(t).empty, failed(t).to_string()
    lmp = t[t.engine == "lammps"]
    assert not (lmp.quantity == "run").any()                         # every option realized (both families)
    # frictional cases run with LAMMPS' one cap, 'total' (suite.convention)
    assert set(lmp["model"]) >= {"free", "clamped/incremental/total-cap", "clamped/total/total-cap"}
    assert lmp[lmp.quantity.isin(["beta", "spin_change", "tangential_impulse"])]["passed"].all()


@pytest.mark.lammps
def test_lammps_contact_law_total_cap_with_tangential_damping(tmp_path):
    cases = (LawCase("tangential-cycle", tangential_spring="total", coulomb_cap="total", tangential_damping_ratio=1.0),
             LawCase("tangential-cycle", tangential_spring="incremental", coulomb_cap="total",
                     tangential_damping_ratio=1.0),
             LawCase("tangential-cycle", tangential_spring="total", coulomb_cap="elastic", tangential_damping_ratio=1.0))
    out = run_contact_law({"lammps": get_engine("lammps")}, SPEC, tmp_path, cases=cases)
    t = out.table[out.table.engine == "lammps"]
    refused = t[t.quantity == "run"]
    assert list(refused["case"]) == ["tangential-cycle-damped/total/elastic-cap/ct=1"]
    checks = t[t.quantity != "run"]
    assert len(checks) == 2 * 4 and checks["passed"].all(), checks.to_string()


@pytest.mark.liggghts
def test_liggghts_contact_law_tangential_damping_at_its_natural_ratio(tmp_path):
    from validation.compare.contact_law import natural_ratio
    case = LawCase("tangential-cycle", tangential_spring="total", coulomb_cap="elastic",
                   tangential_damping_ratio=natural_ratio(SPEC.poisson))
    out = run_contact_law({"liggghts": get_engine("liggghts")}, SPEC, tmp_path, cases=(case,))
    t = out.table[out.table.engine == "liggghts"]
    assert len(t) == 4 and t["passed"].all(), t.to_string()


@pytest.mark.yade
def test_yade_spinning_contact_follows_the_twist_closed_form_not_the_plain_one(tmp_path):
    """YADE's ScGeom::rotate turns the shear force about the normal: the twist closed form holds to ~1e-6, and
    the same run is several percent off the no-twist closed form the reference engine follows."""
    from validation.compare.contact_law import (SPIN, closed_form, compare_law_run, engine_curve, law_scene)
    twist = LawCase("tangential-cycle", tangential_spring="incremental", spin=SPIN, twist=True)
    plain = LawCase("tangential-cycle", tangential_spring="incremental", spin=SPIN)
    res = get_engine("yade").run(law_scene(SPEC, twist), tmp_path)
    for case, ok in ((twist, True), (plain, False)):
        cf = closed_form(SPEC, case)
        rows = compare_law_run("yade", SPEC, case, engine_curve(SPEC, case, res.timeseries, cf), cf.attrs["mu"])
        verdict = {r.quantity: r.passed for r in rows}
        assert verdict["tangential_stick"] is ok and verdict["coulomb_cap"] is ok, rows
