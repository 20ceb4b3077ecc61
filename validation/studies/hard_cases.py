"""Hard cases every engine must survive, each a Scene plus the checks its outcome must pass.

A case is a :class:`HardCase`: a validated Scene, a one-line statement of what is hard about it, and
``check(result) -> list[Check]``, every expectation on the Result as a :class:`validation.checks.Check`
(the case passes when none failed; :func:`validation.checks.failure_lines` gives the failures).  The same
case runs on every engine (:func:`run_hard_case`); an engine that cannot hold a scene says so with
SceneNotSupported before anything runs (e.g. LIGGGHTS refuses e = 0.05: its coefficientRestitution must
lie in (0.05, 1], see :data:`adapters.liggghts.mapping.RESTITUTION_MIN`).

Cases (sizes chosen so that one run takes about a second on any engine):

- ``stiff``: E = 2e11 Pa head-on impact, Hertz closed form within 1 %, e = 1 within 1e-3.
- ``high_speed``: 10 m/s impact of r = 25 mm grains, δ_max ≈ 7 % of r (above 5 %); closed form within 1 %.
- ``low_restitution``: e = 0.05 (clamped end rule): measured e within 5e-3 of 0.05.
- ``mu_one``: μ = 1 (θ = 45°) sphere–plane impact at 85° from the normal, in gross sliding throughout:
  tangential restitution and spin from rigid-body impulse theory within 1 %, e within 2e-3;
  ``mu_one_energy``: a μ = 1 sphere–sphere impact at 30° (stick then slip) must not gain kinetic energy by
  more than 1e-3 (a total-displacement spring whose stiffness changes with the overlap can inject energy).
- ``polydisperse``: radii 1:5 head-on impact; closed form within 1 %.
- ``resting_packing``: an HCP stack 4 × 4 × (1 frozen + 3 free) layers, periodic in x and y, at zero initial
  overlap under gravity, e = 0.5, θ = 15°, resting 0.3 s at Δt = r/c_P; KE never above 1e-2 N m̄ g r̄ and
  below 1e-6 N m̄ g r̄ at the end, the top grains do not creep (height change over the second half below
  1e-4 r̄) and sink by less than 0.01 r̄ (Hertz compression of the stack).
- ``fast_intruder``: a kinematic R = 50 mm intruder at the paper's highest speed (2.5 m/s), 30 mm of travel
  through an 8 × 8 × 6 HCP bed (hole carved out); finite,
  drag resists the motion, no grain overlaps the intruder by more than 25 % of r̄ (the jammed HCP crystal
  reaches 0.134 r̄ at t_c/30, t_c/60 and t_c/120 alike: physical, not a time-step artefact) and the grains'
  KE stays below 1.5 × the work done by the intruder.
- ``grazing``: an elastic frictionless pass with impact parameter 0.999 (r₁ + r₂): KE conserved to 1e-4,
  momentum to 1e-9.
- ``periodic_contact``: a head-on impact across the periodic x boundary; closed form within 1 %.
- ``zero_overlap``: two grains touching at exactly zero overlap, at rest, frictional and damped: nothing
  moves, all forces zero.
- ``dt_near_critical`` (:func:`packing_at`): the packing at 0.9 × its measured critical time step
  (stability.py) stays bounded, and above the first unstable step the same check reports the blow-up.

Rejected at input (never propagated): coincident centres and NaN inputs raise SceneError on construction
(:func:`rejected_inputs` lists the attempts and the field each error names).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from adapters.result import Result
from adapters.scene import Domain, Material, Particles, Recording, Role, Scene
from validation.checks import Check, RecordSink, emit, failure_lines
from validation.collisions import CollisionSpec, analyse_collision, collision_scene, parabolic_peak
from validation.paper import PAPER
from validation.theory import hertz_impact, sliding_spin, sliding_tangential_restitution

log = logging.getLogger(__name__)

__all__ = ["HardCase", "hcp_packing", "collision_case", "stiff", "high_speed",
           "low_restitution", "mu_one_sliding", "mu_one_energy", "polydisperse", "resting_packing",
           "fast_intruder", "grazing", "periodic_contact", "zero_overlap", "packing_at", "rejected_inputs",
           "HARD_CASES", "run_hard_case", "case_checks", "finite_failures", "finite_checks", "kinetic_energy", "packing_scene",
           "packing_energy_scale", "GRAIN_RADIUS"]

GRAIN_RADIUS = PAPER.grain_radius  #: the paper's bed grains (validation/data/paper_table1.yaml)


def _paper_material(restitution: float = 1.0, friction_angle: float = 0.0) -> Material:
    """The paper's grain material (E, ν, ρ of Table I) with the given restitution and friction angle."""
    return Material(PAPER.young, PAPER.poisson, PAPER.density, restitution, friction_angle)


