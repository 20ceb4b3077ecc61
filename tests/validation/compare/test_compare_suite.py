"""Collision suite: the Chung & Ooi data file, the figure's closed-form curves, the check and cross-engine logic
(a wrong engine result fails), streaming of records, and a quick suite on the reference engine."""
from __future__ import annotations


import pytest

from adapters import get_engine
from adapters.errors import SceneNotSupported
from adapters.result import Result
from validation.checks import Expectation
from validation.collisions import CollisionSpec
from validation.compare.cases import SuiteCase
from validation.compare.chung_ooi import chung_ooi_cases, expected_t1_t3, load_data, tolerances
from validation.compare.suite import (CaseRun, cross_engine_checks, headon_cases, run_suite, suite_cases)


def test_data_file_has_provenance_tolerances_and_consistent_numbers():
    data = load_data()
    assert set(data["tests"]) == {1, 2, 3, 4, 5, 6, 7, 8}
    tol = tolerances(data)
    assert tol["hertz"] == 1e-3 and tol["restitution"] == 3e-3
    headon = {c.name: c for c in headon_cases()}
    assert headon["headon-elastic"].expectations["peak_force"].tolerance == tol["hertz"]
    assert headon["headon-elastic"].expectations["restitution"].tolerance == tol["restitution"]
    text = open(__import__("validation.compare.chung_ooi", fromlist=["DATA_FILE"]).DATA_FILE).read()
    assert "Granular Matter 13:643-656 (2011)" in text and "provenance" in text
    table = expected_t1_t3(data)
    assert len(table) == 18
    assert table["rel_error"].max() < 2e-4, table.to_string()    # tabulated to 5 digits


def test_chung_ooi_cases_cover_tests_1_to_8():
    data = load_data()
    groups = {c.group for c in chung_ooi_cases(data)}
    assert groups == {"t1", "t2", "t3", "t4", "t5", "t6", "t7", "t8"}
    t4 = [c for c in chung_ooi_cases(data) if c.group == "t4"]
    sliding = [c for c in t4 if c.params["sliding"]]
    assert sliding and all("angular_velocity" in c.expectations for c in sliding)
    assert all(c.frictional and c.cross_engine for c in t4)
    quick = suite_cases(quick=True)
    assert len(quick) < len(suite_cases()) and {c.group for c in quick} >= {"headon", "layer", "t1", "t3", "t4", "t7",
                                                                              "t5", "t6", "t8"}


def test_rigid_plane_scene_uses_a_stiff_plane_material():
    case = next(c for c in chung_ooi_cases(load_data()) if c.group == "t2")
    scene = case.scene()
    assert len(scene.materials) == 2 and scene.planes[0].material == 1
    assert scene.materials[1].young == pytest.approx(1e6 * scene.materials[0].young)


def test_frozen_layer_case_is_five_bodies_with_four_frozen():
    from validation.compare.suite import layer_cases
    scene = layer_cases()[0].scene()
    assert scene.particles.count == 5 and list(scene.particles.role) == [0, 1, 1, 1, 1]


def test_every_figure_curve_peaks_where_its_check_expects():
    """force_time.png draws reference_curve(case); its peak force, overlap and duration must be the values the
    case's checks use (for the frozen layer the figure once drew a curve peaking at 12.5 N, ending at 0.8 ms,
    against the check's 14.3 N)."""
    from validation.compare.report import reference_curve
    drawn = [c for c in suite_cases() if c.group in ("headon", "layer", "t1", "t2")]
    assert {c.group for c in drawn} == {"headon", "layer", "t1", "t2"}
    layer = next(c for c in drawn if c.name == "frozen-layer/clamped")
    assert layer.expectations["peak_force"].reference == pytest.approx(14.30, rel=1e-3)
    for case in drawn:
        cf = reference_curve(case)
        for q, col in (("peak_force", "force"), ("max_overlap", "overlap")):
            # T1/T2 expect the data file's 5-digit values; the others the reduction's own
            assert cf[col].max() == pytest.approx(case.expectations[q].reference, rel=3e-4), (case.name, q)
        assert cf["time"].iloc[-1] == pytest.approx(case.expectations["contact_time"].reference, rel=3e-4), case.name


