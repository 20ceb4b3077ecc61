"""The two-particle collision suite on every engine, against closed forms and against each other.

Cases: head-on elastic and damped impacts of two equal spheres (Hertz closed form; damped: the exact scaled
damped-Hertz ODE, both end rules where the engine can), a sphere on a frozen grain (m* = m), a sphere on a
frozen grain layer (:func:`validation.theory.layer_reduction`), and Chung & Ooi (2011) tests 1–8
(:mod:`validation.compare.chung_ooi`).  Each engine runs frictional cases with the tangential families it
states (``adapters.base.EngineConventions.tangential_springs``: YADE incremental, LIGGGHTS total; the
reference engine both), so partial-slip oblique impacts, which depend on the family, are compared engine
against reference engine of the same family; an engine that states none has them not realizable.

YADE's precision builds (``yade-longdouble``, ``-float128``, ``-mpfr150``, where installed) run the head-on
cases beside the double build (engine column ``yade-<precision>``): their own checks, and each quantity against
YADE double.  Where the spheres touch exactly at a step (δ = 0 in exact arithmetic, as
:func:`validation.collisions.collision_scene` starts them) the builds' damped restitution differs by ~1e-6:
the round-off sign of that δ decides whether a contact exists, and the Tsuji damping force ∝ δ^{1/4}
(Hilton & Tordesillas 2013, Eq. 3) is singular at first touch, so a 1e-19 m overlap gives a finite one-step
impulse.  They run at t_c/200 (the cost study's resolution, ``/t_c-200``), and the ``/mid-step`` variant starts
first touch half a step into the contact, where the builds agree to round-off (see :mod:`adapters.yade.mapping`).

LAMMPS' contact-point velocity uses the full radii (``EngineConventions.velocity_arm``) and it caps the total
tangential force only (``EngineConventions.coulomb_caps``): it runs the frictional cases with
``velocity_arm = 'radius'`` and ``coulomb_cap = 'total'``, and its rows are asserted against a reference-engine
run of the same case with the same options (run for that comparison only, not a row of its own).  Its plane
contacts (fix wall/gran) take the torque with arm r, not r − δ/2 (Result metadata ``plane_torque_arm``), which
no option selects: on sphere–plane cases its spin rows against the reference are informative
(:func:`torque_arm_note`), the other engines' stay asserted.

Output: :class:`validation.checks.Check` records, one at a time (``on_record``), gathered in a
:class:`SuiteOutcome` whose ``table`` is the tidy table.  A combination an engine cannot realize gives one
record, quantity ``run``, passed None and the engine's reason.  The Hertz and restitution tolerances are
the Chung & Ooi data file's (validation/data/chung_ooi_2011.yaml).
"""
from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
import pandas as pd

from adapters.base import engine_conventions
from adapters.errors import EngineError, EngineUnavailable, SceneNotSupported, UnrealizableOption
from adapters.scene import Domain, Particles, Recording, Role, Scene

from ..checks import Check, CheckedOutcome, Expectation, RecordSink, emit
from ..collisions import CollisionSpec, parabolic_peak, zero_crossings
from ..theory import headon_reduction, layer_reduction
from . import chung_ooi
from .cases import SuiteCase, model_label
from .contact_law import spring_refusal

log = logging.getLogger(__name__)

__all__ = ["SuiteOutcome", "headon_cases", "layer_cases", "layer_spec_reduction", "layer_scene", "analyse_layer",
           "layer_curve", "suite_cases", "CaseRun", "run_suite_case", "iter_suite", "suite_checks", "run_suite",
           "cross_engine_checks", "DAMPED_STEPS_PER_CONTACT", "CROSS_HEADON_TOL", "LAYER_TOL", "LAYER_SPEED",
           "precision_engines", "precision_cases", "precision_checks", "midstep_scene", "PRECISION_TOL",
           "PRECISION_TOUCH_TOL", "PRECISION_STEPS", "convention", "TORQUE_ARM_QUANTITIES", "torque_arm_note"]

