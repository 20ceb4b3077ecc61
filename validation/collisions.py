"""Two-body collisions: build the scene, run it on any engine, measure what theory predicts.

Geometry: body 0 (radius r₁) approaches along +x at speed V cos θ with tangential speed V sin θ along +y;
body 1 is a sphere of radius r₂ at rest, or a plane x = const facing −x whose Young's modulus is
``plane_young_factor`` times the grain's (1: the grain's own material, E* = E/(2(1 − ν²)); a large factor
such as Chung & Ooi's 1e6 makes it rigid, E* → E/(1 − ν²)).  No gravity.  The time step is
the elastic Hertz contact time at the normal speed divided by ``steps_per_contact`` (or an explicit dt).
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from adapters.scene import ContactModel, Domain, Material, Particles, Plane, Recording, Role, Scene
from reference_engine.contact import effective_young

from .paper import PAPER
from .theory import hertz_impact

__all__ = ["CollisionSpec", "CollisionOutcome", "collision_scene", "analyse_collision", "run_collision",
           "parabolic_peak", "zero_crossings"]


@dataclass(frozen=True)
class CollisionSpec:
    """One binary impact.  Angles in degrees; ``radius2 = None`` with ``plane`` means a sphere–plane impact."""
    young: float = PAPER.young            #: defaults: the paper's grains (validation/data/paper_table1.yaml)
    poisson: float = PAPER.poisson
    density: float = PAPER.density
    radius: float = PAPER.grain_radius
    radius2: float | None = None          #: None: equal spheres (unless plane)
    plane: bool = False
    plane_young_factor: float = 1.0       #: the plane's Young's modulus over the grain's (same ν and density)
    frozen_partner: bool = False          #: the second sphere is a frozen grain
    speed: float = 0.5
    angle: float = 0.0                    #: impact angle from the line of centres
    restitution: float = 1.0
    friction_angle: float = 0.0
    damping_end: str = "clamped"
    tangential_spring: str = "incremental"
    coulomb_cap: str = "elastic"
    tangential_damping_ratio: float = 1.0
    velocity_arm: str = "deformed"        #: ContactModel.velocity_arm: r - delta/2 or the full radius
    twist_rotation: bool = False          #: ContactModel.twist_rotation (YADE's ScGeom::rotate)
    steps_per_contact: float = 200.0
    dt: float | None = None

    def __post_init__(self):
        from adapters.scene import SceneError

        if not (math.isfinite(self.speed) and self.speed > 0):
            raise SceneError("speed", self.speed, "must be a finite speed > 0 [m/s]")
        if not (math.isfinite(self.angle) and 0 <= self.angle < 90):
            raise SceneError("angle", self.angle, "allowed range is [0, 90) degrees from the line of centres")
        if self.dt is None and not (math.isfinite(self.steps_per_contact) and self.steps_per_contact >= 5):
            raise SceneError("steps_per_contact", self.steps_per_contact, "must be >= 5")
        if self.plane and self.radius2 is not None:
            raise SceneError("radius2", self.radius2, "give either a second radius or a plane, not both")
        if self.radius2 is not None and not (math.isfinite(self.radius2) and self.radius2 > 0):
            raise SceneError("radius2", self.radius2, "must be > 0 [m]")
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise SceneError("radius", self.radius, "must be > 0 [m]")
        if not (math.isfinite(self.plane_young_factor) and self.plane_young_factor > 0):
            raise SceneError("plane_young_factor", self.plane_young_factor, "must be a finite factor > 0")
        if not self.plane and self.plane_young_factor != 1.0:
            raise SceneError("plane_young_factor", self.plane_young_factor, "applies to a plane impact only")

    @property
    def contact_model(self) -> ContactModel:
        """The scene's ContactModel: this impact's contact-law options."""
        return ContactModel(self.damping_end, self.tangential_spring, self.coulomb_cap, self.tangential_damping_ratio,
                            self.velocity_arm, self.twist_rotation)

    @property
    def material(self) -> Material:
        return Material(self.young, self.poisson, self.density, self.restitution, self.friction_angle)

    @property
    def plane_material(self) -> Material:
        """The plane's material: the grain's, its Young's modulus scaled by ``plane_young_factor``."""
        grain = self.material
        if self.plane_young_factor == 1.0:
            return grain
        return dataclasses.replace(grain, young=grain.young * self.plane_young_factor, name="rigid plane")

    @property
    def r2(self) -> float:
        return self.radius if self.radius2 is None else self.radius2

    def reduced(self) -> tuple[float, float, float]:
        """(E*, R*, m*) of the contact; a plane is an immovable body of :attr:`plane_material`.

        E* = 1/((1 − ν₁²)/E₁ + (1 − ν₂²)/E₂), R* = r₁r₂/(r₁ + r₂) (R* = r₁ on a plane), m* = m₁m₂/(m₁ + m₂)
        (m* = m₁ on a plane or a frozen partner): Hertz's reduced quantities (Johnson, Contact Mechanics, 1985, ch. 4).
        """
        mat = self.material
        m1 = 4 / 3 * math.pi * self.radius ** 3 * mat.density
        if self.plane:
            wall = self.plane_material
            return effective_young(mat.young, mat.poisson, wall.young, wall.poisson), self.radius, m1
        e_star = effective_young(mat.young, mat.poisson, mat.young, mat.poisson)
        m2 = 4 / 3 * math.pi * self.r2 ** 3 * mat.density
        m_star = m1 if self.frozen_partner else m1 * m2 / (m1 + m2)
        return e_star, self.radius * self.r2 / (self.radius + self.r2), m_star

    @property
    def normal_speed(self) -> float:
        return self.speed * math.cos(math.radians(self.angle))

    @property
    def tangential_speed(self) -> float:
        return self.speed * math.sin(math.radians(self.angle))

    def hertz(self):
        return hertz_impact(*self.reduced(), self.normal_speed)

    @property
    def time_step(self) -> float:
        return self.dt if self.dt is not None else self.hertz().contact_time / self.steps_per_contact


