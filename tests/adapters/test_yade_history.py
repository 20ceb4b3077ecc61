"""YADE branches from a reference-engine state with its springs: the hand-over file (pure) and, in real YADE
runs of two spheres (or a sphere and a plane) under load, the forces of the steps after the hand-over
against the reference engine's own next steps (adapters/yade/params.py history_arrays, driver.py
preset_history).  Each YADE run takes about a second."""
from __future__ import annotations

import copy
import dataclasses
import hashlib

import numpy as np
import pytest

from adapters.errors import EngineError
from adapters.reference import ReferenceEngine, scene_at
from adapters.scene import ContactModel, Domain, Material, Particles, Plane, Recording, Scene
from adapters.yade import YadeEngine
from adapters.yade.params import FILES, encode_history, history_arrays, history_entry

E, NU, RHO, R, DT = 1e9, 0.3, 2700.0, 0.025, 2e-6
GRAIN = Material(E, NU, RHO, restitution=0.5, friction_angle=30.0)


def probe(plane: bool = False, twist: bool = False, steps: int = 40, model: ContactModel | None = None,
          ratio: float = 1.0) -> Scene:
    """Two spheres pressed together (or one against a plane x = R − 10 µm), spinning about the normal (x)
    and about z, so the spring loads and the twist of ScGeom::rotate acts; every step sampled."""
    rec = Recording(bodies=(0,) if plane else (0, 1), body_states=True)
    common = dict(materials=(GRAIN,), dt=DT, duration=steps * DT, recording=rec, name="probe",
                  contact_model=model or ContactModel(twist_rotation=twist, tangential_damping_ratio=ratio), domain=Domain((-1, -1, -1), (1, 1, 1)),
                  allow_unstable_dt=True, max_initial_overlap=0.01)
    if plane:
        p = Particles([[0, 0, 0]], [R], velocities=[[0.05, 0.2, 0]], angular_velocities=[[30.0, 0, 0]])
        return Scene(particles=p, planes=(Plane((R - 1e-5, 0, 0), (-1, 0, 0), material=0),), **common)
    p = Particles([[0, 0, 0], [2 * R - 1e-5, 0, 0]], [R, R], velocities=[[0.05, 0, 0], [-0.05, 0, 0]],
                  angular_velocities=[[30.0, 0, 40.0], [0, 10.0, -20.0]])
    return Scene(particles=p, **common)


@pytest.fixture(scope="module")
def states(tmp_path_factory):
    """{"pair" | "plane": the reference engine's RunState 20 steps into the probe, springs loaded}."""
    out = {}
    for kind in ("pair", "plane"):
        scene = probe() if kind == "pair" else probe(True, ratio=0.0)
        _, kept = ReferenceEngine(progress=False).run_from(scene, tmp_path_factory.mktemp(kind), keep_steps=[20])
        out[kind] = kept[20]
    return out


# ----------------------------------------------------------------------------------------- the file (pure)
def test_hand_over_names_each_spring_by_yade_ids_with_the_force_on_b(states):
    pair, plane = states["pair"], states["plane"]
    arrays = history_arrays(probe(), pair)
    assert arrays["ids"].tolist() == [[0, 1]]                      # pair (i, j): the spring is the force on j
    assert arrays["shear"] == pytest.approx(np.asarray(pair.history), abs=0)
    assert np.abs(arrays["shear"]).max() > 1.0                     # a loaded spring (≈ 7 N), not a fresh one
    assert arrays["force"] == pytest.approx(np.asarray(pair.force), abs=0)
    assert arrays["torque"] == pytest.approx(np.asarray(pair.torque), abs=0)
    walls = history_arrays(probe(plane=True, ratio=0.0), plane)
    assert walls["ids"].tolist() == [[0, 1]]                       # grain 0 against plane 0 = YADE body N + 0
    assert walls["shear"] == pytest.approx(np.asarray(plane.plane_history), abs=0)
    apart = dataclasses.replace(pair, history=np.zeros_like(pair.history))
    assert history_arrays(probe(), apart)["ids"].shape == (0, 2)  # a forgotten (zero) spring is not handed over
    data = encode_history(arrays)
    entry = history_entry(data, arrays)
    assert entry == {"file": FILES["history"], "sha256": hashlib.sha256(data).hexdigest(), "springs": 1, "bodies": 2}


def test_hand_over_refuses_a_state_of_other_particles_or_a_displacement_spring(states):
    with pytest.raises(ValueError, match="tangential_spring = 'total'"):
        history_arrays(probe(model=ContactModel(tangential_spring="total")), states["pair"])
    with pytest.raises(ValueError, match="the scene has 1 particles"):
        history_arrays(probe(plane=True), states["pair"])
    with pytest.raises(ValueError, match="keep_steps"):
        YadeEngine().run_from(probe(), "unused", start=states["pair"], keep_steps=[3])