#: damped impacts converge at first order in dt (the damping force sees the half-step velocity and δ^{1/4} is
#: singular at first touch): peak force 6.7e-3, 1.4e-3, 5.3e-4 off the ODE at 100, 400, 1000 steps per contact
DAMPED_STEPS_PER_CONTACT = 1000.0
CROSS_HEADON_TOL = 1e-4    #: head-on impacts, engine against the reference engine at the same dt
LAYER_TOL = 2e-3           #: frozen layer against its 1-D reduction (neglects O(δ/r) geometry; see layer_reduction)
LAYER_SPEED = 0.05         #: m/s; small so that δ/r ~ 1e-3 and the neglected geometric terms stay ~1e-4
#: precision build against YADE double, first touch mid-step: round-off only (measured 3e-14 on e)
PRECISION_TOL = 1e-10
#: the same with first touch exactly on a step: the round-off overlap's one-step damping impulse (measured
#: Δe = 1e-6 with mpfr150 at 200 steps per contact; see the module docstring)
PRECISION_TOUCH_TOL = 1e-5
#: the head-on cases the precision builds run (and their mid-step variants) ...
PRECISION_CASES = ("headon-elastic", "headon-damped/clamped")
#: ... at t_c/200, the cost study's resolution, where the first-touch difference was found
PRECISION_STEPS = 200.0


# ----------------------------------------------------------------------------------------- cases
def _reduction_expectations(reduction, tol: dict[str, float], restitution_ref: float, peak_tol: float,
                            basis: str, restitution_basis: str) -> dict[str, Expectation]:
    ref = reduction.reference()
    out = {q: Expectation(ref[q], peak_tol, basis=basis) for q in ("peak_force", "max_overlap", "contact_time")}
    out["restitution"] = Expectation(restitution_ref, tol["restitution"], absolute=True, basis=restitution_basis)
    return out


def headon_cases(steps_per_contact: float = 100.0, quick: bool = False, data: dict | None = None) -> list[SuiteCase]:
    """Head-on equal spheres (elastic; e = 0.5 clamped and free) and a sphere on a frozen grain (e = 0.5)."""
    tol = chung_ooi.tolerances(data)
    base = CollisionSpec(steps_per_contact=steps_per_contact)
    variants = [("headon-elastic", {}), ("headon-damped/clamped", {"restitution": 0.5}),
                ("headon-damped/free", {"restitution": 0.5, "damping_end": "free"}),
                ("frozen-grain/clamped", {"restitution": 0.5, "frozen_partner": True})]
    if quick:
        variants = [v for v in variants if v[0] != "headon-damped/free"]
    cases = []
    for name, changes in variants:
        spec = dataclasses.replace(base, **changes)
        if spec.restitution < 1:
            spec = dataclasses.replace(spec, steps_per_contact=max(steps_per_contact, DAMPED_STEPS_PER_CONTACT))
        basis = ("Hertz closed form" if spec.restitution == 1 else
                 f"damped-Hertz ODE ({spec.damping_end}), {spec.steps_per_contact:g} steps per contact")
        reduction = headon_reduction(*spec.reduced(), spec.normal_speed, spec.restitution, spec.damping_end, basis)
        expect = _reduction_expectations(reduction, tol, spec.restitution, tol["hertz"], basis, "e_out = e_in")
        cases.append(SuiteCase(name, spec, expect, group="headon",
                               cross_engine=("peak_force", "max_overlap", "contact_time", "restitution"),
                               cross_tolerance=CROSS_HEADON_TOL, reduction=reduction,
                               params={"e_in": spec.restitution, "rule": spec.damping_end}))
    return cases


def layer_spec_reduction(spec: CollisionSpec):
    """:func:`validation.theory.layer_reduction` of ``spec``'s sphere (E*, R* of two of its grains, its mass)."""
    e_star, r_star, _ = spec.reduced()
    mass = 4.0 / 3.0 * math.pi * spec.radius ** 3 * spec.density
    return layer_reduction(e_star, r_star, mass, spec.speed, spec.restitution, spec.damping_end)


