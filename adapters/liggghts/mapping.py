"""Scene → LIGGGHTS 3.8.0 parameter mapping, as pure functions (no LIGGGHTS needed).

LIGGGHTS' ``pair_style gran model hertz tangential history`` (and ``fix wall/gran`` with the same models)
computes, for a contact with overlap δ, effective radius R*, effective mass m*, Y* and G* (standard mixed
forms; R* = r for a wall, m* = the other mass when one partner is in the ``fix freeze`` group):

    S_n = 2 Y* √(R* δ),   F_n = (4/3) Y* √R* δ^{3/2} − γ_n v_n,   γ_n = 2√(5/6) |β(e_L)| √(S_n m*)
    S_t = 8 G* √(R* δ),   F_t = −S_t ξ − γ_t v_t,                 γ_t = 2√(5/6) |β(e_L)| √(S_t m*)
    β(e) = ln e / √(ln² e + π²)

so, written as the reference engine's c_n = α √(m* K_n) δ^{1/4} with K_n = (4/3) E* √R*,

    α_L = √5 |β(e_L)|,     C_t / C_n = √(S_t / S_n) = √(4 G* / Y*)  (= √(2(1−ν)/(2−ν)) for one material).

The reference law asks for α = alpha_from_restitution(e, rule).  For rule ``free`` (LIGGGHTS' default,
``limitForce off``) α is √5|β(e)| itself, so e_L = e.  For ``clamped`` (``limitForce on``) we invert:
β = α/√5, e_L = exp(−π β/√(1 − β²)).  LIGGGHTS accepts only 0.05 < e_L ≤ 1.

LIGGGHTS cannot change its tangential law: the spring is total-displacement (``total``), the Coulomb cap
acts on the elastic part only (``elastic``), and C_t/C_n is either √(4G*/Y*) (``tangential_damping on``)
or 0 (``off``).  :func:`unrealizable` lists what a scene asks for beyond that, as :class:`Deviation`.
"""
from __future__ import annotations

import math

from adapters.base import Deviation
from adapters.errors import SceneNotSupported
# The holding recipe, MPI grid and plane checks are the LAMMPS family's (shared with the LAMMPS adapter).
from adapters.lammps_family.mapping import (HEAVY_DENSITY_FACTOR, check_geometry, holding_modes,
                                            processor_grid, used_material_pairs)
from adapters.lammps_family.mapping import plane_axis as _plane_axis
from adapters.policy import Capabilities, OptionCapability, effective_shear, effective_young, resolve, realized_fields
from adapters.scene import ContactModel, Effect, Material, Scene
from reference_engine import contact
from reference_engine.damping import alpha_from_restitution

__all__ = [
    "ENGINE", "CAPABILITIES", "RESTITUTION_MIN", "YOUNG_HARD", "YOUNG_SOFT", "HEAVY_DENSITY_FACTOR",
    "RATIO_TOLERANCE", "Deviation", "beta", "alpha_liggghts", "restitution_for_alpha", "liggghts_restitution",
    "effective_young", "effective_shear", "natural_damping_ratio", "pair_restitution", "pair_friction",
    "used_material_pairs", "unrealizable", "closest_contact_model", "realized_contact_model", "model_settings", "particle_flags",
    "processor_grid", "check_supported", "plane_axis", "holding_modes",
]

ENGINE = "liggghts"
RESTITUTION_MIN = 0.05          #: LIGGGHTS refuses coefficientRestitution <= 0.05 (global_properties.cpp)
YOUNG_HARD = 1e9                #: above this LIGGGHTS needs ``hard_particles yes``
YOUNG_SOFT = 5e6                #: below this LIGGGHTS needs ``soft_particles yes``
RATIO_TOLERANCE = 1e-4          #: |requested − realizable| C_t/C_n accepted as exact

def _ratio_realizable(scene: Scene) -> tuple[float, ...]:
    """C_t/C_n values LIGGGHTS runs exactly: 0 (tangential_damping off) or, with one material pair, its √(4G*/Y*)."""
    natural = _natural_ratios(scene)
    return (0.0, *natural) if len(natural) == 1 else (0.0,)


