"""Scene → YADE 2023.02a parameter mapping: pure functions, no YADE needed.

YADE's ``Ip2_FrictMat_FrictMat_MindlinPhys`` + ``Law2_ScGeom_MindlinPhys_Mindlin`` realize, per contact,

    F_n = kno δ^{3/2} − c_n v_n (clamped ≥ 0),  kno = 4/3 E* √R,   kn = 3/2 kno √δ  (tangent stiffness)
    c_n = 2 β_n √(m̄ kn) = √6 β_n √(m̄ K_n) δ^{1/4}
    ΔF_s = −ks Δu_s (incremental),  ks = kso √δ,  kso = 8 G* √R,  c_s = 2 β_s √(m̄ ks)

with m̄ the reduced mass, or the dynamic body's mass when the partner is non-dynamic (blocked, wall),
E* = 1/((1−ν_a²)/E_a + (1−ν_b²)/E_b) and G* = 1/(2(2−ν_a)(1+ν_a)/E_a + 2(2−ν_b)(1+ν_b)/E_b).
The reference engine uses c_n = α √(m K_n) δ^{1/4} with the same m rule, so

    β_n = α/√6,   α = alpha_from_restitution(e, 'clamped')
    β_s = ρ_t β_n √(kn/ks) = ρ_t β_n √(E*/(4 G*))       (ρ_t = C_t/C_n; √((2−ν)/(2(1−ν))) for one material)

Sphere–wall contacts in YADE use R = r/2 (both reference radii are the sphere's), while the reference
engine's plane uses R = r.  :func:`wall_material` solves for the wall's own (E_w, ν_w) that make YADE's
E*, G* equal √2 times the target ones, so kno = 4/3 E*_t √r and kso = 8 G*_t √r exactly.  Where no such
material exists (a plane much stiffer than the grains) the walls keep the plane's material and use
``Ig2_Wall_Sphere_ScGeom(hertzian=True)`` (wall radius 1e8 r, so R = r(1 − 1e-8): K_n, K_t low by 5e-9).

Known difference that no input can remove (:func:`known_differences`): YADE's sphere–wall contact point
is the sphere centre projected on the wall, so the wall force's torque arm is r − δ (reference r − δ/2), and
the tangential velocity uses arm r (``noRatch``; with ``noRatch=False`` it is r − δ and the two errors add).
Oblique sphere–plane impacts therefore differ from the reference by ~1e-3 in spin and ~3e-4 in tangential
restitution (measured at 200 steps per contact); normal quantities agree to round-off.  A second one, for any
frictional contact: ``ScGeom::rotate`` (pkg/dem/ScGeom.cpp, yade/trunk) turns the stored shear force by the
normal's rotation *and* about the new normal by ½Δt n·(ω₁ + ω₂) (the "twist" of the contact); the reference
engine's incremental spring only projects and rescales it, so contacts whose bodies spin about the normal differ
(measured on the contact-law cycle with the driver spinning at 300 rad/s about the normal: YADE follows the
closed form with the twist to 4e-7 of μF_n; without it F_t differs by 6.5 % of max |F_t|).

Precision builds (``yade-longdouble``, ``-float128``, ``-mpfr150``) run the same law with wider reals.  On the
collision suite's head-on impacts their damped restitution differs from the double build's by ~1e-6, far
above round-off, and the cause is the scene, not YADE: :func:`validation.collisions.collision_scene` starts
the spheres exactly two steps of travel apart, so at step 2 they touch with δ = 0 in exact arithmetic and the
sign of the round-off decides whether a contact exists.  The mpfr150 build sees δ ≈ +1e-19 m where double sees
δ ≤ 0, and because the Tsuji damping force c_n v_n ∝ δ^{1/4} (Hilton & Tordesillas 2013, Eq. 3) is singular
at first touch, that round-off overlap gives a finite force (−0.019 N against a 30 N peak at 200 steps per
contact) for one step: Δv/v = 5e-7, Δe = 1e-6.  With first touch half a step into the contact the builds agree
to 3e-14 (measured, e = 0.5 clamped at t_c/200: double 0.49940860165942, mpfr150 0.49940860165939).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reference_engine import contact

from ..base import Deviation
from ..errors import SceneNotSupported
from ..policy import Capabilities, OptionCapability, effective_shear, effective_young, resolve, realized_fields
from ..scene import Effect, Material, Role, Scene

__all__ = [
    "PRECISIONS", "CAPABILITIES", "Deviation", "binary_for", "binary_env_var", "effective_young", "effective_shear", "betan_for",
    "betas_for", "pair_restitution", "pair_friction_angle", "wall_material", "plane_axis", "unrealizable",
    "realized_contact_model", "known_differences", "verlet_distance", "cell_lengths", "check_cell", "pair_table", "YadeMaterial",
]

#: precision name → YADE binary (Debian 2023.02a packages)
PRECISIONS: dict[str, str] = {
    "double": "yade",
    "longdouble": "yade-longdouble",
    "float128": "yade-float128",
    "mpfr150": "yade-mpfr150",
}

#: What YADE can realize for each ContactModel option (machine-readable, see adapters.policy.resolve).
#: ``tangential_damping_ratio`` is continuous: any value >= 0 is realized exactly through β_s.
CAPABILITIES: Capabilities = {
    # the Law2 clamps F_n,tot >= 0; cannot be switched off
    "damping_end": OptionCapability(("clamped",), Effect.NORMAL_DAMPING,
                                    "YADE's Law2_ScGeom_MindlinPhys_Mindlin always clamps the damped normal force at 0"),
    # ΔF_s = −k_s Δu_s
    "tangential_spring": OptionCapability(("incremental",), Effect.FRICTION,
                                          "YADE's Mindlin law is an incremental-force spring"),
    # only the elastic shear force is capped; no viscous part while sliding (matters only with C_t > 0)
    "coulomb_cap": OptionCapability(("elastic",), Effect.TANGENTIAL_DAMPING,
                                    "YADE caps only the elastic shear force (no viscous shear force while sliding)"),
    "tangential_damping_ratio": OptionCapability(None, Effect.TANGENTIAL_DAMPING, "any value >= 0 (through betas)"),
    # ScGeom: contact point at the middle of the overlap, its velocity with arms r - delta/2 (sphere-sphere)
    "velocity_arm": OptionCapability(("deformed",), Effect.FRICTION,
                                     "YADE's ScGeom takes the contact-point velocity at the middle of the overlap "
                                     "(arms r - delta/2)"),
    # twist_rotation: YADE always turns the shear force about the normal (ScGeom::rotate).  It is not listed
    # here, which would make every frictional scene without it a deviation; known_differences names it instead
}


@dataclass(frozen=True)
class YadeMaterial:
    """One YADE FrictMat: elastic constants, density and friction angle in radians."""
    young: float
    poisson: float
    density: float
    friction_angle_rad: float
    label: str


def binary_env_var(precision: str) -> str:
    """``DRAGBENCH_YADE`` for the double build, ``DRAGBENCH_YADE_<PRECISION>`` (e.g. ``_LONGDOUBLE``) else."""
    return "DRAGBENCH_YADE" if precision == "double" else f"DRAGBENCH_YADE_{precision.upper()}"


def binary_for(precision: str) -> str:
    """The YADE executable of a precision build: the environment variable :func:`binary_env_var` names
    when set (a source build, say), else Debian's name in :data:`PRECISIONS`; ValueError naming the allowed
    precisions otherwise."""
    import os

    if precision not in PRECISIONS:
        raise ValueError(f"precision = {precision!r}: allowed: {', '.join(PRECISIONS)}")
    return os.environ.get(binary_env_var(precision)) or PRECISIONS[precision]


def betan_for(alpha: float) -> float:
    """β_n = α/√6, so that YADE's c_n = 2β_n√(m̄ kn) = √6 β_n √(m̄ K_n) δ^{1/4} equals α √(m̄ K_n) δ^{1/4}."""
    if not alpha >= 0.0:
        raise ValueError(f"alpha = {alpha!r}: must be >= 0")
    return alpha / math.sqrt(6.0)


