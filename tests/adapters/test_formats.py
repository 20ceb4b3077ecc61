"""adapters.formats: saved scenes validated on load like the constructor (Scene.save/Scene.load), and typed
errors that survive a process pool."""
from __future__ import annotations

import json

import numpy as np
import pytest

from adapters import files, formats
from adapters.scene import Domain, Material, Particles, Recording, Scene, SceneError


def small_scene() -> Scene:
    pos = np.array([[0.0, 0.0, 0.0], [0.0021, 0.0, 0.0]])
    return Scene((Material(1e7, 0.3, 2500.0, 0.8, 20.0),), Particles(pos, np.full(2, 1e-3)),
                 Domain((-0.01, -0.01, -0.01), (0.01, 0.01, 0.01), (False, True, False)), dt=1e-6, duration=1e-4,
                 recording=Recording(bodies=(0, 1), body_states=True), name="pair")


@pytest.fixture
def saved(tmp_path):
    scene = small_scene()
    scene.save(tmp_path / "s")
    return scene, tmp_path / "s"


def _edit(directory, change):
    meta = json.loads((directory / formats.SCENE_JSON).read_text())
    change(meta)
    (directory / formats.SCENE_JSON).write_text(json.dumps(meta))


def test_round_trip_keeps_the_content_hash_and_stores_it(saved):
    scene, d = saved
    assert json.loads((d / formats.SCENE_JSON).read_text())["content_hash"] == scene.content_hash
    assert Scene.load(d).content_hash == scene.content_hash
    assert not [p for p in d.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("change,field", [
    (lambda m: m.pop("dt"), r"^dt = 'missing'"),
    (lambda m: m.update(dt="1e-6"), r"^dt = '1e-6': must be a number"),
    (lambda m: m.update(allow_unstable_dt=1), r"^allow_unstable_dt = 1: must be true or false"),
    (lambda m: m["domain"].update(periodic=[0, 1, 0]), r"^domain\.periodic\[0\] = 0: must be a boolean"),
    (lambda m: m["recording"].update(body_states="yes"), r"^recording\.body_states = 'yes'"),
    (lambda m: m.update(particle_count=3), r"^particle_count = 3: .* holds 2 particles"),
    (lambda m: m["materials"][0].update(young=None), r"^materials\[0\]\.young = None: must be a number"),
    (lambda m: m.update(materials={}), r"^materials = \{\}: must be a list"),
    (lambda m: m.update(gravity=[0, 0]), r"^gravity = \[0, 0\]: must be 3 numbers"),
])
def test_a_damaged_field_is_a_scene_error_naming_it(saved, change, field):
    _, d = saved
    _edit(d, change)
    with pytest.raises(SceneError, match=field):
        Scene.load(d)


def test_an_edited_value_is_caught_by_the_stored_content_hash(saved):
    _, d = saved
    _edit(d, lambda m: m.update(duration=2e-4))       # valid, but not the scene that was saved
    with pytest.raises(SceneError, match=r"^content_hash = .*edited or damaged"):
        Scene.load(d)


def test_edited_particles_are_caught_by_the_stored_content_hash(saved):
    scene, d = saved
    arrays = dict(scene.particle_arrays())
    arrays["radii"] = arrays["radii"] * 1.01
    (d / formats.PARTICLES_NPZ).write_bytes(files.npz_bytes(arrays))
    with pytest.raises(SceneError, match="content_hash"):
        Scene.load(d)


@pytest.mark.parametrize("text,match", [("", "invalid JSON"), ('{"name": "pair", "dt"', "truncated"),
                                        ("[1, 2]", "must hold a JSON object")])
def test_truncated_or_non_object_json_is_a_scene_error(saved, text, match):
    _, d = saved
    (d / formats.SCENE_JSON).write_text(text)
    with pytest.raises(SceneError, match=match):
        Scene.load(d)


def test_missing_or_damaged_files_are_scene_errors(saved, tmp_path):
    _, d = saved
    (d / formats.PARTICLES_NPZ).write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(SceneError, match="particles.npz"):
        Scene.load(d)
    with pytest.raises(SceneError, match="scene.json"):
        Scene.load(tmp_path / "nowhere")


def test_a_scene_saved_without_a_hash_still_loads(saved):
    scene, d = saved
    _edit(d, lambda m: m.pop("content_hash"))
    assert Scene.load(d).content_hash == scene.content_hash


def test_typed_errors_survive_pickling_across_processes():
    """A worker's SceneError/EngineError arrives in the parent as the same typed one-line error."""
    import pickle
    from concurrent.futures import ProcessPoolExecutor

    from adapters.errors import EngineError, EngineTimeout, UnrealizableOption

    errors = [SceneError("material.friction_angle", 90.0, "allowed range is [0, 90) degrees"),
              EngineError("yade exited with status 1", "/tmp/w", "last line"),
              EngineTimeout("liggghts timed out after 2 s", "/tmp/w", "", timeout=2.0),
              UnrealizableOption("yade", "contact_model.damping_end", "free", "only clamped")]
    for exc in errors:
        back = pickle.loads(pickle.dumps(exc))
        assert type(back) is type(exc) and str(back) == str(exc)
    assert pickle.loads(pickle.dumps(errors[2])).timeout == 2.0
    with ProcessPoolExecutor(max_workers=1) as pool:
        with pytest.raises(SceneError, match=r"^material.friction_angle = 90.0: allowed range"):
            pool.submit(Material, 1e9, 0.3, 2700.0, 0.5, 90.0).result()


def test_a_particle_outside_the_domain_is_refused_by_constructor_and_load(saved):
    """50 m above the box on an open axis: refused (LIGGGHTS cannot start it; the others used to run it)."""
    scene, d = saved
    arrays = dict(scene.particle_arrays())
    pos = np.array(arrays["positions"])
    pos[1, 2] = 50.0
    with pytest.raises(SceneError, match=r"^particles.positions\[1\] = .*outside the domain along z"):
        Particles(pos, arrays["radii"]) and scene.with_changes(particles=Particles(pos, arrays["radii"]))
    arrays["positions"] = pos
    (d / formats.PARTICLES_NPZ).write_bytes(files.npz_bytes(arrays))
    with pytest.raises(SceneError, match="outside the domain"):
        Scene.load(d)
    # periodic axes hold unwrapped positions (continued runs): allowed there
    pos = np.array(scene.particles.positions)
    pos[:, 1] += 0.5
    assert scene.with_changes(particles=Particles(pos, scene.particles.radii)).particles.count == 2


def test_contact_point_options_round_trip_and_older_files_read_as_the_defaults(tmp_path):
    from adapters.scene import ContactModel
    scene = small_scene().with_changes(contact_model=ContactModel(velocity_arm="radius", twist_rotation=True))
    scene.save(tmp_path / "arm")
    back = Scene.load(tmp_path / "arm")
    assert back.contact_model == scene.contact_model and back.content_hash == scene.content_hash
    small_scene().save(tmp_path / "plain")         # written without the two options, as before they existed
    meta = json.loads((tmp_path / "plain" / formats.SCENE_JSON).read_text())
    assert "velocity_arm" not in meta["contact_model"]
    assert Scene.load(tmp_path / "plain").contact_model == ContactModel()
    meta["contact_model"]["twist_rotation"] = "no"
    (tmp_path / "plain" / formats.SCENE_JSON).write_text(json.dumps(meta))
    with pytest.raises(SceneError, match="contact_model.twist_rotation = 'no': must be true or false"):
        Scene.load(tmp_path / "plain")
