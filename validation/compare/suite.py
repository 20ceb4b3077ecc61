"""The two-particle collision suite on every engine, against closed forms and against each other.

Cases: head-on elastic and damped impacts of two equal spheres (Hertz closed form; damped: the exact scaled
damped-Hertz ODE, both end rules where the engine can), a sphere on a frozen grain (m* = m), and Chung & Ooi
(2011) tests 1–4 and 7 (:mod:`validation.compare.chung_ooi`).  Each engine runs frictional cases with its own
tangential family (YADE incremental, LIGGGHTS total; the reference engine both), so partial-slip oblique
impacts, which depend on the family, are compared engine against reference engine of the same family.

Output: a tidy DataFrame (engine, case, quantity, value, reference, rel_error, tolerance, passed, model, note).
``rel_error`` is |value − reference|/|reference| for quantities checked relatively and |value − reference| for
those checked absolutely (restitution, symmetric-spin velocities; the note says which).  A combination an
engine cannot realize gives one row, quantity ``run``, passed None and the engine's reason.
"""
from __future__ import annotations

import dataclasses
import functools
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from adapters.errors import SceneNotSupported, UnrealizableOption
from adapters.scene import Scene
from reference_engine.damping import alpha_from_restitution

from ..collisions import CollisionSpec, analyse_collision, collision_scene
from .contact_law import FAMILIES, TIDY_COLUMNS, StreamedRows, row

log = logging.getLogger(__name__)

__all__ = ["Check", "SuiteCase", "SuiteOutcome", "DampedHertz", "damped_hertz", "damped_hertz_curve",
           "headon_cases", "layer_cases", "layer_reference", "layer_scene", "analyse_layer", "suite_cases", "run_case", "run_suite", "impact_curve", "case_rows", "cross_engine_rows",
           "HERTZ_TOL", "RESTITUTION_TOL", "DAMPED_STEPS_PER_CONTACT", "CROSS_HEADON_TOL"]

HERTZ_TOL = 1e-3           #: normal impact quantities at >= 50 steps per contact (issue 3, validation notes H1)
#: damped impacts converge at first order in dt (the damping force sees the half-step velocity and δ^{1/4} is
#: singular at first touch): peak force 6.7e-3, 1.4e-3, 5.3e-4 off the ODE at 100, 400, 1000 steps per contact
DAMPED_STEPS_PER_CONTACT = 1000.0
RESTITUTION_TOL = 3e-3     #: |e_out − e_in| (H3)
CROSS_HEADON_TOL = 1e-4    #: head-on impacts, engine against the reference engine at the same dt
LAYER_TOL = 2e-3           #: frozen layer against its 1-D reduction (neglects O(δ/r) geometry; see layer_cases)


# ----------------------------------------------------------------------------------------- closed forms
@dataclass(frozen=True)
class DampedHertz:
    """Scaled damped-Hertz impact X'' = −F, F = X^{3/2} + α X^{1/4} X' (clamped: F ≥ 0), X(0)=0, X'(0)=1.

    Lengths in x₀ = (m* v²/K)^{2/5}, times in x₀/v, forces in K x₀^{3/2} (K = (4/3)E*√R*)."""
    max_overlap: float
    peak_force: float
    contact_time: float       #: while X > 0
    restitution: float


