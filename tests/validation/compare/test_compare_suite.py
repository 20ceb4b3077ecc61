"""Collision suite: the damped-Hertz ODE, the Chung & Ooi data file, the check and cross-engine logic (a wrong
engine result fails), and a quick suite on the reference engine."""
from __future__ import annotations


import pytest

from adapters import get_engine
from adapters.errors import SceneNotSupported
from adapters.result import Result
from reference_engine.damping import alpha_from_restitution
from validation.collisions import CollisionSpec
from validation.compare.chung_ooi import chung_ooi_cases, expected_t1_t3, load_data
from validation.compare.suite import (HERTZ_TOL, RESTITUTION_TOL, Check, SuiteCase, case_rows, cross_engine_rows,
                                      damped_hertz, damped_hertz_curve, headon_cases, run_suite, suite_cases)
from validation.theory import HERTZ_CONTACT_TIME_CONSTANT


def test_undamped_ode_is_the_hertz_closed_form():
    s = damped_hertz(0.0, "clamped")
    x_max = 1.25 ** 0.4                                # (5/4)^{2/5} in units of (m v²/K)^{2/5}
    assert s.max_overlap == pytest.approx(x_max, rel=1e-9)
    assert s.peak_force == pytest.approx(x_max ** 1.5, rel=1e-9)
    assert s.contact_time == pytest.approx(HERTZ_CONTACT_TIME_CONSTANT * x_max, rel=1e-8)
    assert s.restitution == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("rule", ["clamped", "free"])
@pytest.mark.parametrize("e", [0.3, 0.5, 0.9])
def test_damped_ode_reproduces_the_restitution_of_its_alpha(rule, e):
    s = damped_hertz(alpha_from_restitution(e, rule), rule)
    assert s.restitution == pytest.approx(e, abs=1e-8)
    assert s.peak_force < 1.25 ** 0.6


def test_damped_peak_force_ratio_matches_the_measured_engines():
    """Notes §6.1 (dt = 1e-7 in all three engines): 125.116 N clamped and 128.337 N free against 169.818 N."""
    elastic = damped_hertz(0.0).peak_force
    assert damped_hertz(alpha_from_restitution(0.5, "clamped"), "clamped").peak_force / elastic == \
        pytest.approx(125.116 / 169.818, rel=1e-4)
    assert damped_hertz(alpha_from_restitution(0.5, "free"), "free").peak_force / elastic == \
        pytest.approx(128.337 / 169.818, rel=1e-4)


def test_clamped_curve_ends_force_free_and_free_curve_attracts():
    a = alpha_from_restitution(0.5, "clamped")
    c = damped_hertz_curve(5.4945e8, 0.0125, 0.0884, 0.5, a, "clamped")
    assert c["force"].min() == 0.0 and c["overlap"].iloc[-1] == pytest.approx(0.0, abs=1e-12)
    f = damped_hertz_curve(5.4945e8, 0.0125, 0.0884, 0.5, alpha_from_restitution(0.5, "free"), "free")
    assert f["force"].min() < -0.05 * f["force"].max()


def test_data_file_has_provenance_tolerances_and_consistent_numbers():
    data = load_data()
    assert set(data["tests"]) == {1, 2, 3, 4, 7}
    assert data["tolerances"]["hertz"] == HERTZ_TOL and data["tolerances"]["restitution"] == RESTITUTION_TOL
    text = open(__import__("validation.compare.chung_ooi", fromlist=["DATA_FILE"]).DATA_FILE).read()
    assert "Granular Matter 13:643-656 (2011)" in text and "provenance" in text
    table = expected_t1_t3(data)
    assert len(table) == 18
    assert table["rel_error"].max() < 2e-4, table.to_string()    # tabulated to 5 digits


def test_chung_ooi_cases_cover_tests_1_to_4_and_7():
    data = load_data()
    groups = {c.group for c in chung_ooi_cases(data)}
    assert groups == {"t1", "t2", "t3", "t4", "t7"}
    t4 = [c for c in chung_ooi_cases(data) if c.group == "t4"]
    sliding = [c for c in t4 if c.params["sliding"]]
    assert sliding and all("angular_velocity" in c.checks for c in sliding)
    assert all(c.frictional and c.cross_engine for c in t4)
    quick = suite_cases(quick=True)
    assert len(quick) < len(suite_cases()) and {c.group for c in quick} >= {"headon", "layer", "t1", "t3", "t4", "t7"}


def test_rigid_plane_scene_uses_a_stiff_plane_material():
    case = next(c for c in chung_ooi_cases(load_data()) if c.group == "t2")
    scene = case.scene()
    assert len(scene.materials) == 2 and scene.planes[0].material == 1
    assert scene.materials[1].young == pytest.approx(1e6 * scene.materials[0].young)