def _ratio_candidates(scene: Scene) -> tuple[float, ...]:
    return (0.0, *_natural_ratios(scene))


def _ratio_reason(candidates: tuple) -> str:
    natural = " or ".join(f"{r:.6g}" for r in candidates if r != 0.0) or "sqrt(4G*/Y*) per material pair"
    return f"LIGGGHTS realizes C_t/C_n = sqrt(4G*/Y*) = {natural} (tangential_damping on) or 0 (off)"


#: What LIGGGHTS can realize for each ContactModel option (machine-readable, see adapters.policy.resolve).
CAPABILITIES: Capabilities = {
    "damping_end": OptionCapability(("clamped", "free"), Effect.NORMAL_DAMPING, "limitForce on or off"),
    "tangential_spring": OptionCapability(("total",), Effect.FRICTION,
                                          "LIGGGHTS' history model is total-displacement: F_t = -k_t(delta) xi"),
    "coulomb_cap": OptionCapability(("elastic",), Effect.FRICTION, "LIGGGHTS caps only the elastic tangential force"),
    "tangential_damping_ratio": OptionCapability(_ratio_realizable, Effect.TANGENTIAL_DAMPING, _ratio_reason,
                                                 tolerance=RATIO_TOLERANCE, candidates=_ratio_candidates),
    # the contact point is the middle of the overlap (arms r - delta/2), as in the reference engine
    "velocity_arm": OptionCapability(("deformed",), Effect.FRICTION,
                                     "LIGGGHTS takes the contact-point velocity with arms r - delta/2"),
    "twist_rotation": OptionCapability((False,), Effect.FRICTION,
                                       "LIGGGHTS' total-displacement spring has no twist of the history"),
}


# ----------------------------------------------------------------------------------------- damping
def beta(e: float) -> float:
    """β(e) = ln e / √(ln² e + π²)  (≤ 0; LIGGGHTS' damping ratio parameter)."""
    if not 0.0 < e <= 1.0:
        raise ValueError(f"restitution = {e}: allowed range is (0, 1]")
    le = math.log(e)
    return le / math.sqrt(le * le + math.pi ** 2)


def alpha_liggghts(e_l: float) -> float:
    """α_L = √5 |β(e_L)|: LIGGGHTS' damping in the form c_n = α √(m* K_n) δ^{1/4}."""
    return math.sqrt(5.0) * abs(beta(e_l))


def restitution_for_alpha(alpha: float) -> float:
    """The coefficientRestitution e_L with √5|β(e_L)| = α: β = α/√5, e_L = exp(−π β/√(1−β²)); 0 if α ≥ √5."""
    if alpha < 0:
        raise ValueError(f"alpha = {alpha}: must be >= 0")
    b = alpha / math.sqrt(5.0)
    if b >= 1.0:
        return 0.0
    return math.exp(-math.pi * b / math.sqrt(1.0 - b * b))


def liggghts_restitution(e: float, end_rule: str) -> float:
    """e_L that makes LIGGGHTS realize α = alpha_from_restitution(e, end_rule) (free: e itself).

    Raises SceneNotSupported when e_L falls outside LIGGGHTS' range (0.05, 1].
    """
    if end_rule == "free":
        e_l = float(e)
    elif end_rule == "clamped":
        e_l = restitution_for_alpha(alpha_from_restitution(float(e), "clamped")) if e < 1.0 else 1.0
    else:
        raise ValueError(f"contact_model.damping_end = {end_rule!r}: allowed: clamped, free")
    if not RESTITUTION_MIN < e_l <= 1.0:
        raise SceneNotSupported(f"material restitution = {e} with damping_end = {end_rule!r} needs LIGGGHTS "
                                f"coefficientRestitution {e_l:.4g}: LIGGGHTS allows only (0.05, 1]")
    return e_l