# ----------------------------------------------------------------------------------------- check logic
def test_case_checks_pass_and_fail_relative_and_absolute():
    case = SuiteCase("x", CollisionSpec(), {"peak_force": Expectation(100.0, 1e-3),
                                            "restitution": Expectation(0.5, 3e-3, True)})
    ok = case.checks("e", case.spec, {"peak_force": 100.05, "restitution": 0.502})
    assert [c.passed for c in ok] == [True, True]
    bad = case.checks("e", case.spec, {"peak_force": 100.2, "restitution": 0.504})
    assert [c.passed for c in bad] == [False, False]
    assert bad[0].rel_error == pytest.approx(2e-3) and bad[1].rel_error == pytest.approx(4e-3)


def test_cross_engine_checks_compare_with_the_reference_of_the_same_family():
    case = SuiteCase("t4", CollisionSpec(), {}, frictional=True, cross_engine=("angular_velocity",),
                     cross_tolerance=5e-3)

    def run(engine, family, w):
        return CaseRun(engine, case, family, case.spec, {"angular_velocity": w})
    yade = cross_engine_checks(run("yade", "incremental", -100.2), run("reference", "incremental", -100.0))
    ligg = cross_engine_checks(run("liggghts", "total", -51.0), run("reference", "total", -50.0))
    assert yade[0].passed and yade[0].reference == -100.0 and yade[0].quantity == "angular_velocity (vs reference)"
    assert not ligg[0].passed and ligg[0].reference == -50.0
    assert cross_engine_checks(CaseRun("yade", case, "total", case.spec, None, reason="x"),
                               run("reference", "total", -50.0)) == []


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
    streamed = []
    out = run_suite({"slow": SlowRebound(), "unsupported": Unsupported(), "reference": get_engine("reference")},
                    tmp_path, cases=cases, on_record=streamed.append)
    assert streamed == out.records and len(streamed) == len(out.table)
    assert streamed[0].engine == "reference"          # the reference runs first, so cross checks stream too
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


def test_chung_ooi_does_not_import_the_suite():
    """The suite builds on the Chung & Ooi cases, never the other way round (no import cycle)."""
    import subprocess
    import sys
    code = "import sys, validation.compare.chung_ooi; print('validation.compare.suite' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ----------------------------------------------------------------------------------------- Chung & Ooi 5, 6, 8
def test_t5_expects_impulse_theory_in_gross_sliding_and_the_coulomb_bound_below():
    data = load_data()
    t5 = [c for c in chung_ooi_cases(data) if c.group == "t5"]
    mu, vn = data["tests"][5]["friction"], data["tests"][5]["normal_speed"]
    sliding = [c for c in t5 if c.params["sliding"]]
    partial = [c for c in t5 if not c.params["sliding"]]
    assert sliding and partial and all(c.params["x"] > 7 for c in sliding) and all(c.params["x"] < 7 for c in partial)
    for c in sliding:
        assert c.spec.normal_speed == pytest.approx(vn, rel=1e-12)
        e_t = c.expectations["tangential_restitution"].reference
        assert e_t == pytest.approx(1 - 2 * mu * vn / c.params["tangential_speed"], rel=1e-12)   # e = 1
        assert c.expectations["angular_velocity"].reference * c.spec.radius == pytest.approx(-2.5 * mu * 2 * vn)
        assert not c.cross_engine
    assert all("coulomb_excess" in c.expectations and c.cross_tolerance is None for c in partial)


@pytest.mark.parametrize("test", [6, 8])
def test_spin_sweeps_set_the_spin_from_x_and_expect_beta_x_minus_1(test):
    from validation.compare.chung_ooi import spin_for_x
    data = load_data()
    t = data["tests"][test]
    cases = [c for c in chung_ooi_cases(data) if c.group == f"t{test}"]
    for c in cases:
        scene = c.scene()
        omega = scene.particles.angular_velocities[0, 2]
        assert omega == pytest.approx(spin_for_x(c.params["x"], t["friction"], t["restitution"], t["normal_speed"],
                                                 t["radius"]))
        # x = 3.5 mu (1+e) V_n / (omega R)
        assert 3.5 * t["friction"] * (1 + t["restitution"]) * t["normal_speed"] / (omega * t["radius"]) == \
            pytest.approx(c.params["x"])
        assert scene.particles.velocities[0, 1] == 0.0
        if c.params["sliding"]:
            assert c.expectations["beta"].reference == pytest.approx(c.params["x"] - 1.0)
    geometry = {len(c.scene().planes) for c in cases}
    assert geometry == ({1} if test == 6 else {0})
    if test == 8:
        scene = cases[0].scene()
        assert list(scene.particles.role) == [0, 1] and scene.particles.radii[1] == pytest.approx(5 * t["radius"])


