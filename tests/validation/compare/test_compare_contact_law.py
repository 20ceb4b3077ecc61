"""Contact-law curves: the pure-Python Mindlin integrator against analytic results, the kinematics, the
comparison logic (a wrong engine result fails), and real reference-engine runs."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from adapters import get_engine
from adapters.factory import engine_class
from adapters.errors import EngineError, UnrealizableOption
from adapters.result import Result
from adapters.scene import Role
from validation.compare.contact_law import (LAW_CASES, TOLERANCES, ContactLawSpec, LawCase, closed_form,
                                            compare_law_run, engine_curve, kinematics, law_cases, law_scene,
                                            run_contact_law)
from validation.theory import contact_history

KN, KT = 5.0e7, 6.0e7          # N/m^1.5


def fixed_overlap_path(xi, delta=1e-4):
    """Constant overlap and normal +x, tangential displacement xi(step) along +y: rv = Δξ/Δt with Δt = 1."""
    n = len(xi)
    dxi = np.diff(np.concatenate([[0.0], xi]))
    rv = np.zeros((n, 3))
    rv[:, 1] = dxi
    return np.full(n, delta), np.tile([1.0, 0.0, 0.0], (n, 1)), rv


@pytest.mark.parametrize("spring", ["incremental", "total"])
def test_fixed_overlap_cycle_is_the_elastic_plastic_loop(spring):
    """At fixed δ: F_t = −k_t ξ until μF_n, slide, unload with slope k_t, reverse-slide at −μF_n."""
    delta, mu = 1e-4, 0.3
    kt = KT * math.sqrt(delta)
    fn = KN * delta ** 1.5
    xs = mu * fn / kt                               # slip displacement
    up = np.linspace(0, 2 * xs, 401)[1:]
    down = np.linspace(2 * xs, -2 * xs, 801)[1:]
    xi = np.concatenate([up, down])
    h = contact_history(*fixed_overlap_path(xi, delta), KN, KT, mu=mu, spring=spring)
    ft = -h["ft"][:, 1]                              # force on j opposes j's displacement
    expected_up = np.minimum(kt * up, mu * fn)
    expected_down = np.maximum(mu * fn - kt * (2 * xs - down), -mu * fn)
    np.testing.assert_allclose(ft, np.concatenate([expected_up, expected_down]), rtol=0, atol=1e-9 * fn)
    np.testing.assert_allclose(h["fn"], fn, rtol=1e-15)
    slid = h["sliding"]
    assert slid[:199].sum() == 0 and slid[200:400].all()          # sticks until ξ = ξ_s, then slides
    assert not slid[400:800].any() and slid[801:].all()           # unload 2ξ_s elastically, then reverse slide


def test_incremental_and_total_springs_differ_when_overlap_grows():
    """ξ = cδ, no cap: incremental F = ∫k_t dξ = (2/3) K_t c δ^{3/2}; total F = k_t ξ = K_t c δ^{3/2}."""
    c, n = 0.5, 20000
    delta = np.linspace(1e-4 / n, 1e-4, n)
    normal = np.tile([1.0, 0.0, 0.0], (n, 1))
    rv = np.zeros((n, 3))
    rv[:, 1] = c * np.diff(np.concatenate([[0.0], delta]))
    inc = contact_history(delta, normal, rv, KN, KT, mu=1e6, spring="incremental")
    tot = contact_history(delta, normal, rv, KN, KT, mu=1e6, spring="total")
    d = delta[-1]
    assert -inc["ft"][-1, 1] == pytest.approx(2 / 3 * KT * c * d ** 1.5, rel=2e-4)
    assert -tot["ft"][-1, 1] == pytest.approx(KT * c * d ** 1.5, rel=1e-12)


def test_normal_force_damping_sign_and_end_rules():
    """Approaching (v_n < 0) damping adds repulsion; separating it subtracts; clamped never attracts."""
    delta = np.array([1e-4, 1e-4, 1e-8, 1e-8])
    normal = np.tile([1.0, 0.0, 0.0], (4, 1))
    rv = np.array([[-1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]])
    c0 = 100.0
    free = contact_history(delta, normal, rv, KN, KT, damping=c0, clamp=False)
    clamped = contact_history(delta, normal, rv, KN, KT, damping=c0, clamp=True)
    el = KN * delta ** 1.5
    damp = c0 * delta ** 0.25
    np.testing.assert_allclose(free["fn"], el - damp * rv[:, 0])
    assert free["fn"][0] > el[0] > free["fn"][1]
    assert free["fn"][2] < 0 and clamped["fn"][2] == 0.0
    np.testing.assert_allclose(clamped["fn"][:2], free["fn"][:2])


def test_total_cap_bounds_the_viscous_part_and_elastic_cap_does_not():
    """With tangential damping while sticking, the 'elastic' cap lets |F_t| exceed μF_n, 'total' does not."""
    n = 50
    delta = np.full(n, 1e-4)
    normal = np.tile([1.0, 0.0, 0.0], (n, 1))
    rv = np.zeros((n, 3))
    rv[:, 1] = 1.0                   # k_t v_t dt = 0.6 N per step, C_t v_t = 1 N, mu F_n = 2.5 N
    rv[:, 0] = -1e-3
    kw = dict(damping=10.0, mu=0.05, ct_ratio=1.0, dt=1e-6)
    tot = contact_history(delta, normal, rv, KN, KT, cap="total", **kw)
    el = contact_history(delta, normal, rv, KN, KT, cap="elastic", **kw)
    assert np.all(np.linalg.norm(tot["ft"], axis=1) <= 0.05 * tot["fn"] * (1 + 1e-12))
    assert np.any(np.linalg.norm(el["ft"], axis=1) > 0.05 * el["fn"] * 1.01)


def test_opening_contact_clears_the_tangential_state():
    delta = np.array([1e-4, 1e-4, -1e-6, 1e-4])
    normal = np.tile([1.0, 0.0, 0.0], (4, 1))
    rv = np.array([[0, 1e-7, 0]] * 4)
    h = contact_history(delta, normal, rv, KN, KT, mu=10.0)
    assert h["ft"][2, 1] == 0.0
    assert h["ft"][3, 1] == pytest.approx(h["ft"][0, 1])


def test_bad_options_are_one_line_errors():
    with pytest.raises(ValueError, match="spring = 'linear'"):
        contact_history([1e-4], [[1, 0, 0]], [[0, 0, 0]], KN, KT, spring="linear")
    from adapters.scene import SceneError
    with pytest.raises(SceneError, match="overlap"):
        ContactLawSpec(overlap=1e-3, radius=0.01)


# ----------------------------------------------------------------------------------------- kinematics
SPEC = ContactLawSpec(steps=1000, samples=100)


def test_normal_ramp_peaks_at_half_time_and_ends_at_zero():
    kin = kinematics(SPEC, LawCase("normal-elastic"))
    t = np.array([0.0, SPEC.duration / 2, SPEC.duration])
    delta = 2 * SPEC.radius - np.linalg.norm(kin.position(t), axis=1)
    np.testing.assert_allclose(delta, [0.0, SPEC.overlap, 0.0], atol=1e-12 * SPEC.radius)


def test_cycle_turns_round_and_reverses_to_minus_amplitude():
    kin = kinematics(SPEC, LawCase("tangential-cycle"))
    t1 = SPEC.duration / (1 + math.sqrt(2))
    y = kin.position(np.array([t1, SPEC.duration]))[:, 1]
    a = SPEC.tangential_amplitude * SPEC.overlap
    np.testing.assert_allclose(y, [a, -a], rtol=1e-12)
    assert kin.velocity(np.array([t1]))[0, 1] == pytest.approx(0.0, abs=1e-15)


def test_driver_is_so_heavy_that_the_contact_perturbs_it_by_epsilon():
    for case in LAW_CASES:
        scene = law_scene(SPEC, case)
        kin = kinematics(SPEC, case)
        assert list(scene.particles.role) == [Role.FREE, Role.FROZEN]
        assert scene.recording.bodies == (0, 1)
        mass = 4 / 3 * math.pi * SPEC.radius ** 3 * scene.materials[0].density
        assert SPEC.force_scale / (mass * np.linalg.norm(kin.a)) == pytest.approx(SPEC.perturbation, rel=1e-12)
        assert scene.n_steps == SPEC.steps and scene.sample_every == SPEC.steps // SPEC.samples


def test_damped_ramp_has_the_requested_damping_ratio_at_mid_loading():
    case = LawCase("normal-damped", "clamped")
    cf = closed_form(SPEC, case)
    loading = cf[cf["time"] <= SPEC.duration / 2]
    k = int(np.argmin(np.abs(loading["delta"] - SPEC.overlap / 2)))
    ratio = loading["fn_damping"].iloc[k] / loading["fn_elastic"].iloc[k]
    assert ratio == pytest.approx(SPEC.damping_ratio, rel=2e-2)
    assert kinematics(SPEC, case).restitution < 1.0


def test_damped_cycle_has_the_requested_viscous_fraction_and_the_caps_differ():
    """C_t v_t = f μ F_n at the start; 'total' keeps |F_t| ≤ μF_n throughout, 'elastic' exceeds it while
    sticking (viscous part on top) and the two differ by ~f; the undamped cycle's caps coincide."""
    elastic = dataclasses.replace(DAMPED_TOTAL_CAP, coulomb_cap="elastic")
    assert DAMPED_TOTAL_CAP.name == "tangential-cycle-damped/incremental/total-cap/ct=1"
    assert DAMPED_TOTAL_CAP.model == "clamped/incremental/total-cap/ct=1"
    kin = kinematics(SPEC, DAMPED_TOTAL_CAP)
    assert kin.restitution < 1.0
    scene = law_scene(SPEC, DAMPED_TOTAL_CAP)
    assert scene.contact_model.coulomb_cap == "total" and scene.contact_model.tangential_damping_ratio == 1.0
    tot, el = closed_form(SPEC, DAMPED_TOTAL_CAP), closed_form(SPEC, elastic)
    ft = lambda f: np.linalg.norm(f[["ft_x", "ft_y", "ft_z"]].to_numpy(), axis=1)   # noqa: E731
    assert np.all(ft(tot) <= kin.mu * tot["fn"].to_numpy() * (1 + 1e-12))
    assert np.max(ft(el) / (kin.mu * el["fn"].to_numpy())) > 1 + 0.5 * SPEC.tangential_damping_fraction
    # first step: k_t v_t dt elastic plus C_t v_t viscous, the latter f μ F_n
    alpha = el.attrs["alpha"]
    mass = kin.mass
    c_t = alpha * math.sqrt(mass * SPEC.k_n) * SPEC.overlap ** 0.25
    assert c_t * kin.v0[1] == pytest.approx(SPEC.tangential_damping_fraction * kin.mu * SPEC.force_scale, rel=1e-6)
    undamped = LawCase("tangential-cycle", tangential_spring="incremental")
    a = closed_form(SPEC, undamped)
    b = closed_form(SPEC, dataclasses.replace(undamped, coulomb_cap="total"))
    np.testing.assert_array_equal(a[["ft_x", "ft_y", "ft_z"]].to_numpy(), b[["ft_x", "ft_y", "ft_z"]].to_numpy())