@dataclass(frozen=True)
class HardCase:
    """One hard case: the scene, why it is hard, and ``check(result)``: every expectation on its Result as a
    :class:`~validation.checks.Check` (engine left blank; :func:`run_hard_case` fills it in)."""
    name: str
    scene: Scene
    hard_because: str
    check: Callable[[Result], list[Check]] = field(repr=False)


def finite_failures(result: Result) -> list[str]:
    """Non-finite values anywhere in the time series or the snapshots, as failure lines."""
    out = []
    ts = result.timeseries.select_dtypes(include=[np.number])
    bad = ~np.isfinite(ts.to_numpy(float))
    if bad.any():
        row, col = np.argwhere(bad)[0]
        out.append(f"non-finite {ts.columns[col]} at sample {row}")
    for key, arr in result.snapshots.items():
        arr = np.asarray(arr)
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            out.append(f"non-finite values in snapshot {key}")
    return out


def finite_checks(case: str, result: Result) -> list[Check]:
    """One check that every value of the Result is finite (the first non-finite one named when not)."""
    fails = finite_failures(result)
    return [Check.requirement("", case, "finite", not fails, fails[0] if fails else "every value finite")]


def _within(case: str, name: str, measured: float, expected: float, tol: float,
            relative: bool = True) -> list[Check]:
    """|measured − expected| (relative to |expected| unless ``relative`` is False) within ``tol``."""
    basis = "relative" if relative else "absolute"
    return [Check.of("", case, name, measured, expected, tol, note=f"{basis} error", absolute=not relative)]


def _at_most(case: str, name: str, value: float, limit: float, note: str) -> Check:
    """``value`` ≤ ``limit``: error value/limit against tolerance 1 (value against tolerance 0 when limit = 0)."""
    value = float(value)
    if limit == 0.0:
        return Check.of("", case, name, value, 0.0, 0.0, note=note, rel_error=abs(value) if value > 0 else 0.0)
    return Check.of("", case, name, value, limit, 1.0, note=note, rel_error=value / limit)


# ------------------------------------------------------------------------------------------- collisions
def collision_case(name: str, spec: CollisionSpec, hard_because: str, *, hertz_tol: float | None = 1e-2,
                   e_target: float | None = None, e_tol: float = 1e-3, extra=None) -> HardCase:
    """A binary impact checked against the elastic Hertz closed form and/or a target restitution; ``extra(outcome,
    result)`` adds case-specific checks."""
    scene = collision_scene(spec)

    def check(result: Result) -> list[Check]:
        checks = finite_checks(name, result)
        if failure_lines(checks):
            return checks
        out = analyse_collision(spec, scene, result.timeseries)
        if hertz_tol is not None:
            h = spec.hertz()
            checks += _within(name, "peak_force", out.peak_force, h.peak_force, hertz_tol)
            checks += _within(name, "max_overlap", out.max_overlap, h.max_overlap, hertz_tol)
            checks += _within(name, "contact_time", out.contact_time, h.contact_time, hertz_tol)
        if e_target is not None:
            checks += _within(name, "restitution", out.restitution, e_target, e_tol, relative=False)
        if extra is not None:
            checks += extra(out, result)
        return checks

    return HardCase(name, scene.with_changes(name=name), hard_because, check)


def stiff(steps_per_contact: float = 100.0) -> HardCase:
    """E = 2e11 Pa head-on impact: Hertz closed form within 1 %, e = 1 within 1e-3."""
    spec = CollisionSpec(young=2e11, speed=0.5, steps_per_contact=steps_per_contact)
    return collision_case("stiff", spec, "E = 2e11 Pa: contact time 1/8 of the paper grains', stiffness ×200",
                          e_target=1.0)


