"""TOML scene and sweep files: what they build, and one-line errors naming the file, the key and the value."""
from pathlib import Path

import numpy as np
import pytest

from adapters.scene import Role
from validation.drag.presets import PRESETS
from validation.scene_file import (SceneFileError, apply_settings, load_scene_file, load_sweep_file,
                                   parse_setting)

DATA = Path(__file__).parent / "data"

SMALL = """
dt = 1e-5
duration = 1e-3
[[materials]]
young = 1e7
poisson = 0.3
density = 2500.0
[particles]
positions = [[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]]
radii = [0.01, 0.01]
[domain]
lower = [-1.0, -1.0, -1.0]
upper = [1.0, 1.0, 1.0]
"""


def write(tmp_path, text, name="scene.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_liggghts_pile_scene_imports_the_data_file_with_its_box_and_type_map():
    scene = load_scene_file(DATA / "pile_liggghts.toml")
    assert scene.name == "pile-liggghts" and scene.particles.count == 24
    assert scene.domain.lower == (0.0, 0.0, 0.0) and scene.domain.upper == (0.1, 0.1, 0.2)
    assert scene.domain.periodic == (True, True, False)
    assert scene.particles.role.tolist() == [Role.FROZEN] * 16 + [Role.FREE] * 8
    assert [m.name for m in scene.materials] == ["grain", "floor"]
    assert scene.contact_model.tangential_damping_ratio == 0.9075
    assert scene.recording.bodies == (16,) and scene.recording.snapshot_interval == 0.015
    np.testing.assert_allclose(scene.particles.positions[16], [0.125, 0.025, 0.04])


def test_yade_pile_scene_needs_and_takes_its_domain():
    scene = load_scene_file(DATA / "pile_yade.toml")
    assert scene.particles.material.tolist() == [1] * 16 + [0] * 8
    assert scene.domain.upper == (0.1, 0.1, 0.2)


def test_inline_particles_and_defaults(tmp_path):
    scene = load_scene_file(write(tmp_path, SMALL))
    assert scene.name == "scene" and scene.gravity == (0.0, 0.0, 0.0) and scene.n_steps == 100


@pytest.mark.parametrize("edit, match", [
    (("dt = 1e-5", "dt = '1e-5'"), r"scene.toml: dt = '1e-5': must be a number"),
    (("dt = 1e-5", "dtt = 1e-5"), r"scene.toml: dtt = 1e-05: unknown key; allowed: name, dt, duration"),
    (("young = 1e7", "young = -1e7"), r"scene.toml: material.young = -10000000.0: must be > 0"),
    (("poisson = 0.3", "poisson = 0.3\nhardness = 2"), r"materials\[0\].hardness = 2: unknown key"),
    (("lower = [-1.0, -1.0, -1.0]", "lower = [-1.0, -1.0]"), r"domain.lower = \[-1.0, -1.0\]: must be 3 numbers"),
    (("[domain]", "[contact_model]\ndamping_end = 'sticky'\n[domain]"),
     r"contact_model.damping_end = 'sticky': allowed: clamped, free"),
    (("radii = [0.01, 0.01]", "radii = [0.01, 0.01]\nformat = 'csv'"),
     r"particles.format = 'csv': applies to a particle file only"),
])
def test_bad_scene_files_name_the_file_the_key_and_the_value(tmp_path, edit, match):
    path = write(tmp_path, SMALL.replace(*edit))
    with pytest.raises(SceneFileError, match=match) as err:
        load_scene_file(path)
    assert str(err.value).startswith(str(path)) and "\n" not in str(err.value)


def test_a_data_file_density_that_disagrees_with_its_material_is_refused(tmp_path):
    text = (DATA / "pile_liggghts.toml").read_text().replace("materials = { 2 = 1 }", "materials = { 2 = 0 }")
    path = write(tmp_path, text.replace("../../adapters", str(DATA.parent.parent / "adapters")))
    with pytest.raises(SceneFileError, match=r"atom 1 density = 2600.0: must equal its material's density 2500"):
        load_scene_file(path)


def test_a_missing_domain_without_a_box_is_refused(tmp_path):
    text = (DATA / "pile_yade.toml").read_text()
    text = text.split("[domain]")[0] + "[recording]" + text.split("[recording]")[1]
    path = write(tmp_path, text.replace("../../adapters", str(DATA.parent.parent / "adapters")))
    with pytest.raises(SceneFileError, match=r"domain = 'missing': is required unless the particle file has a box"):
        load_scene_file(path)


# ----------------------------------------------------------------------------------------------- sweeps
def test_sweep_file_sets_any_field_and_the_grid(tmp_path):
    path = write(tmp_path, 'preset = "paper-mini"\nengines = ["reference", "yade"]\n[setup]\nbox_y = 0.6\nseed = 7\n'
                           '[setup.contact_model]\ndamping_end = "free"\n[grid]\nfroude = [0.5, 1]\n', "sweep.toml")
    sweep = load_sweep_file(path)
    assert sweep.base == PRESETS["paper-mini"].with_(box_y=0.6, seed=7,
                                                     contact_model=PRESETS["paper-mini"].contact_model.__class__(
                                                         damping_end="free"))
    assert sweep.froude == [0.5, 1.0] and sweep.speeds is None and sweep.engines == ["reference", "yade"]


@pytest.mark.parametrize("text, match", [
    ("[setup]\nbox_z = 1.0\n", r"sweep.toml: setup.box_z = 1.0: not a DragSetup field; fields: name, box_x"),
    ("[setup]\nseed = 1.5\n", r"setup.seed = 1.5: must be a whole number"),
    ("[setup]\nintruder_radius = 0.2\n", r"sweep.toml: setup.box_y = 0.4: the intruder \(R = 0.2\) must clear"),
    ("[setup.contact_model]\nspring = 'total'\n", r"setup.contact_model.spring = 'total': contact-model options"),
    ("preset = 'huge'\n", r"preset = 'huge': allowed: " + ", ".join(PRESETS)),
    ("engines = ['reference', 'abaqus']\n", r"engines = 'abaqus': allowed: reference, yade, liggghts, lammps"),
    ("[grid]\nfroude = [1]\nspeeds = [1]\n", r"grid.froude = \[1.0\]: give grid.froude or grid.speeds, not both"),
])
def test_bad_sweep_files_name_the_key(tmp_path, text, match):
    with pytest.raises(SceneFileError, match=match):
        load_sweep_file(write(tmp_path, text, "sweep.toml"))


def test_set_values_are_toml_or_bare_strings():
    assert parse_setting("box_y=0.6") == ("box_y", 0.6)
    assert parse_setting("contact_model.damping_end=free") == ("contact_model.damping_end", "free")
    assert parse_setting("seed = 3") == ("seed", 3)
    with pytest.raises(SceneFileError, match=r"^command line: --set = 'box_y': must be FIELD=VALUE"):
        parse_setting("box_y")
    base = PRESETS["ci-tiny"]
    assert apply_settings(base, {"box_y": 0.5, "contact_model.tangential_damping_ratio": 0.9}).box_y == 0.5
    with pytest.raises(SceneFileError, match=r"--set: box_y = 'wide': must be a number"):
        apply_settings(base, {"box_y": "wide"})


def test_every_drag_setup_field_is_reachable_by_set():
    import dataclasses

    base = PRESETS["paper-mini"]
    for f in dataclasses.fields(base):
        value = getattr(base, f.name)
        if f.name == "contact_model":
            for option in ("damping_end", "tangential_spring", "coulomb_cap", "tangential_damping_ratio"):
                key, parsed = parse_setting(f"contact_model.{option}={getattr(value, option)}")
                assert apply_settings(base, {key: parsed}) == base
            continue
        text = f'"{value}"' if isinstance(value, str) else repr(value)
        key, parsed = parse_setting(f"{f.name}={text}")
        assert apply_settings(base, {key: parsed}) == base, f.name
    assert apply_settings(base, {"seed": 11}).seed == 11


def test_a_csv_particle_file_with_a_column_map_and_units(tmp_path):
    (tmp_path / "grains.csv").write_text("X,Y,Z,diameter,kind\n0,0,0,20,1\n50,0,0,20,2\n")
    text = SMALL.replace("positions = [[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]]\nradii = [0.01, 0.01]",
                         'file = "grains.csv"\nformat = "csv"\nlength_unit = "mm"\n'
                         'columns = { x = "X", y = "Y", z = "Z", d = "diameter", type = "kind" }\n'
                         'roles = { 2 = "frozen" }')
    scene = load_scene_file(write(tmp_path, text))
    np.testing.assert_allclose(scene.particles.positions, [[0, 0, 0], [0.05, 0, 0]])
    np.testing.assert_allclose(scene.particles.radii, [0.01, 0.01])
    assert scene.particles.role.tolist() == [Role.FREE, Role.FROZEN]
    bad = write(tmp_path, text.replace('d = "diameter"', 'd = "diam"'), "bad.toml")
    with pytest.raises(SceneFileError, match=r"grains.csv: columns.d = 'diam': the header has X, Y, Z, diameter, kind"):
        load_scene_file(bad)


def test_scene_file_takes_the_contact_point_options(tmp_path):
    text = SMALL + "[contact_model]\nvelocity_arm = 'radius'\ntwist_rotation = true\n"
    cm = load_scene_file(write(tmp_path, text)).contact_model
    assert (cm.velocity_arm, cm.twist_rotation) == ("radius", True)
    with pytest.raises(SceneFileError, match="twist_rotation"):
        load_scene_file(write(tmp_path, SMALL + "[contact_model]\ntwist_rotation = 'yes'\n"))


# ----------------------------------------------------------------------------------------------- limits and types
def test_a_particle_file_outside_the_scene_files_directory_is_refused_unread(tmp_path, monkeypatch):
    """Neither /proc/self/environ nor ../../etc/passwd is read, so no error can quote their first line."""
    import adapters.particles as particles

    opened = []
    real = particles.read_text_file
    monkeypatch.setattr(particles, "read_text_file", lambda path, *a, **k: opened.append(path) or real(path, *a, **k))
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    (tmp_path / "outside.txt").write_text("#format x_y_z_r\n0 0 0 0.01\n")
    (scenes / "link.txt").symlink_to(tmp_path / "outside.txt")
    for name, fmt in (("/proc/self/environ", "csv"), ("../../../../etc/passwd", "yade-text"), ("../outside.txt", "yade-text"),
                      ("link.txt", "yade-text"), (str(tmp_path / "outside.txt"), "yade-text")):
        text = SMALL.split("[particles]")[0] + f'[particles]\nfile = "{name}"\nformat = "{fmt}"\n' + SMALL.split("radii = [0.01, 0.01]\n")[1]
        with pytest.raises(SceneFileError, match=r"particles.file = .*: resolves to .*, outside the scene file's directory "
                                                 r".*; set particles.allow_outside_dir = true") as err:
            load_scene_file(write(scenes, text))
        assert "root:" not in str(err.value) and "PATH=" not in str(err.value) and "\n" not in str(err.value)
    assert opened == []
    allowed = SMALL.split("[particles]")[0] + ('[particles]\nfile = "../outside.txt"\nformat = "yade-text"\n'
                                              'allow_outside_dir = true\n') + SMALL.split("radii = [0.01, 0.01]\n")[1]
    assert load_scene_file(write(scenes, allowed)).particles.count == 1
    environ = allowed.replace("../outside.txt", "/proc/self/environ").replace("yade-text", "csv")
    with pytest.raises(SceneFileError, match=r"environ: file = 'empty': .*pseudo-file") as err:
        load_scene_file(write(scenes, environ))             # allowed outside, a pseudo-file is still refused
    assert "PATH=" not in str(err.value)


def test_fifos_devices_and_oversized_scene_files_are_refused_without_hanging(tmp_path, monkeypatch):
    import os

    import validation.scene_file as scene_file

    fifo = tmp_path / "scene.toml"
    os.mkfifo(fifo)
    with pytest.raises(SceneFileError, match=r"scene.toml: file = 'a FIFO': must be a regular file \(TOML file\)"):
        load_scene_file(fifo)
    data = tmp_path / "grains.csv"
    os.mkfifo(data)
    text = SMALL.split("[particles]")[0] + '[particles]\nfile = "grains.csv"\nformat = "csv"\n' + SMALL.split("radii = [0.01, 0.01]\n")[1]
    with pytest.raises(SceneFileError, match=r"grains.csv: file = 'a FIFO': must be a regular file"):
        load_scene_file(write(tmp_path, text, "s.toml"))
    zero = SMALL.split("[particles]")[0] + '[particles]\nfile = "/dev/zero"\nformat = "csv"\nallow_outside_dir = true\n' \
        + SMALL.split("radii = [0.01, 0.01]\n")[1]
    with pytest.raises(SceneFileError, match=r"/dev/zero: file = 'a device'"):
        load_scene_file(write(tmp_path, zero, "z.toml"))
    assert scene_file.MAX_TOML_BYTES == 16 * 2**20
    monkeypatch.setattr(scene_file, "MAX_TOML_BYTES", 200)
    big = write(tmp_path, SMALL + "#" * 300 + "\n", "big.toml")
    with pytest.raises(SceneFileError, match=r"big.toml: file = '\d+ bytes': a TOML file holds at most 200 bytes"):
        load_scene_file(big)


@pytest.mark.parametrize("edit, match", [
    (lambda t: "a = " + "[" * 5000 + "]" * 5000 + "\n", r"scene.toml: file = 'nested too deeply'"),
    (lambda t: t + "[recording]\nbodies = [{a = 1}]\n", r"scene.toml: recording.bodies\[0\] = \{'a': 1\}: must be a whole number"),
    (lambda t: t + "[recording]\nbodies = 3\n", r"scene.toml: recording.bodies = 3: must be a list"),
    (lambda t: t.replace("young = 1e7\npoisson = 0.3\ndensity = 2500.0\n", ""),
     r"scene.toml: materials\[0\].young = 'missing': is required"),
    (lambda t: t.replace("young = 1e7\n", ""), r"scene.toml: materials\[0\].young = 'missing': is required"),
    (lambda t: t.replace("radii = [0.01, 0.01]", "radii = [0.01, {a = 1}]"), r"particles.radii\[1\] = \{'a': 1\}: must be a number"),
    (lambda t: t.replace("positions = [[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]]", "positions = [[0.0, 0.0], [0.05, 0.0, 0.0]]"),
     r"particles.positions\[0\] = \[0.0, 0.0\]: must be 3 numbers"),
    (lambda t: t.replace("dt = 1e-5", "dt = 1e-300"),
     r"scene.toml: dt = 1e-300: duration 0.001 s / dt = 1e\+297 steps exceeds the cap of 1e\+09 steps per run"),
    (lambda t: t.replace("dt = 1e-5", "dt = 1e-5\nallow_long_run = 1"), r"allow_long_run = 1: must be true or false"),
    (lambda t: t + "[recording]\nsnapshot_interval = 4e-6\n",
     r"recording.snapshot_interval = 4e-06: must be 0 \(none\) or at least dt/2 = 5e-06 s"),
])
def test_type_depth_and_limit_errors_are_one_line_naming_the_file_and_key(tmp_path, edit, match):
    with pytest.raises(SceneFileError, match=match) as err:
        load_scene_file(write(tmp_path, edit(SMALL)))
    assert "\n" not in str(err.value)


def test_a_long_run_is_taken_when_the_file_or_the_caller_allows_it(tmp_path):
    from adapters.scene import MAX_STEPS

    long = SMALL.replace("dt = 1e-5", "dt = 1e-14")            # 1e11 steps
    with pytest.raises(SceneFileError, match="cap of 1e"):
        load_scene_file(write(tmp_path, long))
    scene = load_scene_file(write(tmp_path, long.replace("dt = 1e-14", "dt = 1e-14\nallow_long_run = true")))
    assert scene.allow_long_run and scene.n_steps > MAX_STEPS
    assert load_scene_file(write(tmp_path, long), allow_long_run=True).allow_long_run
    again = scene.save(tmp_path / "saved")
    from adapters.scene import Scene

    assert Scene.load(again.parent if again.is_file() else again).allow_long_run
    # a scene that does not set it hashes as before (the key is written only when set)
    plain = load_scene_file(write(tmp_path, SMALL))
    assert "allow_long_run" not in plain.to_dict()
    assert plain.content_hash != plain.with_changes(allow_long_run=True).content_hash


@pytest.mark.parametrize("key", ["speeds", "froude", "radii", "friction"])
@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_a_sweep_grid_with_a_non_finite_number_is_refused_naming_the_file_and_key(tmp_path, key, value):
    path = write(tmp_path, f"[grid]\n{key} = [0.2, {value}]\n", "sweep.toml")
    with pytest.raises(SceneFileError, match=rf"sweep.toml: grid.{key} = \[0.2, {value.replace('+', '')}\]: must be finite numbers"):
        load_sweep_file(path)


@pytest.mark.parametrize("content, fmt", [("SECRET=hunter2\n0 0 0 0.01\n", "yade-text"),
                                          ("#format x_y_z_r\n0 0 0 SECRET=hunter2\n", "yade-text"),
                                          ("SECRET=hunter2,b\n1,2\n", "csv"),
                                          ("title\n\n1 atoms\n9SECRET=hunter2 atom types\n", "lammps-data")])
def test_errors_on_a_file_outside_the_scene_files_directory_quote_none_of_it(tmp_path, content, fmt):
    """Allowed with allow_outside_dir, such a file (e.g. one under /etc) is read, but no error echoes it;
    the same file inside the directory is quoted (40 characters at most)."""
    from adapters.particles import NOT_QUOTED

    scenes = tmp_path / "scenes"
    scenes.mkdir()
    for where, name, flag in ((tmp_path, "../secret.txt", "allow_outside_dir = true\n"), (scenes, "secret.txt", "")):
        (where / "secret.txt").write_text(content)
        text = SMALL.split("[particles]")[0] + f'[particles]\nfile = "{name}"\nformat = "{fmt}"\n{flag}' \
            + SMALL.split("radii = [0.01, 0.01]\n")[1]
        with pytest.raises(SceneFileError) as err:
            load_scene_file(write(scenes, text))
        message = str(err.value)
        assert "\n" not in message and "secret.txt" in message
        if where is tmp_path:
            assert "SECRET" not in message and "hunter2" not in message and NOT_QUOTED in message
        else:
            assert "SECRET" in message and NOT_QUOTED not in message


def test_inline_roles_take_the_names_the_file_form_takes(tmp_path):
    scene = load_scene_file(write(tmp_path, SMALL.replace("radii = [0.01, 0.01]",
                                                          'radii = [0.01, 0.01]\nrole = ["frozen", "free"]')))
    assert scene.particles.role.tolist() == [Role.FROZEN, Role.FREE]
    numbers = load_scene_file(write(tmp_path, SMALL.replace("radii = [0.01, 0.01]", "radii = [0.01, 0.01]\nrole = [2, 0]")))
    assert numbers.particles.role.tolist() == [Role.KINEMATIC, Role.FREE]


@pytest.mark.parametrize("role", ['["free", "stuck"]', '["free", 7]', '["free", true]'])
def test_a_bad_inline_role_lists_every_allowed_value(tmp_path, role):
    with pytest.raises(SceneFileError, match=r"particles.role\[1\] = .*: allowed: \"free\" \(0\), \"frozen\" \(1\), "
                                             r"\"kinematic\" \(2\)$") as err:
        load_scene_file(write(tmp_path, SMALL.replace("radii = [0.01, 0.01]", f"radii = [0.01, 0.01]\nrole = {role}")))
    assert "int64" not in str(err.value)


def test_fixes_are_phrased_as_a_scene_file_sets_them(tmp_path):
    unstable = SMALL.replace("dt = 1e-5", "dt = 1e-2").replace("duration = 1e-3", "duration = 1e-1")
    with pytest.raises(SceneFileError, match=r"set allow_unstable_dt = true to run it anyway") as err:
        load_scene_file(write(tmp_path, unstable))
    assert "=True" not in str(err.value)
    with pytest.raises(SceneFileError, match=r"set allow_long_run = true to run it anyway"):
        load_scene_file(write(tmp_path, SMALL.replace("dt = 1e-5", "dt = 1e-14")))
