"""One contact driven through prescribed kinematics in every engine, against closed forms, term by term.

Realization (and why).  A kinematic–frozen pair is no good: the reference engine leaves pairs of two non-free
bodies out of its pair list (they cannot change the dynamics), and LIGGGHTS excludes them from its neighbour
list too.  A kinematic driver and a free, very heavy receiver is no good either: a kinematic body moves at one
constant velocity per Scene, so a load–unload–reverse cycle would need several Scenes, and every engine starts
a Scene with an empty tangential history.  Instead the contact is driven by **gravity**:

- body 0, the *driver*, is a FREE sphere of huge density; gravity (which acts on free grains only, in every
  engine) gives it the constant acceleration a, so its path is the parabola p(t) = p₀ + v₀t + ½at², which turns
  round by itself: v₀ against a gives a load–unload ramp in one Scene;
- body 1, the *probe*, is a FROZEN sphere at the origin whose contact force is recorded (m* = m_driver in every
  engine: reference and YADE use the free body's mass against a fixed partner; LIGGGHTS holds the recorded probe
  with ``fix move`` at zero velocity and 1e12 × its density, so m* = m_driver to ~1e-12);
- the driver's mass is chosen so that the contact force changes its acceleration by a fraction
  ``perturbation`` ε = F/(m|a|) only (1e-7), so the overlap follows the prescribed ramp to ~ε; the recorded
  driver position checks that (quantity ``trajectory``).

Cases (probe at the origin, driver on the −x side, n = +x from driver to probe):

- ``normal-elastic``: touching at t = 0, v₀ = 4δ_max/T along +x, a = −8δ_max/T²: δ(t) = v₀t − ½|a|t² rises to
  δ_max at T/2 and returns to 0 at T.  Closed form F_n = K_n δ^{3/2}, K_n = (4/3)E*√R*.
- ``normal-damped`` (per end rule): the same ramp with e < 1 chosen so that the damping force is
  ``damping_ratio`` × the elastic force halfway up the ramp (e is within 1e-3 of 1: the driver is heavy);
  F_n = K_n δ^{3/2} − α√(m K_n) δ^{1/4} v_n, clamped at 0 (``clamped``) or allowed to attract (``free``).
- ``tangential-cycle`` (per tangential family): overlap δ₀ held (initial overlap, no normal velocity), the driver
  moves along +y and gravity −y brings it back: ξ = y rises to A = ``tangential_amplitude``·δ₀, returns and
  reverses to −A.  With μ = tan θ the spring sticks, slides at the Coulomb cap μF_n, unloads, reverses and slides
  again.  At fixed overlap the incremental and total springs coincide: F_t = k_t ξ until the cap, k_t = 8G*√(R*δ).
- ``tangential-cycle-damped`` (per family and Coulomb cap): the cycle with C_t = C_n (ρ_t = 1, the paper's
  choice) and an e < 1 chosen so that the viscous force C_t v_t is ``tangential_damping_fraction`` × μF_n at the
  start.  The caps now differ: 'elastic' caps |F_el| ≤ μF_n with no viscous part while sliding (YADE,
  LIGGGHTS), 'total' caps |F_el − C_t v_t| ≤ μF_n (Eq. 4 as printed; LAMMPS); the reference engine runs both.
- ``tangential-cycle-spinning`` (incremental with and without twist, total without): the cycle with the driver
  spinning at ``SPIN`` about the normal.  Its contact point also moves with ω × (r − δ/2)n, and YADE's
  incremental spring turns the stored force about the normal by ½Δt n·(ω_i + ω_j) each step (ScGeom::rotate,
  pkg/dem/ScGeom.cpp), which the reference engine's does not: each engine is compared with the closed form of
  the twist it states (``EngineConventions.twist``: YADE 'twist', the others 'no-twist', the reference engine
  both), and the informative ``twist_difference`` row gives the size of the effect.
- ``oblique-ramp`` (per family): the normal ramp with a tangential parabola that turns round at T/3, so k_t(δ)
  changes while ξ loads, unloads and reverses — where the incremental spring (ΔF = −k_t Δξ, YADE) and the
  total-displacement spring (F = −k_t ξ, LIGGGHTS) differ.

The closed forms are evaluated on the prescribed kinematics, step by step, by
:func:`validation.theory.contact_history` (a small
pure-Python integrator of the Mindlin spring with Coulomb cap, for both families); at step k it sees the
positions at t_k and the mean velocity over the step, (x_k − x_{k−1})/Δt, which is what every engine's
velocity-Verlet or leap-frog force evaluation sees.
"""
from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from adapters.base import engine_conventions
from adapters.errors import EngineError, EngineUnavailable, SceneNotSupported, UnrealizableOption
from adapters.scene import ContactModel, Domain, Material, Particles, Recording, Role, Scene, as_name