def high_speed(speed: float = 10.0, steps_per_contact: float = 100.0) -> HardCase:
    """A ``speed`` impact of the paper's grains, max overlap above 5 % of r: closed form within 1 %."""
    spec = CollisionSpec(**PAPER.elastic(), speed=speed, steps_per_contact=steps_per_contact)
    frac = spec.hertz().max_overlap / spec.radius
    return collision_case("high_speed", spec, f"{speed} m/s impact: max overlap {100 * frac:.1f} % of r",
                          e_target=1.0)


def low_restitution(e: float = 0.05, end_rule: str = "clamped", steps_per_contact: float = 200.0) -> HardCase:
    """Restitution ``e`` (nearly critically damped under the clamped rule): measured e within 5e-3."""
    spec = CollisionSpec(**PAPER.elastic(), restitution=e, damping_end=end_rule, steps_per_contact=steps_per_contact)
    return collision_case("low_restitution", spec, f"e = {e}: damping α far above the paper's (clamped end: "
                          "nearly critically damped)", hertz_tol=None, e_target=e, e_tol=5e-3)


def mu_one_sliding(angle: float = 85.0, steps_per_contact: float = 200.0,
                   tangential_spring: str = "incremental") -> HardCase:
    """μ = 1 oblique sphere–plane impact in gross sliding (tan θ = 11.4 > 3.5 μ (1+e) = 7).

    A plane keeps the contact normal fixed; between two spheres at 85° the line of centres turns by ~1° during
    the contact, enough to change the normal speed by 20 % and void the impulse-theory comparison.
    """
    spec = CollisionSpec(**PAPER.elastic(), plane=True, friction_angle=45.0, angle=angle, speed=0.5,
                         steps_per_contact=steps_per_contact, tangential_spring=tangential_spring,
                         tangential_damping_ratio=0.0)
    mu, e = 1.0, 1.0
    e_t = sliding_tangential_restitution(mu, e, angle)
    spin = sliding_spin(mu, e, spec.normal_speed, spec.radius, 1.0)     # R ω = 2.5 μ (1+e) V_n on a plane

    def extra(out, result):
        return (_within("mu_one", "tangential_restitution", out.tangential_restitution, e_t, 1e-2)
                + _within("mu_one", "|angular_velocity|", abs(out.angular_velocity), spin, 1e-2))

    return collision_case("mu_one", spec, "μ = 1: the largest friction the paper's parameters allow; gross "
                          "sliding must follow rigid-body impulse theory", hertz_tol=None, e_target=1.0,
                          e_tol=2e-3, extra=extra)


def mu_one_energy(angle: float = 30.0, steps_per_contact: float = 200.0,
                  tangential_spring: str = "incremental") -> HardCase:
    """μ = 1 elastic impact partly in stick: the kinetic energy must not grow by more than 1e-3."""
    spec = CollisionSpec(**PAPER.elastic(), friction_angle=45.0, angle=angle, speed=0.5,
                         steps_per_contact=steps_per_contact, tangential_spring=tangential_spring,
                         tangential_damping_ratio=0.0)
    scene = collision_scene(spec)
    ke0 = kinetic_energy(scene)

    def extra(out, result):
        ke = float(result.timeseries["kinetic_energy"].iloc[-1])
        return [_at_most("mu_one_energy", "kinetic_energy_gain", ke / ke0 - 1.0, 1e-3,
                         "relative kinetic-energy gain of a mu = 1 stick-slip impact (tangential springs can "
                         "inject energy)")]

    return collision_case("mu_one_energy", spec, "μ = 1 stick–slip: tangential springs can inject energy",
                          hertz_tol=None, extra=extra)


def polydisperse(ratio: float = 5.0, steps_per_contact: float = 200.0) -> HardCase:
    """Radii 1:``ratio`` head-on impact: closed form within 1 %."""
    spec = CollisionSpec(**PAPER.elastic(), radius=GRAIN_RADIUS, radius2=ratio * GRAIN_RADIUS, speed=0.5,
                         steps_per_contact=steps_per_contact)
    return collision_case("polydisperse", spec, f"radii 1:{ratio:g}: mass ratio {ratio ** 3:g}, neighbour "
                          "binning must see both sizes", e_target=1.0)