# ----------------------------------------------------------------------------------------- real YADE runs
def _forces(result, bodies):
    ts = result.timeseries
    return np.array([[ts[f"f{c}_{b}"].to_numpy() for c in "xyz"] for b in bodies])   # (bodies, 3, steps)


@pytest.mark.yade
def test_preset_springs_give_the_reference_engines_next_forces(states, tmp_path):
    """Two spheres: after the hand-over YADE's forces are the reference engine's (twist on, YADE's model)
    to round-off while the normal has not turned (steps 1–2), then within the O(φ²) by which the two codes'
    rules of turning a spring into a new tangent plane differ (φ ≈ 3e-7 rad per step here); without the
    springs they differ by several times the force."""
    state = states["pair"]
    ref, _ = ReferenceEngine(progress=False).run_from(scene_at(probe(twist=True, steps=5), state), tmp_path / "r",
                                                      start=state)
    yade = YadeEngine()
    carried, _ = yade.run_from(scene_at(probe(steps=5), state), tmp_path / "y", start=state)
    reset = yade.run(scene_at(probe(steps=5), state), tmp_path / "z")
    a, b, z = (_forces(r, (0, 1)) for r in (ref, carried, reset))
    scale = np.abs(a).max()
    assert np.abs(b - a)[..., :2].max() <= 2e-15 * scale
    assert np.abs(b - a).max() <= 1e-11 * scale
    assert np.abs(z - a)[..., 0].max() >= 1.0 * scale
    assert "history: preset 1 springs" in (tmp_path / "y" / FILES["log"]).read_text()


@pytest.mark.yade
def test_preset_wall_spring_gives_the_reference_engines_next_force(states, tmp_path):
    """A sphere sliding on a plane (no tangential damping): the wall's spring, signed for YADE's (wall,
    sphere) order, gives the reference engine's next normal force to round-off and its tangential force to
    within the sphere–wall difference of one spring increment, which both codes show without springs too
    (2.4e-4 of −k_t v_t Δt here, measured); without the spring the force is off by a third."""
    state = states["plane"]
    ref = ReferenceEngine(progress=False)
    a = _forces(ref.run_from(scene_at(probe(True, True, 5, ratio=0.0), state), tmp_path / "r", start=state)[0], (0,))
    fresh = _forces(ref.run(scene_at(probe(True, True, 5, ratio=0.0), state), tmp_path / "f"), (0,))
    yade = YadeEngine()
    b = _forces(yade.run_from(scene_at(probe(True, steps=5, ratio=0.0), state), tmp_path / "y", start=state)[0], (0,))
    z = _forces(yade.run(scene_at(probe(True, steps=5, ratio=0.0), state), tmp_path / "z"), (0,))
    scale = np.abs(a).max()
    assert np.abs(b - a)[0, 0].max() <= 1e-14 * scale                    # normal force: the same δ and v_n
    increment = abs(fresh[0, 1, 0])                                       # one step's spring from zero
    assert abs(b[0, 1, 0] - a[0, 1, 0]) <= 5e-4 * increment
    assert np.abs(z - a)[0, 1, 0] >= 0.2 * scale


@pytest.mark.yade
def test_driver_refuses_a_damaged_or_unplaced_hand_over(states, tmp_path):
    yade = YadeEngine()
    scene = scene_at(probe(steps=2), states["pair"])
    runner = copy.copy(yade)                                       # as run_from sets it up, input written by hand
    runner._start = states["pair"]
    runner.write_input(scene, tmp_path)
    path = tmp_path / FILES["history"]
    data = bytearray(path.read_bytes())
    data[-9] ^= 1                                                  # one bit of the last array flipped
    path.write_bytes(bytes(data))
    with pytest.raises(EngineError):
        runner.execute(scene, tmp_path)
    assert "SHA-256 differs" in (tmp_path / FILES["log"]).read_text()
    # a spring handed over for two spheres that do not touch in the scene: refused, never dropped
    far = scene.particles.positions.copy()
    far[1, 0] += 0.01
    apart = scene.with_changes(particles=dataclasses.replace(scene.particles, positions=far))
    with pytest.raises(EngineError, match="did not finish|yade"):
        yade.run_from(apart, tmp_path / "apart", start=states["pair"])
    assert "have no YADE contact" in (tmp_path / "apart" / FILES["log"]).read_text()
