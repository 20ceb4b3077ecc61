"""Particle import: files written by LIGGGHTS (write_data) and YADE (export.textExt), CSV with a column map."""
from pathlib import Path

import numpy as np
import pytest

from adapters.particles import ParticleFileError, read_csv, read_lammps_data, read_particles, read_yade_text
from adapters.scene import Role

DATA = Path(__file__).parent / "data" / "particles"


def test_liggghts_write_data_file_is_read_with_unwrapped_images_and_velocities():
    t = read_lammps_data(DATA / "pile_liggghts.data")
    assert len(t) == 24 and t.box == ((0.0, 0.0, 0.0), (0.1, 0.1, 0.2))
    assert t.types.tolist() == [2] * 16 + [1] * 8
    np.testing.assert_allclose(t.radii, [0.0125] * 16 + [0.01] * 8, rtol=1e-15)
    np.testing.assert_allclose(t.density, [2600.0] * 16 + [2500.0] * 8)
    # atom 17 was written wrapped at x = 0.025 with image flag 1: unwrapped x = 0.025 + 0.1
    np.testing.assert_allclose(t.positions[16], [0.125, 0.025, 0.04], rtol=1e-15)
    np.testing.assert_allclose(t.positions[17], [0.025, 0.075, 0.04], rtol=1e-15)
    np.testing.assert_allclose(t.velocities[16:], [[0.05, 0.0, -0.1]] * 8, rtol=1e-15)
    np.testing.assert_array_equal(t.velocities[:16], 0.0)


def test_roles_and_materials_come_from_the_type_map():
    p = read_lammps_data(DATA / "pile_liggghts.data").to_particles(roles={2: "frozen"}, materials={2: 1})
    assert p.role.tolist() == [Role.FROZEN] * 16 + [Role.FREE] * 8
    assert p.material.tolist() == [1] * 16 + [0] * 8


def test_a_type_map_naming_a_missing_type_or_role_is_refused():
    t = read_lammps_data(DATA / "pile_liggghts.data")
    with pytest.raises(ParticleFileError, match=r"pile_liggghts.data: roles\[3\] = 'frozen': types in the file are \[1, 2\]"):
        t.to_particles(roles={3: "frozen"})
    with pytest.raises(ParticleFileError, match=r"roles\[2\] = 'stuck': allowed: free, frozen, kinematic"):
        t.to_particles(roles={2: "stuck"})


def test_yade_textext_with_matid_is_read_as_types():
    t = read_yade_text(DATA / "pile_yade.txt")
    assert len(t) == 24 and t.box is None and t.density is None
    assert t.types.tolist() == [1] * 16 + [0] * 8
    np.testing.assert_allclose(t.positions[16], [0.025, 0.025, 0.04])
    np.testing.assert_allclose(t.radii[16:], 0.01)
    np.testing.assert_array_equal(t.velocities, 0.0)


def test_length_unit_scales_lengths_and_velocities(tmp_path):
    t = read_lammps_data(DATA / "pile_liggghts.data", length_unit="mm")
    np.testing.assert_allclose(t.radii[0], 0.0125e-3)
    np.testing.assert_allclose(t.velocities[16], [0.05e-3, 0.0, -0.1e-3])
    with pytest.raises(ParticleFileError, match=r"length_unit = 'inch': allowed: m, cm, mm, um"):
        read_yade_text(DATA / "pile_yade.txt", length_unit="inch")


def test_csv_with_a_column_map_and_units(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("X,Y,Z,diam,kind,wx,wy,wz\n10,20,30,4,1,0,0.5,0\n20,20,30,4,2,0,-0.5,0\n")
    t = read_csv(f, {"x": "X", "y": "Y", "z": "Z", "d": "diam", "type": "kind"}, length_unit="mm")
    np.testing.assert_allclose(t.positions, [[0.01, 0.02, 0.03], [0.02, 0.02, 0.03]])
    np.testing.assert_allclose(t.radii, [0.002, 0.002])
    assert t.types.tolist() == [1, 2]
    np.testing.assert_allclose(t.angular_velocities[:, 1], [0.5, -0.5])        # rad/s, not scaled
    np.testing.assert_array_equal(t.velocities, 0.0)
    partial = tmp_path / "q.csv"
    partial.write_text("x,y,z,r,wy\n0,0,0,1,0.5\n")
    with pytest.raises(ParticleFileError, match=r"columns = 'wx/wy/wz partly given': give all three or none"):
        read_csv(partial)
    with pytest.raises(ParticleFileError, match=r"p.csv: columns.r = 'radius': the header has X, Y, Z"):
        read_csv(f, {"x": "X", "y": "Y", "z": "Z", "r": "radius"})


@pytest.mark.parametrize("text, match", [
    ("title\n\n2 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n\nAtoms\n\n1 1 0.1 1000 0.5 0.5 0.5\n",
     "no zlo zhi line"),
    ("title\n\n2 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n\nAtoms\n\n1 1 0.1 1000 0.5 0.5 0.5\n",
     "Atoms = '1 rows': the header states 2 atoms"),
    ("title\n\n1 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n\nAtoms # atomic\n\n1 1 0.5 0.5 0.5\n",
     "allowed atom styles: granular, sphere"),
    ("title\n\n1 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n\nAtoms\n\n1 1 0.1 1000 0.5 0.5 0.5 0 0\n",
     "rows have 7 or 10 columns"),
    ("title\n\n1 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n\nAtoms\n\n1 1 -0.1 1000 0.5 0.5 0.5\n",
     "particle 1 radius = -0.05: must be finite and > 0"),
])
def test_bad_data_files_are_one_line_errors_naming_the_file(tmp_path, text, match):
    f = tmp_path / "bad.data"
    f.write_text(text)
    with pytest.raises(ParticleFileError, match=match) as err:
        read_lammps_data(f)
    assert str(err.value).startswith(str(f)) and "\n" not in str(err.value)


def test_bad_yade_header_and_format_name(tmp_path):
    f = tmp_path / "y.txt"
    f.write_text("#format x_y_z\n0 0 0\n")
    with pytest.raises(ParticleFileError, match=r"line 1 = '#format x_y_z': must be '#format x_y_z_r'"):
        read_yade_text(f)
    with pytest.raises(ParticleFileError, match=r"format = 'xyz': allowed: lammps-data, yade-text, csv"):
        read_particles(f, "xyz")


def test_round_trip_through_the_liggghts_adapters_data_file(tmp_path):
    """A LIGGGHTS-written file → Scene → the data file the LIGGGHTS adapter writes → the same particles."""
    from adapters.liggghts import inputs
    from adapters.scene import Domain, Material, Scene

    table = read_lammps_data(DATA / "pile_liggghts.data")
    mats = (Material(1e7, 0.3, 2500.0), Material(1e7, 0.3, 2600.0))
    scene = Scene(mats, table.to_particles(roles={2: "frozen"}, materials={2: 1}),
                  Domain(*table.box, periodic=(True, True, False)), dt=5e-5, duration=1e-3)
    written = tmp_path / "particles.data"
    written.write_text(inputs.data_file_text(scene, inputs.make_plan(scene)))
    again = read_lammps_data(written)
    np.testing.assert_array_equal(again.positions, scene.particles.positions)   # 17 digits, images unwrapped
    np.testing.assert_array_equal(again.radii, scene.particles.radii)
    np.testing.assert_array_equal(again.velocities[16:], scene.particles.velocities[16:])
    np.testing.assert_array_equal(again.density, table.density)
    assert again.box == table.box