def _spun_timeseries(spec, scene, w_after, vt_after, e):
    """A recorded impact on a plane: approach, contact, rebound at e, then the given spin and V_t."""
    import numpy as np
    import pandas as pd
    t = np.linspace(0, 1, 101)[1:]
    wall = scene.planes[0].point[0]
    x = np.where(t < 0.5, wall - spec.radius + 1e-6 * (t - 0.4), wall - spec.radius - 1e-6 * (t - 0.6))
    after = t > 0.6
    return pd.DataFrame({"time": t, "x_0": x, "y_0": 0.0, "vx_0": np.where(after, -e * spec.normal_speed, 1.0),
                         "vy_0": np.where(after, vt_after, 0.0), "wz_0": np.where(after, w_after, 1.0),
                         "fx_0": -np.exp(-((t - 0.5) / 0.05) ** 2)})


def test_analyse_spun_reads_impulse_theory_exactly_and_flags_a_coulomb_violation():
    import math
    from validation.compare.chung_ooi import analyse_spun
    case = next(c for c in chung_ooi_cases(load_data()) if c.group == "t6" and c.params["sliding"])
    spec, scene = case.spec, case.scene()
    mu, e, vn, r = math.tan(math.radians(spec.friction_angle)), spec.restitution, spec.normal_speed, spec.radius
    omega = scene.particles.angular_velocities[0, 2]
    imp = mu * (1 + e) * vn
    good = analyse_spun(spec, scene, _spun_timeseries(spec, scene, omega - 2.5 * imp / r, -imp, e))
    assert good["beta"] == pytest.approx(case.params["x"] - 1.0, abs=1e-12)
    assert good["spin_change"] == pytest.approx(1.0) and good["coulomb_excess"] == 0.0
    assert all(c.passed for c in case.checks("fake", spec, good))
    bad = analyse_spun(spec, scene, _spun_timeseries(spec, scene, omega - 2.5 * 1.05 * imp / r, -imp, e))
    assert bad["coulomb_excess"] == pytest.approx(0.05)
    assert not {c.quantity: c.passed for c in case.checks("fake", spec, bad)}["spin_change"]


def test_reference_engine_passes_tests_5_6_8(tmp_path):
    data = load_data()
    cases = [c for c in chung_ooi_cases(data, quick=True) if c.group in ("t5", "t6", "t8")]
    assert len(cases) == 3
    out = run_suite({"reference": get_engine("reference")}, tmp_path, cases=cases)
    checks = out.table[out.table["passed"].notna()]
    assert len(checks) >= 3 * 2 * 3 and checks["passed"].all(), checks.to_string()


# ----------------------------------------------------------------------------------------- precision builds
def test_precision_cases_add_a_mid_step_variant_touching_half_a_step_in():
    from validation.compare.suite import PRECISION_STEPS, midstep_scene, precision_cases
    cases = precision_cases(headon_cases())
    names = [c.name for c in cases]
    assert names == ["headon-elastic/t_c-200", "headon-elastic/t_c-200/mid-step", "headon-damped/clamped/t_c-200",
                     "headon-damped/clamped/t_c-200/mid-step"]
    assert all(c.spec.steps_per_contact == PRECISION_STEPS and set(c.expectations) == {"restitution"} for c in cases)
    spec = cases[3].spec
    on_step, mid = cases[2].scene(), midstep_scene(spec)
    gap = lambda sc: sc.particles.positions[1, 0] - sc.particles.positions[0, 0] - 2 * spec.radius  # noqa: E731
    step = spec.normal_speed * spec.time_step
    assert gap(on_step) == pytest.approx(2 * step, rel=1e-9) and gap(mid) == pytest.approx(1.5 * step, rel=1e-9)


def test_precision_checks_are_tight_mid_step_and_allow_the_first_touch_impulse_on_step():
    from validation.compare.suite import PRECISION_TOL, PRECISION_TOUCH_TOL, precision_cases, precision_checks
    on_step, mid = precision_cases(headon_cases())[2:]

    def run(case, engine, e):
        return CaseRun(engine, case, "incremental", case.spec, {"restitution": e, "peak_force": 1.0})

    ok = precision_checks(run(on_step, "yade-mpfr150", 0.5 + 1e-6), run(on_step, "yade", 0.5))
    assert all(c.passed for c in ok) and ok[0].tolerance == PRECISION_TOUCH_TOL
    assert {c.quantity for c in ok} == {"restitution (vs yade double)", "peak_force (vs yade double)"}
    bad = precision_checks(run(mid, "yade-mpfr150", 0.5 + 1e-6), run(mid, "yade", 0.5))
    assert bad[0].tolerance == PRECISION_TOL and not all(c.passed for c in bad)


