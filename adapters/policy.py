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

__all__ = ["OptionCapability", "Capabilities", "resolve", "describe_capabilities", "effective_young",
           "effective_shear"]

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


def describe_capabilities(capabilities: Capabilities) -> dict[str, str]:
    """A readable summary per option (for ``dragbench engines`` and docs): the realizable values or 'any'."""
    out = {}
    for option, cap in capabilities.items():
        if cap.realizable is None:
            out[option] = "any"
        elif callable(cap.realizable):
            out[option] = cap.why(()) if callable(cap.reason) else "scene-dependent"
        else:
            out[option] = ", ".join(map(str, cap.realizable))
    return out


def effective_young(a: Material, b: Material) -> float:
    """E* = 1 / ((1−ν_a²)/E_a + (1−ν_b²)/E_b) of two materials (reference_engine.contact.effective_young)."""
    return float(contact.effective_young(float(a.young), float(a.poisson), float(b.young), float(b.poisson)))


def effective_shear(a: Material, b: Material) -> float:
    """G* = 1 / (2(2−ν_a)(1+ν_a)/E_a + 2(2−ν_b)(1+ν_b)/E_b) (reference_engine.contact.effective_shear)."""
    return float(contact.effective_shear(float(a.young), float(a.poisson), float(b.young), float(b.poisson)))