from ..checks import Check, CheckedOutcome, RecordSink, emit
from ..paper import PAPER
from ..theory import alpha_for, contact_history

log = logging.getLogger(__name__)

__all__ = ["failure_line", "UNITS", "ContactLawSpec", "LawCase", "Kinematics", "LAW_CASES", "law_cases", "kinematics", "engine_curve",
           "family_checks", "law_scene", "closed_form", "compare_law_run", "run_contact_law", "ContactLawOutcome",
           "TOLERANCES", "natural_ratio", "SPIN", "realizes_twist", "engine_case", "spring_refusal", "declared_refusal"]

#: per-term tolerances on max |engine − closed form| / scale (see :func:`compare_law_run`)
TOLERANCES = {
    "normal_elastic": 1e-4,
    "normal_damping": 1e-3,
    "initial_stick": 1e-3,
    "tangential_stick": 1e-3,
    "coulomb_cap": 1e-3,
    "tangential_varying_overlap": 1e-3,
    "trajectory": 1e-5,
}
#: each term's unit: every term compares a force but the trajectory (an overlap)
UNITS = {**{q: "N" for q in TOLERANCES}, "trajectory": "m"}


def failure_line(row) -> str:
    """One failed term as a reader weighs it: the largest difference *of* the term's scale, then the ratio
    against the tolerance, e.g. ``max |Δ| 5.18 N of scale 51.8 N (0.10 > 1e-4)`` (``row``: a tidy-table row or
    a :class:`~validation.checks.Check`; value = max |Δ|, reference = the scale, rel_error = their ratio)."""
    get = row.get if isinstance(row, dict) else lambda k: getattr(row, k)
    unit = UNITS.get(get("quantity"), "")
    unit = f" {unit}" if unit else ""
    return (f"max |Δ| {get('value'):.3g}{unit} of scale {get('reference'):.3g}{unit} "
            f"({_short(get('rel_error'), 2)} > {_short(get('tolerance'), None)})")


def _short(x: float, digits: int | None) -> str:
    """``x`` to ``digits`` significant digits with trailing zeros kept (0.10), or exactly (``digits`` None:
    a tolerance, 2.5e-3); a small one as 1e-4, not 0.0001 or 1e-04."""
    if not math.isfinite(x) or x == 0:
        return f"{x:g}"
    if 1e-2 <= abs(x) < 1e4:
        return f"{x:g}" if digits is None else f"{x:#.{digits}g}".rstrip(".")
    mantissa, exponent = (f"{x:.12e}" if digits is None else f"{x:.{digits - 1}e}").split("e")
    if digits is None:
        mantissa = mantissa.rstrip("0").rstrip(".")
    return f"{mantissa}e{int(exponent)}"


