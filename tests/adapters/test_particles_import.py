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


# ----------------------------------------------------------------------------------------------- what is not a particle
def _data(atoms: str, header: str = "2 atom types\n", sections: str = "") -> str:
    return ("title\n\n1 atoms\n" + header + "0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n\nAtoms\n\n" + atoms + "\n"
            + sections)


def test_length_unit_scales_positions_and_the_box_as_well_as_radii(tmp_path):
    """Every length is in length_unit: a reader that scaled radii only would leave centres 1000× outside the box."""
    m = read_lammps_data(DATA / "pile_liggghts.data")
    mm = read_lammps_data(DATA / "pile_liggghts.data", length_unit="mm")
    np.testing.assert_allclose(mm.positions, m.positions * 1e-3, rtol=1e-15)
    np.testing.assert_allclose(mm.radii, m.radii * 1e-3, rtol=1e-15)
    np.testing.assert_allclose(mm.box, np.asarray(m.box) * 1e-3, rtol=1e-15)
    lo, hi = np.asarray(mm.box)
    wrapped = mm.positions - np.floor((mm.positions - lo) / (hi - lo)) * (hi - lo)
    assert np.all((wrapped >= lo) & (wrapped <= hi))                  # the centres are where the box is
    y = read_yade_text(DATA / "pile_yade.txt")
    y_um = read_yade_text(DATA / "pile_yade.txt", length_unit="um")
    np.testing.assert_allclose(y_um.positions, y.positions * 1e-6, rtol=1e-15)
    np.testing.assert_allclose(y_um.radii, y.radii * 1e-6, rtol=1e-15)
    f = tmp_path / "p.csv"
    f.write_text("x,y,z,r\n10,20,30,2\n")
    np.testing.assert_allclose(read_csv(f, length_unit="cm").positions, [[0.1, 0.2, 0.3]])


@pytest.mark.parametrize("bad", ["nan", "inf", "1e30", "-3", "1.7", "0", "3"])
def test_lammps_atom_types_are_whole_numbers_within_the_headers_types(tmp_path, bad):
    f = tmp_path / "t.data"
    f.write_text(_data(f"1 {bad} 0.1 1000 0.5 0.5 0.5"))
    with pytest.raises(ParticleFileError, match=r"particle 1 type = .*: atom types .*whole numbers 1\.\.2\b") as err:
        read_lammps_data(f)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("bad", ["nan", "inf", "1e30", "-3", "1.7"])
def test_yade_matids_and_csv_types_are_whole_numbers_in_range(tmp_path, bad):
    y = tmp_path / "y.txt"
    y.write_text(f"#format x_y_z_r_matId\n0 0 0 1 {bad}\n")
    with pytest.raises(ParticleFileError, match=r"particle 1 matId = .*: matIds are whole numbers 0\.\.2147483647"):
        read_yade_text(y)
    c = tmp_path / "c.csv"
    c.write_text(f"x,y,z,r,kind\n0,0,0,1,{bad}\n")
    with pytest.raises(ParticleFileError, match=r"(particle 1 column kind = .*: types are whole numbers 0\.\.2147483647"
                                                r"|row 2 column kind = 'nan': must be a number)"):
        read_csv(c, {"type": "kind"})


def test_a_frozen_floor_type_cannot_silently_become_free(tmp_path):
    """NaN cast to int64 was −9.2e18: roles = {1: frozen} then matched nothing and the grain moved."""
    f = tmp_path / "t.data"
    f.write_text(_data("1 nan 0.1 1000 0.5 0.5 0.5", header="1 atom types\n"))
    with pytest.raises(ParticleFileError, match="particle 1 type = nan"):
        read_lammps_data(f).to_particles(roles={1: "frozen"})


@pytest.mark.parametrize("flags, match", [("1e15 0 0", r"image flags = \[1000000000000000\.0, 0\.0, 0\.0\]: are whole numbers with \|i\| <= 512"),
                                          ("0 0.5 0", r"image flags = \[0\.0, 0\.5, 0\.0\]"),
                                          ("0 0 nan", r"image flags"), ("513 0 0", r"\|i\| <= 512")])