def test_quick_cases_are_a_subset():
    quick = law_cases(quick=True)
    assert set(quick) < set(LAW_CASES) and {c.kind for c in quick} == {"normal-elastic", "normal-damped",
                                                                  "tangential-cycle"}


# ----------------------------------------------------------------------------------------- comparison logic
def fake_timeseries(spec, case, scale=1.0, drop_last=False) -> pd.DataFrame:
    """What a perfect engine would record (closed form at the sample steps), forces times ``scale``."""
    cf = closed_form(spec, case)
    every = spec.steps // spec.samples
    s = cf[cf["step"] % every == 0]
    n = s[["n_x", "n_y", "n_z"]].to_numpy()
    force = scale * (s["fn"].to_numpy()[:, None] * n + s[["ft_x", "ft_y", "ft_z"]].to_numpy())
    pos = -(n * (2 * spec.radius - s["delta"].to_numpy())[:, None])
    ts = pd.DataFrame({"time": s["time"].to_numpy(), "fx_1": force[:, 0], "fy_1": force[:, 1],
                       "fz_1": force[:, 2], "x_0": pos[:, 0], "y_0": pos[:, 1], "z_0": pos[:, 2]})
    return ts.iloc[:-1] if drop_last else ts


DAMPED_TOTAL_CAP = LawCase("tangential-cycle", tangential_spring="incremental", coulomb_cap="total",
                           tangential_damping_ratio=1.0)


