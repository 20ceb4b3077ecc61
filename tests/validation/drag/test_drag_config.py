"""``dragbench drag --config sweep.toml`` and ``--set FIELD=VALUE``: every DragSetup field reachable."""
import argparse
import dataclasses

import pytest

from validation import drag_cli
from validation.drag.presets import PRESETS
from validation.scene_file import SceneFileError


def parse(*argv):
    parser = argparse.ArgumentParser(prog="dragbench")
    drag_cli.register(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(["drag", *argv])


def spelled_out(name: str) -> str:
    """A sweep file that rebuilds preset ``name`` field by field on top of the ``paper`` preset."""
    target, paper = PRESETS[name], PRESETS["paper"]
    lines = ['preset = "paper"', "[setup]"]
    for f in dataclasses.fields(target):
        value = getattr(target, f.name)
        if f.name != "contact_model" and value != getattr(paper, f.name):
            lines.append(f"{f.name} = {value!r}" if not isinstance(value, str) else f'{f.name} = "{value}"')
    return "\n".join(lines) + "\n"


def test_config_reproduces_preset_paper_mini_exactly(tmp_path):
    path = tmp_path / "mini.toml"
    path.write_text(spelled_out("paper-mini") + '[grid]\nfroude = [0.2, 0.5, 1, 2, 4]\nfriction = [0, 15]\n')
    from_config = drag_cli.setups_from_args(parse("--config", str(path)))
    from_preset = drag_cli.setups_from_args(parse("--preset", "paper-mini", "--froude", "0.2,0.5,1,2,4",
                                                  "--friction", "0,15"))
    assert len(from_config) == 10 and from_config == from_preset
    assert [dataclasses.asdict(s) for s in from_config] == [dataclasses.asdict(s) for s in from_preset]


def test_config_plan_keys_equal_the_preset_plan_keys(tiny_cache, tmp_path):
    """The job keys plan() makes (bed, scene hash, engine identity, set-up) are the same both ways."""
    from validation.drag.sweep import plan

    path = tmp_path / "tiny.toml"
    path.write_text(spelled_out("ci-tiny") + "[grid]\nspeeds = [0.5, 1.0]\n")
    from_config = drag_cli.setups_from_args(parse("--config", str(path)))
    from_preset = drag_cli.setups_from_args(parse("--preset", "ci-tiny", "--speeds", "0.5,1"))
    keys = [j.key for j in plan(from_config, ["reference"], tmp_path / "a", tiny_cache)]
    assert keys == [j.key for j in plan(from_preset, ["reference"], tmp_path / "b", tiny_cache)]
    assert len(set(keys)) == 2


def test_set_reaches_a_field_no_flag_has():
    with pytest.raises(ValueError, match=r"^box_y = 0.5: the intruder \(R = 0.2\) must clear"):
        drag_cli.setups_from_args(parse("--preset", "paper-mini", "--radii", "0.2"))
    (s,) = drag_cli.setups_from_args(parse("--preset", "paper-mini", "--radii", "0.2", "--set", "box_y=1.0",
                                           "--set", "intruder_height=0.35", "--set", "contact_model.damping_end=free"))
    assert s.box_y == 1.0 and s.intruder_radius == 0.2 and s.contact_model.damping_end == "free"
    with pytest.raises(SceneFileError, match=r"^--set: box_z = 1: not a DragSetup field"):
        drag_cli.setups_from_args(parse("--set", "box_z=1"))


def test_flags_override_the_config_and_engines_come_from_it(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('preset = "ci-tiny"\nengines = ["yade"]\n[setup]\nseed = 5\n[grid]\nspeeds = [0.25]\n')
    (s,) = drag_cli.setups_from_args(parse("--config", str(path), "--speeds", "0.75"))
    assert s.speed == 0.75 and s.seed == 5
    assert drag_cli._with_config_engines(parse("--config", str(path))).engines == ["yade"]
    assert drag_cli._with_config_engines(parse("--config", str(path), "--engines", "reference")).engines == ["reference"]
    assert drag_cli._with_config_engines(parse()).engines == ["reference"]