@functools.lru_cache(maxsize=64)
def damped_hertz(alpha: float, end_rule: str = "clamped") -> DampedHertz:
    """Solve the scaled damped-Hertz impact (DOP853, rtol 1e-12): peak overlap, peak total force, overlap time, e.

    Clamped rule: once F reaches 0 the bodies separate force-free, X decreases linearly to 0."""
    sol, t_f, state = _solve(alpha, end_rule)
    grid = np.linspace(0.0, t_f, 20001)
    x, v = sol.sol(grid)
    force = np.maximum(x, 0.0) ** 1.5 + alpha * np.maximum(x, 0.0) ** 0.25 * v
    k = int(np.argmax(force))
    from scipy.optimize import minimize_scalar

    def neg_force(t):
        xx, vv = sol.sol(t)
        return -(max(xx, 0.0) ** 1.5 + alpha * max(xx, 0.0) ** 0.25 * vv)

    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    peak_f = -minimize_scalar(neg_force, bounds=(lo, hi), method="bounded", options={"xatol": 1e-13}).fun
    kx = int(np.argmax(x))
    lo, hi = grid[max(kx - 1, 0)], grid[min(kx + 1, len(grid) - 1)]
    peak_x = -minimize_scalar(lambda t: -sol.sol(t)[0], bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-13}).fun
    x_end, v_end = state
    contact = t_f + (x_end / -v_end if x_end > 0 and v_end < 0 else 0.0)
    return DampedHertz(float(peak_x), float(max(peak_f, force[k])), float(contact), float(-v_end))


def _solve(alpha, end_rule):
    from scipy.integrate import solve_ivp

    def rhs(_t, y):
        x, v = y
        xp = max(x, 0.0)
        f = xp ** 1.5 + alpha * xp ** 0.25 * v
        if end_rule == "clamped" and f < 0.0:
            f = 0.0
        return [v, -f]

    def overlap_zero(_t, y):
        return y[0]
    overlap_zero.terminal, overlap_zero.direction = True, -1

    def force_zero(_t, y):
        x, v = y
        return x ** 1.25 + alpha * v if x > 0 else -1.0
    force_zero.terminal, force_zero.direction = True, -1

    events = [overlap_zero] + ([force_zero] if end_rule == "clamped" and alpha > 0 else [])
    t0 = 1e-9
    sol = solve_ivp(rhs, (t0, 50.0), [t0, 1.0], method="DOP853", rtol=1e-12, atol=1e-14, events=events,
                    dense_output=True)
    if sol.status != 1:
        raise ValueError(f"alpha = {alpha}: the damped impact does not end (over-damped)")
    return sol, float(sol.t[-1]), (float(sol.y[0, -1]), float(sol.y[1, -1]))


def damped_hertz_curve(e_star: float, r_star: float, m_star: float, speed: float, alpha: float,
                       end_rule: str = "clamped", points: int = 400) -> pd.DataFrame:
    """Dimensional closed-form curve (time, overlap, force) of a damped (α > 0) or elastic (α = 0) impact."""
    k = 4.0 / 3.0 * e_star * math.sqrt(r_star)
    x0 = (m_star * speed ** 2 / k) ** 0.4
    t0, f0 = x0 / speed, k * x0 ** 1.5
    sol, t_f, (x_end, v_end) = _solve(alpha, end_rule)
    tau = np.linspace(1e-9, t_f, points)
    x, v = sol.sol(tau)
    xp = np.maximum(x, 0.0)
    force = xp ** 1.5 + alpha * xp ** 0.25 * v
    if end_rule == "clamped":
        force = np.maximum(force, 0.0)
    if x_end > 0 and v_end < 0:     # force-free separation after a clamped end
        tail = np.linspace(t_f, t_f + x_end / -v_end, 20)[1:]
        tau = np.concatenate([tau, tail])
        x = np.concatenate([x, x_end + v_end * (tail - t_f)])
        force = np.concatenate([force, np.zeros(len(tail))])
    return pd.DataFrame({"time": tau * t0, "overlap": x * x0, "force": force * f0})


def scaled_reference(spec: CollisionSpec, e_star: float, r_star: float, m_star: float) -> dict[str, float]:
    """Peak force, max overlap, contact time and restitution of ``spec``'s head-on impact from the scaled ODE."""
    k = 4.0 / 3.0 * e_star * math.sqrt(r_star)
    v = spec.normal_speed
    x0 = (m_star * v ** 2 / k) ** 0.4
    alpha = alpha_from_restitution(spec.restitution, spec.damping_end) if spec.restitution < 1 else 0.0
    if alpha == 0.0:
        from ..theory import hertz_impact
        h = hertz_impact(e_star, r_star, m_star, v)
        return {"peak_force": h.peak_force, "max_overlap": h.max_overlap, "contact_time": h.contact_time,
                "restitution": 1.0}
    s = damped_hertz(alpha, spec.damping_end)
    return {"peak_force": s.peak_force * k * x0 ** 1.5, "max_overlap": s.max_overlap * x0,
            "contact_time": s.contact_time * x0 / v, "restitution": s.restitution}