def collision_scene(spec: CollisionSpec) -> Scene:
    """The Scene of ``spec``: bodies just apart (two steps of travel), run until well after separation."""
    dt = spec.time_step
    r1, r2 = spec.radius, spec.r2
    gap = 2.0 * spec.normal_speed * dt
    t_c = spec.hertz().contact_time
    duration = gap / spec.normal_speed + 2.5 * t_c + 10 * dt   # damped contacts last up to ~1.3 t_c
    vel = [[spec.normal_speed, spec.tangential_speed, 0.0]]
    big = max(r1, r2)
    travel = spec.speed * duration
    lower = (-r1 - travel - 4 * big, -travel - 4 * big, -4 * big)
    upper = (r1 + 2 * r2 + gap + travel + 4 * big, travel + 4 * big, 4 * big)
    if spec.plane:
        particles = Particles([[0.0, 0.0, 0.0]], [r1], velocities=vel)
        wall = spec.plane_material
        materials = (spec.material,) if wall == spec.material else (spec.material, wall)
        planes = (Plane((r1 + gap, 0.0, 0.0), (-1.0, 0.0, 0.0), len(materials) - 1),)
        bodies = (0,)
    else:
        role = [Role.FREE, Role.FROZEN if spec.frozen_partner else Role.FREE]
        particles = Particles([[0.0, 0.0, 0.0], [r1 + r2 + gap, 0.0, 0.0]], [r1, r2], role=role,
                              velocities=vel + [[0.0, 0.0, 0.0]])
        planes = ()
        materials = (spec.material,)
        bodies = (0, 1)
    return Scene(
        materials=materials, particles=particles, domain=Domain(lower, upper), dt=dt, duration=duration,
        planes=planes, name="collision",
        contact_model=spec.contact_model,
        recording=Recording(bodies=bodies, body_states=True, kinetic_energy=True, coordination=False),
        allow_unstable_dt=spec.dt is not None,
    )


@dataclass(frozen=True)
class CollisionOutcome:
    peak_force: float            #: N, largest normal contact force
    max_overlap: float           #: m
    contact_time: float          #: s, while the overlap is positive
    restitution: float           #: normal coefficient of restitution
    tangential_restitution: float | None = None
    angular_velocity: float | None = None   #: rad/s, z-spin of body 0 after the impact
    rebound_angle: float | None = None      #: deg, of the relative centre velocity after the impact

    def to_dict(self) -> dict:
        return {k: v for k, v in asdict(self).items() if v is not None}