def betas_for(betan: float, ratio: float, e_star: float, g_star: float) -> float:
    """β_s = ρ_t β_n √(kn/ks) with kn/ks = (3/2)(4/3)E*/(8G*) = E*/(4G*), so that c_s = ρ_t c_n."""
    if ratio < 0:
        raise ValueError(f"tangential_damping_ratio = {ratio!r}: must be >= 0")
    return ratio * betan * math.sqrt(e_star / (4.0 * g_star))


def pair_restitution(scene: Scene, i: int, j: int) -> float:
    """Restitution of a contact between materials i and j: the reference engine's rule (the arithmetic mean)."""
    return float(contact.pair_restitution(scene.materials[i].restitution, scene.materials[j].restitution))


def pair_friction_angle(scene: Scene, i: int, j: int) -> float:
    """Friction angle [radians] of an i–j contact: atan of the reference engine's pair μ (the smaller one)."""
    return math.atan(float(contact.pair_friction(scene.materials[i].friction, scene.materials[j].friction)))


def wall_material(sphere: Material, plane: Material) -> tuple[float, float]:
    """(E_w, ν_w) of a YADE wall so that a sphere–wall contact (R = r/2 in YADE) gets the target stiffness.

    Target (reference engine, plane R = r): K_n = 4/3 E*_t √r and k_t = 8 G*_t √(r δ), E*_t, G*_t mixed from
    the sphere's and the plane's materials.  With R = r/2 YADE needs E*_Y = √2 E*_t and G*_Y = √2 G*_t:

        A = (1−ν_w²)/E_w      = 1/(√2 E*_t) − (1−ν_s²)/E_s
        B = 2(2−ν_w)(1+ν_w)/E_w = 1/(√2 G*_t) − 2(2−ν_s)(1+ν_s)/E_s
        q = B/(2A) = (2−ν_w)/(1−ν_w)  ⇒  ν_w = (q−2)/(q−1),  E_w = (1−ν_w²)/A

    Identical materials give ν_w = ν and E_w = E/(√2 − 1).  A plane much stiffer than the sphere has no
    solution (A ≤ 0): SceneNotSupported.
    """
    e_t, g_t = effective_young(sphere, plane), effective_shear(sphere, plane)
    a = 1.0 / (math.sqrt(2.0) * e_t) - (1.0 - sphere.poisson ** 2) / sphere.young
    b = 1.0 / (math.sqrt(2.0) * g_t) - 2.0 * (2.0 - sphere.poisson) * (1.0 + sphere.poisson) / sphere.young
    if a <= 0.0 or b <= 0.0:
        raise SceneNotSupported(
            f"plane material {plane.name!r} (E = {plane.young:g}) against {sphere.name!r} (E = {sphere.young:g}): "
            "no YADE wall material realizes the plane's Hertz stiffness (YADE walls use R = r/2; the plane must be "
            "softer than about E_s/(√2−1)·(1−ν_p²)/(1−ν_s²)); use a layer of frozen spheres instead")
    q = b / (2.0 * a)
    if q <= 1.5:
        raise SceneNotSupported(
            f"plane material {plane.name!r} against {sphere.name!r}: the wall Poisson ratio needed is below −1; "
            "use a layer of frozen spheres instead")
    nu_w = (q - 2.0) / (q - 1.0)
    return (1.0 - nu_w ** 2) / a, nu_w