# ----------------------------------------------------------------------------------------- specification
@dataclass(frozen=True)
class ContactLawSpec:
    """Material, overlap scale, time scale and numerical choices of the contact-law curves (SI, angles in deg)."""
    young: float = PAPER.young            #: the paper's grains (validation/data/paper_table1.yaml)
    poisson: float = PAPER.poisson
    radius: float = 0.01
    overlap: float = 1e-4                 #: δ_max of the normal ramps, δ₀ of the tangential cycle [m]
    duration: float = 1e-3                #: T of each ramp or cycle [s]
    friction_angle: float = math.degrees(math.atan(0.3))          #: cycle: μ = 0.3
    oblique_friction_angle: float = math.degrees(math.atan(0.5))  #: oblique ramp: μ = 0.5
    tangential_amplitude: float = 0.5     #: A/δ₀ of the cycle (the cap is reached at ≈ 0.24 δ₀ for μ = 0.3)
    oblique_amplitude: float = 0.3        #: tangential excursion / δ_max of the oblique ramp
    damping_ratio: float = 0.5            #: damping / elastic normal force halfway up the damped ramp
    tangential_damping_fraction: float = 0.3  #: damped cycle: C_t v_t(0) / (μ F_n) at the held overlap
    perturbation: float = 1e-7            #: ε = contact force / (driver mass × imposed acceleration)
    steps: int = 4000
    samples: int = 400

    def __post_init__(self):
        from adapters.scene import SceneError
        for name in ("young", "radius", "overlap", "duration", "damping_ratio", "perturbation",
                     "tangential_damping_fraction",
                     "tangential_amplitude", "oblique_amplitude"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise SceneError(name, v, "must be a finite number > 0")
        if self.overlap >= 0.05 * self.radius:
            raise SceneError("overlap", self.overlap, f"must be below 0.05 radius = {0.05 * self.radius:g} m")
        if self.steps < 100 or self.samples < 10 or self.steps % self.samples:
            raise SceneError("steps", (self.steps, self.samples),
                             "need steps >= 100, samples >= 10 and steps a multiple of samples")

    @property
    def dt(self) -> float:
        """Δt = T / steps [s]."""
        return self.duration / self.steps

    @property
    def e_star(self) -> float:
        """E* = E/(2(1−ν²)) for two spheres of one material."""
        return self.young / (2.0 * (1.0 - self.poisson ** 2))

    @property
    def g_star(self) -> float:
        """G* = E/(4(2−ν)(1+ν))."""
        return self.young / (4.0 * (2.0 - self.poisson) * (1.0 + self.poisson))

    @property
    def r_star(self) -> float:
        """R* = r/2 for two spheres of one radius."""
        return 0.5 * self.radius

    @property
    def k_n(self) -> float:
        """K_n = (4/3)E*√R*."""
        return 4.0 / 3.0 * self.e_star * math.sqrt(self.r_star)

    @property
    def kt_prefactor(self) -> float:
        """k_t/√δ = 8G*√R*."""
        return 8.0 * self.g_star * math.sqrt(self.r_star)

    @property
    def force_scale(self) -> float:
        """K_n δ^{3/2} at the spec's overlap."""
        return self.k_n * self.overlap ** 1.5


@dataclass(frozen=True)
class LawCase:
    """One contact-law scene: its kind, the normal end rule, the tangential family it runs with, the Coulomb
    cap and the tangential damping ratio C_t/C_n (> 0 only on the damped tangential cycle, whose e < 1 is
    chosen so that the viscous force is ``tangential_damping_fraction`` of the cap at the start)."""
    kind: str                     #: normal-elastic | normal-damped | tangential-cycle | oblique-ramp
    damping_end: str = "clamped"
    tangential_spring: str = "incremental"
    coulomb_cap: str = "elastic"
    tangential_damping_ratio: float = 0.0
    spin: float = 0.0             #: the driver's angular velocity about the normal (+x) [rad/s], cycle only
    twist: bool = False           #: the stored force turns about the normal (YADE's rotate; twist_rotation)
    velocity_arm: str = "deformed"    #: ContactModel.velocity_arm (the closed form's contact-point arm)

    @property
    def damped_tangential(self) -> bool:
        """True when a viscous tangential force acts (the only case where the two Coulomb caps differ)."""
        return self.kind == "tangential-cycle" and self.tangential_damping_ratio > 0

    @property
    def name(self) -> str:
        """kind, with the end rule (damped ramp) or the spring family (tangential cases) after a slash."""
        if self.kind == "normal-damped":
            return f"{self.kind}/{self.damping_end}"
        if self.spin:
            return (f"{self.kind}-spinning/{self.tangential_spring}/{'twist' if self.twist else 'no-twist'}"
                    + self._arm)
        if self.damped_tangential:
            return (f"{self.kind}-damped/{self.tangential_spring}/{self.coulomb_cap}-cap"
                    f"/ct={self.tangential_damping_ratio:g}")
        if self.kind in ("tangential-cycle", "oblique-ramp"):
            return f"{self.kind}/{self.tangential_spring}"
        return self.kind

    @property
    def model(self) -> str:
        """The model column of the case's records: end rule, and spring family and cap when frictional."""
        if not self.frictional:
            return self.damping_end
        ct = f"/ct={self.tangential_damping_ratio:g}" if self.damped_tangential else ""
        spin = f"/spin={self.spin:g}/{'twist' if self.twist else 'no-twist'}{self._arm}" if self.spin else ""
        return f"{self.damping_end}/{self.tangential_spring}/{self.coulomb_cap}-cap{ct}{spin}"

    @property
    def _arm(self) -> str:
        """The name's mark of a non-default velocity arm (it enters the closed form only with spin)."""
        return "" if self.velocity_arm == "deformed" else f"/{self.velocity_arm}-arm"

    @property
    def frictional(self) -> bool:
        """True for the cases with a tangential force (cycle, oblique ramp)."""
        return self.kind in ("tangential-cycle", "oblique-ramp")


#: the spinning cycle's driver spin about the normal [rad/s]: the twist turns F_t by ½ωT ≈ 8.6° over the cycle
SPIN = 300.0


def natural_ratio(poisson: float) -> float:
    """LIGGGHTS' one tangential damping ratio for two grains of one material (``tangential_damping on``):
    C_t/C_n = √(S_t/S_n) = √(4G*/E*) = √(2(1−ν)/(2−ν)) (0.9075 at ν = 0.3; adapters/liggghts/mapping.py)."""
    return math.sqrt(2.0 * (1.0 - poisson) / (2.0 - poisson))


LAW_CASES = (
    LawCase("normal-elastic"),
    LawCase("normal-damped", "clamped"),
    LawCase("normal-damped", "free"),
    LawCase("tangential-cycle", tangential_spring="incremental"),
    LawCase("tangential-cycle", tangential_spring="total"),
    LawCase("oblique-ramp", tangential_spring="incremental"),
    LawCase("oblique-ramp", tangential_spring="total"),
    # load-unload-reverse with C_t = C_n (the paper's choice) under each cap: the caps differ only here
    *(LawCase("tangential-cycle", tangential_spring=f, coulomb_cap=cap, tangential_damping_ratio=1.0)
      for cap in ("total", "elastic") for f in ("incremental", "total")),
    # and at the ratio LIGGGHTS realizes for the paper's grains, so its viscous tangential force is checked too
    *(LawCase("tangential-cycle", tangential_spring=f, coulomb_cap="elastic",
              tangential_damping_ratio=natural_ratio(PAPER.poisson)) for f in ("incremental", "total")),
    # the driver spinning about the normal: YADE's incremental spring turns with the contact (twist), the
    # reference engine's and the total-displacement springs do not
    LawCase("tangential-cycle", tangential_spring="incremental", spin=SPIN, twist=True),
    LawCase("tangential-cycle", tangential_spring="incremental", spin=SPIN),
    LawCase("tangential-cycle", tangential_spring="total", spin=SPIN),
)

def realizes_twist(engine, twist: bool) -> bool:
    """Whether ``engine`` (an Engine or its class) runs the spinning cycle with (``twist``) or without YADE's
    twist rotation: the values its ``EngineConventions.twist`` states (YADE always, the reference engine as
    the scene asks, the others never)."""
    return twist in engine_conventions(engine).twist


def engine_case(engine, case: LawCase) -> LawCase:
    """``case`` with ``engine``'s contact-point arm (``EngineConventions.velocity_arm``) where it is frictional
    (LAMMPS pair_granular.cpp: the relative velocity has the full radii r_i w_i + r_j w_j)."""
    arm = engine_conventions(engine).velocity_arm
    return dataclasses.replace(case, velocity_arm=arm) if case.frictional and arm != case.velocity_arm else case


def spring_refusal(engine) -> str | None:
    """Why no frictional check can run on ``engine``: it states no tangential spring family; None when it
    states one (the collision suite's frictional cases read it too)."""
    if engine_conventions(engine).tangential_springs:
        return None
    return (f"{getattr(engine, 'name', type(engine).__name__)} states no tangential spring "
            "(conventions.tangential_springs = ())")


def declared_refusal(engine, case: LawCase) -> str | None:
    """Why ``engine``'s stated conventions leave ``case`` out of its reach, or None: a frictional case with no
    tangential spring stated (:func:`spring_refusal`), or a damped cycle (the one case where the caps differ)
    with a cap not stated."""
    conv = engine_conventions(engine)
    name = getattr(engine, "name", type(engine).__name__)
    refused = spring_refusal(engine) if case.frictional else None
    if refused is not None:
        return refused
    if case.damped_tangential and case.coulomb_cap not in conv.coulomb_caps:
        return (f"{name} states coulomb_caps = {', '.join(conv.coulomb_caps)}: the {case.coulomb_cap} cap is "
                "not among them")
    return None


def law_cases(quick: bool = False) -> tuple[LawCase, ...]:
    """All cases; ``quick`` drops the oblique ramps, the free-rule damped ramp and the elastic-cap damped
    cycles (keeping the total-cap ones)."""
    if quick:
        return tuple(c for c in LAW_CASES if c.kind != "oblique-ramp" and c.damping_end == "clamped"
                     and not (c.damped_tangential and c.coulomb_cap == "elastic") and not c.spin)
    return LAW_CASES


# ----------------------------------------------------------------------------------------- kinematics
@dataclass(frozen=True)
class Kinematics:
    """Driver path p(t) = p0 + v0 t + ½ a t² (probe at the origin), its friction and restitution."""
    p0: tuple[float, float, float]
    v0: tuple[float, float, float]
    a: tuple[float, float, float]
    mu: float
    restitution: float
    mass: float
    spin: float = 0.0             #: angular velocity about +x [rad/s]

    def position(self, t: np.ndarray) -> np.ndarray:
        """p(t) = p0 + v0 t + ½ a t², shape (len(t), 3)."""
        t = np.asarray(t, float)[:, None]
        return np.asarray(self.p0) + np.asarray(self.v0) * t + 0.5 * np.asarray(self.a) * t * t

    def velocity(self, t: np.ndarray) -> np.ndarray:
        """v(t) = v0 + a t, shape (len(t), 3)."""
        t = np.asarray(t, float)[:, None]
        return np.asarray(self.v0) + np.asarray(self.a) * t


def _damped_restitution(spec: ContactLawSpec, mass: float, vn: float, end_rule: str) -> float:
    """e whose α makes damping = spec.damping_ratio × elastic at δ = δ_max/2 on loading (speed v₀/√2):
    α = D K_n δ_m^{3/2} / (√(m K_n) δ_m^{1/4} v_m)."""
    from reference_engine.damping import restitution_from_alpha

    d_m, v_m = 0.5 * spec.overlap, vn / math.sqrt(2.0)
    alpha = spec.damping_ratio * spec.k_n * d_m ** 1.25 / (math.sqrt(mass * spec.k_n) * v_m)
    return restitution_from_alpha(alpha, end_rule)


def _tangential_damping_restitution(spec: ContactLawSpec, mass: float, vt: float, mu: float, ratio: float,
                                    end_rule: str) -> float:
    """e whose α makes the viscous tangential force C_t v_t = f μ K_n δ₀^{3/2} at the start of the cycle
    (f = spec.tangential_damping_fraction, C_t = ρ_t α √(m K_n) δ₀^{1/4}, Eq. 3 and C_t = ρ_t C_n):
    α = f μ K_n δ₀^{5/4} / (ρ_t √(m K_n) v_t)."""
    from reference_engine.damping import restitution_from_alpha

    d0 = spec.overlap
    alpha = spec.tangential_damping_fraction * mu * spec.k_n * d0 ** 1.25 / (ratio * math.sqrt(mass * spec.k_n) * vt)
    return restitution_from_alpha(alpha, end_rule)


def kinematics(spec: ContactLawSpec, case: LawCase) -> Kinematics:
    """The imposed driver path of ``case`` (see the module docstring)."""
    r, d, T = spec.radius, spec.overlap, spec.duration
    vn, gn = 4.0 * d / T, 8.0 * d / T ** 2
    if case.kind in ("normal-elastic", "normal-damped"):
        p0, v0, a, mu = (-2.0 * r, 0.0, 0.0), (vn, 0.0, 0.0), (-gn, 0.0, 0.0), 0.0
    elif case.kind == "tangential-cycle":
        t1 = T / (1.0 + math.sqrt(2.0))                   # turn-round time: y(t1) = A, y(T) = −A
        vt = 2.0 * spec.tangential_amplitude * d / t1
        p0, v0, a = (-(2.0 * r - d), 0.0, 0.0), (0.0, vt, 0.0), (0.0, -vt / t1, 0.0)
        mu = math.tan(math.radians(spec.friction_angle))
    elif case.kind == "oblique-ramp":
        t1 = T / 3.0
        vt = 2.0 * spec.oblique_amplitude * d / t1
        p0, v0, a = (-2.0 * r, 0.0, 0.0), (vn, vt, 0.0), (-gn, -vt / t1, 0.0)
        mu = math.tan(math.radians(spec.oblique_friction_angle))
    else:
        raise ValueError(f"case.kind = {case.kind!r}: allowed: normal-elastic, normal-damped, tangential-cycle, "
                         "oblique-ramp")
    acc = float(np.linalg.norm(a))
    mass = spec.force_scale / (spec.perturbation * acc)
    if case.kind == "normal-damped":
        e = _damped_restitution(spec, mass, vn, case.damping_end)
    elif case.damped_tangential:
        e = _tangential_damping_restitution(spec, mass, vt, mu, case.tangential_damping_ratio, case.damping_end)
    else:
        e = 1.0
    return Kinematics(p0, v0, a, mu, e, mass, case.spin if case.kind == "tangential-cycle" else 0.0)


def law_scene(spec: ContactLawSpec, case: LawCase) -> Scene:
    """The Scene of ``case``: heavy free driver (body 0) under gravity, frozen probe (body 1) at the origin."""
    kin = kinematics(spec, case)
    r = spec.radius
    density = kin.mass / (4.0 / 3.0 * math.pi * r ** 3)
    theta = math.degrees(math.atan(kin.mu))
    mat = Material(spec.young, spec.poisson, density, restitution=kin.restitution, friction_angle=theta,
                   name="driver-probe")
    particles = Particles([list(kin.p0), [0.0, 0.0, 0.0]], [r, r], role=[Role.FREE, Role.FROZEN],
                          velocities=[list(kin.v0), [0.0, 0.0, 0.0]],
                          angular_velocities=[[kin.spin, 0.0, 0.0], [0.0, 0.0, 0.0]])
    every = spec.steps // spec.samples
    return Scene(
        materials=(mat,), particles=particles, domain=Domain((-8 * r, -4 * r, -4 * r), (4 * r, 4 * r, 4 * r)),
        dt=spec.dt, duration=spec.dt * spec.steps, gravity=kin.a,
        contact_model=ContactModel(case.damping_end, case.tangential_spring, case.coulomb_cap,
                                   case.tangential_damping_ratio, case.velocity_arm, case.twist),
        recording=Recording(bodies=(0, 1), body_states=True, kinetic_energy=False, coordination=False,
                            sample_interval=every * spec.dt),
        max_initial_overlap=min(0.5, 2.0 * spec.overlap / r), name=as_name(f"contact-law {case.name}"))


# ----------------------------------------------------------------------------------------- closed forms
def closed_form(spec: ContactLawSpec, case: LawCase, spring: str | None = None) -> pd.DataFrame:
    """Closed-form force on the probe at every step 1..N of ``case`` along the prescribed path.

    Columns: step, time, delta, xi_y (driver's y displacement), fn_elastic (K_n δ^{3/2}), fn_damping, fn, ft_x,
    ft_y, ft_z, sliding, n_x, n_y, n_z.  ``spring`` overrides the case's tangential family.
    """
    kin = kinematics(spec, case)
    steps = np.arange(1, spec.steps + 1)
    t = steps * spec.dt
    pos = kin.position(t)
    vel_mid = kin.velocity(t - 0.5 * spec.dt)            # (x_k − x_{k−1})/Δt exactly, for a parabola
    d = -pos                                             # probe centre minus driver centre
    dist = np.linalg.norm(d, axis=1)
    normal = d / dist[:, None]
    delta = 2.0 * spec.radius - dist
    alpha = alpha_for(kin.restitution, case.damping_end)
    damping = alpha * math.sqrt(kin.mass * spec.k_n)
    twist = None
    if kin.spin:
        # the driver's contact point also moves with ω × (r − δ/2) n (the reference engine's default arm and
        # YADE's sphere-sphere geometry; r with velocity_arm = radius, LAMMPS); the probe is frozen, so the
        # twist angle is ½Δt n·ω_driver
        arms = np.full_like(delta, spec.radius) if case.velocity_arm == "radius" else spec.radius - 0.5 * delta
        arm = arms[:, None] * normal
        vel_mid = vel_mid + np.cross(np.array([kin.spin, 0.0, 0.0]), arm)
        if case.twist:
            twist = 0.5 * spec.dt * normal[:, 0] * kin.spin
    hist = contact_history(delta, normal, -vel_mid, spec.k_n, spec.kt_prefactor, damping, kin.mu,
                           case.tangential_damping_ratio, case.damping_end == "clamped",
                           spring or case.tangential_spring, case.coulomb_cap, spec.dt, twist=twist)
    frame = pd.DataFrame({"step": steps, "time": t, "delta": delta, "xi_y": pos[:, 1] - kin.p0[1],
                          "fn_elastic": hist["fn_elastic"], "fn_damping": hist["fn_damping"], "fn": hist["fn"],
                          "ft_x": hist["ft"][:, 0], "ft_y": hist["ft"][:, 1], "ft_z": hist["ft"][:, 2],
                          "sliding": hist["sliding"], "n_x": normal[:, 0], "n_y": normal[:, 1],
                          "n_z": normal[:, 2]})
    frame.attrs["mu"] = kin.mu
    frame.attrs["alpha"] = alpha
    return frame


# ----------------------------------------------------------------------------------------- comparison
def engine_curve(spec: ContactLawSpec, case: LawCase, timeseries: pd.DataFrame, cf: pd.DataFrame) -> pd.DataFrame:
    """The engine's probe force split along the closed-form normal, beside the closed form at the same steps.

    Raises EngineError when the samples do not cover the whole run (an unfinished run must not compare)."""
    from adapters.errors import EngineError

    ts = timeseries
    steps = np.rint(ts["time"].to_numpy() / spec.dt).astype(int)
    expected = np.arange(1, spec.samples + 1) * (spec.steps // spec.samples)
    if len(steps) != len(expected) or not np.array_equal(steps, expected):
        raise EngineError(f"{len(steps)} samples at steps {steps[:3].tolist()}..., expected {len(expected)} "
                          f"at steps {expected[:3].tolist()}...: the run is incomplete or misaligned")
    ref = cf.set_index("step").loc[steps]
    n = ref[["n_x", "n_y", "n_z"]].to_numpy()
    force = ts[["fx_1", "fy_1", "fz_1"]].to_numpy()
    fn = np.einsum("ij,ij->i", force, n)
    ft = force - fn[:, None] * n
    driver = ts[["x_0", "y_0", "z_0"]].to_numpy()
    delta_rec = 2.0 * spec.radius - np.linalg.norm(driver, axis=1)
    return pd.DataFrame({
        "step": steps, "time": ts["time"].to_numpy(), "delta": ref["delta"].to_numpy(), "delta_recorded": delta_rec,
        "xi_y": ref["xi_y"].to_numpy(), "fn": fn, "ft_x": ft[:, 0], "ft_y": ft[:, 1], "ft_z": ft[:, 2],
        "fn_cf": ref["fn"].to_numpy(), "fn_elastic_cf": ref["fn_elastic"].to_numpy(),
        "fn_damping_cf": ref["fn_damping"].to_numpy(), "ft_x_cf": ref["ft_x"].to_numpy(),
        "ft_y_cf": ref["ft_y"].to_numpy(), "ft_z_cf": ref["ft_z"].to_numpy(), "sliding_cf": ref["sliding"].to_numpy(),
    })


def compare_law_run(engine: str, spec: ContactLawSpec, case: LawCase, curve: pd.DataFrame,
                    mu: float) -> list[Check]:
    """Per-term rows (max |engine − closed form| over the relevant samples / the term's scale):

    normal_elastic: F_n against K_n δ^{3/2}, scale max F_n;  normal_damping: F_n against the damped (clamped or
    free) closed form, scale max |damping force|;  initial_stick / tangential_stick / coulomb_cap: |ΔF_t| on the
    samples where the closed form sticks before its first slide / sticks afterwards (unload, reverse) / slides,
    scale μ max F_n;  tangential_varying_overlap: |ΔF_t| on all samples, scale
    max |F_t|;  trajectory: max |δ_recorded − δ_prescribed| / δ scale (checks the heavy-driver realization).
    """
    rows = []
    model, name = case.model, case.name
    dfn = np.abs(curve["fn"] - curve["fn_cf"]).to_numpy()
    dft = np.linalg.norm(curve[["ft_x", "ft_y", "ft_z"]].to_numpy()
                         - curve[["ft_x_cf", "ft_y_cf", "ft_z_cf"]].to_numpy(), axis=1)

    def add(quantity, diffs, scale, note):
        value = float(np.max(diffs)) if len(diffs) else float("nan")
        rows.append(Check.of(engine, name, quantity, value, scale, TOLERANCES[quantity], model, note,
                             rel_error=value / scale))

    if case.kind == "normal-elastic":
        add("normal_elastic", dfn, float(curve["fn_cf"].max()), "max |F_n - K_n delta^1.5| [N] / max F_n")
    elif case.kind == "normal-damped":
        add("normal_damping", dfn, float(np.max(np.abs(curve["fn_damping_cf"]))),
            f"max |F_n - closed form ({case.damping_end})| [N] / max |damping force|")
    elif case.kind == "tangential-cycle":
        slide = curve["sliding_cf"].to_numpy(bool)
        first = int(np.argmax(slide)) if slide.any() else len(slide)
        later = np.arange(len(slide)) >= first
        scale = mu * float(curve["fn_cf"].max())
        add("initial_stick", dft[:first], scale,
            "max |F_t - k_t xi| before the first slide [N] / mu F_n (how the history of a contact present at t = 0 "
            "starts: one spurious increment is k_t v_t dt)")
        add("tangential_stick", dft[later & ~slide], scale,
            "max |F_t - closed form| while sticking after the first slide (unload, reverse) [N] / mu F_n")
        add("coulomb_cap", dft[slide], scale, "max |F_t - mu F_n| while sliding [N] / mu F_n")
    elif case.kind == "oblique-ramp":
        scale = float(np.max(np.linalg.norm(curve[["ft_x_cf", "ft_y_cf", "ft_z_cf"]].to_numpy(), axis=1)))
        add("tangential_varying_overlap", dft, scale,
            f"max |F_t - closed form ({case.tangential_spring} spring)| [N] / max |F_t|")
    ddelta = np.abs(curve["delta_recorded"] - curve["delta"]).to_numpy()
    add("trajectory", ddelta, spec.overlap, "max |delta recorded - prescribed| [m] / overlap scale")
    return rows


@dataclass
class ContactLawOutcome(CheckedOutcome):
    """The records and, per (engine, case name), the engine-vs-closed-form curve; closed forms per case."""
    curves: dict[tuple[str, str], pd.DataFrame] = field(default_factory=dict)
    closed_forms: dict[str, pd.DataFrame] = field(default_factory=dict)


def family_checks(spec: ContactLawSpec, cases) -> tuple[list[Check], dict[str, pd.DataFrame]]:
    """Closed forms of every case, and informative records: how far the incremental and total springs differ."""
    forms, rows = {}, []
    for case in cases:
        forms[case.name] = closed_form(spec, case)
    for kind in ("tangential-cycle", "oblique-ramp"):
        inc, tot = forms.get(f"{kind}/incremental"), forms.get(f"{kind}/total")
        if inc is None or tot is None:
            continue
        ft_i, ft_t = inc[["ft_x", "ft_y", "ft_z"]].to_numpy(), tot[["ft_x", "ft_y", "ft_z"]].to_numpy()
        scale = float(np.max(np.linalg.norm(ft_i, axis=1)))
        value = float(np.max(np.linalg.norm(ft_i - ft_t, axis=1)))
        rows.append(Check.of("closed-form", kind, "family_difference", value, scale, None, "incremental vs total",
                             "max |F_t(incremental) - F_t(total)| [N] / max |F_t| (informative)",
                             rel_error=value / scale))
    twist, plain = forms.get("tangential-cycle-spinning/incremental/twist"), \
        forms.get("tangential-cycle-spinning/incremental/no-twist")
    if twist is not None and plain is not None:
        ft_a, ft_b = twist[["ft_x", "ft_y", "ft_z"]].to_numpy(), plain[["ft_x", "ft_y", "ft_z"]].to_numpy()
        scale = float(np.max(np.linalg.norm(ft_b, axis=1)))
        value = float(np.max(np.linalg.norm(ft_a - ft_b, axis=1)))
        rows.append(Check.of("closed-form", "tangential-cycle-spinning/incremental", "twist_difference", value,
                             scale, None, f"twist vs no twist, spin {SPIN:g} rad/s about the normal",
                             "max |F_t(twist) - F_t(no twist)| [N] / max |F_t| (informative: the effect of "
                             "YADE's twist rotation on a spinning contact)", rel_error=value / scale))
    for case in cases:
        if not (case.damped_tangential and case.coulomb_cap == "total"):
            continue
        other = forms.get(case.name.replace("/total-cap/", "/elastic-cap/"))
        if other is None:
            continue
        ft_a = forms[case.name][["ft_x", "ft_y", "ft_z"]].to_numpy()
        ft_b = other[["ft_x", "ft_y", "ft_z"]].to_numpy()
        scale = float(np.max(np.linalg.norm(ft_a, axis=1)))
        value = float(np.max(np.linalg.norm(ft_a - ft_b, axis=1)))
        rows.append(Check.of("closed-form", f"tangential-cycle-damped/{case.tangential_spring}", "cap_difference",
                             value, scale, None, "total vs elastic cap",
                             "max |F_t(total cap) - F_t(elastic cap)| [N] / max |F_t| (informative)",
                             rel_error=value / scale))
    return rows, forms


def run_contact_law(engines: dict, spec: ContactLawSpec | None = None, workdir: str | Path = "contact-law",
                    quick: bool = False, cases: tuple[LawCase, ...] | None = None,
                    on_record: RecordSink | None = None) -> ContactLawOutcome:
    """Run every case on every engine (``engines``: name → Engine) that realizes its family; each Check goes
    to ``on_record`` as it is made and into the outcome.

    An engine that cannot realize a case's options gives one record with quantity ``run``, ``passed`` None and
    the engine's reason in ``note`` ('not realizable: ...'), as does a case its stated conventions leave out
    (:func:`declared_refusal`).  ``cases`` overrides the (``quick``) case list.  Each engine runs the frictional
    cases of the tangential families it states (``EngineConventions.tangential_springs``: YADE incremental,
    LIGGGHTS total, the reference engine both), so each is compared with its own family's closed form.
    """
    spec = spec or ContactLawSpec()
    cases = tuple(cases) if cases is not None else law_cases(quick)
    informative, forms = family_checks(spec, cases)
    outcome = ContactLawOutcome([], {}, forms)
    for c in informative:
        emit(c, outcome.records, on_record)
    workdir = Path(workdir)
    for name, engine in engines.items():
        families = engine_conventions(engine).tangential_springs
        for case in cases:
            if families and case.frictional and case.tangential_spring not in families:
                continue          # compared in its own family instead
            if case.spin and not realizes_twist(engine, case.twist):
                continue          # compared with the closed form of its own spring rotation
            case = engine_case(engine, case)
            refused = declared_refusal(engine, case)
            if refused is not None:
                emit(Check.not_realizable(name, case.name, case.model, refused), outcome.records, on_record)
                continue
            if case.name not in forms:          # a convention that enters the closed form (spin with another arm)
                forms[case.name] = closed_form(spec, case)
            scene = law_scene(spec, case)
            try:
                result = engine.run(scene, workdir / name / case.name.replace("/", "-"))
                curve = engine_curve(spec, case, result.timeseries, forms[case.name])
            except (UnrealizableOption, SceneNotSupported) as exc:
                emit(Check.not_realizable(name, case.name, case.model, str(exc).splitlines()[0]), outcome.records,
                     on_record)
                continue
            except (EngineError, EngineUnavailable) as exc:     # recorded as a failed run; the others go on
                emit(Check.engine_failed(name, case.name, exc, case.model), outcome.records, on_record)
                continue
            outcome.curves[(name, case.name)] = curve
            for c in compare_law_run(name, spec, case, curve, forms[case.name].attrs["mu"]):
                emit(c, outcome.records, on_record)
            log.info("contact law %s on %s: done", case.name, name)
    return outcome