def layer_scene(spec: CollisionSpec) -> Scene:
    """Sphere 0 above the hollow of four frozen grains (1–4) at (±r, ±r, 0), two steps of travel from contact."""
    r, v, dt = spec.radius, spec.speed, spec.time_step
    z_c = r * math.sqrt(2.0)
    t_c = layer_spec_reduction(spec).reference()["contact_time"]
    gap = 2.0 * v * dt
    pos = [[0.0, 0.0, z_c + gap]] + [[sx * r, sy * r, 0.0] for sx in (-1, 1) for sy in (-1, 1)]
    particles = Particles(pos, [r] * 5, role=[Role.FREE] + [Role.FROZEN] * 4,
                          velocities=[[0.0, 0.0, -v]] + [[0.0, 0.0, 0.0]] * 4)
    return Scene(materials=(spec.material,), particles=particles,
                 domain=Domain((-4 * r, -4 * r, -4 * r), (4 * r, 4 * r, 6 * r)), dt=dt,
                 duration=gap / v + 1.5 * t_c + 10 * dt, name="frozen-layer",
                 contact_model=spec.contact_model,
                 recording=Recording(bodies=(0,), body_states=True, kinetic_energy=False, coordination=False),
                 allow_unstable_dt=spec.dt is not None)


def analyse_layer(spec: CollisionSpec, scene: Scene, ts: pd.DataFrame) -> dict[str, float]:
    """Peak vertical force on the sphere, max overlap with one grain, overlap time and −v_z(end)/v."""
    r = spec.radius
    t = np.concatenate([[0.0], ts["time"].to_numpy()])
    centre = np.stack([np.concatenate([[scene.particles.positions[0, a]], ts[f"{q}_0"].to_numpy()])
                       for a, q in enumerate("xyz")], axis=1)
    overlap = 2.0 * r - np.linalg.norm(centre - scene.particles.positions[1], axis=1)
    t_in, t_out = zero_crossings(t, overlap)
    if not math.isfinite(t_in) or overlap[-1] > 0:
        raise EngineError("the sphere did not leave the layer within the simulated time: no complete impact")
    force = np.concatenate([[0.0], ts["fz_0"].to_numpy()])
    return {"peak_force": parabolic_peak(t, force), "max_overlap": parabolic_peak(t, overlap),
            "contact_time": t_out - t_in, "restitution": float(ts["vz_0"].iloc[-1] / spec.speed)}


def layer_curve(spec: CollisionSpec, scene: Scene, ts: pd.DataFrame) -> pd.DataFrame:
    """time, overlap with one grain and the vertical force on the sphere, for figures."""
    centre = ts[["x_0", "y_0", "z_0"]].to_numpy()
    overlap = 2.0 * spec.radius - np.linalg.norm(centre - scene.particles.positions[1], axis=1)
    return pd.DataFrame({"time": ts["time"].to_numpy(), "overlap": overlap, "force": ts["fz_0"].to_numpy(),
                         "tangential_force": np.zeros(len(ts))})


def layer_cases(steps_per_contact: float = 1000.0, quick: bool = False, data: dict | None = None) -> list[SuiteCase]:
    """The sphere on a frozen grain layer, elastic and e = 0.5 (clamped; free unless ``quick``)."""
    tol = chung_ooi.tolerances(data)
    variants = [("frozen-layer/elastic", 1.0, "clamped"), ("frozen-layer/clamped", 0.5, "clamped"),
                ("frozen-layer/free", 0.5, "free")]
    if quick:
        variants = variants[1:2]
    cases = []
    steps = max(steps_per_contact, DAMPED_STEPS_PER_CONTACT)
    for name, e, rule in variants:
        probe = CollisionSpec(speed=LAYER_SPEED, restitution=e, damping_end=rule)
        t_c = layer_spec_reduction(probe).reference()["contact_time"]
        spec = dataclasses.replace(probe, dt=t_c / steps)
        reduction = layer_spec_reduction(spec)
        basis = f"{reduction.basis}; {steps:g} steps per contact"
        expect = _reduction_expectations(reduction, tol, reduction.reference()["restitution"], LAYER_TOL, basis,
                                         f"restitution of sqrt(2) alpha ({rule}), e_in = {e:g}")
        cases.append(SuiteCase(name, spec, expect, build=layer_scene, analyse=analyse_layer, curve=layer_curve,
                               group="layer", reduction=reduction,
                               cross_engine=("peak_force", "max_overlap", "contact_time", "restitution"),
                               cross_tolerance=CROSS_HEADON_TOL, params={"e_in": e, "rule": rule}))
    return cases