def plane_axis(normal: tuple[float, float, float], index: int) -> tuple[int, int]:
    """(axis, sense) of an axis-aligned plane normal; SceneNotSupported for any other normal."""
    n = np.asarray(normal, dtype=float)
    axis = int(np.argmax(np.abs(n)))
    others = np.delete(n, axis)
    if np.any(np.abs(others) > 1e-12):
        raise SceneNotSupported(f"planes[{index}].normal = {tuple(normal)}: YADE adapter supports only axis-aligned "
                                "planes (normal ±x, ±y or ±z)")
    return axis, (1 if n[axis] > 0 else -1)


def unrealizable(scene: Scene) -> list[Deviation]:
    """ContactModel options of ``scene`` that YADE cannot realize (only options whose effect the scene has)."""
    return resolve(scene, CAPABILITIES, engine="yade", closest=True, label="YADE")[1]


def realized_contact_model(scene: Scene, *, closest: bool = False) -> tuple[dict, list[Deviation]]:
    """The contact model YADE runs on ``scene``: (ContactModel fields, deviations), adapters.policy.realized_fields."""
    return realized_fields(scene, CAPABILITIES, engine="yade", closest=closest, label="YADE")


def known_differences(scene: Scene) -> list[str]:
    """Differences from the reference engine that YADE cannot remove for this scene (reported in metadata)."""
    out = []
    if Effect.FRICTION in scene.effects and not scene.contact_model.twist_rotation:
        out.append("twist: YADE's ScGeom::rotate also turns the stored shear force about the contact normal by "
                   "dt/2 n.(w1 + w2) each step; the reference engine's incremental spring only projects and "
                   "rescales it unless contact_model.twist_rotation (contacts spinning about their normal differ)")
    if scene.planes and Effect.FRICTION in scene.effects:
        out.append("sphere-plane contacts: YADE's wall contact point is the sphere centre projected on the wall "
                   "(torque arm r - delta, reference r - delta/2) and the tangential velocity uses arm r; "
                   "oblique sphere-plane spin differs by ~1e-3 relative")
    return out


