"""``dragbench collide`` and ``dragbench engines`` through validation.cli.main."""
from __future__ import annotations

import json
import math

import pytest

from validation.cli import main
from validation.collisions import CollisionSpec


def run_cli(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_collide_json_prints_one_object_with_the_keys(capsys):
    rc, out, _ = run_cli(capsys, "collide", "--json", "--steps-per-contact", "50")
    assert rc == 0
    data = json.loads(out)
    assert set(data) == {"peak_force", "max_overlap", "contact_time", "restitution"}
    h = CollisionSpec().hertz()
    assert data["peak_force"] == pytest.approx(h.peak_force, rel=1e-3)
    assert data["max_overlap"] == pytest.approx(h.max_overlap, rel=1e-3)
    assert data["contact_time"] == pytest.approx(h.contact_time, rel=1e-3)
    assert data["restitution"] == pytest.approx(1.0, abs=5e-4)


def test_collide_json_oblique_adds_the_tangential_keys(capsys):
    rc, out, _ = run_cli(capsys, "collide", "--json", "--plane", "--angle", "45", "--friction-angle", "15",
                         "--restitution", "0.5", "--steps-per-contact", "50")
    assert rc == 0
    data = json.loads(out)
    assert set(data) == {"peak_force", "max_overlap", "contact_time", "restitution", "tangential_restitution",
                         "angular_velocity", "rebound_angle"}
    assert data["restitution"] == pytest.approx(0.5, abs=3e-3)
    assert 0 < data["tangential_restitution"] < 1 and data["angular_velocity"] < 0
    assert all(math.isfinite(v) for v in data.values())


def test_collide_options_reach_the_engine(capsys, tmp_path):
    rc, out, _ = run_cli(capsys, "collide", "--json", "--radius", "0.01", "--radius2", "0.02", "--speed", "1.0",
                         "--young", "5e8", "--poisson", "0.25", "--density", "1500", "--precision", "float32",
                         "--steps-per-contact", "50", "--workdir", str(tmp_path))
    assert rc == 0
    spec = CollisionSpec(young=5e8, poisson=0.25, density=1500, radius=0.01, radius2=0.02, speed=1.0)
    assert json.loads(out)["peak_force"] == pytest.approx(spec.hertz().peak_force, rel=2e-3)
    assert (tmp_path / "scene" / "scene.json").exists()


def test_collide_human_output(capsys):
    rc, out, _ = run_cli(capsys, "collide", "--steps-per-contact", "50", "--frozen-partner")
    assert rc == 0
    assert "elastic Hertz" in out and "peak_force" in out and "reference" in out


@pytest.mark.parametrize("argv,field_name", [
    (["--poisson", "0.7"], "material.poisson"),
    (["--young", "-1"], "material.young"),
    (["--restitution", "0"], "material.restitution"),
    (["--friction-angle", "90"], "material.friction_angle"),
    (["--speed", "-1"], "speed"),
    (["--angle", "95"], "angle"),
    (["--radius", "0"], "radius"),
    (["--steps-per-contact", "2"], "steps_per_contact"),
    (["--tangential-damping-ratio", "-1"], "contact_model.tangential_damping_ratio"),
    (["--precision", "float16"], "precision"),
])
def test_bad_input_exits_2_with_one_line_naming_the_field(capsys, argv, field_name):
    rc, out, err = run_cli(capsys, "collide", "--json", *argv)
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("dragbench collide: error: ") and f"{field_name} = " in lines[0]


def test_argparse_rejects_unknown_choices_with_status_2(capsys):
    with pytest.raises(SystemExit) as info:
        main(["collide", "--damping-end", "sticky"])
    assert info.value.code == 2
    assert "--damping-end" in capsys.readouterr().err


def test_engines_json_lists_the_reference_engine(capsys):
    rc, out, _ = run_cli(capsys, "engines", "--json")
    rows = {r["engine"]: r for r in json.loads(out)}
    assert set(rows) == {"reference", "yade", "liggghts"}
    ref = rows["reference"]
    assert ref["available"] is True and ref["precisions"] == ["float64", "float32"] and ref["version"]
    assert rc == (0 if all(r["available"] for r in rows.values()) else 1)


def test_closest_is_accepted_by_the_reference_engine(capsys):
    """The reference engine realizes every option exactly, so --closest changes nothing (it used to crash)."""
    rc, out, err = run_cli(capsys, "collide", "--json", "--closest", "--steps-per-contact", "50")
    assert rc == 0, err
    assert json.loads(out)["restitution"] == pytest.approx(1.0, abs=5e-4)


def test_an_option_the_engine_does_not_take_is_one_line_exit_2(capsys):
    rc, out, err = run_cli(capsys, "collide", "--json", "--engine", "liggghts", "--precision", "float32")
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "precision = 'float32'" in lines[0], err