def suite_cases(quick: bool = False, steps_per_contact: float | None = None,
                data: dict | None = None) -> list[SuiteCase]:
    """Every suite case: head-on, frozen grain, frozen grain layer and Chung & Ooi tests 1–8 (``quick``:
    a CI subset).  ``data``: the Chung & Ooi data (default: the data file)."""
    data = data if data is not None else chung_ooi.load_data()
    n = float(steps_per_contact or data["steps_per_contact"])
    return headon_cases(n, quick, data) + layer_cases(n, quick, data) + chung_ooi.chung_ooi_cases(data, quick, n)


# ----------------------------------------------------------------------------------------- running
@dataclass(frozen=True)
class CaseRun:
    """One case run on one engine with one tangential family: measured values (None when not realizable or
    failed, ``reason`` then says why) and the recorded force curve."""
    engine: str
    case: SuiteCase
    family: str
    spec: CollisionSpec
    values: dict[str, float] | None
    curve: pd.DataFrame | None = None
    reason: str = ""
    error: BaseException | None = None      #: the engine's failure (crash, timeout, divergence, unavailable)
    #: the torque arm of its plane contacts: 'deformed' (r − δ/2, the reference engine's) unless the engine's
    #: Result metadata states another (``plane_torque_arm``; LAMMPS' fix wall/gran: 'radius', the full r)
    plane_torque_arm: str = "deformed"


def convention(engine, case: SuiteCase) -> dict:
    """The ContactModel options ``engine`` runs ``case`` with, only in frictional cases (where the contact
    point's velocity and the tangential cap matter): its stated contact-point arm
    (``EngineConventions.velocity_arm``) where it is not the case's, and its stated Coulomb cap
    (``EngineConventions.coulomb_caps``, the first) where the case's is not among them.  The reference
    engine runs the same cases with the same options for that engine's cross-engine rows, so that each is
    compared like with like: partial slip depends on the velocity arm at the 1e-3 level, and with a viscous
    tangential force on the cap.  (LAMMPS' ω in Chung & Ooi test 4 at 5°, 2 % off even with both options
    matched, is its plane contacts' torque arm r, not an option: :func:`torque_arm_note`.)"""
    if not case.frictional:
        return {}
    stated = engine_conventions(engine)
    options = {}
    if stated.velocity_arm != case.spec.velocity_arm:
        options["velocity_arm"] = stated.velocity_arm
    if stated.coulomb_caps and case.spec.coulomb_cap not in stated.coulomb_caps:
        options["coulomb_cap"] = stated.coulomb_caps[0]
    return options


def run_suite_case(engine_name: str, engine, case: SuiteCase, family: str, workdir: Path,
                   options: dict | None = None) -> CaseRun:
    """Run ``case`` on ``engine`` with tangential ``family`` (and the spec ``options``, e.g. a contact-point
    convention) in ``workdir``.  A run the engine refuses is not realizable; one that fails (EngineError:
    crash, timeout, divergence, an incomplete impact; or EngineUnavailable) is kept as the run's ``error`` so
    that the suite records it and goes on."""
    spec = dataclasses.replace(case.spec, tangential_spring=family) if case.frictional else case.spec
    spec = dataclasses.replace(spec, **(options or {}))
    scene = case.scene(spec)
    try:
        result = engine.run(scene, workdir)
        values = case.measure(spec, scene, result.timeseries)
    except (UnrealizableOption, SceneNotSupported) as exc:
        return CaseRun(engine_name, case, family, spec, None, reason=str(exc).splitlines()[0])
    except (EngineError, EngineUnavailable) as exc:
        log.warning("collision %s on %s (%s) failed: %s", case.name, engine_name, family, str(exc).splitlines()[0])
        return CaseRun(engine_name, case, family, spec, None, reason=str(exc).splitlines()[0], error=exc)
    arm = str(result.metadata.get("plane_torque_arm", "deformed")) if scene.planes else "deformed"
    return CaseRun(engine_name, case, family, spec, values, case.impact_curve(spec, scene, result.timeseries),
                   plane_torque_arm=arm)