def parabolic_peak(t: np.ndarray, y: np.ndarray) -> float:
    """Peak of a sampled smooth curve, refined by a parabola through the largest sample and its neighbours."""
    k = int(np.argmax(y))
    if 0 < k < len(y) - 1:
        y0, y1, y2 = y[k - 1], y[k], y[k + 1]
        denom = y0 - 2 * y1 + y2
        if denom < 0:
            return float(y1 - 0.125 * (y2 - y0) ** 2 / denom)
    return float(y[k])


def zero_crossings(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """First upward and last downward zero crossing of y(t), linearly interpolated."""
    pos = np.flatnonzero(y > 0)
    if len(pos) == 0:
        return math.nan, math.nan
    a, b = pos[0], pos[-1]
    t_in = t[a] if a == 0 else t[a - 1] + (t[a] - t[a - 1]) * (-y[a - 1]) / (y[a] - y[a - 1])
    t_out = t[b] if b == len(y) - 1 else t[b] + (t[b + 1] - t[b]) * y[b] / (y[b] - y[b + 1])
    return float(t_in), float(t_out)


def analyse_collision(spec: CollisionSpec, scene: Scene, timeseries: Mapping) -> CollisionOutcome:
    """Peak force, max overlap, contact time and restitutions from the recorded body states.

    ``timeseries``: a Result's DataFrame or its :attr:`~adapters.result.Result.series` (column → array;
    that one needs no pandas)."""
    def col(name: str) -> np.ndarray:
        return np.asarray(timeseries[name], dtype=float)

    t = np.concatenate([[0.0], col("time")])
    x0 = np.concatenate([[scene.particles.positions[0, 0]], col("x_0")])
    if spec.plane:
        wall = scene.planes[0].point[0]
        overlap = spec.radius - (wall - x0)
        v_rel_n_after = -col("vx_0")[-1]
        v_rel_t_after = col("vy_0")[-1]
    else:
        x1 = np.concatenate([[scene.particles.positions[1, 0]], col("x_1")])
        y0 = np.concatenate([[0.0], col("y_0")])
        y1 = np.concatenate([[0.0], col("y_1")])
        dist = np.hypot(x1 - x0, y1 - y0)
        overlap = spec.radius + spec.r2 - dist
        v_rel_n_after = col("vx_1")[-1] - col("vx_0")[-1]
        v_rel_t_after = col("vy_0")[-1] - col("vy_1")[-1]
    # normal force on body 0 is along −x (away from the partner)
    normal_force = np.concatenate([[0.0], -col("fx_0")])
    t_in, t_out = zero_crossings(t, overlap)
    if not math.isfinite(t_in) or overlap[-1] > 0:
        from adapters.errors import EngineError
        raise EngineError("the bodies did not separate within the simulated time: no complete impact recorded")
    restitution = float(v_rel_n_after / spec.normal_speed)
    oblique = spec.angle > 0
    return CollisionOutcome(
        peak_force=parabolic_peak(t, normal_force),
        max_overlap=parabolic_peak(t, overlap),
        contact_time=t_out - t_in,
        restitution=restitution,
        tangential_restitution=float(v_rel_t_after / spec.tangential_speed) if oblique else None,
        angular_velocity=float(col("wz_0")[-1]) if oblique else None,
        rebound_angle=float(math.degrees(math.atan2(v_rel_t_after, v_rel_n_after))) if oblique else None,
    )


def run_collision(spec: CollisionSpec, engine, workdir: str | Path, snapshot_interval: float = 0.0):
    """Run ``spec`` on ``engine``; return (outcome, result).  ``snapshot_interval`` > 0 also records the
    particles' state that often (Result.snapshots), e.g. to export them."""
    scene = collision_scene(spec)
    if snapshot_interval:
        scene = scene.with_changes(recording=dataclasses.replace(scene.recording, snapshot_interval=snapshot_interval))
    result = engine.run(scene, Path(workdir))
    return analyse_collision(spec, scene, result.series), result
