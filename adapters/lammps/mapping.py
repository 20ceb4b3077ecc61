"""Scene → LAMMPS (29 Sep 2021, GRANULAR ``pair_style granular``) parameter mapping, as pure functions.

For a contact with overlap δ, R*, m* (the other mass when one partner is in the ``fix freeze`` group) and
a = √(R* δ), ``pair_coeff i j hertz/material E e ν damping tsuji tangential mindlin k x μ [limit_damping]``
computes (src/GRANULAR/pair_granular.cpp, lammps/lammps, 2021 stable branch):

    knfac = K·a,  K = (4/3)·E/(2(1−ν²))          F_ne = knfac·δ = K √R* δ^{3/2}
    η_n = α_poly(e)·√(m*·knfac) = α_poly(e)·√(m* K√R*)·δ^{1/4}     F_n = F_ne − η_n v_n  [≥ 0 with limit_damping]
    k_t = k·a,  η_t = x·η_n                       F_t = −k_t ξ − η_t v_t  (``mindlin``: ξ total displacement)
                                                  F_t = F_el − η_t v_t, F_el −= k_t v_t Δt  (``mindlin/force``)
    |F_t| ≤ μ|F_n|  on the total (elastic + viscous) tangential force; the history is reset to match.

α_poly(e) = 1.2728 − 4.2783e + 11.087e² − 22.348e³ + 27.467e⁴ − 18.022e⁵ + 4.8218e⁶ (the Tsuji fit LAMMPS
evaluates on the restitution input).  So with K = (4/3)E* and k = 8G*, the reference engine's
c_n = α √(m* K_n) δ^{1/4} (Hilton & Tordesillas 2013, Eq. 3), k_t = 8G*√(R*δ) (Eq. 5) and C_t = x·C_n hold
term by term when the input e is α_poly⁻¹(α) for α = alpha_from_restitution(e, end rule).  The input is a
parameter of the fit, not a restitution: LAMMPS evaluates the polynomial on any value, so α > α_poly(0) takes
a negative input and α < α_poly(1) = 3e-4 an input in (1, 1.00065] (:func:`tsuji_input`).  An undamped
pair (α = 0) uses ``damping velocity`` with η = 0, because α_poly(1) = 3e-4 still damps.

Per pair, E is written as 2(1−ν²)E*_ref so that LAMMPS' K equals the reference engine's (4/3)E* for any
two materials, and k is given explicitly as 8G*_ref (not NULL), so no LAMMPS mixing rule enters.  A plane
is ``fix wall/gran granular`` with the same law (R* = r, m* = the grain's mass); its E is rescaled for the
wall's own modulus formula (:func:`wall_coeff`).  Rolling and twisting resistance stay off (as in the
reference engine): the adapter never writes them.

What LAMMPS cannot realize (``UNREALIZABLE``): the elastic-only Coulomb cap (``coulomb_cap = 'elastic'``) when a
viscous tangential force exists (C_t > 0 with normal damping; without it the two caps are one law); contact-point
velocity arms r − δ/2 (``velocity_arm = 'deformed'``): pair_granular.cpp's relative velocity uses the full radii
r_i ω_i + r_j ω_j (``velocity_arm = 'radius'``), which alone leaves ~1.5e-3 in spin and tangential restitution
on an oblique impact against the deformed arms; and YADE's twist of the history (``twist_rotation``).
Differences that no ContactModel option names are listed by :func:`known_differences`.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from scipy.optimize import brentq

from adapters.base import Deviation
from adapters.errors import SceneNotSupported
from adapters.policy import Capabilities, OptionCapability, effective_shear, effective_young, resolve, realized_fields
from adapters.scene import ContactModel, Effect, Material, Scene
from reference_engine import contact
from reference_engine.damping import alpha_from_restitution

# The holding recipe, MPI grid and plane checks are the LAMMPS family's (shared with the LIGGGHTS adapter).
from adapters.lammps_family.mapping import (HEAVY_DENSITY_FACTOR, check_geometry, holding_modes,
                                            processor_grid, used_material_pairs)
from adapters.lammps_family.mapping import plane_axis as _plane_axis

__all__ = [
    "ENGINE", "CAPABILITIES", "UNREALIZABLE", "known_differences", "HEAVY_DENSITY_FACTOR", "TSUJI_COEFFS", "alpha_poly",
    "TSUJI_ROOT", "tsuji_input", "PairCoeff", "pair_coeff", "wall_coeff", "used_material_pairs", "unrealizable", "closest_contact_model",
    "realized_contact_model", "check_supported", "plane_axis", "holding_modes", "processor_grid",
    "PLANE_TORQUE_ARM", "PLANE_TORQUE_ARM_NOTE",
]

ENGINE = "lammps"
#: Tsuji polynomial α_poly(e) = Σ c_k e^k as pair_granular.cpp evaluates it (k = 0..6).
TSUJI_COEFFS = (1.2728, -4.2783, 11.087, -22.348, 27.467, -18.022, 4.8218)
_TSUJI_INPUT_MIN = -20.0        #: search bracket for α_poly⁻¹ (α_poly(−20) ≈ 4e8, far beyond any useful α)

#: What it cannot realize, and why.
UNREALIZABLE = {
    "coulomb_cap=elastic": "pair_granular caps the total (elastic + viscous) tangential force; there is no "
                           "keyword to cap the elastic part alone",
    "velocity_arm=deformed": "pair_granular's relative velocity uses the full radii r_i w_i + r_j w_j (its torque "
                             "arms are r - delta/2); arms r - delta/2 are not selectable",
    "twist_rotation": "pair_granular's history is projected on the new tangent plane and rescaled, never turned "
                      "about the normal",
}

#: What LAMMPS can realize for each ContactModel option (machine-readable, see adapters.policy.resolve).
CAPABILITIES: Capabilities = {
    "damping_end": OptionCapability(("clamped", "free"), Effect.NORMAL_DAMPING, "limit_damping or not"),
    "tangential_spring": OptionCapability(("incremental", "total"), Effect.FRICTION,
                                          "tangential mindlin/force or mindlin"),
    # exercised only with a viscous tangential force: with C_t = 0 (or no normal damping) the capped force is the
    # elastic one and both caps are the same law, |F_el| <= mu F_n
    "coulomb_cap": OptionCapability(("total",), Effect.TANGENTIAL_DAMPING, UNREALIZABLE["coulomb_cap=elastic"]),
    "tangential_damping_ratio": OptionCapability(None, Effect.TANGENTIAL_DAMPING, "any x_gammat = C_t/C_n >= 0"),
    "velocity_arm": OptionCapability(("radius",), Effect.FRICTION, UNREALIZABLE["velocity_arm=deformed"]),
    "twist_rotation": OptionCapability((False,), Effect.FRICTION, UNREALIZABLE["twist_rotation"]),
}


# ----------------------------------------------------------------------------------------- damping
def alpha_poly(e: float) -> float:
    """α_poly(e) = 1.2728 − 4.2783e + 11.087e² − 22.348e³ + 27.467e⁴ − 18.022e⁵ + 4.8218e⁶ (LAMMPS ``tsuji``)."""
    return float(sum(c * e ** k for k, c in enumerate(TSUJI_COEFFS)))


#: The zero of α_poly just above 1 (≈ 1.000654): the end of the input range where α_poly falls monotonically.
TSUJI_ROOT = float(brentq(alpha_poly, 1.0, 1.01, xtol=1e-16))


def tsuji_input(alpha: float) -> float:
    """The ``hertz/material`` damping input e_P with α_poly(e_P) = α (the reference engine's Tsuji α, Eq. 3).

    α_poly falls monotonically from +∞ (e → −∞) through α_poly(0) = 1.2728 and α_poly(1) = 3e-4 to 0 at
    e = TSUJI_ROOT ≈ 1.00065 (LAMMPS evaluates the polynomial on any input), so every α > 0 has one root
    in [−20, TSUJI_ROOT]: strong damping takes a negative input, damping weaker than α_poly(1) an input
    just above 1.  α = 0 is handled by the caller (``damping velocity`` with η = 0).
    """
    if not (math.isfinite(alpha) and alpha > 0):
        raise ValueError(f"alpha = {alpha}: must be a finite damping constant > 0")
    if alpha >= alpha_poly(_TSUJI_INPUT_MIN):
        raise SceneNotSupported(f"damping alpha = {alpha:.4g}: beyond alpha_poly(-20) = "
                                f"{alpha_poly(_TSUJI_INPUT_MIN):.3g}")
    return float(brentq(lambda e: alpha_poly(e) - alpha, _TSUJI_INPUT_MIN, TSUJI_ROOT, xtol=1e-15, rtol=1e-15))


@dataclass(frozen=True)
class PairCoeff:
    """The ``hertz/material ... tangential ...`` arguments of one material pair (see the module docstring)."""
    young: float                 #: E written to LAMMPS (chosen so that its K equals the reference (4/3)E*)
    damping_input: float         #: the Tsuji-fit input e_P (``tsuji``) or η = 0 (``velocity``)
    poisson: float
    damping_model: str           #: 'tsuji' | 'velocity'
    tangential_model: str        #: 'mindlin' (total) | 'mindlin/force' (incremental)
    kt: float                    #: k in k_t = k·√(R*δ): 8 G*
    ratio: float                 #: x_γt = C_t / C_n
    friction: float              #: μ
    limit_damping: bool          #: clamped end rule
    alpha: float                 #: the reference engine's Tsuji α this realizes

    def args(self, fmt=repr) -> str:
        """The text after ``pair_coeff i j`` (or after ``fix ... wall/gran granular``)."""
        s = (f"hertz/material {fmt(self.young)} {fmt(self.damping_input)} {fmt(self.poisson)} "
             f"damping {self.damping_model} tangential {self.tangential_model} {fmt(self.kt)} "
             f"{fmt(self.ratio)} {fmt(self.friction)}")
        return s + (" limit_damping" if self.limit_damping else "")

    def as_dict(self) -> dict:
        return asdict(self)


def pair_coeff(scene: Scene, a: Material, b: Material) -> PairCoeff:
    """Arguments that make LAMMPS realize the reference engine's a–b contact law (module docstring).

    E_in = 2(1−ν_in²)E* with ν_in = (ν_a + ν_b)/2 (LAMMPS' K = (4/3)E_in/(2(1−ν_in²)) = (4/3)E*);
    k = 8G*; damping input α_poly⁻¹(α) with α = alpha_from_restitution(e_ab, damping_end), or
    ``damping velocity`` η = 0 for an undamped pair; x = C_t/C_n; μ = the reference pair friction.
    """
    fx = scene.effects
    cm = scene.contact_model
    e_star, g_star = effective_young(a, b), effective_shear(a, b)
    nu = 0.5 * (a.poisson + b.poisson)
    young = 2.0 * (1.0 - nu * nu) * e_star
    e_pair = contact.pair_restitution(a.restitution, b.restitution)
    alpha = alpha_from_restitution(e_pair, cm.damping_end) if Effect.NORMAL_DAMPING in fx else 0.0
    if alpha > 0.0:
        damping_model, damping_input = "tsuji", tsuji_input(alpha)
    else:
        damping_model, damping_input = "velocity", 0.0
    spring = "mindlin" if cm.tangential_spring == "total" else "mindlin/force"
    ratio = cm.tangential_damping_ratio if Effect.TANGENTIAL_DAMPING in fx else 0.0
    mu = contact.pair_friction(a.friction, b.friction) if Effect.FRICTION in fx else 0.0
    return PairCoeff(young=young, damping_input=damping_input, poisson=nu, damping_model=damping_model,
                     tangential_model=spring, kt=8.0 * g_star, ratio=float(ratio), friction=float(mu),
                     limit_damping=cm.damping_end == "clamped" and alpha > 0.0, alpha=float(alpha))


def wall_coeff(coeff: PairCoeff) -> PairCoeff:
    """The ``fix wall/gran granular`` arguments for the contact law ``coeff`` (R* = r, m* = the grain's mass).

    fix_wall_gran.cpp stores K = (4/3)·E/(2(1−ν)) for hertz/material (not 2(1−ν²) as pair_granular), so
    E_wall = E_in·(1−ν) / (1−ν²) = E_in/(1+ν) gives the same K; k, damping and μ are taken as given.
    """
    return replace(coeff, young=coeff.young / (1.0 + coeff.poisson))


# ----------------------------------------------------------------------------------------- options
def unrealizable(scene: Scene) -> list[Deviation]:
    """The ContactModel options of ``scene`` LAMMPS cannot realize exactly (unexercised ones never listed)."""
    return resolve(scene, CAPABILITIES, engine=ENGINE, closest=True, label="LAMMPS")[1]


def closest_contact_model(scene: Scene, closest: bool = True) -> ContactModel:
    """The ContactModel LAMMPS runs: the requested one with an exercised elastic cap replaced by 'total'.
    UnrealizableOption instead when ``closest`` is False and an exercised option differs."""
    return resolve(scene, CAPABILITIES, engine=ENGINE, closest=closest, label="LAMMPS")[0]


def realized_contact_model(scene: Scene, *, closest: bool = False) -> tuple[dict, list[Deviation]]:
    """The contact model LAMMPS runs on ``scene``: (ContactModel fields, deviations), adapters.policy.realized_fields."""
    return realized_fields(scene, CAPABILITIES, engine=ENGINE, closest=closest, label="LAMMPS")


# ----------------------------------------------------------------------------------------- support
#: The torque arm of a plane contact (Result metadata ``plane_torque_arm``): fix_wall_gran.cpp's granular()
#: (LAMMPS 2021-22, the Debian build) applies ``torque -= radius*(n x F_t)``, the full radius r, where
#: pair_granular.cpp uses dist_to_contact = r - delta/2 as the reference engine does for both.  No keyword
#: selects it (later LAMMPS, granular_model.cpp, uses r - delta/2 for walls too).
PLANE_TORQUE_ARM = "radius"
PLANE_TORQUE_ARM_NOTE = ("plane contacts (fix wall/gran): torque arm r, not r - delta/2 (the reference engine's "
                         "and pair_granular's), so the sphere gets delta/2 x F_t more torque; fix wall/gran also "
                         "counts delta = 0 as a contact (its test is rsq > r^2), so a first touch exactly on a "
                         "step starts the spring one step early")


def plane_axis(normal: tuple[float, float, float]) -> int:
    """Index of the axis an axis-aligned plane normal points along; SceneNotSupported otherwise."""
    return _plane_axis(normal, "LAMMPS")


def known_differences(scene: Scene) -> list[str]:
    """Differences from the reference engine that no ContactModel option selects, for this scene (reported
    in metadata).  It acts through the tangential force only, so a frictionless scene has none.  (The
    contact-point velocity arm, the full radii here, is the ContactModel option ``velocity_arm``.)"""
    if Effect.FRICTION not in scene.effects:
        return []
    out = []
    if scene.planes:
        out.append(PLANE_TORQUE_ARM_NOTE)
    if scene.contact_model.tangential_spring == "total":
        out.append("the total-displacement history is rescaled to its length after the projection on the new "
                   "tangent plane (the reference engine only projects it): second order in the normal's "
                   "rotation per step (~1e-9 on the oblique impact)")
    return out


def check_supported(scene: Scene) -> None:
    """Raise SceneNotSupported (one line) for what this adapter cannot hold in LAMMPS."""
    mats = scene.materials
    for i, j in used_material_pairs(scene):
        pair_coeff(scene, mats[i], mats[j])           # raises for an unrealizable damping constant
    check_geometry(scene, "LAMMPS")
