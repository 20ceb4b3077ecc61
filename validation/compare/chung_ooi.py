"""Chung & Ooi (2011) tests 1–8 as suite cases; inputs and expected values from validation/data.

- T1: two identical spheres head-on, elastic (glass, limestone): peak force, max overlap, contact time.
- T2: sphere on a rigid plane, elastic (Al alloy, Mg alloy): the same quantities.
- T3: sphere on a rigid plane, restitution swept (Al oxide: clamped and free rules; cast iron: clamped): e_out = e_in.
- T4: oblique impact of an Al-oxide sphere on a rigid plane, |V| = 3.9 m/s, μ = 0.092, e = 0.98: in gross sliding
  (θ > 32.5°) impulse theory e_t = 1 − μ(1+e)/tan θ and Rω = −2.5 μ(1+e)V_n; below, engine against reference
  engine of the same tangential family.
- T5: oblique impact on a rigid plane at fixed V_n = 5 m/s, tangential velocity swept (steel, polyethylene; μ = 0.3,
  e = 1): in gross sliding (x = V_t/(μV_n) > 7) e_t = 1 − 2μV_n/V_t and Rω' = −2.5μ(1+e)V_n; below, engine
  against reference engine of the same family.
- T6: a sphere spinning at ω on a rigid plane, centre V_t = 0, V_n = 0.2 m/s (Al alloy, nylon; μ = 0.4, e = 0.5):
  with x = 3.5μ(1+e)V_n/(ωR) < 1 the contact slides throughout and β = −V'_st/V_st = x − 1,
  R(ω − ω') = 2.5μ(1+e)V_n, V'_t = −μ(1+e)V_n; for x > 1 engine against reference engine.
- T7: two identical spheres head-on with opposite spins whose surfaces move together at the contact: no slip,
  so ω' = ω and V'_t = 0.
- T8: T6 on a frozen sphere five times larger instead of the plane (R* = 5R/6, m* = m): the impulse theory is the
  same (its factor 3.5 does not depend on the radii or masses of solid spheres).

The "rigid" plane is a plane material ``rigid_plane_young_factor`` (1e6) times stiffer than the sphere, so E* is
within ~1e-6 of E/(1−ν²).  A plane, not a frozen grain, because the tests are defined on a plane; YADE's wall
radius (R = r/2) is handled by its adapter.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd

from adapters.scene import Particles, Scene
from reference_engine.contact import effective_young

from ..checks import Expectation
from ..collisions import CollisionSpec, analyse_collision, collision_scene
from ..theory import ImpactReduction, headon_reduction, hertz_impact, sliding_spin, sliding_tangential_restitution
from .cases import SuiteCase
from .chung_ooi_data import DATA_FILE, load_data

__all__ = ["DATA_FILE", "load_data", "tolerances", "material_spec", "rigid_e_star", "plane_builder", "spin_builder",
           "spun_builder", "analyse_spin", "analyse_spun", "analyse_oblique", "plane_reduction", "chung_ooi_cases",
           "expected_t1_t3", "spin_for_x"]


def tolerances(data: dict | None = None) -> dict[str, float]:
    """The data file's tolerances (hertz, restitution, gross_sliding, symmetric_spin, cross_engine)."""
    data = data if data is not None else load_data()
    return {k: float(v) for k, v in data["tolerances"].items()}


def material_spec(data: dict, key: str, **changes) -> CollisionSpec:
    """A CollisionSpec with the elastic constants and density of material ``key``."""
    m = data["materials"][key]
    return CollisionSpec(young=float(m["young"]), poisson=float(m["poisson"]), density=float(m["density"]), **changes)


def rigid_e_star(spec: CollisionSpec, factor: float) -> float:
    """E* of the sphere against a plane of the same ν and ``factor`` × E: 1/((1−ν²)/E (1 + 1/factor))."""
    return float(effective_young(spec.young, spec.poisson, factor * spec.young, spec.poisson))


def plane_builder(factor: float):
    """Scene builder: ``collision_scene`` with the plane given its own, ``factor`` times stiffer material."""
    def build(spec: CollisionSpec) -> Scene:
        return collision_scene(dataclasses.replace(spec, plane_young_factor=factor))
    return build


def plane_reduction(spec: CollisionSpec, factor: float) -> ImpactReduction:
    """The sphere–plane impact of ``spec`` against the ``factor`` × stiffer plane: R* = r, m* = m."""
    mass = 4.0 / 3.0 * math.pi * spec.radius ** 3 * spec.density
    return headon_reduction(rigid_e_star(spec, factor), spec.radius, mass, spec.normal_speed, spec.restitution,
                            spec.damping_end, f"rigid plane (E x {factor:g})")