def test_absurd_or_fractional_image_flags_are_refused(tmp_path, flags, match):
    f = tmp_path / "i.data"
    f.write_text(_data(f"1 1 0.1 1000 0.5 0.5 0.5 {flags}"))
    with pytest.raises(ParticleFileError, match=match):
        read_lammps_data(f)


def test_whole_image_flags_within_range_unwrap(tmp_path):
    f = tmp_path / "i.data"
    f.write_text(_data("1 1 0.1 1000 0.5 0.5 0.5 -512 3 0"))
    np.testing.assert_allclose(read_lammps_data(f).positions, [[-511.5, 3.5, 0.5]])


def test_a_second_section_of_the_same_name_is_refused(tmp_path):
    f = tmp_path / "d.data"
    f.write_text(_data("1 1 0.1 1000 0.5 0.5 0.5", sections="\nAtoms\n\n1 1 0.1 1000 0.2 0.2 0.2\n"))
    with pytest.raises(ParticleFileError, match=r"line 13 = 'Atoms': a second Atoms section \(the first is at line 9\)"):
        read_lammps_data(f)
    f.write_text(_data("1 1 0.1 1000 0.5 0.5 0.5", sections="\nVelocities\n\n1 0 0 0 0 0 0\n\nVelocities\n\n1 1 1 1 0 0 0\n"))
    with pytest.raises(ParticleFileError, match=r"a second Velocities section"):
        read_lammps_data(f)


@pytest.mark.parametrize("atoms, match", [("1.5 1 0.1 1000 0.5 0.5 0.5", "particle 1 id = 1.5"),
                                          ("1 1 0.1 nan 0.5 0.5 0.5", "particle 1 density = nan"),
                                          ("1 1 0.1 1000 500 0.5 0.5", "lies more than a box length outside")])
def test_ids_densities_and_centres_are_checked(tmp_path, atoms, match):
    f = tmp_path / "a.data"
    f.write_text(_data(atoms))
    with pytest.raises(ParticleFileError, match=match):
        read_lammps_data(f)


@pytest.mark.parametrize("reader", [read_lammps_data, read_yade_text, read_csv])
def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path, reader):
    import os
    import time

    fifo = tmp_path / "grains"
    os.mkfifo(fifo)
    start = time.monotonic()
    with pytest.raises(ParticleFileError, match=r"grains: file = 'a FIFO': must be a regular file"):
        reader(fifo)
    assert time.monotonic() - start < 5


def test_devices_and_pseudo_files_are_refused_before_reading():
    import tracemalloc

    tracemalloc.start()
    with pytest.raises(ParticleFileError, match=r"/dev/zero: file = 'a device': must be a regular file"):
        read_csv("/dev/zero")
    assert tracemalloc.get_traced_memory()[1] < 50e6            # nothing was read (the old reader took 2.46 GB)
    tracemalloc.stop()
    with pytest.raises(ParticleFileError, match=r"environ: file = 'empty': .*pseudo-file") as err:
        read_csv("/proc/self/environ")
    assert "PATH" not in str(err.value)


def test_a_file_over_the_size_limit_is_refused_unread(tmp_path, monkeypatch):
    import adapters.particles as particles

    f = tmp_path / "big.txt"
    f.write_text("#format x_y_z_r\n" + "0 0 0 1\n" * 100)
    monkeypatch.setattr(particles, "MAX_PARTICLE_FILE_BYTES", 500)
    with pytest.raises(ParticleFileError, match=r"big.txt: file = '816 bytes': a YADE textExt file holds at most 500 bytes"):
        read_yade_text(f)


def test_errors_quote_at_most_40_printable_characters_of_a_file(tmp_path):
    secret = "SECRET=" + "x" * 200 + "\x1b[2J"
    f = tmp_path / "s.txt"
    f.write_text(secret + "\n0 0 0 1\n")
    with pytest.raises(ParticleFileError) as err:
        read_yade_text(f)
    assert "x" * 41 not in str(err.value) and "\x1b" not in str(err.value)
    c = tmp_path / "c.csv"
    c.write_text(",".join(f"column{k}" for k in range(100)) + "\n" + ",".join("1" * 100) + "\n")
    with pytest.raises(ParticleFileError, match=r"the header has column0, .*\.\.\.$") as err:
        read_csv(c)
    assert "column99" not in str(err.value)