# ----------------------------------------------------------------------------------------- cases
@dataclass(frozen=True)
class Check:
    """One expected value: relative (|Δ|/|ref|) or absolute (|Δ|) error within ``tolerance``."""
    reference: float
    tolerance: float
    absolute: bool = False
    basis: str = ""


@dataclass(frozen=True)
class SuiteCase:
    """One collision: its spec, how to build and analyse it, what to expect, and what to compare across engines."""
    name: str
    spec: CollisionSpec
    checks: dict[str, Check] = field(default_factory=dict)
    build: Callable[[CollisionSpec], Scene] | None = None
    analyse: Callable[[CollisionSpec, Scene, pd.DataFrame], dict[str, float]] | None = None
    frictional: bool = False
    cross_engine: tuple[str, ...] = ()      #: quantities compared with the reference engine of the same family
    cross_tolerance: float = 5e-3
    group: str = ""                         #: for figures: headon, t3, t4, ...
    params: dict = field(default_factory=dict)
    curve: Callable[[CollisionSpec, Scene, pd.DataFrame], pd.DataFrame] | None = None   #: default impact_curve

    def scene(self, spec: CollisionSpec | None = None) -> Scene:
        spec = spec or self.spec
        return self.build(spec) if self.build is not None else collision_scene(spec)

    def measure(self, spec: CollisionSpec, scene: Scene, ts: pd.DataFrame) -> dict[str, float]:
        if self.analyse is not None:
            return self.analyse(spec, scene, ts)
        return analyse_collision(spec, scene, ts).to_dict()


def _headon_checks(spec: CollisionSpec, e_star: float, r_star: float, m_star: float, basis: str) -> dict[str, Check]:
    ref = scaled_reference(spec, e_star, r_star, m_star)
    return {"peak_force": Check(ref["peak_force"], HERTZ_TOL, basis=basis),
            "max_overlap": Check(ref["max_overlap"], HERTZ_TOL, basis=basis),
            "contact_time": Check(ref["contact_time"], HERTZ_TOL, basis=basis),
            "restitution": Check(spec.restitution, RESTITUTION_TOL, absolute=True, basis="e_out = e_in")}


def headon_cases(steps_per_contact: float = 100.0, quick: bool = False) -> list[SuiteCase]:
    """Head-on equal spheres (elastic; e = 0.5 clamped and free) and a sphere on a frozen grain (e = 0.5)."""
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
        cases.append(SuiteCase(name, spec, _headon_checks(spec, *spec.reduced(), basis), group="headon",
                               cross_engine=("peak_force", "max_overlap", "contact_time", "restitution"),
                               cross_tolerance=CROSS_HEADON_TOL,
                               params={"e_in": spec.restitution, "rule": spec.damping_end}))
    return cases


# A sphere falling (no gravity, speed v along −z) into the hollow of a 2×2 square layer of touching frozen grains
# of its own radius r: four contacts at φ = 45° from the vertical (cos φ = 1/√2).  With δ ≈ Δ cos φ (Δ the
# sphere's penetration along z; geometric terms of order δ/r are neglected) the four contacts give
#   m δ̈ = −4 cos²φ (K δ^{3/2} + α √(m K) δ^{1/4} δ̇)   (each contact damps with the free sphere's mass m),
# the damped-Hertz impact with m_eff = m/(4cos²φ) = m/2, approach speed v cos φ and α_eff = α √(m/m_eff) = √2 α.
# So the layer's restitution is that of √2 α, not e: a check of the mass each engine puts in the damping.
LAYER_SPEED = 0.05         #: m/s; small so that δ/r ~ 1e-3 and the neglected geometric terms stay ~1e-4