def _plane_spec(data, key, steps, factor, speed, radius, **changes) -> CollisionSpec:
    spec = material_spec(data, key, radius=radius, speed=speed, plane=True, **changes)
    e_star = rigid_e_star(spec, factor)
    mass = 4.0 / 3.0 * math.pi * radius ** 3 * spec.density
    t_c = hertz_impact(e_star, radius, mass, spec.normal_speed).contact_time
    return dataclasses.replace(spec, dt=t_c / steps)


def spin_builder(omega: float):
    """Scene builder: the two-sphere collision with spins +ω and −ω about z (surfaces move together at contact)."""
    def build(spec: CollisionSpec) -> Scene:
        scene = collision_scene(spec)
        p = scene.particles
        particles = Particles(p.positions, p.radii, p.material, p.role, p.velocities,
                              [[0.0, 0.0, omega], [0.0, 0.0, -omega]])
        return scene.with_changes(particles=particles)
    return build


def analyse_spin(spec: CollisionSpec, scene: Scene, ts: pd.DataFrame) -> dict[str, float]:
    """Restitution plus the spins after the impact and the relative tangential centre velocity."""
    out = analyse_collision(spec, scene, ts).to_dict()
    out["spin_0"] = float(ts["wz_0"].iloc[-1])
    out["spin_1"] = float(ts["wz_1"].iloc[-1])
    out["tangential_velocity"] = float(ts["vy_0"].iloc[-1] - ts["vy_1"].iloc[-1])
    return out


def spun_builder(omega: float, build=None):
    """Scene builder: ``build`` (default :func:`collision_scene`) with body 0 spinning at ω about z, the rest
    not spinning, so that its contact point (at +R x̂) moves at ωR along +y (Chung & Ooi T6, T8)."""
    def spun(spec: CollisionSpec) -> Scene:
        scene = build(spec) if build is not None else collision_scene(spec)
        p = scene.particles
        spins = np.zeros((p.count, 3))
        spins[0, 2] = omega
        return scene.with_changes(particles=Particles(p.positions, p.radii, p.material, p.role, p.velocities,
                                                      spins))
    return spun


def analyse_spun(spec: CollisionSpec, scene: Scene, ts: pd.DataFrame) -> dict[str, float]:
    """Restitution, spin ω' and centre tangential velocity V'_t of body 0 after the impact, and the normalised
    recoil: β = −V'_st/V_st (V_st = ω R the contact point's initial speed; partner at rest; arm R once apart),
    spin_change = R(ω − ω')/(2.5 μ(1+e)V_n) and tangential_impulse = −V'_t/(μ(1+e)V_n), both 1 in gross
    sliding (rigid-body impulse theory, Chung & Ooi 2011 §2)."""
    out = analyse_collision(spec, scene, ts).to_dict()
    omega0 = float(scene.particles.angular_velocities[0, 2])
    w, vt = float(ts["wz_0"].iloc[-1]), float(ts["vy_0"].iloc[-1])
    impulse = math.tan(math.radians(spec.friction_angle)) * (1.0 + spec.restitution) * spec.normal_speed
    out.update(angular_velocity=w, tangential_velocity=vt,
               beta=-(vt + w * spec.radius) / (omega0 * spec.radius),
               spin_change=spec.radius * (omega0 - w) / (2.5 * impulse), tangential_impulse=-vt / impulse)
    out["coulomb_excess"] = max(0.0, out["spin_change"] - 1.0, out["tangential_impulse"] - 1.0)
    return {k: v for k, v in out.items() if v is not None}


def analyse_oblique(spec: CollisionSpec, scene: Scene, ts: pd.DataFrame) -> dict[str, float]:
    """:func:`analyse_collision` of an oblique impact on a plane plus ``coulomb_excess``: by how much the
    tangential impulse exceeds the Coulomb bound μ × the normal impulse, read from the centre's tangential
    velocity change and the spin (ΔV_t ≤ μ(1+e)V_n, R|ω'| ≤ 2.5μ(1+e)V_n; 0 when within it)."""
    out = {k: v for k, v in analyse_collision(spec, scene, ts).to_dict().items() if v is not None}
    impulse = math.tan(math.radians(spec.friction_angle)) * (1.0 + out["restitution"]) * spec.normal_speed
    dv = spec.tangential_speed * (1.0 - out["tangential_restitution"]) / impulse
    spin = spec.radius * abs(out["angular_velocity"]) / (2.5 * impulse)
    out["coulomb_excess"] = max(0.0, dv - 1.0, spin - 1.0)
    return out