@pytest.mark.parametrize("case", [LawCase("normal-elastic"), LawCase("normal-damped", "free"),
                                  LawCase("tangential-cycle", tangential_spring="total"), DAMPED_TOTAL_CAP],
                         ids=lambda c: c.name)
def test_a_perfect_engine_passes_and_a_one_percent_wrong_one_fails(case):
    cf = closed_form(SPEC, case)
    mu = cf.attrs["mu"]
    good = compare_law_run("fake", SPEC, case, engine_curve(SPEC, case, fake_timeseries(SPEC, case), cf), mu)
    assert all(r.passed for r in good)
    bad = compare_law_run("fake", SPEC, case, engine_curve(SPEC, case, fake_timeseries(SPEC, case, 1.01), cf), mu)
    force_rows = [r for r in bad if r.quantity != "trajectory"]
    assert force_rows and not any(r.passed for r in force_rows)
    assert all(r.rel_error > TOLERANCES[r.quantity] for r in force_rows)


def test_an_incomplete_run_is_an_error_not_a_comparison():
    case = LawCase("normal-elastic")
    with pytest.raises(EngineError, match="incomplete"):
        engine_curve(SPEC, case, fake_timeseries(SPEC, case, drop_last=True), closed_form(SPEC, case))


class ScaledReference:
    """A deliberately wrong engine: the reference engine with every recorded force 2 % too large."""
    name = "scaled"

    def __init__(self):
        self.inner = get_engine("reference")

    def run(self, scene, workdir):
        res = self.inner.run(scene, workdir)
        ts = res.timeseries.copy()
        for c in ("fx_1", "fy_1", "fz_1"):
            ts[c] *= 1.02
        return Result(ts, res.metadata, res.snapshots)