def layer_reference(spec: CollisionSpec) -> dict[str, float]:
    """Peak vertical force on the sphere, max overlap of each contact, contact time and restitution (above)."""
    e_star, r_star, _ = spec.reduced()
    m = 4.0 / 3.0 * math.pi * spec.radius ** 3 * spec.density
    k = 4.0 / 3.0 * e_star * math.sqrt(r_star)
    cos_phi = 1.0 / math.sqrt(2.0)
    m_eff, v_n = m / (4.0 * cos_phi ** 2), spec.speed * cos_phi
    alpha = alpha_from_restitution(spec.restitution, spec.damping_end) if spec.restitution < 1 else 0.0
    s = damped_hertz(alpha * math.sqrt(m / m_eff), spec.damping_end)
    x0 = (m_eff * v_n ** 2 / k) ** 0.4
    return {"peak_force": 4.0 * cos_phi * s.peak_force * k * x0 ** 1.5, "max_overlap": s.max_overlap * x0,
            "contact_time": s.contact_time * x0 / v_n, "restitution": s.restitution}


def layer_scene(spec: CollisionSpec) -> Scene:
    """Sphere 0 above the hollow of four frozen grains (1–4) at (±r, ±r, 0), two steps of travel from contact."""
    from adapters.scene import ContactModel, Domain, Particles, Recording, Role

    r, v, dt = spec.radius, spec.speed, spec.time_step
    z_c = r * math.sqrt(2.0)
    t_c = layer_reference(spec)["contact_time"]
    gap = 2.0 * v * dt
    pos = [[0.0, 0.0, z_c + gap]] + [[sx * r, sy * r, 0.0] for sx in (-1, 1) for sy in (-1, 1)]
    particles = Particles(pos, [r] * 5, role=[Role.FREE] + [Role.FROZEN] * 4,
                          velocities=[[0.0, 0.0, -v]] + [[0.0, 0.0, 0.0]] * 4)
    return Scene(materials=(spec.material,), particles=particles,
                 domain=Domain((-4 * r, -4 * r, -4 * r), (4 * r, 4 * r, 6 * r)), dt=dt,
                 duration=gap / v + 1.5 * t_c + 10 * dt, name="frozen-layer",
                 contact_model=ContactModel(spec.damping_end, spec.tangential_spring, spec.coulomb_cap,
                                            spec.tangential_damping_ratio),
                 recording=Recording(bodies=(0,), body_states=True, kinetic_energy=False, coordination=False),
                 allow_unstable_dt=spec.dt is not None)


def analyse_layer(spec: CollisionSpec, scene: Scene, ts: pd.DataFrame) -> dict[str, float]:
    """Peak vertical force on the sphere, max overlap with one grain, overlap time and −v_z(end)/v."""
    from ..collisions import _parabolic_peak, _zero_crossings
    from adapters.errors import EngineError

    r = spec.radius
    t = np.concatenate([[0.0], ts["time"].to_numpy()])
    centre = np.stack([np.concatenate([[scene.particles.positions[0, a]], ts[f"{q}_0"].to_numpy()])
                       for a, q in enumerate("xyz")], axis=1)
    overlap = 2.0 * r - np.linalg.norm(centre - scene.particles.positions[1], axis=1)
    t_in, t_out = _zero_crossings(t, overlap)
    if not math.isfinite(t_in) or overlap[-1] > 0:
        raise EngineError("the sphere did not leave the layer within the simulated time: no complete impact")
    force = np.concatenate([[0.0], ts["fz_0"].to_numpy()])
    return {"peak_force": _parabolic_peak(t, force), "max_overlap": _parabolic_peak(t, overlap),
            "contact_time": t_out - t_in, "restitution": float(ts["vz_0"].iloc[-1] / spec.speed)}