def suite_checks(run: CaseRun) -> list[Check]:
    """The Checks of one run: its expectations, one failed ``run`` record, or one not-realizable record."""
    if run.error is not None:
        return [Check.engine_failed(run.engine, run.case.name, run.error, model_label(run.spec, run.case.frictional))]
    if run.values is None:
        return [Check.not_realizable(run.engine, run.case.name, model_label(run.spec, run.case.frictional),
                                     run.reason)]
    return run.case.checks(run.engine, run.spec, run.values)


def _conventions(spec: CollisionSpec) -> dict:
    """The contact-point and cap options of ``spec`` (those an engine's conventions may set, :func:`convention`)."""
    return {"velocity_arm": spec.velocity_arm, "twist_rotation": spec.twist_rotation,
            "coulomb_cap": spec.coulomb_cap}


def cross_engine_checks(run: CaseRun, reference: CaseRun) -> list[Check]:
    """``run`` against the reference engine's run of the same case and family, for the case's ``cross_engine``
    quantities (model-specific, no closed form)."""
    case = run.case
    if run.values is None or reference.values is None:
        return []
    tol, why = case.cross_tolerance, "relative error"
    if tol is None:
        why = "relative difference, informative: model-specific (contact-point arms, spring details)"
    mine, theirs = _conventions(run.spec), _conventions(reference.spec)
    if case.frictional and mine != theirs:
        tol, why = None, f"relative difference, informative: {mine} here, {theirs} in the reference run"
    elif case.frictional:
        why += f" (both {', '.join(f'{k} = {v}' for k, v in mine.items())})"
    arms = case.frictional and run.plane_torque_arm != reference.plane_torque_arm
    return [Check.of(run.engine, case.name, f"{q} (vs reference)", run.values[q], reference.values[q],
                     None if arms and q in TORQUE_ARM_QUANTITIES else tol, model_label(run.spec, case.frictional),
                     f"against the reference engine, {run.family} spring (model-specific, no closed form); "
                     + (torque_arm_note(run.plane_torque_arm, reference.plane_torque_arm)
                        if arms and q in TORQUE_ARM_QUANTITIES else why))
            for q in case.cross_engine if q in run.values and q in reference.values]


#: the cross-engine quantities a plane contact's torque arm acts on directly (the spin; the tangential
#: restitution only through the spin's feedback on the spring: 1e-3 at Chung & Ooi T4 5°, it stays asserted)
TORQUE_ARM_QUANTITIES = ("angular_velocity",)


def torque_arm_note(mine: str, theirs: str) -> str:
    """Why a spin row is informative: the plane contact's torque arm differs (``mine`` here, ``theirs`` in
    the reference run).  T = arm n × F_t with arm r (``radius``) or r − δ/2 (``deformed``): arm r gives δ/2 × |F_t|
    more torque, Δω/ω = ⟨δ⟩_F/(2r) in gross sliding (1.1e-3 on T4 at 40°) and amplified where the spin reverses
    in partial slip (T4 at 5°: ω 1.9e-2 off with the total spring, 5.6e-3 incremental); the same case against a
    frozen sphere (both arms r − δ/2) agrees to 1e-13."""
    return (f"relative difference, informative: plane torque arm {_ARMS.get(mine, mine)} here, "
            f"{_ARMS.get(theirs, theirs)} in the reference run (torque = arm n x F_t: arm r gives delta/2 x "
            f"|F_t| more, d_omega/omega = <delta>_F/(2r) in gross sliding, amplified where the spin reverses)")