class Refuses:
    name = "refuses"

    def run(self, scene, workdir):
        raise UnrealizableOption("refuses", "contact_model.damping_end", scene.contact_model.damping_end,
                                 "only a test")


def test_run_contact_law_flags_a_wrong_engine_and_records_unrealizable(tmp_path):
    cases_spec = dataclasses.replace(SPEC)
    out = run_contact_law({"scaled": ScaledReference(), "refuses": Refuses()}, cases_spec, tmp_path, quick=True)
    t = out.table
    scaled = t[(t.engine == "scaled") & (t.quantity != "trajectory")]
    assert len(scaled) and not scaled["passed"].any()
    refused = t[t.engine == "refuses"]
    assert (refused["quantity"] == "run").all() and refused["passed"].isna().all()
    assert refused["note"].str.startswith("not realizable: refuses cannot realize").all()
    assert not out.passed


# ----------------------------------------------------------------------------------------- reference engine
def test_reference_engine_matches_the_closed_forms(tmp_path):
    """Normal elastic, damped (both rules), tangential unload/reverse, Coulomb cap and the oblique ramp."""
    out = run_contact_law({"reference": get_engine("reference")}, SPEC, tmp_path)
    t = out.table[(out.table.engine == "reference") & (out.table.quantity != "initial_stick")]
    ran = list(LAW_CASES)                 # the twist case too: the reference engine runs it with twist_rotation
    cycles = sum(c.kind == "tangential-cycle" for c in ran)
    assert len(t) == 2 * len(ran) + cycles            # a term and the trajectory per case; cycles have two terms
    bad = t[~t["passed"].astype(bool)]
    assert bad.empty, bad.to_string()
    fam = out.table[out.table.quantity == "family_difference"].set_index("case")["rel_error"]
    assert fam["oblique-ramp"] > 0.1 > 1e-3 > fam["tangential-cycle"]   # families differ only with varying overlap


def test_reference_engine_twist_option_follows_the_twist_closed_form(tmp_path):
    """With twist_rotation the reference engine's spinning contact follows the twist closed form (YADE's
    ScGeom::rotate), and is measurably off the plain one; without it, the reverse."""
    from validation.compare.contact_law import SPIN, compare_law_run, engine_curve, law_scene, realizes_twist
    twist = LawCase("tangential-cycle", tangential_spring="incremental", spin=SPIN, twist=True)
    plain = dataclasses.replace(twist, twist=False)
    assert law_scene(SPEC, twist).contact_model.twist_rotation and realizes_twist(engine_class("reference"), True)
    assert not realizes_twist(engine_class("liggghts"), True) and not realizes_twist(engine_class("yade"), False)
    for ran in (twist, plain):
        res = get_engine("reference").run(law_scene(SPEC, ran), tmp_path / ran.name.replace("/", "-"))
        for case in (twist, plain):
            cf = closed_form(SPEC, case)
            rows = compare_law_run("reference", SPEC, case, engine_curve(SPEC, case, res.timeseries, cf),
                                   cf.attrs["mu"])
            verdict = {r.quantity: r.passed for r in rows}
            assert verdict["tangential_stick"] is (case == ran) and verdict["coulomb_cap"] is (case == ran), rows