def layer_curve(spec: CollisionSpec, scene: Scene, ts: pd.DataFrame) -> pd.DataFrame:
    """time, overlap with one grain and the vertical force on the sphere, for figures."""
    centre = ts[["x_0", "y_0", "z_0"]].to_numpy()
    overlap = 2.0 * spec.radius - np.linalg.norm(centre - scene.particles.positions[1], axis=1)
    return pd.DataFrame({"time": ts["time"].to_numpy(), "overlap": overlap, "force": ts["fz_0"].to_numpy(),
                         "tangential_force": np.zeros(len(ts))})


def layer_cases(steps_per_contact: float = 1000.0, quick: bool = False) -> list[SuiteCase]:
    """The sphere on a frozen grain layer, elastic and e = 0.5 (clamped; free unless ``quick``)."""
    variants = [("frozen-layer/elastic", 1.0, "clamped"), ("frozen-layer/clamped", 0.5, "clamped"),
                ("frozen-layer/free", 0.5, "free")]
    if quick:
        variants = variants[1:2]
    cases = []
    for name, e, rule in variants:
        probe = CollisionSpec(speed=LAYER_SPEED, restitution=e, damping_end=rule)
        t_c = layer_reference(probe)["contact_time"]
        spec = dataclasses.replace(probe, dt=t_c / max(steps_per_contact, DAMPED_STEPS_PER_CONTACT))
        ref = layer_reference(spec)
        basis = (f"four contacts at 45 deg: damped-Hertz ODE with m/2 and sqrt(2) alpha ({rule}); "
                 f"{max(steps_per_contact, DAMPED_STEPS_PER_CONTACT):g} steps per contact")
        checks = {q: Check(ref[q], LAYER_TOL, basis=basis) for q in ("peak_force", "max_overlap", "contact_time")}
        checks["restitution"] = Check(ref["restitution"], RESTITUTION_TOL, absolute=True,
                                      basis=f"restitution of sqrt(2) alpha ({rule}), e_in = {e:g}")
        cases.append(SuiteCase(name, spec, checks, build=layer_scene, analyse=analyse_layer, curve=layer_curve,
                               group="layer",
                               cross_engine=("peak_force", "max_overlap", "contact_time", "restitution"),
                               cross_tolerance=CROSS_HEADON_TOL, params={"e_in": e, "rule": rule}))
    return cases


def suite_cases(quick: bool = False, steps_per_contact: float | None = None) -> list[SuiteCase]:
    """Every suite case: head-on, frozen grain, frozen grain layer and Chung & Ooi tests 1–4 and 7 (``quick``:
    a CI subset)."""
    from .chung_ooi import chung_ooi_cases, load_data

    data = load_data()
    n = float(steps_per_contact or data["steps_per_contact"])
    return headon_cases(n, quick) + layer_cases(n, quick) + chung_ooi_cases(data, quick, n)


# ----------------------------------------------------------------------------------------- running
def impact_curve(spec: CollisionSpec, scene: Scene, ts: pd.DataFrame) -> pd.DataFrame:
    """time, overlap and normal force on body 0 (along −x) of a recorded impact, for figures."""
    t = ts["time"].to_numpy()
    x0 = ts["x_0"].to_numpy()
    if scene.planes:
        overlap = spec.radius - (scene.planes[0].point[0] - x0)
    else:
        d = np.hypot(ts["x_1"].to_numpy() - x0, ts["y_1"].to_numpy() - ts["y_0"].to_numpy())
        overlap = spec.radius + spec.r2 - d
    return pd.DataFrame({"time": t, "overlap": overlap, "force": -ts["fx_0"].to_numpy(),
                         "tangential_force": -ts["fy_0"].to_numpy()})


def _model(spec: CollisionSpec, frictional: bool) -> str:
    return f"{spec.damping_end}/{spec.tangential_spring}/{spec.coulomb_cap}-cap" if frictional else spec.damping_end