_ARMS = {"radius": "r", "deformed": "r - delta/2"}


@dataclass
class SuiteOutcome(CheckedOutcome):
    """The suite's records plus its runs (per (engine, case name, family)) and cases, for figures."""
    runs: dict[tuple[str, str, str], CaseRun] = field(default_factory=dict)
    cases: list = field(default_factory=list)

    @property
    def curves(self) -> dict[tuple[str, str, str], pd.DataFrame]:
        """Recorded force curves of the runs that completed."""
        return {k: r.curve for k, r in self.runs.items() if r.curve is not None}

    @property
    def measured(self) -> dict[tuple[str, str, str], tuple[CollisionSpec, dict]]:
        """(spec, measured values) of the runs that completed."""
        return {k: (r.spec, r.values) for k, r in self.runs.items() if r.values is not None}


def _families(engine, case: SuiteCase) -> tuple[str, ...]:
    """The families ``engine`` runs ``case`` in: its stated ones when frictional (every family when it states
    none: each is then not realizable, see :func:`iter_suite`)."""
    if not case.frictional:
        return (case.spec.tangential_spring,)
    from adapters.scene import TANGENTIAL_SPRINGS

    return engine_conventions(engine).tangential_springs or TANGENTIAL_SPRINGS


def iter_suite(engines: dict, workdir: Path, cases: list[SuiteCase],
               done: dict | None = None) -> Iterator[tuple[CaseRun, list[Check]]]:
    """Run the cases engine by engine (reference first), yielding each run with its Checks, cross-engine
    ones included as soon as the reference run of that case and family exists (in this call or in ``done``,
    earlier runs keyed by (engine, case name, family), which this call extends)."""
    order = sorted(engines, key=lambda n: n != "reference")
    done = done if done is not None else {}
    matched: dict = {}      # reference runs with an engine's convention, for its cross-engine rows only
    for name in order:
        for case in cases:
            for family in _families(engines[name], case):
                tag = case.name.replace("/", "-") + (f"-{family}" if case.frictional else "")
                options = convention(engines[name], case)
                refused = spring_refusal(engines[name]) if case.frictional else None
                if refused is not None:           # not run: the engine states no tangential spring
                    spec = dataclasses.replace(case.spec, tangential_spring=family, **options)
                    run = CaseRun(name, case, family, spec, None, reason=refused)
                else:
                    run = run_suite_case(name, engines[name], case, family, workdir / name / tag, options)
                done[(name, case.name, family)] = run
                checks = suite_checks(run)
                ref = done.get(("reference", case.name, family))
                if options and "reference" in engines and name != "reference" and case.cross_engine:
                    key = (case.name, family, tuple(sorted(options.items())))
                    if key not in matched:
                        label = "-".join(f"{k}-{v}" for k, v in sorted(options.items()))
                        matched[key] = run_suite_case("reference", engines["reference"], case, family,
                                                      workdir / "reference" / f"{tag}-{label}", options)
                    ref = matched[key]
                if name != "reference" and ref is not None and case.cross_engine:
                    checks += cross_engine_checks(run, ref)
                log.info("collision %s on %s (%s): %s", case.name, name, family, run.values or run.reason)
                yield run, checks


# ----------------------------------------------------------------------------------------- precision builds
def midstep_scene(spec: CollisionSpec) -> Scene:
    """:func:`validation.collisions.collision_scene` with the partner half a step of travel closer, so that
    first touch falls mid-step (δ = v Δt/2 at the first contact step, far above round-off)."""
    from ..collisions import collision_scene

    scene = collision_scene(spec)
    p = scene.particles
    pos = p.positions.copy()
    pos[1, 0] -= 0.5 * spec.normal_speed * spec.time_step
    return scene.with_changes(particles=Particles(pos, p.radii, p.material, p.role, p.velocities,
                                                  p.angular_velocities))


