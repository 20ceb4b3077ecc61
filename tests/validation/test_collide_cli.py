"""``dragbench collide`` and ``dragbench engines`` through validation.cli.main."""
from __future__ import annotations

import json
import math

import pytest

from adapters import ENGINE_NAMES

from validation.cli import main
from validation.collisions import CollisionSpec
from validation.theory import hertz_impact

OUTCOME_KEYS = {"peak_force", "max_overlap", "contact_time", "restitution"}


def run_cli(capsys, *argv):
    try:
        rc = main(list(argv))
    except SystemExit as exc:        # argparse refused a value (its one-line error, status 2)
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture
def collide(capsys, tmp_path):
    """Run ``dragbench collide ARGS --out TMP``; (status, stdout, stderr)."""
    def run(*argv):
        return run_cli(capsys, "collide", *argv, "--out", str(tmp_path / "collide"))
    return run


def test_collide_json_prints_one_object_with_the_keys(collide):
    rc, out, _ = collide("--json", "--steps-per-contact", "50")
    assert rc == 0
    assert len(out.splitlines()) == 1
    data = json.loads(out)
    assert OUTCOME_KEYS <= set(data) and data["engine"] == "reference" and data["partner"] == "sphere"
    assert "plane_material" not in data and "tangential_restitution" not in data
    h = CollisionSpec().hertz()
    assert data["peak_force"] == pytest.approx(h.peak_force, rel=1e-3)
    assert data["max_overlap"] == pytest.approx(h.max_overlap, rel=1e-3)
    assert data["contact_time"] == pytest.approx(h.contact_time, rel=1e-3)
    assert data["restitution"] == pytest.approx(1.0, abs=5e-4)
    assert data["hertz"]["peak_force"] == pytest.approx(h.peak_force, rel=1e-12)


def rigid_plane_closed_form(young=1e9, poisson=0.3, density=2700.0, radius=0.025, speed=0.5):
    """Hertz impact on a rigid plane: E* = E/(1 − ν²), R* = r, m* = m (Chung & Ooi 2011, test 2)."""
    mass = 4.0 / 3.0 * math.pi * radius ** 3 * density
    return hertz_impact(young / (1.0 - poisson ** 2), radius, mass, speed)


@pytest.mark.parametrize("engine", ["reference", pytest.param("yade", marks=pytest.mark.yade),
                                    pytest.param("liggghts", marks=pytest.mark.liggghts)])
def test_plane_impact_is_on_a_rigid_plane_by_default(collide, engine):
    """The default plane is rigid: peak force, overlap and contact time of the rigid-plane closed form within
    2e-3 (a plane given the grain's material, or the engine ignoring the plane's own material, peaks 24 % low
    and stays in contact 32 % long)."""
    rc, out, err = collide("--json", "--engine", engine, "--plane", "--steps-per-contact", "100")
    assert rc == 0, err
    data = json.loads(out)
    assert data["plane_material"] == "rigid" and data["plane_young_factor"] == 1e6
    h = rigid_plane_closed_form()
    for q in ("peak_force", "max_overlap", "contact_time"):
        assert data[q] == pytest.approx(getattr(h, q), rel=2e-3), q
    assert data["restitution"] == pytest.approx(1.0, abs=3e-3)


def test_plane_of_the_grain_material_halves_e_star(collide):
    rc, out, _ = collide("--json", "--plane", "--plane-material", "grain", "--steps-per-contact", "50")
    assert rc == 0
    data = json.loads(out)
    assert data["plane_material"] == "grain" and data["plane_young_factor"] == 1.0
    mass = 4.0 / 3.0 * math.pi * 0.025 ** 3 * 2700.0
    h = hertz_impact(1e9 / (2 * (1 - 0.3 ** 2)), 0.025, mass, 0.5)
    assert data["hertz"]["e_star"] == pytest.approx(1e9 / (2 * (1 - 0.3 ** 2)), rel=1e-12)
    assert data["peak_force"] == pytest.approx(h.peak_force, rel=1e-3)
    assert data["peak_force"] < 0.8 * rigid_plane_closed_form().peak_force


def test_human_output_says_which_plane_material_ran(collide):
    rc, out, _ = collide("--plane", "--steps-per-contact", "50")
    assert rc == 0 and "plane material: rigid (E = 1e+06 × the grain's)" in out
    rc, out, _ = collide("--plane", "--plane-material", "grain", "--steps-per-contact", "50")
    assert rc == 0 and "plane material: grain (E = 1 × the grain's)" in out