def test_frictional_rows_are_asserted_only_against_a_reference_run_with_the_same_velocity_arm():
    import dataclasses
    case = next(c for c in chung_ooi_cases(load_data()) if c.name == "co-t4/theta=5")
    radius = dataclasses.replace(case.spec, velocity_arm="radius")

    def run(engine, spec, w):
        return CaseRun(engine, case, "incremental", spec, {"angular_velocity": w, "tangential_restitution": 0.9})

    same = {c.quantity: c.passed for c in cross_engine_checks(run("lammps", radius, -34.8),
                                                              run("reference", radius, -35.3))}
    assert same == {"tangential_restitution (vs reference)": True, "angular_velocity (vs reference)": False}
    other = cross_engine_checks(run("lammps", radius, -34.8), run("reference", case.spec, -35.3))
    assert other and all(c.passed is None for c in other) and "'radius'" in other[0].note
    yade = cross_engine_checks(run("yade", case.spec, -34.8), run("reference", case.spec, -35.3))
    verdict = {c.quantity: c.passed for c in yade}
    assert verdict == {"tangential_restitution (vs reference)": True,
                       "angular_velocity (vs reference)": False}        # 1.4 % > 5e-3: still asserted for YADE


def test_an_engine_with_a_convention_is_compared_with_a_reference_run_of_that_convention(tmp_path, monkeypatch):
    """LAMMPS' frictional cases run with velocity_arm = radius and its one Coulomb cap (total), and so does the
    reference run they are checked against (an extra run, not a row of its own); frictionless cases keep the
    default."""
    import dataclasses

    from adapters.factory import engine_class
    from validation.compare import suite
    cases = [c for c in chung_ooi_cases(load_data()) if c.name in ("co-t4/theta=5", "co-t1/glass")]
    assert len(cases) == 2 and any(c.frictional for c in cases)
    seen, caps = [], []

    def fake_run(engine_name, engine, case, family, workdir, options=None):
        spec = dataclasses.replace(case.spec, tangential_spring=family) if case.frictional else case.spec
        spec = dataclasses.replace(spec, **(options or {}))
        seen.append((engine_name, case.name, spec.velocity_arm))
        caps.append((engine_name, case.name, spec.velocity_arm, spec.coulomb_cap))
        return CaseRun(engine_name, case, family, spec, {q: 1.0 for q in case.cross_engine})

    monkeypatch.setattr(suite, "run_suite_case", fake_run)
    # the engines' classes: the suite reads their stated conventions (LAMMPS: velocity_arm = radius)
    rows = list(suite.iter_suite({"reference": engine_class("reference"), "lammps": engine_class("lammps")},
                                 tmp_path, cases))
    for case in cases:
        arm = "radius" if case.frictional else "deformed"
        assert ("lammps", case.name, arm) in seen and ("reference", case.name, "deformed") in seen
        assert (("reference", case.name, "radius") in seen) == case.frictional
    cross = [c for _, checks in rows for c in checks if c.engine == "lammps" and "(vs reference)" in c.quantity]
    assert cross and all(c.passed for c in cross)
    assert not any(r.engine == "reference" and r.spec.velocity_arm == "radius" for r, _ in rows)
    # the cap: the case asks for an elastic one, LAMMPS states only 'total'; its partner runs 'total' too
    frictional = next(c for c in cases if c.frictional)
    assert frictional.spec.coulomb_cap == "elastic"
    assert ("lammps", frictional.name, "radius", "total") in caps
    assert ("reference", frictional.name, "radius", "total") in caps
    assert ("reference", frictional.name, "deformed", "elastic") in caps


def test_precision_engines_need_yade():
    from validation.compare.suite import precision_engines
    assert precision_engines({"reference": get_engine("reference")}) == {}