def test_frozen_layer_reduces_to_a_damped_hertz_impact_with_half_mass_and_root2_alpha():
    from validation.compare.suite import layer_cases, layer_reference
    from reference_engine.damping import restitution_from_alpha
    spec = CollisionSpec(speed=0.05, restitution=0.5)
    ref = layer_reference(spec)
    assert ref["restitution"] == pytest.approx(restitution_from_alpha(2 ** 0.5 * alpha_from_restitution(0.5, "clamped"),
                                                                      "clamped"), abs=1e-9)
    assert ref["restitution"] < 0.45                    # the layer damps more than one contact of e = 0.5
    elastic = layer_reference(CollisionSpec(speed=0.05))
    e_star, r_star, m = CollisionSpec(speed=0.05, frozen_partner=True).reduced()
    from validation.theory import hertz_impact
    h = hertz_impact(e_star, r_star, m / 2, 0.05 / 2 ** 0.5)
    assert elastic["max_overlap"] == pytest.approx(h.max_overlap, rel=1e-9)
    assert elastic["peak_force"] == pytest.approx(2 * 2 ** 0.5 * h.peak_force, rel=1e-9)
    scene = layer_cases()[0].scene()
    assert scene.particles.count == 5 and list(scene.particles.role) == [0, 1, 1, 1, 1]


# ----------------------------------------------------------------------------------------- check logic
def test_case_rows_pass_and_fail_relative_and_absolute():
    case = SuiteCase("x", CollisionSpec(), {"peak_force": Check(100.0, 1e-3), "restitution": Check(0.5, 3e-3, True)})
    ok = case_rows("e", case, case.spec, {"peak_force": 100.05, "restitution": 0.502})
    assert [r["passed"] for r in ok] == [True, True]
    bad = case_rows("e", case, case.spec, {"peak_force": 100.2, "restitution": 0.504})
    assert [r["passed"] for r in bad] == [False, False]
    assert bad[0]["rel_error"] == pytest.approx(2e-3) and bad[1]["rel_error"] == pytest.approx(4e-3)


def test_cross_engine_rows_compare_with_the_reference_of_the_same_family():
    case = SuiteCase("t4", CollisionSpec(), {}, frictional=True, cross_engine=("angular_velocity",),
                     cross_tolerance=5e-3)
    measured = {("reference", "t4", "incremental"): (case.spec, {"angular_velocity": -100.0}),
                ("reference", "t4", "total"): (case.spec, {"angular_velocity": -50.0}),
                ("yade", "t4", "incremental"): (case.spec, {"angular_velocity": -100.2}),
                ("liggghts", "t4", "total"): (case.spec, {"angular_velocity": -51.0})}
    rows = {r["engine"]: r for r in cross_engine_rows(measured, [case])}
    assert rows["yade"]["passed"] and rows["yade"]["reference"] == -100.0
    assert not rows["liggghts"]["passed"] and rows["liggghts"]["reference"] == -50.0


class SlowRebound:
    """A deliberately wrong engine: the reference engine with the final velocities 1 % low (e_out 1 % low)."""
    name = "slow"

    def __init__(self):
        self.inner = get_engine("reference")

    def run(self, scene, workdir):
        res = self.inner.run(scene, workdir)
        ts = res.timeseries.copy()
        after = ts.index >= len(ts) - 5
        for c in [c for c in ts.columns if c.startswith("vx_")]:
            ts.loc[after, c] *= 0.99
        return Result(ts, res.metadata, res.snapshots)


class Unsupported:
    name = "unsupported"

    def run(self, scene, workdir):
        raise SceneNotSupported("no planes here (test)")


def test_a_wrong_engine_fails_the_suite_and_an_unsupported_case_is_recorded(tmp_path):
    cases = [c for c in headon_cases(50) if c.name == "headon-damped/clamped"]
    out = run_suite({"reference": get_engine("reference"), "slow": SlowRebound(), "unsupported": Unsupported()},
                    tmp_path, cases=cases)
    t = out.table
    assert t[t.engine == "reference"]["passed"].all()
    slow = t[t.engine == "slow"].set_index("quantity")
    assert not slow.loc["restitution", "passed"] and not slow.loc["restitution (vs reference)", "passed"]
    un = t[t.engine == "unsupported"]
    assert list(un["quantity"]) == ["run"] and un["note"].iloc[0] == "not realizable: no planes here (test)"
    assert not out.passed


def test_quick_suite_on_the_reference_engine_passes(tmp_path):
    out = run_suite({"reference": get_engine("reference")}, tmp_path, quick=True)
    failed = out.table[out.table["passed"].eq(False)]
    assert failed.empty, failed.to_string()
    assert out.passed and len(out.table) >= 25
    assert set(out.table["case"]) >= {"headon-elastic", "frozen-layer/clamped", "co-t1/glass", "co-t4/theta=60"}