def test_collide_json_oblique_adds_the_tangential_keys(collide):
    rc, out, _ = collide("--json", "--plane", "--angle", "45", "--friction-angle", "15",
                         "--restitution", "0.5", "--steps-per-contact", "50")
    assert rc == 0
    data = json.loads(out)
    tangential = {"tangential_restitution", "angular_velocity", "rebound_angle"}
    assert OUTCOME_KEYS | tangential <= set(data)
    assert data["restitution"] == pytest.approx(0.5, abs=3e-3)
    assert 0 < data["tangential_restitution"] < 1 and data["angular_velocity"] < 0
    assert all(math.isfinite(data[k]) for k in OUTCOME_KEYS | tangential)


def test_collide_options_reach_the_engine(capsys, tmp_path):
    rc, out, _ = run_cli(capsys, "collide", "--json", "--radius", "0.01", "--radius2", "0.02", "--speed", "1.0",
                         "--young", "5e8", "--poisson", "0.25", "--density", "1500", "--precision", "float32",
                         "--steps-per-contact", "50", "--out", str(tmp_path))
    assert rc == 0
    spec = CollisionSpec(young=5e8, poisson=0.25, density=1500, radius=0.01, radius2=0.02, speed=1.0)
    assert json.loads(out)["peak_force"] == pytest.approx(spec.hertz().peak_force, rel=2e-3)
    assert (tmp_path / "scene" / "scene.json").exists()


def test_collide_human_output(collide):
    rc, out, _ = collide("--steps-per-contact", "50", "--frozen-partner")
    assert rc == 0
    assert "elastic Hertz" in out and "peak_force" in out and "reference" in out


@pytest.mark.parametrize("argv,flag", [
    (["--poisson", "0.7"], "--poisson"),
    (["--young", "-1"], "--young"),
    (["--young", "1e300"], "--young"),
    (["--density", "nan"], "--density"),
    (["--restitution", "0"], "--restitution"),
    (["--friction-angle", "90"], "--friction-angle"),
    (["--speed", "-1"], "--speed"),
    (["--angle", "95"], "--angle"),
    (["--radius", "0"], "--radius"),
    (["--radius", "1e-300"], "--radius"),
    (["--radius2", "inf"], "--radius2"),
    (["--steps-per-contact", "2"], "--steps-per-contact"),
    (["--steps-per-contact", "1e12"], "--steps-per-contact"),
    (["--tangential-damping-ratio", "-1"], "--tangential-damping-ratio"),
    (["--precision", "float16"], "--precision"),
    (["--plane-material", "grain"], "--plane-material"),
    (["--dt", "nan"], "--dt"),
    (["--dt", "0.001"], "--dt"),                # above the p-wave bound (3.5e-5 s)
    (["--dt", "1e-15"], "--dt"),                # 2e12 steps
    (["--timeout", "nan"], "--timeout"),
    (["--timeout", "-1"], "--timeout"),
    (["--timeout", "inf"], "--timeout"),
    (["--threads", "0"], "--threads"),
    (["--mpi-ranks", "2"], "--mpi-ranks"),      # the reference engine takes no MPI ranks
])
def test_bad_input_exits_2_with_one_line_naming_the_flag(collide, tmp_path, argv, flag):
    """Each value is checked against the flag the user typed before a Scene is built (a NaN --dt once
    surfaced as particles.positions[1, 0])."""
    rc, out, err = collide("--json", *argv)
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("dragbench collide: error: ") and flag in lines[0] and argv[1] in lines[0]
    assert not any((tmp_path / "collide").rglob("*")), "an engine ran"


def test_an_explicit_dt_above_the_stability_bound_runs_with_allow_unstable_dt(collide):
    from adapters.scene import pwave_time_step
    import numpy as np

    spec = CollisionSpec(young=1e9, poisson=0.3, density=2700, radius=0.025)
    bound = pwave_time_step([spec.material], np.array([0.025]), np.array([0]))
    dt = 1.5 * bound
    rc, _, err = collide("--json", "--dt", f"{dt!r}")
    assert rc == 2 and "p-wave stability bound" in err and "--allow-unstable-dt" in err
    rc, out, _ = collide("--json", "--dt", f"{dt!r}", "--allow-unstable-dt")
    assert rc == 0 and json.loads(out)["dt"] == pytest.approx(dt)