def _coulomb_bound(tol: float) -> Expectation:
    return Expectation(0.0, tol, absolute=True,
                       basis="Coulomb bound: tangential impulse <= mu x normal impulse (measured excess over it)")


def spin_for_x(x: float, mu: float, e: float, normal_speed: float, radius: float) -> float:
    """ω of Chung & Ooi T6/T8 at normalised incidence x = 3.5μ(1+e)V_n/(ωR): ω = 3.5μ(1+e)V_n/(xR)."""
    return 3.5 * mu * (1.0 + e) * normal_speed / (x * radius)


def _hertz_checks(expected: dict, tol: float, basis: str) -> dict[str, Expectation]:
    return {q: Expectation(float(expected[q]), tol, basis=basis) for q in ("peak_force", "max_overlap", "contact_time")}


def chung_ooi_cases(data: dict, quick: bool = False, steps: float | None = None) -> list[SuiteCase]:
    """Suite cases of tests 1–8 (``quick``: one case per test)."""
    tol = tolerances(data)
    steps = float(steps or data["steps_per_contact"])
    factor = float(data["rigid_plane_young_factor"])
    tests = data["tests"]
    cases: list[SuiteCase] = []
    e_ok = Expectation(1.0, tol["restitution"], absolute=True, basis="elastic: e_out = 1")

    t1 = tests[1]
    for key in (["glass"] if quick else list(t1["expected"])):
        spec = material_spec(data, key, radius=t1["radius"], speed=t1["relative_speed"], steps_per_contact=steps)
        checks = _hertz_checks(t1["expected"][key], tol["hertz"], "Chung & Ooi T1, Hertz closed form (data file)")
        cases.append(SuiteCase(f"co-t1/{key}", spec, {**checks, "restitution": e_ok}, group="t1",
                               params={"material": key},
                               reduction=headon_reduction(*spec.reduced(), spec.normal_speed)))

    t2 = tests[2]
    # the quick set keeps one rigid-plane elastic impact: it is the check that the plane's own material is used
    for key in (list(t2["expected"])[:1] if quick else list(t2["expected"])):
        spec = _plane_spec(data, key, steps, factor, t2["speed"], t2["radius"])
        checks = _hertz_checks(t2["expected"][key], tol["hertz"], "Chung & Ooi T2, rigid plane (data file)")
        cases.append(SuiteCase(f"co-t2/{key}", spec, {**checks, "restitution": e_ok}, build=plane_builder(factor),
                               group="t2", params={"material": key}, reduction=plane_reduction(spec, factor)))

    t3 = tests[3]
    for key in (["al_oxide"] if quick else list(t3["expected"])):
        inputs = t3["quick_restitution_inputs"] if quick else t3["restitution_inputs"][key]
        rules = ("clamped", "free") if key == "al_oxide" and not quick else ("clamped",)
        for rule in rules:
            for e in inputs:
                if e == 1.0 and rule == "free":
                    continue
                spec = _plane_spec(data, key, steps, factor, t3["speed"], t3["radius"], restitution=float(e),
                                   damping_end=rule)
                checks = {"restitution": Expectation(float(e), tol["restitution"], absolute=True,
                                               basis="Chung & Ooi T3: e_out = e_in")}
                if e == 1.0:
                    checks.update(_hertz_checks(t3["expected"][key], tol["hertz"], "Chung & Ooi T3 elastic (data file)"))
                name = f"co-t3/{key}/e={e:g}" + ("" if e == 1.0 else f"/{rule}")
                cases.append(SuiteCase(name, spec, checks, build=plane_builder(factor), group="t3",
                                       params={"material": key, "e_in": float(e), "rule": rule},
                                       reduction=plane_reduction(spec, factor)))

    t4 = tests[4]
    mu, e4 = float(t4["friction"]), float(t4["restitution"])
    theta_f = math.degrees(math.atan(mu))
    sliding = t4["quick_angles"] if quick else t4["gross_sliding_angles"]
    partial = [] if quick else t4["partial_slip_angles"]
    for angle in sorted([*sliding, *partial]):
        spec = _plane_spec(data, t4["material"], steps, factor, t4["speed"], t4["radius"], angle=float(angle),
                           restitution=e4, friction_angle=theta_f,
                           tangential_damping_ratio=float(t4["tangential_damping_ratio"]))
        checks = {"restitution": Expectation(e4, tol["restitution"], absolute=True, basis="e_out = e_in"),
                  "coulomb_excess": _coulomb_bound(tol["gross_sliding"])}
        if angle in sliding:
            et = sliding_tangential_restitution(mu, e4, angle)
            w = -sliding_spin(mu, e4, spec.normal_speed, spec.radius)
            checks["tangential_restitution"] = Expectation(et, tol["gross_sliding"], basis="impulse theory, gross sliding")
            checks["angular_velocity"] = Expectation(w, tol["gross_sliding"], basis="impulse theory, gross sliding")
        cases.append(SuiteCase(f"co-t4/theta={angle:g}", spec, checks, build=plane_builder(factor),
                               analyse=analyse_oblique, frictional=True,
                               cross_engine=("tangential_restitution", "angular_velocity"),
                               cross_tolerance=float(tol["cross_engine"]), group="t4",
                               params={"angle": float(angle), "sliding": angle in sliding}))

    t7 = tests[7]
    spins = t7["quick_spins"] if quick else t7["spins"]
    keys = t7["materials"][:1] if quick else t7["materials"]
    theta7 = math.degrees(math.atan(float(t7["friction"])))
    for key in keys:
        for omega in spins:
            spec = material_spec(data, key, radius=t7["radius"], speed=2.0 * float(t7["normal_speed"]),
                                 restitution=float(t7["restitution"]), friction_angle=theta7,
                                 tangential_damping_ratio=0.0, steps_per_contact=steps)
            s = float(tol["symmetric_spin"])
            checks = {"spin_0": Expectation(float(omega), s, basis="symmetry: omega' = omega"),
                      "spin_1": Expectation(-float(omega), s, basis="symmetry: omega' = omega"),
                      "tangential_velocity": Expectation(0.0, s * float(omega) * spec.radius, absolute=True,
                                                   basis="symmetry: V_t' = 0 [m/s]"),
                      "restitution": Expectation(float(t7["restitution"]), tol["restitution"], absolute=True,
                                           basis="e_out = e_in")}
            cases.append(SuiteCase(f"co-t7/{key}/omega={omega:g}", spec, checks, build=spin_builder(float(omega)),
                                   analyse=analyse_spin, frictional=True, group="t7",
                                   params={"material": key, "omega": float(omega)}))
    cases += _t5_cases(data, tests[5], tol, steps, factor, quick)
    for test in (6, 8):
        cases += _spin_sweep_cases(data, test, tests[test], tol, steps, factor, quick)
    return cases