# ----------------------------------------------------------------------------------------- agreement table
def test_agreement_table_pairs_engines_of_the_same_model_with_their_digits():
    from validation.compare.report import agreement_digits, agreement_summary, collision_agreement
    from validation.compare.suite import SuiteOutcome
    assert agreement_digits(1e-3) == pytest.approx(3.0) and agreement_digits(0.0) == 16.0
    case = next(c for c in chung_ooi_cases(load_data()) if c.group == "t4" and not c.params["sliding"])
    runs = {}
    for engine, family, w in [("reference", "incremental", -100.0), ("yade", "incremental", -100.01),
                              ("lammps", "incremental", -100.1), ("reference", "total", -90.0),
                              ("liggghts", "total", -90.0)]:
        runs[(engine, case.name, family)] = CaseRun(engine, case, family, case.spec.__class__(
            **{**case.spec.__dict__, "tangential_spring": family}),
            {"angular_velocity": w, "tangential_restitution": 0.5})
    table = collision_agreement(SuiteOutcome([], runs, [case]))
    w = table[table.quantity == "angular_velocity"].set_index(["engine_a", "engine_b"])["digits"]
    assert w[("reference", "yade")] == pytest.approx(4.0, abs=1e-3)
    assert w[("reference", "lammps")] == pytest.approx(3.0, abs=1e-3)
    assert w[("reference", "liggghts")] == 16.0
    assert ("liggghts", "yade") not in w.index and ("reference", "reference") not in w.index  # other family
    summ = agreement_summary(table).set_index(["engine_a", "engine_b"])
    assert summ.loc[("lammps", "yade"), "worst_digits"] == pytest.approx(-__import__("math").log10(0.09 / 100.1))


def test_spin_rows_against_a_reference_with_another_plane_torque_arm_are_informative_and_say_why():
    """LAMMPS' fix wall/gran takes the plane contact's torque with arm r (the reference engine: r − δ/2), which
    no option selects: its spin row against the reference is informative, naming the arm and the formula; the
    tangential restitution, and every row where the arms agree, stay asserted at the case's tolerance."""
    import dataclasses
    case = next(c for c in chung_ooi_cases(load_data()) if c.name == "co-t4/theta=5")
    spec = dataclasses.replace(case.spec, velocity_arm="radius", coulomb_cap="total")

    def run(engine, arm, w, et=0.95):
        return CaseRun(engine, case, "total", spec, {"angular_velocity": w, "tangential_restitution": et},
                       plane_torque_arm=arm)
    ref = run("reference", "deformed", -16.2799)
    rows = {c.quantity: c for c in cross_engine_checks(run("lammps", "radius", -15.9633), ref)}
    spin, et = rows["angular_velocity (vs reference)"], rows["tangential_restitution (vs reference)"]
    assert spin.passed is None and spin.tolerance is None and spin.rel_error == pytest.approx(0.01944, rel=1e-3)
    assert "torque arm r here, r - delta/2 in the reference run" in spin.note and "<delta>_F/(2r)" in spin.note
    assert et.passed is True and et.tolerance == case.cross_tolerance
    assert not cross_engine_checks(run("lammps", "radius", 0.0, et=0.9), ref)[1].passed     # e_t still fails
    same = {c.quantity: c.passed for c in cross_engine_checks(run("yade", "deformed", -15.9633), ref)}
    assert same["angular_velocity (vs reference)"] is False                                  # arms agree: asserted


def test_run_suite_case_records_the_plane_torque_arm_the_engine_states(tmp_path):
    """The arm comes from the Result metadata (``plane_torque_arm``) on plane cases; unstated: r − δ/2."""
    import dataclasses

    from adapters.lammps import mapping
    from adapters.result import Result
    from validation.compare.suite import run_suite_case
    case = next(c for c in chung_ooi_cases(load_data()) if c.name == "co-t4/theta=5")
    ref = get_engine("reference")

    class Stating:
        def run(self, scene, workdir):
            r = ref.run(scene, workdir)
            return Result(r.timeseries, {**r.metadata, "plane_torque_arm": mapping.PLANE_TORQUE_ARM})
    stated = run_suite_case("lammps-like", Stating(), case, "total", tmp_path / "a")
    plain = run_suite_case("reference", ref, case, "total", tmp_path / "b")
    assert stated.plane_torque_arm == "radius" and plain.plane_torque_arm == "deformed"
    assert stated.values == plain.values
    spec = dataclasses.replace(case.spec, velocity_arm="radius", coulomb_cap="total")
    assert mapping.PLANE_TORQUE_ARM_NOTE in mapping.known_differences(case.scene(spec))
