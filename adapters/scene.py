"""The Scene: one frozen, validated description of a DEM simulation in SI units.

Every engine (reference, YADE, LIGGGHTS) consumes the same Scene.  It holds the materials, the exact
particle table, optional rigid planes, the domain and its periodic axes, gravity, the time step and
duration, the contact-model options that Hilton & Tordesillas (PRE 88, 062203, 2013) leave open, and
what to record.  ``scene.effects`` derives the set of physics the scene needs, so that engines simulate
only those.

Validation happens on construction: a bad value raises :class:`SceneError` with one line naming the
field, the value and what is allowed, before anything runs.
"""
from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np

from .errors import SceneError
from .formats import PARTICLES_NPZ, SCENE_JSON, Fields, read_scene, write_scene

__all__ = [
    "SceneError", "Material", "ContactModel", "Plane", "Domain", "Particles", "Recording", "Scene",
    "Effect", "Role", "pwave_time_step", "rayleigh_time_step", "near_pairs", "NAME_CHARS", "NAME_MAX",
    "check_name", "as_name",
]

SCENE_FORMAT_VERSION = 1

#: the most steps (duration / dt) a scene may ask for unless ``allow_long_run``: 10⁹ steps take the reference
#: engine about 20 minutes for a 2-grain scene (~1 µs a step) and days for the 5 000-grain benchmark bed
#: (6.5e6 particle-steps/s, benchmarks/README.md), 10³ times a paper-scale drag run's 10⁶ steps; a count above it
#: is almost surely a mistyped dt (dt = 1e-300 asks for 10²⁹⁷ steps), refused before anything runs
MAX_STEPS = 10**9


class Role(enum.IntEnum):
    """How a particle moves: integrated, held fixed, or moved at its imposed constant velocity."""
    FREE = 0
    FROZEN = 1
    KINEMATIC = 2


class Effect(str, enum.Enum):
    """Physics a scene may need.  Engines build only the terms a scene's ``effects`` contain."""
    GRAVITY = "gravity"
    NORMAL_DAMPING = "normal_damping"
    FRICTION = "friction"                       # Coulomb friction with tangential spring history
    TANGENTIAL_DAMPING = "tangential_damping"
    ROTATION = "rotation"
    PERIODIC = "periodic"
    PLANES = "planes"
    FROZEN = "frozen"
    KINEMATIC = "kinematic"


#: the characters a name (Scene, Material, DragSetup) may hold, and its length: a name is a label for people,
#: logs and file listings; it never reaches an engine's input files (adapters/lammps_family/inputs.py writes a
#: constant data-file title, adapters/yade/params.py fixed material labels)
NAME_CHARS = "A-Za-z0-9 _.+-"
NAME_MAX = 64
_NAME = re.compile(f"[{NAME_CHARS}]{{1,{NAME_MAX}}}")
_NOT_NAME_CHAR = re.compile(f"[^{NAME_CHARS}]")


def check_name(field_name: str, value) -> str:
    """``value`` if it is a name: a string of 1–NAME_MAX characters from ``[A-Za-z0-9 _.+-]``; else a one-line
    SceneError naming ``field_name`` (no newline, quote, ``#``, ``$`` or other character an engine input or a
    shell could read as syntax)."""
    if not isinstance(value, str) or _NAME.fullmatch(value) is None:
        raise SceneError(field_name, value, f"must be 1-{NAME_MAX} characters from [{NAME_CHARS}]")
    return value


def as_name(text: str, suffix: str = "") -> str:
    """A valid name (:func:`check_name`) made from other text, for names the project derives (a file's stem, a
    case label, a set-up's name plus a suffix): each character outside ``[A-Za-z0-9 _.+-]`` becomes ``_`` and
    ``text`` is cut so that ``text + suffix`` holds at most NAME_MAX characters (``suffix`` kept whole)."""
    suffix = _NOT_NAME_CHAR.sub("_", str(suffix))[:NAME_MAX - 1]
    head = _NOT_NAME_CHAR.sub("_", str(text))[:NAME_MAX - len(suffix)]
    return check_name("name", head + suffix or "_")