def _t5_cases(data, t5, tol, steps, factor, quick) -> list[SuiteCase]:
    """T5: V_n fixed, V_t swept; impulse theory in gross sliding (x > 7), cross-engine below."""
    mu, e, vn = float(t5["friction"]), float(t5["restitution"]), float(t5["normal_speed"])
    theta_f = math.degrees(math.atan(mu))
    sliding = t5["quick_tangential_speeds"] if quick else t5["gross_sliding_tangential_speeds"]
    partial = [] if quick else t5["partial_slip_tangential_speeds"]
    keys = t5["materials"][:1] if quick else t5["materials"]
    cases = []
    for key in keys:
        for vt in sorted([*sliding, *partial]):
            vt = float(vt)
            angle = math.degrees(math.atan2(vt, vn))
            spec = _plane_spec(data, key, steps, factor, math.hypot(vn, vt), t5["radius"], angle=angle,
                               restitution=e, friction_angle=theta_f,
                               tangential_damping_ratio=float(t5["tangential_damping_ratio"]))
            x = vt / (mu * vn)
            checks = {"restitution": Expectation(e, tol["restitution"], absolute=True, basis="e_out = e_in")}
            if vt in sliding:
                basis = f"impulse theory, gross sliding (x = {x:.3g} > 7)"
                checks["tangential_restitution"] = Expectation(sliding_tangential_restitution(mu, e, angle),
                                                               tol["gross_sliding"], basis=basis)
                # the torque arm is r - delta/2 (reference engine), r - delta (YADE wall) or r (LAMMPS), not the
                # rigid-body r: R omega' is low by up to delta/R, ~3 % on the soft polyethylene
                arm = plane_reduction(spec, factor).reference()["max_overlap"] / spec.radius
                checks["angular_velocity"] = Expectation(-sliding_spin(mu, e, spec.normal_speed, spec.radius),
                                                         tol["gross_sliding"] + arm,
                                                         basis=f"{basis}; tolerance + delta_max/R = {arm:.2g} "
                                                               "(torque arm r - O(delta))")
            else:
                checks["coulomb_excess"] = _coulomb_bound(tol["gross_sliding"])
            # partial slip depends on the model and on each engine's contact-point arms (r - delta/2, r - delta,
            # r: see the adapters' known differences), so engine against engine is reported, not asserted
            cases.append(SuiteCase(f"co-t5/{key}/vt={vt:g}", spec, checks, build=plane_builder(factor),
                                   analyse=analyse_oblique, frictional=True,
                                   cross_engine=() if vt in sliding else ("tangential_restitution", "angular_velocity"),
                                   cross_tolerance=None, group="t5",
                                   params={"material": key, "x": x, "tangential_speed": vt,
                                           "sliding": vt in sliding}))
    return cases