def kinetic_energy(scene: Scene) -> float:
    """Σ over free bodies of ½ m v² + ½ (2/5) m r² ω² of the Scene's initial state [J]."""
    p = scene.particles
    rho = np.array([m.density for m in scene.materials])[p.material]
    m = 4.0 / 3.0 * math.pi * p.radii ** 3 * rho
    free = p.role == Role.FREE
    v2 = np.einsum("ij,ij->i", p.velocities, p.velocities)
    w2 = np.einsum("ij,ij->i", p.angular_velocities, p.angular_velocities)
    return float(np.sum((0.5 * m * v2 + 0.5 * 0.4 * m * p.radii ** 2 * w2)[free]))


# ------------------------------------------------------------------------------------------- packings
def hcp_packing(nx: int = 4, ny: int = 4, layers: int = 4, radius: float = GRAIN_RADIUS) -> tuple[np.ndarray, Domain]:
    """(positions (nx·ny·layers, 3), periodic Domain) of an HCP stack of touching spheres of one radius.

    Layer k is a triangular lattice of spacing d = 2r (rows d√3/2 apart, every other row shifted by d/2),
    shifted by (d/2, d√3/6) on odd layers, at height r + k d √(2/3): each sphere rests in a pocket of three.
    ``ny`` must be even so that the lattice is periodic in y.  Layer 0 is meant to be FROZEN.
    """
    if ny % 2:
        raise ValueError(f"ny = {ny}: must be even (the triangular lattice repeats every 2 rows)")
    if nx < 3 or ny < 4 or layers < 2:
        raise ValueError(f"nx, ny, layers = {nx}, {ny}, {layers}: need nx >= 3, ny >= 4, layers >= 2")
    d = 2.0 * radius
    row = d * math.sqrt(3.0) / 2.0
    dz = d * math.sqrt(2.0 / 3.0)
    pts = []
    for k in range(layers):
        ox, oy = (0.5 * d, d * math.sqrt(3.0) / 6.0) if k % 2 else (0.0, 0.0)
        for j in range(ny):
            for i in range(nx):
                pts.append((ox + (i + 0.5 * (j % 2)) * d, oy + j * row, radius + k * dz))
    pos = np.array(pts)
    lx, ly = nx * d, ny * row
    top = radius + (layers - 1) * dz
    domain = Domain((0.0, 0.0, -2 * d), (lx, ly, top + 20 * d), (True, True, False))
    return pos, domain