def test_argparse_rejects_unknown_choices_with_status_2_in_one_line(capsys):
    with pytest.raises(SystemExit) as info:
        main(["collide", "--damping-end", "sticky"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--damping-end" in err and "clamped" in err


def test_engines_json_lists_every_engine_one_line_each(capsys):
    rc, out, _ = run_cli(capsys, "engines", "--json")
    rows = {r["engine"]: r for r in map(json.loads, out.splitlines())}
    assert set(rows) == set(ENGINE_NAMES)
    ref = rows["reference"]
    assert ref["available"] is True and ref["precisions"] == ["float64", "float32"] and ref["version"]
    assert ref["binary"] == ""                 # in-process
    assert all(set(r) == {"engine", "available", "binary", "version", "precisions", "reason"} for r in rows.values())
    assert rc == (0 if all(r["available"] for r in rows.values()) else 1)


def test_engines_table_has_a_header_and_one_row_per_engine(capsys):
    rc, out, _ = run_cli(capsys, "engines")
    lines = out.splitlines()
    assert lines[0].split() == ["engine", "available", "binary", "version", "precisions"]
    assert [line.split()[0] for line in lines[1:]] == list(ENGINE_NAMES)
    assert "(in-process)" in lines[1]


def test_closest_is_accepted_by_the_reference_engine(collide):
    """The reference engine realizes every option exactly, so --closest changes nothing (it used to crash)."""
    rc, out, err = collide("--json", "--closest", "--steps-per-contact", "50")
    assert rc == 0, err
    assert json.loads(out)["restitution"] == pytest.approx(1.0, abs=5e-4)


def test_an_option_the_engine_does_not_take_is_one_line_exit_2(collide):
    rc, out, err = collide("--json", "--engine", "liggghts", "--precision", "float32")
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "precision = 'float32'" in lines[0], err


def test_engines_table_shows_a_missing_binary_and_why(capsys, monkeypatch, tmp_path):
    missing = tmp_path / "no-such-liggghts"
    monkeypatch.setenv("DRAGBENCH_LIGGGHTS", str(missing))
    rc, out, err = run_cli(capsys, "engines")
    row = next(line for line in out.splitlines() if line.startswith("liggghts"))
    assert rc == 1 and row.split()[1:3] == ["no", str(missing)]
    assert err.startswith("liggghts: ") and "not found" in err


def test_collide_snapshots_exports_the_impact_for_paraview_and_ovito(tmp_path, capsys):
    import importlib.util
    from pathlib import Path

    pytest.importorskip("vtkmodules", reason="pip install vtk (the test extra)")
    spec = importlib.util.spec_from_file_location("particle_readers",
                                                  Path(__file__).parents[1] / "adapters" / "particle_readers.py")
    readers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(readers)
    out = tmp_path / "c"
    assert main(["collide", "--engine", "reference", "--snapshots", "2e-4", "--out", str(out), "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    series = readers.read_pvd(out / "particles" / "reference.pvd")
    assert len(series) == len([f for f in record["files"] if f.endswith(".vtu")]) >= 3
    assert [frame["step"] for _, frame in series] == sorted(frame["step"] for _, frame in series)
    radius = CollisionSpec().radius
    assert series[0][1]["radius"].tolist() == [radius, radius]
    # the spheres approach, touch (one contact each) at some frame and separate
    assert max(frame["contacts"].max() for _, frame in series) == 1
    assert main(["collide", "--engine", "reference", "--snapshots", "0", "--out", str(out)]) == 2


def test_velocity_arm_and_twist_flags_reach_the_scene(collide, tmp_path):
    """--velocity-arm radius changes the spin an oblique impact leaves (the contact point's velocity with the
    full radius), and both options are stored in the scene the run saves."""
    from adapters.scene import Scene

    oblique = ("--json", "--angle", "30", "--friction-angle", "16.7", "--restitution", "0.5",
               "--steps-per-contact", "50")
    rc, out, _ = collide(*oblique)
    assert rc == 0
    deformed = json.loads(out)
    rc, out, _ = collide(*oblique, "--velocity-arm", "radius", "--twist-rotation")
    assert rc == 0
    radius = json.loads(out)
    assert radius["angular_velocity"] != pytest.approx(deformed["angular_velocity"], rel=1e-4)
    assert radius["restitution"] == pytest.approx(deformed["restitution"], rel=1e-4)     # normal: barely
    cm = Scene.load(tmp_path / "collide" / "scene").contact_model
    assert (cm.velocity_arm, cm.twist_rotation) == ("radius", True)


def test_an_unknown_velocity_arm_is_one_line_exit_2(capsys):
    with pytest.raises(SystemExit) as info:
        main(["collide", "--velocity-arm", "full"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--velocity-arm" in err and "radius" in err