def verlet_distance(scene: Scene) -> float:
    """Verlet margin given to InsertionSortCollider: 0.5 r_min (YADE's default, made explicit)."""
    return 0.5 * float(np.min(scene.particles.radii))


def cell_lengths(scene: Scene) -> list[float] | None:
    """YADE's periodic cell (periodic in all three axes) or None for a scene without periodic axes.

    Periodic axes get the domain length.  A non-periodic axis gets L = 3·(span + 4 r_max) where span is the
    larger of the domain length and the particles' extent, so no particle meets an image of another unless
    it travels about twice the bed's size.
    """
    if not any(scene.domain.periodic):
        return None
    pos, rmax = scene.particles.positions, float(np.max(scene.particles.radii))
    lengths = []
    for axis in range(3):
        if scene.domain.periodic[axis]:
            lengths.append(float(scene.domain.lengths[axis]))
        else:
            span = max(float(scene.domain.lengths[axis]), float(np.ptp(pos[:, axis])))
            lengths.append(3.0 * (span + 4.0 * rmax))
    return lengths


def check_cell(scene: Scene) -> None:
    """SceneNotSupported when a body's Aabb (diameter + 2 Verlet margins) is not below half the periodic cell.

    YADE's InsertionSortCollider aborts with "Body larger than half of the cell size" when 2(r + v) ≥ L/2
    (measured: the boundary is exact), and asserts on walls in a periodic cell.
    """
    cell = cell_lengths(scene)
    if cell is None:
        return
    if scene.planes:
        raise SceneNotSupported("planes in a periodic scene: YADE 2023.02a cannot hold a wall in a periodic cell "
                                "(InsertionSortCollider assertion); use a layer of frozen spheres instead")
    radii, v = scene.particles.radii, verlet_distance(scene)
    i = int(np.argmax(radii))
    width = 2.0 * (float(radii[i]) + v)
    for axis in range(3):
        if width >= 0.5 * cell[axis]:
            role = Role(int(scene.particles.role[i])).name.lower()
            raise SceneNotSupported(
                f"particles.radii[{i}] = {radii[i]:.6g}: the {role} body's YADE bounding box 2(r + verlet {v:.3g}) = "
                f"{width:.6g} m must be below half the periodic cell {cell[axis]:.6g} m along {'xyz'[axis]}")


def pair_table(scene: Scene, wall_materials: dict[int, int], alpha_of) -> list[dict]:
    """Per-pair YADE inputs (β_n, β_s, friction angle [rad]) for every material pair that can touch.

    ``wall_materials`` maps YADE wall material id → scene plane material index; the wall's YADE (E_w, ν_w)
    is not used for β_s: its target E*_t, G*_t (the plane's scene material) are, since kno, kso are the targets.
    ``alpha_of(e)`` is the clamped α(e) map.
    """
    used = sorted(set(np.unique(scene.particles.material).tolist()))
    ratio = scene.contact_model.tangential_damping_ratio
    rows = []

    def row(a_id, b_id, mat_a, mat_b):
        e = pair_restitution(scene, mat_a, mat_b)
        betan = betan_for(alpha_of(e))
        ma, mb = scene.materials[mat_a], scene.materials[mat_b]
        betas = betas_for(betan, ratio, effective_young(ma, mb), effective_shear(ma, mb))
        rows.append({"a": a_id, "b": b_id, "betan": betan, "betas": betas, "friction_angle_rad": pair_friction_angle(scene, mat_a, mat_b),
                     "restitution": e})

    for x, i in enumerate(used):
        for j in used[x:]:
            row(i, j, i, j)
    for wall_id, plane_mat in wall_materials.items():
        for i in used:
            row(i, wall_id, i, plane_mat)
    return rows