def precision_cases(cases: list[SuiteCase]) -> list[SuiteCase]:
    """The :data:`PRECISION_CASES` among ``cases`` at t_c/:data:`PRECISION_STEPS` (``<name>/t_c-200``),
    each followed by its ``/mid-step`` variant; they expect e_out = e_in only (the peak quantities of a
    damped impact at 200 steps carry the first-order time-step error, see DAMPED_STEPS_PER_CONTACT)."""
    out = []
    for case in cases:
        if case.name in PRECISION_CASES:
            spec = dataclasses.replace(case.spec, steps_per_contact=PRECISION_STEPS)
            base = dataclasses.replace(case, name=f"{case.name}/t_c-{PRECISION_STEPS:g}", spec=spec,
                                       expectations={"restitution": case.expectations["restitution"]},
                                       group="precision", cross_engine=())
            out += [base, dataclasses.replace(base, name=f"{base.name}/mid-step", build=midstep_scene)]
    return out


def precision_engines(engines: dict) -> dict:
    """``yade-<precision>`` → YadeEngine for every installed precision build beyond double, configured as the
    given ``yade`` engine (none when ``yade`` is not among ``engines``)."""
    yade = engines.get("yade")
    if yade is None or not hasattr(yade, "precision"):
        return {}
    from adapters.yade import PRECISIONS, YadeEngine

    out = {}
    for precision in PRECISIONS:
        if precision == yade.precision:
            continue
        engine = YadeEngine(precision=precision, closest=yade.closest, timeout=yade.timeout, threads=yade.threads)
        info = engine.info()
        if info.available:
            out[f"yade-{precision}"] = engine
        else:
            log.info("precision build %s skipped: %s", precision, info.reason)
    return out


def precision_checks(run: CaseRun, double: CaseRun) -> list[Check]:
    """``run`` (a precision build) against YADE double's run of the same case, every measured quantity."""
    if run.values is None or double.values is None:
        return []
    tol = PRECISION_TOL if run.case.name.endswith("/mid-step") else PRECISION_TOUCH_TOL
    why = ("first touch mid-step: round-off only" if tol == PRECISION_TOL else
           "first touch exactly on a step: the round-off overlap's one-step damping impulse (delta^1/4)")
    return [Check.of(run.engine, run.case.name, f"{q} (vs yade double)", run.values[q], double.values[q], tol,
                     model_label(run.spec, run.case.frictional), f"precision build against YADE double; {why}; "
                     "relative error")
            for q in ("peak_force", "max_overlap", "contact_time", "restitution")
            if q in run.values and q in double.values]


def run_suite(engines: dict, workdir: str | Path = "collisions", quick: bool = False,
              cases: list[SuiteCase] | None = None, on_record: RecordSink | None = None,
              precisions: bool = True) -> SuiteOutcome:
    """Run every case on every engine (``engines``: name → Engine); each Check goes to ``on_record`` as it is
    made and into the outcome.  ``precisions``: with ``yade`` among the engines, also run the head-on cases on
    YADE's installed precision builds (engine ``yade-<precision>``) against YADE double."""
    cases = cases if cases is not None else suite_cases(quick)
    workdir = Path(workdir)
    outcome = SuiteOutcome([], {}, list(cases))
    for run, checks in iter_suite(engines, workdir, cases):
        outcome.runs[(run.engine, run.case.name, run.family)] = run
        for c in checks:
            emit(c, outcome.records, on_record)
    extra = precision_engines(engines) if precisions else {}
    pcases = precision_cases(cases) if extra else []
    if extra and pcases:
        outcome.cases += pcases
        runs = {**{n: engines[n] for n in ("reference", "yade") if n in engines}, **extra}
        for run, checks in iter_suite(runs, workdir / "precision", pcases, outcome.runs):
            if run.engine in extra:
                double = outcome.runs.get(("yade", run.case.name, run.family))
                checks = checks + (precision_checks(run, double) if double is not None else [])
            for c in checks:
                emit(c, outcome.records, on_record)
    return outcome