def case_rows(engine: str, case: SuiteCase, spec: CollisionSpec, values: dict[str, float]) -> list[dict]:
    """Rows of ``values`` (measured) against ``case.checks``."""
    rows = []
    model = _model(spec, case.frictional)
    for quantity, check in case.checks.items():
        if quantity not in values:
            continue
        v = float(values[quantity])
        err = abs(v - check.reference) if check.absolute else abs(v - check.reference) / abs(check.reference)
        note = f"{check.basis}; {'absolute' if check.absolute else 'relative'} error"
        rows.append(row(engine, case.name, quantity, v, check.reference, check.tolerance, model, note, rel_error=err))
    return rows


def run_case(engine, case: SuiteCase, family: str, workdir: Path) -> tuple[CollisionSpec, dict | str, pd.DataFrame | None]:
    """Run ``case`` on ``engine`` with tangential ``family``; (spec, measured values or the not-realizable reason,
    impact curve)."""
    spec = dataclasses.replace(case.spec, tangential_spring=family) if case.frictional else case.spec
    scene = case.scene(spec)
    try:
        result = engine.run(scene, workdir)
    except (UnrealizableOption, SceneNotSupported) as exc:
        return spec, f"not realizable: {str(exc).splitlines()[0]}", None
    values = case.measure(spec, scene, result.timeseries)
    return spec, values, (case.curve or impact_curve)(spec, scene, result.timeseries)


def cross_engine_rows(measured: dict, cases: list[SuiteCase]) -> list[dict]:
    """Engine against the reference engine of the same family for each case's ``cross_engine`` quantities."""
    rows = []
    by_name = {c.name: c for c in cases}
    for (engine, name, family), (spec, values) in measured.items():
        case = by_name[name]
        if engine == "reference" or not case.cross_engine:
            continue
        ref = measured.get(("reference", name, family))
        if ref is None:
            continue
        for q in case.cross_engine:
            if q in values and q in ref[1]:
                rows.append(row(engine, name, f"{q} (vs reference)", values[q], ref[1][q], case.cross_tolerance,
                                _model(spec, case.frictional),
                                f"against the reference engine, {family} spring (model-specific, no closed form); "
                                "relative error"))
    return rows


@dataclass
class SuiteOutcome:
    table: pd.DataFrame
    curves: dict[tuple[str, str, str], pd.DataFrame] = field(default_factory=dict)
    measured: dict = field(default_factory=dict)
    cases: list = field(default_factory=list)

    @property
    def passed(self) -> bool:
        checks = self.table["passed"].dropna()
        return bool(len(checks)) and bool(checks.astype(bool).all())


def run_suite(engines: dict, workdir: str | Path = "collisions", quick: bool = False,
              cases: list[SuiteCase] | None = None, on_record=None) -> SuiteOutcome:
    """Run every case on every engine (``engines``: name → Engine); tabulate checks and cross-engine rows.
    ``on_record(row)`` gets each row as it is added."""
    cases = cases if cases is not None else suite_cases(quick)
    workdir = Path(workdir)
    rows, curves, measured = StreamedRows(on_record), {}, {}
    for name, engine in engines.items():
        for case in cases:
            families = FAMILIES.get(name, ("incremental", "total")) if case.frictional else (case.spec.tangential_spring,)
            for family in families:
                tag = case.name.replace("/", "-") + (f"-{family}" if case.frictional else "")
                spec, values, curve = run_case(engine, case, family, workdir / name / tag)
                if isinstance(values, str):
                    rows.append(row(name, case.name, "run", float("nan"), float("nan"), None,
                                    _model(spec, case.frictional), values, rel_error=float("nan")))
                    continue
                measured[(name, case.name, family)] = (spec, values)
                curves[(name, case.name, family)] = curve
                rows.extend(case_rows(name, case, spec, values))
                log.info("collision %s on %s (%s): %s", case.name, name, family, values)
    rows.extend(cross_engine_rows(measured, cases))
    return SuiteOutcome(pd.DataFrame(rows, columns=TIDY_COLUMNS), curves, measured, cases)
