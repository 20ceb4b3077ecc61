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
    assert set(data["tests"]) == {1, 2, 3, 4, 7}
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


def test_chung_ooi_cases_cover_tests_1_to_4_and_7():
    data = load_data()
    groups = {c.group for c in chung_ooi_cases(data)}
    assert groups == {"t1", "t2", "t3", "t4", "t7"}
    t4 = [c for c in chung_ooi_cases(data) if c.group == "t4"]
    sliding = [c for c in t4 if c.params["sliding"]]
    assert sliding and all("angular_velocity" in c.expectations for c in sliding)
    assert all(c.frictional and c.cross_engine for c in t4)
    quick = suite_cases(quick=True)
    assert len(quick) < len(suite_cases()) and {c.group for c in quick} >= {"headon", "layer", "t1", "t3", "t4", "t7"}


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
