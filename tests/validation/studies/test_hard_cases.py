"""Hard cases on every engine: each case's own checks must pass (stiff, high speed, e = 0.05, μ = 1, 1:5,
resting packing, fast intruder, grazing, periodic contact, zero overlap), and bad inputs are refused.

Each engine run takes about a second (YADE up to a few); YADE and LIGGGHTS tests are skipped only when the
binary is absent."""
from __future__ import annotations

import math

import numpy as np
import pytest

from adapters import get_engine
from adapters.errors import EngineDiverged, SceneNotSupported
from adapters.scene import SceneError
from validation.checks import failure_lines
from validation.studies import hard_cases as hc
from validation.studies import stability as st

ENGINE_CASES = sorted(hc.HARD_CASES)


def _engine(name: str):
    return get_engine(name) if name == "reference" else get_engine(name, closest=True)


def _run(name: str, case: hc.HardCase, tmp_path):
    engine = _engine(name)
    streamed = []
    result, checks = hc.run_hard_case(case, engine, tmp_path / name, on_record=streamed.append)
    assert streamed == checks and checks and all(c.engine == engine.name and c.case for c in checks)
    fails = failure_lines(checks)
    assert not fails, f"{name} / {case.name}: " + "; ".join(fails)
    return result


# ------------------------------------------------------------------------------------ reference engine
@pytest.mark.parametrize("case", ENGINE_CASES)
def test_reference_hard_case(case, tmp_path):
    _run("reference", hc.HARD_CASES[case](), tmp_path)


def test_high_speed_case_is_above_five_percent_overlap():
    case = hc.high_speed()
    spec_overlap = float(case.hard_because.split("max overlap ")[1].split(" %")[0])
    assert spec_overlap > 5.0


def test_stiff_case_is_stiff():
    assert hc.stiff().scene.materials[0].young == 2e11


def test_polydisperse_case_ratio():
    radii = hc.polydisperse().scene.particles.radii
    assert radii.max() / radii.min() == pytest.approx(5.0)


def test_checks_catch_a_broken_outcome(tmp_path):
    """A case's checks fail when the physics is wrong: a 2e11 Pa impact judged against 1e9 Pa theory."""
    soft = hc.stiff()
    wrong = hc.collision_case("wrong", hc.CollisionSpec(young=1e9, speed=0.5, steps_per_contact=100),
                              "judged against the wrong modulus", e_target=1.0)
    result = get_engine("reference").run(soft.scene, tmp_path / "w")
    fails = failure_lines(wrong.check(result))
    assert fails and "peak_force" in fails[0], "checks passed a 200x stiffer collision as if it were the soft one"


def test_resting_packing_check_detects_creep(tmp_path):
    case = hc.resting_packing()
    result = get_engine("reference").run(case.scene, tmp_path / "r")
    b = case.scene.recording.bodies[0]
    ts = result.timeseries.copy()
    ts[f"z_{b}"] = ts[f"z_{b}"] - np.linspace(0, 1e-3, len(ts))      # a slow sink of 1 mm
    result.timeseries = ts
    assert any("creep" in f for f in failure_lines(case.check(result)))


def test_zero_overlap_case_touches_exactly():
    p = hc.zero_overlap().scene.particles
    assert np.linalg.norm(p.positions[1] - p.positions[0]) == p.radii[0] + p.radii[1]


def test_periodic_contact_straddles_the_boundary():
    scene = hc.periodic_contact().scene
    p = scene.particles
    direct = abs(p.positions[1, 0] - p.positions[0, 0])
    assert direct > 4 * p.radii[0] and scene.domain.lengths[0] - direct < 2 * p.radii[0] + 1e-3


def test_dt_just_below_critical_reference(tmp_path):
    """Measured critical Δt of the packing; 0.9 × it stays bounded, 1.3 × the unstable step blows up."""
    res = st.critical_time_step(st.CASES["packing"], "reference", tmp_path / "bisect", rel_tol=0.1)
    assert res.critical_dt is not None and res.unstable_dt is not None
    near = hc.packing_at(0.9 * res.critical_dt)
    _run("reference", near, tmp_path)
    over = hc.packing_at(1.3 * res.unstable_dt)
    # a diverging run stops early with a typed error (the engine's blow-up check), never a normal result
    with pytest.raises(EngineDiverged, match="blew up"):
        get_engine("reference").run(over.scene, tmp_path / "over")


@pytest.mark.parametrize("what, build, field", hc.rejected_inputs(), ids=[r[0] for r in hc.rejected_inputs()])
def test_rejected_at_input(what, build, field):
    with pytest.raises(SceneError) as info:
        build()
    assert info.value.field_name == field, f"{what}: error names {info.value.field_name!r}"
    assert "\n" not in str(info.value)


def test_nan_never_reaches_an_engine(tmp_path):
    """A scene is validated on construction, so with_changes cannot smuggle NaN through either."""
    scene = hc.stiff().scene
    with pytest.raises(SceneError):
        scene.with_changes(dt=math.nan)
    with pytest.raises(SceneError):
        scene.with_changes(gravity=(0.0, math.inf, 0.0))


# ------------------------------------------------------------------------------------ YADE
@pytest.mark.yade
@pytest.mark.parametrize("case", ENGINE_CASES)
def test_yade_hard_case(case, tmp_path):
    _run("yade", hc.HARD_CASES[case](), tmp_path)


@pytest.mark.yade
def test_yade_dt_just_below_critical(tmp_path):
    res = st.critical_time_step(st.CASES["packing"], "reference", tmp_path / "bisect", rel_tol=0.1)
    _run("yade", hc.packing_at(0.9 * res.critical_dt, duration_steps=1500), tmp_path)


# ------------------------------------------------------------------------------------ LIGGGHTS
LIGGGHTS_CASES = [c for c in ENGINE_CASES if c != "low_restitution"]


@pytest.mark.liggghts
@pytest.mark.parametrize("case", LIGGGHTS_CASES)
def test_liggghts_hard_case(case, tmp_path):
    _run("liggghts", hc.HARD_CASES[case](), tmp_path)


@pytest.mark.liggghts
def test_liggghts_refuses_e_005_and_runs_the_nearest(tmp_path):
    """LIGGGHTS requires coefficientRestitution > 0.05: e = 0.05 is refused before anything runs (clamped: it
    would need e_L = 0 — overdamped; free: e_L = 0.05 itself); e = 0.06 with the free end rule runs."""
    for rule in ("clamped", "free"):
        with pytest.raises(SceneNotSupported, match="0.05"):
            _engine("liggghts").run(hc.low_restitution(0.05, rule).scene, tmp_path / rule)
    _run("liggghts", hc.low_restitution(0.06, "free"), tmp_path)


@pytest.mark.liggghts
def test_liggghts_dt_just_below_critical(tmp_path):
    res = st.critical_time_step(st.CASES["packing"], "reference", tmp_path / "bisect", rel_tol=0.1)
    _run("liggghts", hc.packing_at(0.9 * res.critical_dt, duration_steps=1500), tmp_path)