def test_lammps_spinning_case_takes_its_full_radius_arm_in_the_closed_form():
    from validation.compare.contact_law import SPIN, engine_case
    plain = LawCase("tangential-cycle", tangential_spring="incremental", spin=SPIN)
    lmp = engine_case(engine_class("lammps"), plain)
    assert lmp.velocity_arm == "radius" and lmp.name == plain.name + "/radius-arm"
    assert engine_case(engine_class("yade"), plain) is plain
    assert engine_case(engine_class("lammps"), LawCase("normal-elastic")).velocity_arm == "deformed"
    assert law_scene(SPEC, lmp).contact_model.velocity_arm == "radius"
    a, b = closed_form(SPEC, plain), closed_form(SPEC, lmp)
    diff = np.abs(a["ft_y"] - b["ft_y"]).max() + np.abs(a["ft_z"] - b["ft_z"]).max()
    assert diff > 1e-9 * np.abs(a["ft_y"]).max()


def test_reference_engine_starts_a_contact_present_at_t0_with_an_empty_history(tmp_path):
    case = LawCase("tangential-cycle", tangential_spring="total")
    res = get_engine("reference").run(law_scene(SPEC, case), tmp_path)
    cf = closed_form(SPEC, case)
    rows = compare_law_run("reference", SPEC, case, engine_curve(SPEC, case, res.timeseries, cf), cf.attrs["mu"])
    assert {r.quantity: r.passed for r in rows}["initial_stick"]


def test_natural_ratio_is_the_one_liggghts_realizes():
    from adapters.liggghts.mapping import natural_damping_ratio
    from adapters.scene import Material
    from validation.compare.contact_law import natural_ratio
    m = Material(SPEC.young, SPEC.poisson, 2500.0)
    assert natural_ratio(SPEC.poisson) == pytest.approx(natural_damping_ratio(m, m), rel=1e-14)
    assert natural_ratio(0.3) == pytest.approx(0.9075, abs=1e-4)
    damped = [c for c in LAW_CASES if c.damped_tangential and c.tangential_damping_ratio != 1.0]
    assert {(c.tangential_spring, c.coulomb_cap) for c in damped} == {("incremental", "elastic"), ("total", "elastic")}


def test_twist_turns_the_stored_force_about_the_normal_by_phi_per_step():
    """No tangential motion, a stored force along +y and φ per step about n = +x: F_el turns towards +z by
    φ per step (to first order, F_el -= F_el x φn as YADE's ScGeom::rotate); without twist it stays put."""
    n, phi = 200, 1e-4
    delta = np.full(n, 1e-4)
    normal = np.tile([1.0, 0.0, 0.0], (n, 1))
    rv = np.zeros((n, 3))
    rv[0, 1] = -1.0                                  # one increment: F_el = +k_t dt along y (dt = 1e-6)
    kw = dict(mu=10.0, dt=1e-6)
    plain = contact_history(delta, normal, rv, KN, KT, **kw)
    turned = contact_history(delta, normal, rv, KN, KT, twist=np.full(n, phi), **kw)
    assert plain["ft"][-1, 2] == 0.0
    angle = math.atan2(turned["ft"][-1, 2], turned["ft"][-1, 1])
    assert angle == pytest.approx((n - 1) * phi, rel=1e-6)    # the first step's twist acts on F_el = 0
    with pytest.raises(ValueError, match="twist with spring = 'total'"):
        contact_history(delta, normal, rv, KN, KT, spring="total", twist=np.full(n, phi))


def test_spinning_cycle_closed_forms_measure_the_twist():
    from validation.compare.contact_law import SPIN, family_checks, realizes_twist
    spinning = [c for c in LAW_CASES if c.spin]
    assert {c.name for c in spinning} == {"tangential-cycle-spinning/incremental/twist",
                                          "tangential-cycle-spinning/incremental/no-twist",
                                          "tangential-cycle-spinning/total/no-twist"}
    scene = law_scene(SPEC, spinning[0])
    assert scene.particles.angular_velocities[0].tolist() == [SPIN, 0.0, 0.0]
    rows, forms = family_checks(SPEC, spinning)
    twist = {r.quantity: r.rel_error for r in rows}["twist_difference"]
    assert 0.03 < twist < 0.15                       # F_t turned by ~½ω t: several percent at 300 rad/s over 1 ms
    twisting = [n for n in ("reference", "yade", "liggghts", "lammps") if realizes_twist(engine_class(n), True)]
    assert twisting == ["reference", "yade"] and realizes_twist(engine_class("reference"), False)