def _spin_sweep_cases(data, test, t, tol, steps, factor, quick) -> list[SuiteCase]:
    """T6 (plane) and T8 (frozen larger sphere): V_n fixed, centre V_t = 0, spin ω swept through x."""
    mu, e, vn, radius = float(t["friction"]), float(t["restitution"]), float(t["normal_speed"]), float(t["radius"])
    theta_f = math.degrees(math.atan(mu))
    sliding = t["quick_x"] if quick else t["gross_sliding_x"]
    partial = [] if quick else t["partial_slip_x"]
    keys = t["materials"][:1] if quick else t["materials"]
    common = dict(restitution=e, friction_angle=theta_f, tangential_damping_ratio=float(t["tangential_damping_ratio"]))
    cases = []
    for key in keys:
        for x in sorted([*sliding, *partial]):
            x = float(x)
            omega = spin_for_x(x, mu, e, vn, radius)
            if t["geometry"] == "sphere-plane":
                spec = _plane_spec(data, key, steps, factor, vn, radius, **common)
                build = spun_builder(omega, plane_builder(factor))
            else:
                spec = material_spec(data, key, radius=radius, radius2=float(t["partner_radius"]), speed=vn,
                                     frozen_partner=True, steps_per_contact=steps, **common)
                build = spun_builder(omega)
            checks = {"restitution": Expectation(e, tol["restitution"], absolute=True, basis="e_out = e_in")}
            if x in sliding:
                basis = f"impulse theory, gross sliding (x = {x:g} < 1)"
                s = tol["sliding_recoil"]
                checks["beta"] = Expectation(x - 1.0, s, absolute=True, basis=basis + ": beta = x - 1")
                checks["spin_change"] = Expectation(1.0, s, absolute=True,
                                                    basis=basis + ": R(w - w') = 2.5 mu (1+e) V_n")
                checks["tangential_impulse"] = Expectation(1.0, s, absolute=True,
                                                           basis=basis + ": V_t' = -mu (1+e) V_n")
            else:
                checks["coulomb_excess"] = _coulomb_bound(tol["gross_sliding"])
            cases.append(SuiteCase(f"co-t{test}/{key}/x={x:g}", spec, checks, build=build, analyse=analyse_spun,
                                   frictional=True,
                                   cross_engine=() if x in sliding else ("beta", "spin_change", "tangential_impulse"),
                                   cross_tolerance=None, group=f"t{test}",
                                   params={"material": key, "x": x, "omega": omega, "sliding": x in sliding}))
    return cases


def expected_t1_t3(data: dict) -> pd.DataFrame:
    """Closed-form Hertz values of T1–T3 recomputed from the data file's inputs beside the tabulated ones."""
    rows = []
    factor = float(data["rigid_plane_young_factor"])
    for test in (1, 2, 3):
        t = data["tests"][test]
        for key, exp in t["expected"].items():
            if t["geometry"] == "sphere-sphere":
                spec = material_spec(data, key, radius=t["radius"], speed=t["relative_speed"])
                h = headon_reduction(*spec.reduced(), spec.normal_speed).reference()
            else:
                spec = material_spec(data, key, radius=t["radius"], speed=t["speed"], plane=True)
                h = plane_reduction(spec, factor).reference()
            for q in ("peak_force", "max_overlap", "contact_time"):
                rows.append({"test": test, "material": key, "quantity": q, "tabulated": float(exp[q]),
                             "closed_form": float(h[q])})
    frame = pd.DataFrame(rows)
    frame["rel_error"] = np.abs(frame["closed_form"] - frame["tabulated"]) / frame["tabulated"]
    return frame