def _finite(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise SceneError(name, value, "must be a real number") from None
    if not math.isfinite(value):
        raise SceneError(name, value, "must be finite")
    return value


def _positive(name: str, value: float) -> float:
    value = _finite(name, value)
    if value <= 0:
        raise SceneError(name, value, "must be > 0")
    return value


def _vector3(name: str, value) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise SceneError(name, value, "must be a 3-vector")
    if not np.all(np.isfinite(arr)):
        raise SceneError(name, value, "must be finite")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class Material:
    """Elastic and dissipative constants of one grain material (SI units)."""
    young: float                 #: Young's modulus E [Pa], > 0
    poisson: float               #: Poisson's ratio ν, in (-1, 0.5)
    density: float               #: ρ [kg/m³], > 0
    restitution: float = 1.0     #: normal coefficient of restitution e, in (0, 1]
    friction_angle: float = 0.0  #: interparticle friction angle θ [degrees], in [0, 90); μ = tan θ
    name: str = "grain"

    def __post_init__(self):
        check_name("material.name", self.name)
        _positive("material.young", self.young)
        nu = _finite("material.poisson", self.poisson)
        if not -1.0 < nu < 0.5:
            raise SceneError("material.poisson", self.poisson, "allowed range is (-1, 0.5)")
        _positive("material.density", self.density)
        e = _finite("material.restitution", self.restitution)
        if not 0.0 < e <= 1.0:
            raise SceneError("material.restitution", self.restitution, "allowed range is (0, 1]")
        theta = _finite("material.friction_angle", self.friction_angle)
        if not 0.0 <= theta < 90.0:
            raise SceneError("material.friction_angle", self.friction_angle, "allowed range is [0, 90) degrees")

    @property
    def friction(self) -> float:
        """Coulomb coefficient μ = tan θ."""
        return math.tan(math.radians(self.friction_angle))

    @property
    def shear_modulus(self) -> float:
        return self.young / (2.0 * (1.0 + self.poisson))


DAMPING_END_RULES = ("clamped", "free")
TANGENTIAL_SPRINGS = ("incremental", "total")
COULOMB_CAPS = ("elastic", "total")
VELOCITY_ARMS = ("deformed", "radius")


@dataclass(frozen=True)
class ContactModel:
    """Hertz–Mindlin options the paper leaves open (see docs/guide/engines.md, "The options the paper leaves open").

    damping_end: ``clamped`` sets the total normal force to max(F_n, 0) (YADE; LIGGGHTS limitForce on);
        ``free`` lets the damped force turn attractive near the end of contact (LIGGGHTS default).
    tangential_spring: ``incremental`` — ΔF_t = -k_t(δ) v_t Δt (YADE, LAMMPS mindlin/force);
        ``total`` — F_t = -k_t(δ) ξ with ξ the accumulated tangential displacement (LIGGGHTS).
    coulomb_cap: ``elastic`` caps only the elastic tangential part, with no viscous part while sliding
        (YADE, LIGGGHTS); ``total`` caps elastic + viscous (LAMMPS granular).
    tangential_damping_ratio: C_t / C_n.  1 is the paper's C_t = C_n; YADE and LIGGGHTS realize
        √(2(1-ν)/(2-ν)) (0.9075 at ν = 0.3); 0 turns tangential damping off.
    velocity_arm: the arm of the rotational part of the contact-point velocity, v_c = v + ω × (a n):
        ``deformed`` a = r − δ/2, the centre to the middle of the overlap (YADE, LIGGGHTS); ``radius`` a = r
        (LAMMPS pair_granular).  The torque arm is r − δ/2 either way.
    twist_rotation: the incremental spring's stored force also turns about the normal by ½Δt n·(ω₁ + ω₂)
        each step (YADE's ScGeom::rotate); off, it is only carried into the new tangent plane.

    The options after ``tangential_damping_ratio`` came later: :meth:`to_dict` leaves them out at their
    defaults, so a scene saved before they existed keeps its content hash.
    """
    damping_end: str = "clamped"
    tangential_spring: str = "incremental"
    coulomb_cap: str = "elastic"
    tangential_damping_ratio: float = 1.0
    velocity_arm: str = "deformed"
    twist_rotation: bool = False

    #: options written by :meth:`to_dict` only when they differ from their default (see the class docstring)
    LATER_OPTIONS = ("velocity_arm", "twist_rotation")

    def __post_init__(self):
        for name, allowed in (("damping_end", DAMPING_END_RULES), ("tangential_spring", TANGENTIAL_SPRINGS),
                              ("coulomb_cap", COULOMB_CAPS), ("velocity_arm", VELOCITY_ARMS)):
            if getattr(self, name) not in allowed:
                raise SceneError(f"contact_model.{name}", getattr(self, name), f"allowed: {', '.join(allowed)}")
        ratio = _finite("contact_model.tangential_damping_ratio", self.tangential_damping_ratio)
        if ratio < 0:
            raise SceneError("contact_model.tangential_damping_ratio", ratio, "must be >= 0")
        if not isinstance(self.twist_rotation, (bool, np.bool_)):
            raise SceneError("contact_model.twist_rotation", self.twist_rotation, "must be true or false")
        object.__setattr__(self, "twist_rotation", bool(self.twist_rotation))

    def to_dict(self) -> dict:
        """The options as a dict, the :data:`LATER_OPTIONS` only where they differ from their defaults."""
        out = dataclasses.asdict(self)
        for name in self.LATER_OPTIONS:
            if out[name] == type(self).__dataclass_fields__[name].default:
                del out[name]
        return out


@dataclass(frozen=True)
class Plane:
    """A rigid, fixed, infinite plane through ``point`` with unit outward ``normal`` (towards the grains).

    Contacts use R* = r and the free grain's mass.  Engines differ: YADE cannot hold a wall in a periodic cell
    (use a frozen-grain floor there) and LIGGGHTS takes axis-aligned planes only; both refuse clearly.
    """
    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    material: int = 0

    def __post_init__(self):
        object.__setattr__(self, "point", _vector3("plane.point", self.point))
        n = np.asarray(_vector3("plane.normal", self.normal))
        norm = float(np.linalg.norm(n))
        if norm == 0.0:
            raise SceneError("plane.normal", self.normal, "must be a non-zero vector")
        object.__setattr__(self, "normal", tuple(float(x) for x in n / norm))


@dataclass(frozen=True)
class Domain:
    """Axis-aligned box [lower, upper] and which axes are periodic.  Non-periodic axes are open."""
    lower: tuple[float, float, float]
    upper: tuple[float, float, float]
    periodic: tuple[bool, bool, bool] = (False, False, False)

    def __post_init__(self):
        lo = _vector3("domain.lower", self.lower)
        hi = _vector3("domain.upper", self.upper)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        if isinstance(self.periodic, str) or len(self.periodic) != 3 or not all(
                isinstance(p, (bool, np.bool_)) for p in self.periodic):
            raise SceneError("domain.periodic", self.periodic, "must be 3 booleans (x, y, z)")
        object.__setattr__(self, "periodic", tuple(bool(p) for p in self.periodic))
        for axis in range(3):
            if hi[axis] <= lo[axis]:
                raise SceneError(f"domain.upper[{axis}]", hi[axis], f"must exceed domain.lower[{axis}] = {lo[axis]}")

    @property
    def lengths(self) -> np.ndarray:
        return np.asarray(self.upper) - np.asarray(self.lower)


def _frozen_array(name: str, value, dtype, shape_tail: tuple[int, ...]) -> np.ndarray:
    try:
        raw = np.asarray(value)
        arr = np.array(value, dtype=dtype, copy=True)
    except (TypeError, ValueError):
        raise SceneError(name, value, f"must be an array of {np.dtype(dtype).name}") from None
    if np.dtype(dtype).kind == "i" and raw.dtype.kind not in "iub" and raw.size:
        exact = np.isfinite(raw.astype(float)) & (raw.astype(float) == arr)
        if not np.all(exact):
            bad = np.argwhere(~exact)[0]
            raise SceneError(f"{name}[{', '.join(map(str, bad))}]", raw[tuple(bad)].item(), "must be a whole number")
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        raise SceneError(f"{name}.shape", arr.shape, f"must be (N, {', '.join(map(str, shape_tail))})"
                         if shape_tail else "must be (N,)")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise SceneError(f"{name}[{', '.join(map(str, bad))}]", arr[tuple(bad)], "must be finite")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Particles:
    """The exact particle table.  Kinematic particles keep their initial (linear and angular) velocity."""
    positions: np.ndarray                    #: (N, 3) centres [m]
    radii: np.ndarray                        #: (N,) [m], > 0
    material: np.ndarray | None = None       #: (N,) index into Scene.materials (default 0)
    role: np.ndarray | None = None           #: (N,) Role values (default FREE)
    velocities: np.ndarray | None = None     #: (N, 3) [m/s]
    angular_velocities: np.ndarray | None = None  #: (N, 3) [rad/s]

    def __post_init__(self):
        pos = _frozen_array("particles.positions", self.positions, np.float64, (3,))
        n = len(pos)
        if n == 0:
            raise SceneError("particles.positions", "[]", "needs at least one particle")
        radii = _frozen_array("particles.radii", self.radii, np.float64, ())
        if len(radii) != n:
            raise SceneError("particles.radii.shape", radii.shape, f"must be ({n},) like positions")
        if np.any(radii <= 0):
            i = int(np.argmax(radii <= 0))
            raise SceneError(f"particles.radii[{i}]", float(radii[i]), "must be > 0")
        fields = {"positions": pos, "radii": radii}
        defaults = {"material": (np.zeros(n, np.int64), np.int64, ()),
                    "role": (np.full(n, Role.FREE, np.int64), np.int64, ()),
                    "velocities": (np.zeros((n, 3)), np.float64, (3,)),
                    "angular_velocities": (np.zeros((n, 3)), np.float64, (3,))}
        for name, (default, dtype, tail) in defaults.items():
            value = getattr(self, name)
            arr = _frozen_array(f"particles.{name}", default if value is None else value, dtype, tail)
            if len(arr) != n:
                raise SceneError(f"particles.{name}.shape", arr.shape, f"must have N = {n} rows like positions")
            fields[name] = arr
        bad_roles = ~np.isin(fields["role"], [r.value for r in Role])
        if np.any(bad_roles):
            i = int(np.argmax(bad_roles))
            raise SceneError(f"particles.role[{i}]", int(fields["role"][i]), "allowed: 0 free, 1 frozen, 2 kinematic")
        for name, arr in fields.items():
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return len(self.radii)

    @property
    def count(self) -> int:
        return len(self.radii)


@dataclass(frozen=True)
class Recording:
    """What to record, every ``sample_interval`` seconds (rounded to a whole number of steps)."""
    bodies: tuple[int, ...] = ()          #: particle indices whose contact force and contact count are recorded
    body_states: bool = False             #: also record position, velocity and angular velocity of those bodies
    kinetic_energy: bool = True
    coordination: bool = True             #: mean contacts per free grain
    sample_interval: float = 0.0          #: 0 means every step
    snapshot_interval: float = 0.0        #: 0 means no snapshots

    def __post_init__(self):
        for b in self.bodies:
            if isinstance(b, bool) or not float(b).is_integer():
                raise SceneError("recording.bodies", b, "must be whole particle indices")
        object.__setattr__(self, "bodies", tuple(int(b) for b in self.bodies))
        if _finite("recording.sample_interval", self.sample_interval) < 0:
            raise SceneError("recording.sample_interval", self.sample_interval, "must be >= 0")
        if _finite("recording.snapshot_interval", self.snapshot_interval) < 0:
            raise SceneError("recording.snapshot_interval", self.snapshot_interval, "must be >= 0")


def _min_over_materials(step_of, materials, radii, material_index) -> float:
    """min over materials k of step_of(material_k, smallest radius of material k)."""
    best = math.inf
    for k, mat in enumerate(materials):
        mask = material_index == k
        if np.any(mask):
            best = min(best, step_of(mat, float(np.min(radii[mask]))))
    return best


def pwave_time_step(materials: Iterable[Material], radii: np.ndarray, material_index: np.ndarray) -> float:
    """The paper's stability bound Δt < r_min / c_P with c_P = √(E(1−ν)/(ρ(1+ν)(1−2ν)))."""
    def step(mat, r):
        return r / math.sqrt(mat.young * (1 - mat.poisson) / (mat.density * (1 + mat.poisson) * (1 - 2 * mat.poisson)))
    return _min_over_materials(step, materials, radii, material_index)


def rayleigh_time_step(materials: Iterable[Material], radii: np.ndarray, material_index: np.ndarray) -> float:
    """Rayleigh-wave step π r √(ρ/G) / (0.1631 ν + 0.8766), minimised over particles (YADE, LIGGGHTS)."""
    def step(mat, r):
        return math.pi * r * math.sqrt(mat.density / mat.shear_modulus) / (0.1631 * mat.poisson + 0.8766)
    return _min_over_materials(step, materials, radii, material_index)


def _tree_coordinates(positions: np.ndarray, radii: np.ndarray, domain: Domain) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates inside a box suitable for cKDTree: wrapped on periodic axes, padded on the others."""
    pos = np.array(positions, dtype=float, copy=True)
    lo = np.asarray(domain.lower)
    lengths = domain.lengths
    box = np.empty(3)
    for axis in range(3):
        if domain.periodic[axis]:
            wrapped = np.mod(pos[:, axis] - lo[axis], lengths[axis])
            wrapped[wrapped >= lengths[axis]] = 0.0   # mod(−1e-20, L) rounds to L; the tree needs [0, L)
            pos[:, axis] = wrapped
            box[axis] = lengths[axis]
        else:
            span_lo = pos[:, axis].min()
            span = pos[:, axis].max() - span_lo
            pad = 4.0 * float(np.max(radii)) + span
            pos[:, axis] = pos[:, axis] - span_lo + pad
            box[axis] = 2 * pad + span + 1.0
    return pos, box


#: a body more than this many times the median radius is "large" for :func:`near_pairs`: paired by its own
#: query instead of widening everyone's (the same split as the reference engine's pair list)
LARGE_RADIUS_FACTOR = 2.5
#: up to this many bodies :func:`near_pairs` tries every pair instead of a k-d tree: as fast, and a small
#: scene (``dragbench collide``) does not pay scipy.spatial's import (≈ 0.1 s of its start-up)
ALL_PAIRS_MAX = 256


def pair_overlaps(particles: "Particles", domain: Domain):
    """(i, j, |x_j − x_i|, δ / min(r_i, r_j)) of the overlapping pairs (:func:`near_pairs`); a pair of two
    bodies that are not free gets 0 (fixed–fixed overlaps exert no force)."""
    p = particles
    i, j, dist = near_pairs(p.positions, p.radii, domain)
    overlap = (p.radii[i] + p.radii[j] - dist) / np.minimum(p.radii[i], p.radii[j])
    overlap[(p.role[i] != Role.FREE) & (p.role[j] != Role.FREE)] = 0.0
    return i, j, dist, overlap


def plane_overlaps(particles: "Particles", plane: "Plane"):
    """(the centres' signed distances to ``plane``, δ / r of each free body against it, 0 for the others)."""
    p = particles
    gap = (p.positions - np.asarray(plane.point)) @ np.asarray(plane.normal)
    return gap, np.where(p.role == Role.FREE, (p.radii - gap) / p.radii, 0.0)


def largest_overlap(particles: "Particles", domain: Domain, planes=()) -> float:
    """The largest overlap a state holds, as ``Scene`` measures it against ``max_initial_overlap``: δ / r_min
    over sphere pairs with a free body, δ / r over free bodies and planes (0 without any)."""
    worst = pair_overlaps(particles, domain)[3].max(initial=0.0)
    for plane in planes:
        worst = max(worst, plane_overlaps(particles, plane)[1].max(initial=0.0))
    return float(max(worst, 0.0))


def near_pairs(positions: np.ndarray, radii: np.ndarray, domain: Domain) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pairs (i < j) of overlapping spheres, δ = r_i + r_j − |x_j − x_i| > 0 (the paper's Eq. 1, minimum
    image on periodic axes), sorted by (i, j), with their centre distances |x_j − x_i|.

    Candidates: every pair up to ALL_PAIRS_MAX bodies; else from a k-d tree, grains up to
    LARGE_RADIUS_FACTOR × the median radius within twice the largest of them, each larger body (an
    intruder) within its radius plus the largest.  One search radius of twice the largest body for all
    would list every grain's whole neighbourhood around an intruder's size — at 50 000 grains with a 4×
    intruder, hundreds of MB of candidate pairs for a check that keeps a handful.
    """
    empty = np.zeros(0, np.int64)
    if len(radii) < 2:
        return empty, empty, np.zeros(0)
    radii = np.asarray(radii, float)
    pos, box = _tree_coordinates(positions, radii, domain)
    if len(radii) <= ALL_PAIRS_MAX:
        i, j = (k.astype(np.int64) for k in np.triu_indices(len(radii), 1))
    else:
        i, j = _tree_candidates(pos, box, radii)
    if len(i) == 0:
        return empty, empty, np.zeros(0)
    d = pos[j] - pos[i]
    for axis in range(3):
        if domain.periodic[axis]:
            d[:, axis] -= box[axis] * np.round(d[:, axis] / box[axis])
    dist = np.linalg.norm(d, axis=1)
    keep = np.flatnonzero(dist < radii[i] + radii[j])
    keep = keep[np.lexsort((j[keep], i[keep]))]
    return i[keep], j[keep], dist[keep]


def _tree_candidates(pos: np.ndarray, box: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(i, j), i < j, of the pairs :func:`near_pairs` checks on a large scene (see there), each pair once."""
    from scipy.spatial import cKDTree

    large = radii > LARGE_RADIUS_FACTOR * float(np.median(radii))
    small = np.flatnonzero(~large)
    parts = [np.zeros((0, 2), np.int64)]
    if len(small) > 1:
        ss = cKDTree(pos[small], boxsize=box).query_pairs(2.0 * float(np.max(radii[small])), output_type="ndarray")
        parts.append(small[ss.astype(np.int64).reshape(-1, 2)])
    if large.any():
        tree = cKDTree(pos, boxsize=box)
        r_max = float(np.max(radii))
        for b in np.flatnonzero(large):
            near = np.asarray(tree.query_ball_point(pos[b], radii[b] + r_max), np.int64)
            near = near[(near != b) & (~large[near] | (near > b))]      # a large–large pair once
            parts.append(np.column_stack([np.minimum(near, b), np.maximum(near, b)]))
    pairs = np.concatenate(parts)
    return pairs[:, 0], pairs[:, 1]


@dataclass(frozen=True, eq=False)
class Scene:
    """One simulation, in SI units: the contract between every layer of dragbench."""
    materials: tuple[Material, ...]
    particles: Particles
    domain: Domain
    dt: float                                    #: time step [s]
    duration: float                              #: simulated time [s]
    gravity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    planes: tuple[Plane, ...] = ()
    contact_model: ContactModel = field(default_factory=ContactModel)
    recording: Recording = field(default_factory=Recording)
    allow_unstable_dt: bool = False              #: permit dt above the p-wave bound (for stability studies)
    max_initial_overlap: float = 0.01            #: largest initial overlap allowed, as a fraction of the smaller radius
    name: str = "scene"
    allow_long_run: bool = False                 #: permit more than MAX_STEPS steps (duration / dt)

    def __post_init__(self):
        check_name("name", self.name)
        mats = tuple(self.materials) if not isinstance(self.materials, Material) else (self.materials,)
        if not mats or not all(isinstance(m, Material) for m in mats):
            raise SceneError("materials", self.materials, "must be a non-empty sequence of Material")
        object.__setattr__(self, "materials", mats)
        object.__setattr__(self, "gravity", _vector3("gravity", self.gravity))
        object.__setattr__(self, "planes", tuple(self.planes))
        _positive("dt", self.dt)
        _positive("duration", self.duration)
        if self.duration < self.dt:
            raise SceneError("duration", self.duration, f"must be at least one time step (dt = {self.dt})")
        self._check_steps()
        tol = _finite("max_initial_overlap", self.max_initial_overlap)
        if not 0 <= tol < 1:
            raise SceneError("max_initial_overlap", tol, "allowed range is [0, 1) (fraction of the smaller radius)")
        p = self.particles
        if np.any(p.material >= len(mats)) or np.any(p.material < 0):
            i = int(np.argmax((p.material >= len(mats)) | (p.material < 0)))
            raise SceneError(f"particles.material[{i}]", int(p.material[i]), f"must index materials (0..{len(mats) - 1})")
        for k, plane in enumerate(self.planes):
            if not 0 <= plane.material < len(mats):
                raise SceneError(f"planes[{k}].material", plane.material, f"must index materials (0..{len(mats) - 1})")
        for b in self.recording.bodies:
            if not 0 <= b < p.count:
                raise SceneError("recording.bodies", b, f"must be particle indices 0..{p.count - 1}")
        self._check_domain()
        self._check_planes()
        self._check_time_step()
        self._check_overlaps()

    # ----------------------------------------------------------------------------------------- checks
    def _check_domain(self):
        lengths = self.domain.lengths
        p = self.particles
        lo, hi = self.domain.lower, self.domain.upper
        for axis in range(3):
            if self.domain.periodic[axis]:
                continue
            # open axes: particles may leave during a run, but every engine must be able to start them
            # (LIGGGHTS refuses atoms outside its box; a grain far above the box is almost surely a typo)
            outside = (p.positions[:, axis] < lo[axis]) | (p.positions[:, axis] > hi[axis])
            if np.any(outside):
                i = int(np.argmax(outside))
                raise SceneError(f"particles.positions[{i}]", p.positions[i].tolist(),
                                 f"lies outside the domain along {'xyz'[axis]} [{lo[axis]:.6g}, {hi[axis]:.6g}] m "
                                 "(centres must start inside on non-periodic axes)")
        for axis in range(3):
            if not self.domain.periodic[axis]:
                continue
            diam = 2.0 * p.radii
            i = int(np.argmax(diam))
            if diam[i] >= 0.5 * lengths[axis]:
                role = Role(int(p.role[i])).name.lower()
                raise SceneError(f"particles.radii[{i}]", float(p.radii[i]),
                                 f"a {role} body must be narrower than half the periodic length "
                                 f"{lengths[axis]:.6g} m along axis {'xyz'[axis]} (diameter < {0.5 * lengths[axis]:.6g} m)")

    def _check_planes(self):
        p = self.particles
        for k, plane in enumerate(self.planes):
            gap, overlap = plane_overlaps(p, plane)
            behind = (gap < 0) & (p.role == Role.FREE)
            if np.any(behind):
                i = int(np.argmax(behind))
                raise SceneError(f"particles.positions[{i}]", p.positions[i].tolist(),
                                 f"lies behind planes[{k}] (centres must be on the side its normal points to)")
            i = int(np.argmax(overlap))
            if overlap[i] > self.max_initial_overlap:
                raise SceneError(f"particles.positions[{i}]", f"overlap {overlap[i]:.4g} r with planes[{k}]",
                                 f"initial overlaps must not exceed max_initial_overlap = {self.max_initial_overlap} r")

    def _check_steps(self):
        """duration / dt at most MAX_STEPS steps unless ``allow_long_run``, and a snapshot interval, when
        given, of at least dt/2 (it is rounded to whole steps: below dt/2 it would round to no snapshots)."""
        if not isinstance(self.allow_long_run, bool):
            raise SceneError("allow_long_run", self.allow_long_run, "must be true or false")
        steps = self.duration / self.dt
        if steps > MAX_STEPS and not self.allow_long_run:
            raise SceneError("dt", self.dt, f"duration {self.duration:.6g} s / dt = {steps:.3g} steps exceeds the "
                             f"cap of {MAX_STEPS:.0e} steps per run (set allow_long_run=True to run it anyway)")
        snap = _finite("recording.snapshot_interval", self.recording.snapshot_interval)
        if 0 < snap < 0.5 * self.dt:
            raise SceneError("recording.snapshot_interval", snap, f"must be 0 (none) or at least dt/2 = "
                             f"{0.5 * self.dt:.6g} s (it is rounded to whole time steps)")

    def _check_time_step(self):
        bound = self.stability_time_step
        if self.dt > bound and not self.allow_unstable_dt:
            raise SceneError("dt", self.dt, f"exceeds the p-wave stability bound r_min/c_P = {bound:.4g} s "
                             "(set allow_unstable_dt=True to run it anyway)")

    def _check_overlaps(self):
        p = self.particles
        i, j, dist, overlap = pair_overlaps(p, self.domain)
        if len(i) == 0:
            return
        coincident = dist <= 1e-9 * np.minimum(p.radii[i], p.radii[j])
        if np.any(coincident):
            k = int(np.argmax(coincident))
            raise SceneError(f"particles.positions[{int(j[k])}]", p.positions[j[k]].tolist(),
                             f"coincides with the centre of particle {int(i[k])}; centres must be distinct")
        k = int(np.argmax(overlap))
        if overlap[k] > self.max_initial_overlap:
            raise SceneError(f"particles.positions[{int(i[k])}],[{int(j[k])}]", f"overlap {overlap[k]:.4g} r_min",
                             f"initial overlaps must not exceed max_initial_overlap = {self.max_initial_overlap} r_min")

    # ----------------------------------------------------------------------------------------- derived
    @property
    def stability_time_step(self) -> float:
        """The p-wave bound r_min/c_P (the paper's criterion); dt above it is refused unless allowed."""
        return pwave_time_step(self.materials, self.particles.radii, self.particles.material)

    @property
    def rayleigh_time_step(self) -> float:
        return rayleigh_time_step(self.materials, self.particles.radii, self.particles.material)

    @property
    def n_steps(self) -> int:
        return max(1, int(round(self.duration / self.dt)))

    @property
    def sample_every(self) -> int:
        return max(1, int(round(self.recording.sample_interval / self.dt)))

    @property
    def effects(self) -> frozenset[Effect]:
        """The set of physics this scene calls for; engines simulate only these."""
        p = self.particles
        effects: set[Effect] = set()
        if any(g != 0.0 for g in self.gravity) and np.any(p.role == Role.FREE):
            effects.add(Effect.GRAVITY)
        used = set(np.unique(p.material).tolist()) | {pl.material for pl in self.planes}
        mats = [self.materials[k] for k in sorted(used)]
        if any(m.restitution < 1.0 for m in mats):
            effects.add(Effect.NORMAL_DAMPING)
        if any(m.friction_angle > 0.0 for m in mats):
            effects.add(Effect.FRICTION)
            effects.add(Effect.ROTATION)
            if Effect.NORMAL_DAMPING in effects and self.contact_model.tangential_damping_ratio > 0:
                effects.add(Effect.TANGENTIAL_DAMPING)
        if np.any(p.angular_velocities[p.role != Role.FROZEN] != 0.0):
            effects.add(Effect.ROTATION)
        if any(self.domain.periodic):
            effects.add(Effect.PERIODIC)
        if self.planes:
            effects.add(Effect.PLANES)
        if np.any(p.role == Role.FROZEN):
            effects.add(Effect.FROZEN)
        if np.any(p.role == Role.KINEMATIC):
            effects.add(Effect.KINEMATIC)
        return frozenset(effects)

    def with_changes(self, **changes) -> "Scene":
        """A new validated Scene with some fields replaced (Scenes are immutable)."""
        return dataclasses.replace(self, **changes)

    # ----------------------------------------------------------------------------------------- files
    def to_dict(self) -> dict:
        """The scalar part of the scene (everything except the particle arrays)."""
        return {
            "format_version": SCENE_FORMAT_VERSION,
            "name": self.name,
            "materials": [dataclasses.asdict(m) for m in self.materials],
            "domain": {"lower": list(self.domain.lower), "upper": list(self.domain.upper),
                       "periodic": list(self.domain.periodic)},
            "dt": self.dt, "duration": self.duration, "gravity": list(self.gravity),
            "planes": [{"point": list(pl.point), "normal": list(pl.normal), "material": pl.material}
                       for pl in self.planes],
            "contact_model": self.contact_model.to_dict(),
            "recording": {**dataclasses.asdict(self.recording), "bodies": list(self.recording.bodies)},
            "allow_unstable_dt": self.allow_unstable_dt,
            "max_initial_overlap": self.max_initial_overlap,
            "particle_count": self.particles.count,
            # written only when set, so that the content hash of every other scene stays what it was
            **({"allow_long_run": True} if self.allow_long_run else {}),
        }

    def particle_arrays(self) -> dict[str, np.ndarray]:
        p = self.particles
        return {"positions": p.positions, "radii": p.radii, "material": p.material, "role": p.role,
                "velocities": p.velocities, "angular_velocities": p.angular_velocities}

    @property
    def content_hash(self) -> str:
        """A stable SHA-256 of everything that affects the simulation (the name excluded)."""
        h = hashlib.sha256()
        meta = self.to_dict()
        meta.pop("name")
        h.update(json.dumps(meta, sort_keys=True, separators=(",", ":")).encode())
        for key, arr in sorted(self.particle_arrays().items()):
            h.update(key.encode())
            h.update(np.ascontiguousarray(arr, dtype="<f8" if arr.dtype.kind == "f" else "<i8").tobytes())
        return h.hexdigest()

    def save(self, directory: str | os.PathLike) -> Path:
        """Write ``scene.json`` (:meth:`to_dict` with the content hash) and ``particles.npz`` into
        ``directory``, each atomically (:func:`adapters.formats.write_scene`)."""
        return write_scene(directory, {**self.to_dict(), "content_hash": self.content_hash}, self.particle_arrays())

    @classmethod
    def load(cls, directory: str | os.PathLike) -> "Scene":
        """The Scene saved in ``directory`` by :meth:`save`, validated like the constructor.

        Every problem is a one-line SceneError naming the file and the field: a missing or unreadable file,
        truncated or non-object JSON (:func:`adapters.formats.read_scene`), missing or mistyped fields (strings
        for numbers, numbers for booleans), a particle count that disagrees with the particle file, and a
        stored content hash that disagrees with the loaded scene (an edited or damaged file).
        """
        directory = Path(directory)
        meta, arrays = read_scene(directory)
        scene = cls.from_dict(meta, arrays, directory)
        stored = meta.get("content_hash")
        if stored is not None and stored != scene.content_hash:
            raise SceneError("content_hash", stored, f"does not match the scene in {directory} "
                             f"({scene.content_hash[:12]}...): an edited or damaged file")
        return scene

    @classmethod
    def from_dict(cls, meta: dict, raw: dict[str, np.ndarray], directory: str | os.PathLike = ".") -> "Scene":
        """The Scene of a :meth:`to_dict` object ``meta`` and its :meth:`particle_arrays` ``raw``, every field
        type-checked (:class:`adapters.formats.Fields`) and then validated by the constructors; errors name
        the files of the scene ``directory`` they came from."""
        directory = Path(directory)
        path = directory / SCENE_JSON
        if meta.get("format_version") != SCENE_FORMAT_VERSION:
            raise SceneError("format_version", meta.get("format_version"), f"this dragbench reads {SCENE_FORMAT_VERSION}")
        f = Fields(meta, path)
        count = f.integer("particle_count")
        if len(raw["radii"]) != count:
            raise SceneError("particle_count", count, f"{directory / PARTICLES_NPZ} holds {len(raw['radii'])} particles")
        particles = Particles(**{k: raw[k] for k in ("positions", "radii", "material", "role", "velocities",
                                                     "angular_velocities") if k in raw})
        domain = f.obj("domain")
        recording = f.obj("recording")
        return cls(
            name=f.string("name"),
            materials=tuple(Material(**Fields(m, path, f"materials[{i}]").take(
                float_fields=("young", "poisson", "density", "restitution", "friction_angle"), str_fields=("name",)))
                for i, m in enumerate(f.list("materials"))),
            particles=particles,
            domain=Domain(tuple(Fields(domain, path, "domain").numbers("lower", 3)),
                          tuple(Fields(domain, path, "domain").numbers("upper", 3)),
                          tuple(Fields(domain, path, "domain").booleans("periodic", 3))),
            dt=f.number("dt"), duration=f.number("duration"), gravity=tuple(f.numbers("gravity", 3)),
            planes=tuple(Plane(tuple(Fields(pl, path, f"planes[{i}]").numbers("point", 3)),
                               tuple(Fields(pl, path, f"planes[{i}]").numbers("normal", 3)),
                               Fields(pl, path, f"planes[{i}]").integer("material"))
                         for i, pl in enumerate(f.list("planes"))),
            contact_model=ContactModel(
                **Fields(f.obj("contact_model"), path, "contact_model").take(
                    float_fields=("tangential_damping_ratio",), str_fields=("damping_end", "tangential_spring", "coulomb_cap")),
                # written only away from their defaults (ContactModel.LATER_OPTIONS)
                **Fields(f.obj("contact_model"), path, "contact_model").take(
                    str_fields=("velocity_arm",), bool_fields=("twist_rotation",), optional=True)),
            recording=Recording(**{**Fields(recording, path, "recording").take(
                float_fields=("sample_interval", "snapshot_interval"),
                bool_fields=("body_states", "kinetic_energy", "coordination")),
                "bodies": tuple(Fields(recording, path, "recording").integers("bodies"))}),
            allow_unstable_dt=f.boolean("allow_unstable_dt"), max_initial_overlap=f.number("max_initial_overlap"),
            **f.take(bool_fields=("allow_long_run",), optional=True),      # written only when set (Scene.to_dict)
        )
