"""Engine policy shared by the adapters: which contact-model options an engine realizes, what it runs
instead, and the effective moduli its parameter mappings start from.

:func:`resolve` is the one rule: for each :class:`~adapters.scene.ContactModel` option the scene's physics
exercises (its :class:`OptionCapability.exercised_by` effect is in ``scene.effects``), a requested value
the engine cannot realize is either refused (:class:`~adapters.errors.UnrealizableOption`) or, with
``closest``, replaced by the closest realizable value and recorded as a :class:`~adapters.base.Deviation`.
Options the scene does not exercise are realized trivially (kept as requested).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable, Union

from reference_engine import contact

from .base import Deviation
from .errors import UnrealizableOption
from .scene import ContactModel, Effect, Material, Scene

__all__ = ["OptionCapability", "Capabilities", "resolve", "realized_fields", "effective_young",
           "effective_shear", "DivergenceLimits", "divergence_limits", "initial_elastic_energy"]

Realizable = Union[tuple, Callable[[Scene], tuple], None]


@dataclass(frozen=True)
class OptionCapability:
    """What an engine realizes for one ContactModel option.

    ``realizable``: the values it runs exactly — a tuple, a function of the scene giving them (e.g.
    per-material damping ratios), or None for any value.  ``candidates``: what the closest option is chosen
    from when the request is not realizable (default: ``realizable``) — the first for a categorical option,
    the nearest for a numeric one.  ``exercised_by``: the scene effect that makes the option matter.
    ``reason``: why other values cannot run (a string, or a function of the candidates).  ``tolerance``: a
    numeric request within this of a realizable value is that value (no deviation).
    """
    realizable: Realizable
    exercised_by: Effect
    reason: Union[str, Callable[[tuple], str]]
    tolerance: float = 0.0
    candidates: Realizable = None

    def values(self, scene: Scene) -> tuple | None:
        return self.realizable(scene) if callable(self.realizable) else self.realizable

    def stand_ins(self, scene: Scene) -> tuple | None:
        if self.candidates is None:
            return self.values(scene)
        return self.candidates(scene) if callable(self.candidates) else self.candidates

    def why(self, values: tuple | None) -> str:
        return self.reason(values) if callable(self.reason) else self.reason


Capabilities = dict  #: option name → OptionCapability


def _numeric(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _closest(requested, values: tuple, candidates: tuple, tolerance: float):
    """(realized value, exact?) for ``requested``: a realizable value within ``tolerance`` (numeric) or
    equal (categorical), else the nearest (numeric) or first (categorical) of ``candidates``."""
    if _numeric(requested):
        best = min(values, key=lambda v: abs(float(v) - float(requested)))
        if abs(float(best) - float(requested)) <= tolerance:
            return best, True
        return min(candidates, key=lambda v: abs(float(v) - float(requested))), False
    if requested in values:
        return requested, True
    return candidates[0], False


def resolve(scene: Scene, capabilities: Capabilities, *, engine: str, closest: bool = False,
            label: str | None = None) -> tuple[ContactModel, list[Deviation]]:
    """(the ContactModel the engine runs, the deviations from the requested one) for ``scene``.

    Raises UnrealizableOption for the first exercised option the engine cannot realize unless ``closest``.
    ``engine`` names it in errors; ``label`` (default ``engine.upper()``) in deviation descriptions.
    """
    cm = scene.contact_model
    effects = scene.effects
    realized: dict = {}
    deviations: list[Deviation] = []
    for option, cap in capabilities.items():
        requested = getattr(cm, option)
        values = cap.values(scene)
        if cap.exercised_by not in effects or values is None:
            continue
        candidates = tuple(cap.stand_ins(scene))
        value, exact = _closest(requested, tuple(values), candidates, cap.tolerance)
        realized[option] = value
        if exact:
            continue
        reason = cap.why(candidates)
        if not closest:
            raise UnrealizableOption(engine, f"contact_model.{option}", requested, f"{reason}; closest is {value!r}")
        deviations.append(Deviation(option, requested, value, reason, label if label is not None else engine.upper()))
    return dataclasses.replace(cm, **realized), deviations


def realized_fields(scene: Scene, capabilities: Capabilities, *, engine: str, closest: bool = False,
                    label: str | None = None) -> tuple[dict, list[Deviation]]:
    """The contact model an engine runs on ``scene`` — "realized": the requested ContactModel with each option
    the scene exercises set to what the engine can do (options the scene does not exercise kept as
    requested) — as (ContactModel fields, the deviations from the request); UnrealizableOption instead when
    ``closest`` is False and an exercised option differs (:func:`resolve`).  Every adapter's
    ``realized_contact_model`` is this with its own capabilities; the fields are metadata['contact_model']."""
    realized, deviations = resolve(scene, capabilities, engine=engine, closest=closest, label=label)
    return realized.to_dict(), deviations


def effective_young(a: Material, b: Material) -> float:
    """E* = 1 / ((1−ν_a²)/E_a + (1−ν_b²)/E_b) of two materials (reference_engine.contact.effective_young)."""
    return float(contact.effective_young(float(a.young), float(a.poisson), float(b.young), float(b.poisson)))


def effective_shear(a: Material, b: Material) -> float:
    """G* = 1 / (2(2−ν_a)(1+ν_a)/E_a + 2(2−ν_b)(1+ν_b)/E_b) (reference_engine.contact.effective_shear)."""
    return float(contact.effective_shear(float(a.young), float(a.poisson), float(b.young), float(b.poisson)))


# ----------------------------------------------------------------------------------------------- divergence
@dataclass(frozen=True)
class DivergenceLimits:
    """When an engine ends a run as diverged (checked every ``every`` steps): the kinetic energy of all
    bodies above ``kinetic_energy`` [J] or not finite, or an overlap above ``overlap_fraction`` of the
    smaller radius."""
    kinetic_energy: float
    overlap_fraction: float
    every: int


DIVERGENCE_FACTOR = 100.0       #: margin on the energy a run can reach physically
DIVERGENCE_OVERLAP = 0.5        #: Hertz contacts of a stable run stay at a few % of r
DIVERGENCE_EVERY = 100          #: fewest steps between checks (each is one KE sum and one overlap maximum)


def initial_elastic_energy(scene: Scene) -> float:
    """Hertz elastic energy stored in the scene's initial overlaps [J]: Σ (8/15) E* √R* δ^{5/2} over
    grain pairs (R* = r_i r_j/(r_i + r_j), minimum image on periodic axes) and grain–plane contacts (R* = r)."""
    import numpy as np

    from .scene import near_pairs

    p = scene.particles
    mats = scene.materials
    e_star = {}

    def pair_modulus(a: int, b: int) -> float:
        key = (min(a, b), max(a, b))
        if key not in e_star:
            e_star[key] = effective_young(mats[key[0]], mats[key[1]])
        return e_star[key]

    energy = 0.0
    i, j, dist = near_pairs(p.positions, p.radii, scene.domain)
    delta = p.radii[i] + p.radii[j] - dist
    for a, b, d in zip(i[delta > 0], j[delta > 0], delta[delta > 0]):
        r_star = p.radii[a] * p.radii[b] / (p.radii[a] + p.radii[b])
        energy += 8.0 / 15.0 * pair_modulus(int(p.material[a]), int(p.material[b])) * np.sqrt(r_star) * d ** 2.5
    for plane in scene.planes:
        gap = (p.positions - np.asarray(plane.point)) @ np.asarray(plane.normal)
        depth = p.radii - gap
        for a in np.flatnonzero(depth > 0):
            energy += (8.0 / 15.0 * pair_modulus(int(p.material[a]), plane.material) * np.sqrt(p.radii[a])
                       * depth[a] ** 2.5)
    return float(energy)


def divergence_limits(scene: Scene) -> DivergenceLimits:
    """The blow-up limits of ``scene``: DIVERGENCE_FACTOR × an upper bound on the kinetic energy it can
    physically reach,

        E = KE(0) + M_free |g| (L_g + 2 r_max) + ½ M_free (2 v_kin)² + U_elastic(0),

    the initial kinetic energy of every body, the potential energy of the free grains falling through the
    domain along gravity, what kinematic bodies moving at up to v_kin can give them (a grain struck by a
    body at v rebounds at most at 2v), and the elastic energy of the initial overlaps
    (:func:`initial_elastic_energy`).  Checked every max(DIVERGENCE_EVERY, n_steps/1000) steps.
    """
    import math

    import numpy as np

    from .scene import Role

    p = scene.particles
    dens = np.array([m.density for m in scene.materials])[p.material]
    mass = 4.0 / 3.0 * math.pi * p.radii ** 3 * dens
    inertia = 0.4 * mass * p.radii ** 2
    ke0 = float(np.sum(0.5 * mass * np.sum(p.velocities ** 2, axis=1)
                       + 0.5 * inertia * np.sum(p.angular_velocities ** 2, axis=1)))
    free = p.role == Role.FREE
    m_free = float(mass[free].sum())
    g = np.asarray(scene.gravity)
    axis = int(np.argmax(np.abs(g)))
    fall = float(np.linalg.norm(g)) * (float(scene.domain.lengths[axis]) + 2 * float(p.radii.max()))
    kin = p.role == Role.KINEMATIC
    v_kin = float(np.max(np.linalg.norm(p.velocities[kin], axis=1))) if kin.any() else 0.0
    bound = ke0 + m_free * fall + 0.5 * m_free * (2 * v_kin) ** 2 + initial_elastic_energy(scene)
    every = max(DIVERGENCE_EVERY, -(-scene.n_steps // 1000))
    return DivergenceLimits(DIVERGENCE_FACTOR * bound, DIVERGENCE_OVERLAP, every)