def packing_scene(dt: float | None = None, duration: float = 0.2, *, nx: int = 4, ny: int = 4, layers: int = 4,
                  restitution: float = PAPER.restitution, friction_angle: float = 15.0, young: float = PAPER.young,
                  bodies: tuple[int, ...] | None = None, allow_unstable_dt: bool = False,
                  sample_interval: float | None = None, name: str = "hcp-packing") -> Scene:
    """The HCP stack at rest under gravity (−z), base layer frozen; dt defaults to 0.1 × Rayleigh."""
    pos, domain = hcp_packing(nx, ny, layers)
    n_layer = nx * ny
    role = np.full(len(pos), Role.FREE)
    role[:n_layer] = Role.FROZEN
    mat = Material(young, PAPER.poisson, PAPER.density, restitution, friction_angle)
    radii = np.full(len(pos), GRAIN_RADIUS)
    if dt is None:
        from adapters.scene import rayleigh_time_step
        dt = 0.1 * rayleigh_time_step([mat], radii, np.zeros(len(pos), int))
    top = tuple(range(len(pos) - n_layer, len(pos), max(1, n_layer // 4))) if bodies is None else bodies
    if sample_interval is None:
        sample_interval = duration / 200
    return Scene(materials=(mat,), particles=Particles(pos, radii, role=role), domain=domain, dt=dt,
                 duration=duration, gravity=(0.0, 0.0, -9.81),
                 recording=Recording(bodies=top, body_states=True, kinetic_energy=True, coordination=True,
                                     sample_interval=sample_interval),
                 allow_unstable_dt=allow_unstable_dt, name=name)


def packing_energy_scale(scene: Scene) -> float:
    """N_free m̄ g r̄: the kinetic energy at which the grains could jump a radius (blow-up scale) [J]."""
    p = scene.particles
    free = p.role == Role.FREE
    m = 4.0 / 3.0 * math.pi * p.radii[free] ** 3 * scene.materials[0].density
    return float(np.sum(m) * abs(scene.gravity[2]) * np.mean(p.radii[free]))


def resting_packing(duration: float = 0.3, **kw) -> HardCase:
    """The HCP stack resting for ``duration`` at the p-wave bound r/c_P (its critical Δt is ≈ 11 × that)."""
    base = packing_scene(None, duration, **kw)
    scene = packing_scene(base.stability_time_step, duration, **kw).with_changes(name="resting_packing")
    scale = packing_energy_scale(scene)
    r = GRAIN_RADIUS

    name = "resting_packing"

    def check(result: Result) -> list[Check]:
        checks = finite_checks(name, result)
        if failure_lines(checks):
            return checks
        ts = result.timeseries
        ke = ts["kinetic_energy"].to_numpy(float)
        # released potential energy is bounded by N m g δ_static per layer, far below m g r
        checks.append(_at_most(name, "peak_kinetic_energy", ke.max(), 1e-2 * scale, "[J], at most 1e-2 N m g r"))
        checks.append(_at_most(name, "final_kinetic_energy", ke[-1], 1e-6 * scale,
                               "[J], at most 1e-6 N m g r (at rest)"))
        half = len(ts) // 2
        for b in scene.recording.bodies:
            z = ts[f"z_{b}"].to_numpy(float)
            creep = float(np.max(np.abs(z[half:] - z[half])))
            checks.append(_at_most(name, f"creep_{b}", creep, 1e-4 * r,
                                   f"[m] grain {b} moved in the second half: creep above 1e-4 r"))
            sink = scene.particles.positions[b, 2] - z[-1]
            checks.append(Check.requirement("", name, f"sink_{b}", bool(0 <= sink < 0.01 * r),
                                            f"grain {b} sank {sink:.3g} m: must lie in [0, 0.01 r) for a Hertz "
                                            "stack at rest"))
        return checks

    return HardCase("resting_packing", scene, "a dense packing resting for a long time: no creep, no energy "
                    "drift, zero initial overlap", check)


def packing_at(dt: float, duration_steps: int = 4000, name: str = "dt_near_critical", **kw) -> HardCase:
    """The resting packing at an explicit dt (e.g. 0.9 × measured critical): it must stay bounded."""
    scene = packing_scene(dt, duration_steps * dt, allow_unstable_dt=True, **kw).with_changes(name=name)
    scale = packing_energy_scale(scene)

    def check(result: Result) -> list[Check]:
        checks = finite_checks(name, result)
        if failure_lines(checks):
            return checks
        ke = result.timeseries["kinetic_energy"].to_numpy(float)
        checks.append(_at_most(name, "peak_kinetic_energy", ke.max(), scale, "[J], at most N m g r (else blew up)"))
        return checks

    return HardCase(name, scene, f"dt = {dt:.3g} s, just below the critical step", check)


def fast_intruder(speed: float = PAPER.highest_speed, travel: float = 0.03, nx: int = 8, ny: int = 8,
                  layers: int = 6, intruder_radius: float = 0.05, steps_per_collision: float = 60.0,
                  dt: float | None = None, n_steps: int | None = None) -> HardCase:
    """A kinematic intruder (R = 50 mm) driven at ``speed`` through an HCP bed, its hole carved out.

    dt defaults to the intruder–grain Hertz contact time at ``speed`` over ``steps_per_collision``; the run
    lasts ``travel / speed`` or, given ``n_steps``, n_steps · dt (dt above the p-wave bound then allowed).
    """
    pos, domain = hcp_packing(nx, ny, layers)
    n_layer = nx * ny
    r = GRAIN_RADIUS
    lx, ly = domain.lengths[0], domain.lengths[1]
    centre = np.array([0.3 * lx, 0.5 * ly, r + 0.5 * (layers - 1) * 2 * r * math.sqrt(2 / 3)])
    keep = np.linalg.norm(pos - centre, axis=1) > intruder_radius + r * 1.02
    keep[:n_layer] = True
    pos = pos[keep]
    role = np.full(len(pos), Role.FREE)
    role[:n_layer] = Role.FROZEN
    pos = np.vstack([pos, centre])
    radii = np.append(np.full(len(pos) - 1, r), intruder_radius)
    role = np.append(role, Role.KINEMATIC)
    vel = np.zeros((len(pos), 3))
    vel[-1] = (speed, 0.0, 0.0)
    mat = _paper_material(PAPER.restitution, 15.0)
    # the intruder–grain collision at `speed`, grain mass (kinematic partner): t_c / steps_per_collision
    h = hertz_impact(mat.young / (2 * (1 - mat.poisson ** 2)), r * intruder_radius / (r + intruder_radius),
                     4 / 3 * math.pi * r ** 3 * mat.density, speed)
    explicit = dt is not None
    dt = h.contact_time / steps_per_collision if dt is None else dt
    duration = travel / speed if n_steps is None else n_steps * dt
    intruder = len(pos) - 1
    scene = Scene(materials=(mat,), particles=Particles(pos, radii, role=role, velocities=vel), domain=domain,
                  dt=dt, duration=duration, gravity=(0.0, 0.0, -9.81),
                  recording=Recording(bodies=(intruder,), body_states=True, kinetic_energy=True, coordination=True,
                                      sample_interval=duration / 100, snapshot_interval=duration / 10),
                  allow_unstable_dt=explicit, name="fast_intruder")

    name = "fast_intruder"

    def check(result: Result) -> list[Check]:
        checks = finite_checks(name, result)
        if failure_lines(checks):
            return checks
        ts = result.timeseries
        drag = -ts[f"fx_{intruder}"].to_numpy(float)
        late = float(np.mean(drag[len(drag) // 2:]))
        checks.append(Check.requirement("", name, "drag_resists", late > 0,
                                        f"mean drag over the second half {late:.3g} N: must resist motion (> 0)"))
        work = float(np.sum(np.clip(drag, 0, None)) * speed * duration / len(drag))
        ke = ts["kinetic_energy"].to_numpy(float)
        checks.append(_at_most(name, "grain_kinetic_energy", ke.max(), 1.5 * max(work, 1e-12),
                               f"[J], at most 1.5 x the intruder's work {work:.3g} J"))
        x = ts[f"x_{intruder}"].to_numpy(float)
        checks.append(Check.requirement("", name, "steady_motion", not np.any(np.diff(np.unwrap(x, period=lx)) <= 0),
                                        "the kinematic intruder must move steadily along +x"))
        if "positions" in result.snapshots:
            worst = 0.0
            for frame in np.asarray(result.snapshots["positions"]):
                d = frame[:-1] - frame[-1]
                for axis in (0, 1):
                    d[:, axis] -= domain.lengths[axis] * np.round(d[:, axis] / domain.lengths[axis])
                worst = max(worst, float((intruder_radius + r - np.linalg.norm(d, axis=1)).max()))
            checks.append(_at_most(name, "intruder_overlap", worst / r, 0.25,
                                   "largest grain-intruder overlap in the snapshots / r, at most 0.25"))
        return checks

    return HardCase("fast_intruder", scene, f"intruder at {speed} m/s (the paper's highest speed) through a bed",
                    check)


# ------------------------------------------------------------------------------------------- geometry
def grazing(offset: float = 0.999, speed: float = 0.5, steps_per_contact: float = 200.0) -> HardCase:
    """Elastic frictionless pass with impact parameter ``offset`` (r₁ + r₂): a barely-touching contact."""
    r = GRAIN_RADIUS
    b = offset * 2 * r
    mat = _paper_material()
    m = 4 / 3 * math.pi * r ** 3 * mat.density
    # normal approach speed at first touch: v cos φ with sin φ = offset
    vn = speed * math.sqrt(1 - offset ** 2)
    h = hertz_impact(mat.young / (2 * (1 - mat.poisson ** 2)), r / 2, m / 2, vn)
    dt = h.contact_time / steps_per_contact
    x_gap = math.sqrt((2 * r) ** 2 - b ** 2)
    start = 4 * speed * dt
    duration = start / speed + 2.5 * h.contact_time
    pos = [[-x_gap - start, 0.0, 0.0], [0.0, b, 0.0]]
    span = speed * duration + 8 * r
    scene = Scene(materials=(mat,), particles=Particles(pos, [r, r], velocities=[[speed, 0, 0], [0, 0, 0]]),
                  domain=Domain((-span, -span, -span), (span, span, span)), dt=dt, duration=duration,
                  recording=Recording(bodies=(0, 1), body_states=True, kinetic_energy=True, coordination=False,
                                      sample_interval=0.0), name="grazing")
    ke0 = 0.5 * m * speed ** 2

    name = "grazing"

    def check(result: Result) -> list[Check]:
        checks = finite_checks(name, result)
        if failure_lines(checks):
            return checks
        ts = result.timeseries
        checks.append(Check.requirement("", name, "touched", ts["contacts_0"].max() >= 1,
                                        "the grazing pair must touch"))
        checks.append(Check.requirement("", name, "separated", ts["contacts_0"].iloc[-1] == 0,
                                        "the grazing pair must have separated at the end of the run"))
        checks += _within(name, "final kinetic energy", float(ts["kinetic_energy"].iloc[-1]), ke0, 1e-4)
        p = np.array([ts[f"v{q}_0"].iloc[-1] + ts[f"v{q}_1"].iloc[-1] for q in "xyz"]) * m
        drift = float(np.linalg.norm(p - np.array([m * speed, 0, 0])) / (m * speed))
        checks.append(_at_most(name, "momentum_change", drift, 1e-9, "relative change of the total momentum"))
        return checks

    return HardCase("grazing", scene, f"impact parameter {offset} (r1 + r2): the overlap stays "
                    f"{h.max_overlap / r:.2g} r", check)


def periodic_contact(speed: float = 0.5, steps_per_contact: float = 200.0) -> HardCase:
    """A head-on impact whose contact straddles the periodic x boundary."""
    spec = CollisionSpec(**PAPER.elastic(), speed=speed, steps_per_contact=steps_per_contact)
    h = spec.hertz()
    r = spec.radius
    dt = spec.time_step
    gap = 2 * speed * dt
    length = 12 * r
    pos = [[length - r - 0.5 * gap, 0.0, 0.0], [r + 0.5 * gap, 0.0, 0.0]]   # images touch across x = L ≡ 0
    duration = gap / speed + 2.5 * h.contact_time + 10 * dt
    scene = Scene(materials=(spec.material,),
                  particles=Particles(pos, [r, r], velocities=[[speed, 0, 0], [0, 0, 0]]),
                  domain=Domain((0.0, -4 * r, -4 * r), (length, 4 * r, 4 * r), (True, False, False)), dt=dt,
                  duration=duration, recording=Recording(bodies=(0, 1), body_states=True, kinetic_energy=True,
                                                         coordination=False), name="periodic_contact")

    name = "periodic_contact"

    def check(result: Result) -> list[Check]:
        checks = finite_checks(name, result)
        if failure_lines(checks):
            return checks
        ts = result.timeseries
        t = np.concatenate([[0.0], ts["time"].to_numpy(float)])
        f = np.concatenate([[0.0], -ts["fx_0"].to_numpy(float)])
        checks += _within(name, "peak_force", parabolic_peak(t, f), h.peak_force, 1e-2)
        steps = int(np.sum(ts["contacts_0"].to_numpy() > 0))
        checks += _within(name, "contact_time", steps * dt, h.contact_time, 2e-2)
        e = (ts["vx_1"].iloc[-1] - ts["vx_0"].iloc[-1]) / speed
        checks += _within(name, "restitution", float(e), 1.0, 1e-3, relative=False)
        return checks

    return HardCase("periodic_contact", scene, "the contact is across the periodic x boundary", check)


def zero_overlap(duration_steps: int = 200) -> HardCase:
    """Two grains at rest touching at exactly zero overlap (frictional, damped): nothing may move."""
    r = GRAIN_RADIUS
    mat = _paper_material(PAPER.restitution, 30.0)
    pos = [[0.0, 0.0, 0.0], [2 * r, 0.0, 0.0]]
    probe = Scene(materials=(mat,), particles=Particles(pos, [r, r]), domain=Domain((-4 * r,) * 3, (6 * r,) * 3),
                  dt=1e-6, duration=1e-6)
    dt = 0.1 * probe.rayleigh_time_step
    scene = probe.with_changes(dt=dt, duration=duration_steps * dt, name="zero_overlap",
                               recording=Recording(bodies=(0, 1), body_states=True, kinetic_energy=True,
                                                   coordination=True))

    name = "zero_overlap"

    def check(result: Result) -> list[Check]:
        checks = finite_checks(name, result)
        if failure_lines(checks):
            return checks
        ts = result.timeseries
        forces = ts[[f"f{q}_{b}" for q in "xyz" for b in (0, 1)]].to_numpy(float)
        checks.append(_at_most(name, "force", np.abs(forces).max(), 0.0, "[N] a contact at zero overlap: none"))
        moved = max(abs(ts["x_0"].iloc[-1] - 0.0), abs(ts["x_1"].iloc[-1] - 2 * r))
        checks.append(_at_most(name, "displacement", moved, 0.0, "[m] a grain touching at zero overlap: none"))
        checks.append(_at_most(name, "kinetic_energy", ts["kinetic_energy"].max(), 0.0, "[J] from nothing: none"))
        return checks

    return HardCase("zero_overlap", scene, "δ = 0 exactly: δ^{1/4} damping and √δ stiffness at their root",
                    check)


# ------------------------------------------------------------------------------------------- rejected
def rejected_inputs() -> list[tuple[str, Callable[[], object], str]]:
    """(what, build, field named in the SceneError) for inputs that must be refused on construction."""
    r = GRAIN_RADIUS
    mat = _paper_material()
    dom = Domain((-1, -1, -1), (1, 1, 1))
    nan = float("nan")
    return [
        ("coincident centres", lambda: Scene((mat,), Particles([[0, 0, 0], [0, 0, 0]], [r, r]), dom, 1e-6, 1e-5),
         "particles.positions[1]"),
        ("NaN position", lambda: Particles([[0, 0, nan]], [r]), "particles.positions[0, 2]"),
        ("NaN radius", lambda: Particles([[0, 0, 0]], [nan]), "particles.radii[0]"),
        ("NaN velocity", lambda: Particles([[0, 0, 0]], [r], velocities=[[nan, 0, 0]]), "particles.velocities[0, 0]"),
        ("inf spin", lambda: Particles([[0, 0, 0]], [r], angular_velocities=[[0, float("inf"), 0]]),
         "particles.angular_velocities[0, 1]"),
        ("NaN Young's modulus", lambda: Material(nan, PAPER.poisson, PAPER.density), "material.young"),
        ("NaN restitution", lambda: _paper_material(nan), "material.restitution"),
        ("NaN time step", lambda: Scene((mat,), Particles([[0, 0, 0]], [r]), dom, nan, 1e-5), "dt"),
        ("NaN gravity", lambda: Scene((mat,), Particles([[0, 0, 0]], [r]), dom, 1e-6, 1e-5, gravity=(0, 0, nan)),
         "gravity"),
        ("NaN impact speed", lambda: CollisionSpec(speed=nan), "speed"),
    ]


#: the hard cases by name, each a builder with default arguments
HARD_CASES: dict[str, Callable[[], HardCase]] = {
    "stiff": stiff, "high_speed": high_speed, "low_restitution": low_restitution, "mu_one": mu_one_sliding,
    "mu_one_energy": mu_one_energy, "polydisperse": polydisperse, "resting_packing": resting_packing,
    "fast_intruder": fast_intruder, "grazing": grazing, "periodic_contact": periodic_contact,
    "zero_overlap": zero_overlap,
}


def run_hard_case(case: HardCase, engine, workdir: str | Path,
                  on_record: RecordSink | None = None) -> tuple[Result, list[Check]]:
    """Run ``case`` on ``engine`` in ``workdir``; return (result, checks), each check carrying the engine's
    name and handed to ``on_record`` as it is made (failures: :func:`validation.checks.failure_lines`)."""
    import dataclasses

    result = engine.run(case.scene, Path(workdir))
    checks: list[Check] = []
    for c in case.check(result):
        emit(dataclasses.replace(c, engine=engine.name, case=c.case or case.name), checks, on_record)
    return result, checks


def case_checks(name: str, engine, case_name: str, out: str | Path, on_record: RecordSink | None = None) -> list[Check]:
    """The checks of the hard case ``case_name`` on the engine ``name`` (run in ``out/runs/<name>/<case>``),
    also handed to ``on_record`` as they are made: a scene the engine refuses before running is one
    not-realizable record, a run that crashes or times out one failed ``run`` check (``dragbench hard-cases``,
    ``dragbench certify``)."""
    from adapters.errors import EngineError, EngineUnavailable, SceneNotSupported, UnrealizableOption

    case = HARD_CASES[case_name]()
    try:
        return run_hard_case(case, engine, Path(out) / "runs" / name / case_name, on_record)[1]
    except (SceneNotSupported, UnrealizableOption) as exc:
        record = Check.not_realizable(name, case_name, "", str(exc).splitlines()[0])
    except (EngineError, EngineUnavailable) as exc:
        record = Check.engine_failed(name, case_name, exc)
    return [emit(record, [], on_record)]
