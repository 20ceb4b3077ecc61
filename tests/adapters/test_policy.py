"""adapters.policy.resolve: the one rule for realizing contact-model options, for every engine."""
from __future__ import annotations

import numpy as np
import pytest

from adapters.errors import UnrealizableOption
from adapters.liggghts import mapping as lmap
from adapters.policy import OptionCapability, effective_shear, effective_young, resolve
from adapters.scene import ContactModel, Domain, Effect, Material, Particles, Scene
from adapters.yade import mapping as ymap
from reference_engine import contact

CAPS = {
    "damping_end": OptionCapability(("clamped",), Effect.NORMAL_DAMPING, "only clamped"),
    "tangential_damping_ratio": OptionCapability((0.0, 0.5), Effect.TANGENTIAL_DAMPING,
                                                 lambda values: f"only {values}", tolerance=1e-3,
                                                 candidates=(0.0, 0.5, 0.9)),
}


def pair(material: Material, cm: ContactModel) -> Scene:
    return Scene((material,), Particles(np.array([[0, 0, 0], [0.0021, 0, 0]]), np.full(2, 1e-3)),
                 Domain((-0.01,) * 3, (0.01,) * 3), dt=1e-6, duration=1e-4, contact_model=cm)


DAMPED = Material(1e7, 0.3, 2500.0, restitution=0.5, friction_angle=20.0)
ELASTIC = Material(1e7, 0.3, 2500.0)


def test_realizable_request_has_no_deviation():
    cm, devs = resolve(pair(DAMPED, ContactModel("clamped", tangential_damping_ratio=0.5004)), CAPS, engine="x")
    assert devs == [] and cm.tangential_damping_ratio == 0.5          # within tolerance: the realizable value


def test_unrealizable_request_is_refused_with_the_closest_named():
    with pytest.raises(UnrealizableOption, match=r"x cannot realize contact_model.damping_end = 'free': only "
                                                 r"clamped; closest is 'clamped'"):
        resolve(pair(DAMPED, ContactModel("free")), CAPS, engine="x")


def test_closest_runs_the_nearest_candidate_and_records_it():
    cm, devs = resolve(pair(DAMPED, ContactModel("free", tangential_damping_ratio=0.8)), CAPS, engine="x",
                       closest=True)
    assert (cm.damping_end, cm.tangential_damping_ratio) == ("clamped", 0.9)
    assert [(d.option, d.requested, d.realized) for d in devs] == [("damping_end", "free", "clamped"),
                                                                   ("tangential_damping_ratio", 0.8, 0.9)]
    assert "X ran 0.9" in devs[1].describe() and "only (0.0, 0.5, 0.9)" in devs[1].describe()


def test_an_option_the_scene_does_not_exercise_is_kept_as_requested():
    cm, devs = resolve(pair(ELASTIC, ContactModel("free", tangential_damping_ratio=0.8)), CAPS, engine="x")
    assert devs == [] and cm == ContactModel("free", tangential_damping_ratio=0.8)


@pytest.mark.parametrize("mapping,name", [(ymap, "YADE"), (lmap, "LIGGGHTS")])
def test_both_mappings_resolve_through_the_policy(mapping, name):
    scene = pair(DAMPED, ContactModel("free", "total", "total", 0.3))
    devs = mapping.unrealizable(scene)
    assert devs and all(f"{name} ran" in d.describe() for d in devs)
    assert devs == resolve(scene, mapping.CAPABILITIES, engine=name.lower(), closest=True, label=name)[1]


def test_effective_moduli_are_the_reference_engines():
    a, b = Material(1e9, 0.3, 2700.0), Material(2e11, 0.28, 7800.0)
    assert effective_young(a, b) == contact.effective_young(1e9, 0.3, 2e11, 0.28)
    assert effective_shear(a, b) == contact.effective_shear(1e9, 0.3, 2e11, 0.28)
    assert ymap.effective_young is effective_young and lmap.effective_shear is effective_shear


def test_divergence_limit_is_a_hundred_times_the_energy_a_scene_can_reach():
    from adapters.policy import DIVERGENCE_FACTOR, divergence_limits, initial_elastic_energy

    r, m = 1e-3, 2500.0 * 4 / 3 * np.pi * 1e-9
    moving = Scene((ELASTIC,), Particles(np.array([[0, 0, 0], [0.0021, 0, 0]]), np.full(2, r),
                                         velocities=np.array([[1.0, 0, 0], [0, 0, 0]])),
                   Domain((-0.01,) * 3, (0.01,) * 3), dt=1e-6, duration=1e-4)
    assert initial_elastic_energy(moving) == 0.0
    assert divergence_limits(moving).kinetic_energy == pytest.approx(DIVERGENCE_FACTOR * 0.5 * m * 1.0)
    delta = 1e-5
    pressed = moving.with_changes(particles=Particles(np.array([[0, 0, 0], [2 * r - delta, 0, 0]]), np.full(2, r)))
    e_star = effective_young(ELASTIC, ELASTIC)
    assert initial_elastic_energy(pressed) == pytest.approx(8 / 15 * e_star * np.sqrt(r / 2) * delta ** 2.5, rel=1e-9)
    assert divergence_limits(moving.with_changes(duration=1.0)).every == 1000     # at most 1000 checks a run