# ----------------------------------------------------------------------------------------- moduli
def natural_damping_ratio(a: Material, b: Material) -> float:
    """LIGGGHTS' C_t/C_n = √(S_t/S_n) = √(8G*/(2Y*)); for a = b it is √(2(1−ν)/(2−ν)) (0.9075 at ν = 0.3)."""
    return math.sqrt(4.0 * effective_shear(a, b) / effective_young(a, b))


# ----------------------------------------------------------------------------------------- pair values
def pair_restitution(a: Material, b: Material) -> float:
    """Restitution of an a–b contact, by the reference engine's rule (reference_engine.contact.pair_restitution)."""
    return float(contact.pair_restitution(a.restitution, b.restitution))


def pair_friction(a: Material, b: Material) -> float:
    """Coulomb μ of an a–b contact, by the reference engine's rule (reference_engine.contact.pair_friction)."""
    return float(contact.pair_friction(a.friction, b.friction))


# ----------------------------------------------------------------------------------------- options
def _natural_ratios(scene: Scene) -> list[float]:
    mats = scene.materials
    return sorted({round(natural_damping_ratio(mats[i], mats[j]), 12) for i, j in used_material_pairs(scene)})


def unrealizable(scene: Scene) -> list[Deviation]:
    """The ContactModel options of ``scene`` that LIGGGHTS cannot realize exactly (options the scene's
    physics does not exercise are never listed)."""
    return resolve(scene, CAPABILITIES, engine=ENGINE, closest=True, label="LIGGGHTS")[1]


def closest_contact_model(scene: Scene, closest: bool = True) -> ContactModel:
    """The ContactModel LIGGGHTS runs: exercised options set to what LIGGGHTS realizes (the exact
    C_t/C_n = √(4G*/Y*) or 0, 'total', 'elastic'); options the scene does not exercise kept as requested.
    UnrealizableOption instead when ``closest`` is False and an exercised option differs."""
    return resolve(scene, CAPABILITIES, engine=ENGINE, closest=closest, label="LIGGGHTS")[0]


def realized_contact_model(scene: Scene, *, closest: bool = False) -> tuple[dict, list[Deviation]]:
    """The contact model LIGGGHTS runs on ``scene``: (ContactModel fields, deviations), adapters.policy.realized_fields."""
    return realized_fields(scene, CAPABILITIES, engine=ENGINE, closest=closest, label="LIGGGHTS")


def model_settings(scene: Scene) -> dict[str, str]:
    """The pair_style / wall settings keywords: limitForce (clamped) and tangential_damping (ratio > 0)."""
    cm = closest_contact_model(scene)
    return {"limitForce": "on" if cm.damping_end == "clamped" else "off",
            "tangential_damping": "on" if cm.tangential_damping_ratio > 0 else "off"}


def particle_flags(scene: Scene) -> list[str]:
    """Global LIGGGHTS commands the materials need: ``hard_particles yes`` (Y > 1e9), ``soft_particles yes`` (Y < 5e6)."""
    used = {m for pair in used_material_pairs(scene) for m in pair}
    youngs = [scene.materials[m].young for m in used]
    flags = []
    if max(youngs) > YOUNG_HARD:
        flags.append("hard_particles yes")
    if min(youngs) < YOUNG_SOFT:
        flags.append("soft_particles yes")
    return flags


# ----------------------------------------------------------------------------------------- support
def plane_axis(normal: tuple[float, float, float]) -> int:
    """Index of the axis an axis-aligned plane normal points along; SceneNotSupported otherwise."""
    return _plane_axis(normal, "LIGGGHTS")


def check_supported(scene: Scene) -> None:
    """Raise SceneNotSupported (one line) for what LIGGGHTS cannot hold; restitutions are checked too."""
    used = sorted({m for pair in used_material_pairs(scene) for m in pair})
    for m in used:
        mat = scene.materials[m]
        if mat.poisson < 0.0:
            raise SceneNotSupported(f"materials[{m}].poisson = {mat.poisson}: LIGGGHTS allows only [0, 0.5]")
    for i, j in used_material_pairs(scene):
        liggghts_restitution(pair_restitution(scene.materials[i], scene.materials[j]),
                             scene.contact_model.damping_end)
    check_geometry(scene, "LIGGGHTS")
