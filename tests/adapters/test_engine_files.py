"""What reaches an engine's files, and how they are written.

- names never reach an engine file: the LAMMPS/LIGGGHTS data-file title is ``dragbench <content hash>``, the
  input script's comment carries no name, YADE's params.json no name or material name;
- a LAMMPS-family log that reports a triclinic box, or other bounds than the scene's domain, is refused
  (EngineInputMismatch), read from the stored real logs of tests/adapters/data/lammps_family/ (made by
  make_triclinic_logs.py there) and injected into real runs;
- work directories a previous run prepared are emptied before a run without following symlinks, any other
  non-empty folder is refused (adapters.files.fresh_workdir), and inputs, logs and figures are written atomically
  or with O_NOFOLLOW: a symlink planted at any of their names never redirects a write to its target;
- YADE's driver keeps its work directory off sys.path (real YADE runs with planted modules:
  tests/adapters/test_yade_engine.py).
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from adapters import get_engine
from adapters.base import run_logged
from adapters.errors import EngineInputMismatch
from adapters.files import WORKDIR_MARK, WorkdirNotFresh, fresh_workdir, open_nofollow, write_figure
from adapters.lammps_family import inputs, outputs, parse
from adapters.scene import Material, SceneError
from lammps_family import LAMMPS, LIGGGHTS

DATA = Path(__file__).parent / "data" / "lammps_family"
#: the scene name of issue-style input: a newline, then a header line that makes the data file's box triclinic
TILT_NAME = "grain\n0.03 0 0 xy xz yz\n#"

FAMILY = [pytest.param(LIGGGHTS, marks=pytest.mark.liggghts), pytest.param(LAMMPS, marks=pytest.mark.lammps)]


def outside_file(tmp_path: Path, text: str = "precious\n") -> Path:
    path = tmp_path / "outside" / "precious.txt"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


# ----------------------------------------------------------------------------------------- names
def test_the_data_file_title_and_script_carry_no_name():
    scene = LIGGGHTS.scene().with_changes(name="bed 1.5+x_y-z")
    for name in ("liggghts", "lammps"):
        engine = get_engine(name)
        plan = engine.inputs.make_plan(scene, None)
        data = engine.inputs.data_file_text(scene, plan)
        script = engine.inputs.input_script(scene, plan)
        assert data.splitlines()[0] == f"dragbench {scene.content_hash}" == inputs.data_title(scene)
        assert data.splitlines()[1] == ""                        # the header starts on the third line
        assert "bed 1.5" not in data and "bed 1.5" not in script
        comment = "LIGGGHTS 3.8.0" if name == "liggghts" else "LAMMPS pair_style granular"
        assert script.splitlines()[0] == f"# dragbench -> {comment}: scene {scene.content_hash}"


def test_yade_params_carry_no_scene_or_material_name():
    from adapters.yade.params import build_params

    scene = LIGGGHTS.scene().with_changes(name="bed-7",
                                          materials=(Material(1e9, 0.3, 2700.0, restitution=0.5, name="glass beads"),))
    params, _, _ = build_params(scene, closest=True)
    text = json.dumps(params)
    assert "bed-7" not in text and "glass beads" not in text
    assert [m["label"] for m in params["materials"]] == ["material0"]
    assert params["scene_hash"] == scene.content_hash


def test_the_issue_name_is_refused_where_the_scene_is_built():
    with pytest.raises(SceneError, match=r"^name = 'grain\\n0\.03 0 0 xy xz yz\\n#': must be 1-64 characters"):
        LIGGGHTS.scene().with_changes(name=TILT_NAME)


@pytest.mark.parametrize("key, value, field", [("name", TILT_NAME, "name"), ("name", "x" * 300, "name"),
                                               ("materials_name", "glass\nbeads", "material.name")])
def test_a_scene_file_with_the_issue_name_is_refused_in_one_line(tmp_path, key, value, field):
    """issue row 1 (and LIGGGHTS' 256-byte title: a 300-character name): the scene file is refused as it is
    read, one line naming the field."""
    from validation.scene_file import load_scene_file

    source = Path(__file__).parents[1] / "validation" / "data" / "pile_liggghts.toml"
    lines = source.read_text().splitlines()
    target = 'name = "pile-liggghts"' if key == "name" else 'name = "grain"'
    lines[lines.index(target)] = f"name = {json.dumps(value)}"
    lines[lines.index('file = "../../adapters/data/particles/pile_liggghts.data"')] = 'file = "pile.data"'
    (tmp_path / "pile.toml").write_text("\n".join(lines) + "\n")
    (tmp_path / "pile.data").write_bytes((DATA.parent / "particles" / "pile_liggghts.data").read_bytes())
    with pytest.raises(ValueError, match=rf"{field} = .*must be 1-64 characters") as err:
        load_scene_file(tmp_path / "pile.toml")
    assert "\n" not in str(err.value)


# ----------------------------------------------------------------------------------------- box check
@pytest.mark.parametrize("stored", [LIGGGHTS, LAMMPS], ids=["liggghts", "lammps"])
def test_stored_triclinic_logs_are_parsed(stored):
    text = (DATA / f"triclinic_{stored.name}.log").read_text()
    (box,) = parse.boxes(text)
    assert box.triclinic and box.tilt == (0.03, 0.0, 0.0)
    assert box.lower == (-0.1, -0.1, -0.1) and box.upper == (0.1, 0.1, 0.1)
    (plain,) = parse.boxes(stored.text("collision.log"))
    assert not plain.triclinic and plain.kind == "orthogonal" and plain.upper == (0.1, 0.1, 0.1)


@pytest.mark.parametrize("stored", [LIGGGHTS, LAMMPS], ids=["liggghts", "lammps"])
def test_a_stored_triclinic_log_is_refused_before_its_outputs_are_read(tmp_path, stored):
    """The real log of a run whose data file declared a tilt (it exited 0 and printed the completion marker)."""
    work = stored.workdir(tmp_path, "collision.log", "collision_body_1.txt")
    (work / stored.log_name).write_text((DATA / f"triclinic_{stored.name}.log").read_text())
    with pytest.raises(EngineInputMismatch, match=r"triclinic box with tilt \(0\.03, 0\.0, 0\.0\)"):
        get_engine(stored.name).read_results(stored.scene(), work, 0.5, [work / inputs.INPUT_NAME])


@pytest.mark.parametrize("stored", [LIGGGHTS, LAMMPS], ids=["liggghts", "lammps"])
def test_box_bounds_other_than_the_domain_are_refused(tmp_path, stored):
    text = stored.text("collision.log")
    scene = stored.scene()
    outputs.check_box(scene, tmp_path, text, stored.name)                  # the real run's box matches
    moved = scene.with_changes(domain=type(scene.domain)((-0.1, -0.1, -0.1), (0.1, 0.1, 0.12)))
    with pytest.raises(EngineInputMismatch, match="the scene's domain is"):
        outputs.check_box(moved, tmp_path, text, stored.name)
    no_box = "\n".join(line for line in text.splitlines() if " box = " not in line)
    outputs.check_box(moved, tmp_path, no_box, stored.name)               # nothing to compare: only logged


@pytest.mark.parametrize("stored", FAMILY)
def test_a_real_run_whose_data_file_declares_a_tilt_is_refused(tmp_path, monkeypatch, stored):
    """What the issue's scene name did: the real engine reads a tilt from the data-file header, runs and exits
    0; the adapter must refuse the run instead of returning its Result."""
    engine = get_engine(stored.name)
    original = engine.inputs.data_file_text

    def tilted(scene, plan):
        head, sep, rest = original(scene, plan).partition(" zlo zhi\n")
        return head + sep + "0.03 0 0 xy xz yz\n" + rest

    monkeypatch.setattr(engine.inputs, "data_file_text", tilted)
    with pytest.raises(EngineInputMismatch, match="triclinic box"):
        engine.run(stored.scene(), tmp_path / "work")
    assert "DRAGBENCH_DONE steps 40" in (tmp_path / "work" / stored.log_name).read_text()   # it did run to the end


# ----------------------------------------------------------------------------------------- work directories
def test_fresh_workdir_never_follows_symlinks(tmp_path):
    precious = outside_file(tmp_path)
    other = tmp_path / "outside" / "dir"
    other.mkdir()
    (other / "keep.txt").write_text("kept")
    work = fresh_workdir(tmp_path / "work")                  # a previous run's directory (it holds the mark)
    (work / "sub").mkdir(parents=True)
    (work / "sub" / "link").symlink_to(precious)
    (work / "sub" / "dirlink").symlink_to(other)
    (work / "file.txt").write_text("stale")
    (work / "link.txt").symlink_to(precious)
    (work / "dirlink").symlink_to(other)
    (work / "dangling").symlink_to(tmp_path / "nowhere")
    assert fresh_workdir(work) == work
    assert [p.name for p in work.iterdir()] == [WORKDIR_MARK]
    assert precious.read_text() == "precious\n" and (other / "keep.txt").read_text() == "kept"


def test_a_folder_no_run_prepared_is_refused_not_emptied(tmp_path):
    """``dragbench collide --out .`` runs the engine in the folder itself: a user's files are never removed."""
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("chapter 1")
    with pytest.raises(WorkdirNotFresh, match=rf"^work directory .*mine holds 1 entries and was not prepared by an "
                                              rf"engine run \(no {WORKDIR_MARK}\)"):
        fresh_workdir(mine)
    assert sorted(p.name for p in mine.iterdir()) == ["thesis.tex"]
    (mine / WORKDIR_MARK).symlink_to(tmp_path / "thesis.tex")        # a planted mark that is a link does not count
    with pytest.raises(WorkdirNotFresh):
        fresh_workdir(mine)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert [p.name for p in fresh_workdir(empty).iterdir()] == [WORKDIR_MARK]


def test_fresh_workdir_replaces_a_symlinked_workdir_and_keeps_what_it_is_told(tmp_path):
    target = tmp_path / "outside" / "target"
    target.mkdir(parents=True)
    (target / "data.txt").write_text("theirs")
    link = tmp_path / "work"
    link.symlink_to(target)
    fresh_workdir(link)
    assert link.is_dir() and not link.is_symlink() and [p.name for p in link.iterdir()] == [WORKDIR_MARK]
    assert (target / "data.txt").read_text() == "theirs"
    (link / "checkpoints" / "run").mkdir(parents=True)
    (link / "checkpoints" / "run" / "state.npz").write_text("state")
    (link / "old.log").write_text("old")
    fresh_workdir(link, keep=[link / "checkpoints" / "run"])
    assert sorted(p.name for p in link.iterdir()) == [WORKDIR_MARK, "checkpoints"]
    assert (link / "checkpoints" / "run" / "state.npz").read_text() == "state"


def test_open_nofollow_and_write_figure_replace_a_planted_link(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    precious = outside_file(tmp_path)
    log = tmp_path / "engine.log"
    log.symlink_to(precious)
    with open_nofollow(log) as fh:
        fh.write("log line\n")
    assert not log.is_symlink() and log.read_text() == "log line\n"
    figure = tmp_path / "report" / "fig3_force_history.png"
    figure.parent.mkdir()
    figure.symlink_to(precious)
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    write_figure(fig, figure, dpi=50)
    plt.close(fig)
    assert not figure.is_symlink() and figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert precious.read_text() == "precious\n"
    with pytest.raises(ValueError, match="mode = 'a'"):
        open_nofollow(log, "a")


def test_run_logged_writes_its_log_through_no_symlink(tmp_path):
    precious = outside_file(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    (work / "run.log").symlink_to(precious)
    run_logged([sys.executable, "-c", "print('engine output')"], work, "run.log", timeout=60)
    assert precious.read_text() == "precious\n"
    assert not (work / "run.log").is_symlink() and (work / "run.log").read_text() == "engine output\n"


@pytest.mark.parametrize("stored", FAMILY)
def test_write_input_replaces_links_planted_at_the_input_names(tmp_path, stored):
    """Without the work directory being cleared first (write_input alone), the inputs still go through no link."""
    precious = outside_file(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    for name in (inputs.INPUT_NAME, inputs.DATA_NAME, inputs.GLOBAL_OUTPUT):
        (work / name).symlink_to(precious)
    get_engine(stored.name).write_input(stored.scene(), work)
    assert precious.read_text() == "precious\n"
    assert not (work / inputs.INPUT_NAME).is_symlink() and not (work / inputs.DATA_NAME).is_symlink()
    assert not (work / inputs.GLOBAL_OUTPUT).exists()


@pytest.mark.parametrize("stored", FAMILY)
def test_a_real_run_in_a_reused_work_directory_with_planted_links(tmp_path, stored):
    """A reused ``--out``: links at the input, data, log and output names, a directory link and a stale file;
    the run succeeds, every target is unchanged and nothing of the previous content is left."""
    precious = outside_file(tmp_path)
    other = tmp_path / "outside" / "dir"
    other.mkdir()
    (other / "keep.txt").write_text("kept")
    work = fresh_workdir(tmp_path / "out" / stored.name / "work")     # the directory a previous run used
    for name in (inputs.INPUT_NAME, inputs.DATA_NAME, stored.log_name, inputs.GLOBAL_OUTPUT,
                 inputs.body_output_name(1), inputs.FINAL_OUTPUT):
        (work / name).symlink_to(precious)
    (work / "scene").symlink_to(other)
    (work / "stale.txt").write_text("from a previous run")
    result = get_engine(stored.name).run(stored.scene(), work)
    assert result.metadata["complete"]
    assert precious.read_text() == "precious\n" and sorted(p.name for p in other.iterdir()) == ["keep.txt"]
    assert not (work / "stale.txt").exists()
    assert not any(p.is_symlink() for p in work.rglob("*"))


# ----------------------------------------------------------------------------------------- planted names, real runs
@pytest.mark.parametrize("stored", FAMILY)
def test_a_real_run_of_the_planted_name_scene_runs_the_scenes_box(tmp_path, stored):
    """The issue's scene name, set on the frozen scene past check_name: it reaches no engine file, so the engine
    runs the scene's orthogonal box and the same data file and forces as the plainly named scene."""
    planted = stored.scene()
    object.__setattr__(planted, "name", TILT_NAME)
    engine = get_engine(stored.name)
    res = engine.run(planted, tmp_path / "planted")
    plain = engine.run(stored.scene(), tmp_path / "plain")
    (box,) = parse.boxes((tmp_path / "planted" / stored.log_name).read_text())
    assert not box.triclinic and box.upper == (0.1, 0.1, 0.1)
    for name in (inputs.DATA_NAME, inputs.INPUT_NAME):
        assert (tmp_path / "planted" / name).read_text() == (tmp_path / "plain" / name).read_text()
    assert res.metadata["complete"]
    np.testing.assert_array_equal(res.timeseries.to_numpy(), plain.timeseries.to_numpy())


# ----------------------------------------------------------------------------------------- YADE's sys.path
def test_driver_environment_keeps_the_work_directory_off_pythonpath(tmp_path):
    from adapters.yade import driver_environment

    work = tmp_path / "work"
    work.mkdir()
    env = {"PYTHONPATH": os.pathsep.join([".", "", "/opt/lib", str(work), str(work / "sub"), "rel/dir"])}
    assert driver_environment(env, work) == {"PYTHONPATH": "/opt/lib"}
    assert driver_environment({}, work) == {}


def test_the_driver_leaves_its_directory_off_sys_path_before_any_import(tmp_path):
    """Run by a plain Python, the driver's own directory is sys.path[0] (Python documentation, sys.path): modules
    planted beside it must not be imported by its ``import json`` / ``traceback`` (it then stops on its usage)."""
    import shutil
    import subprocess

    from adapters.yade import DRIVER

    ran = tmp_path / "planted-module-ran"
    work = tmp_path / "work"
    work.mkdir()
    shutil.copy(DRIVER, work / "driver.py")
    for module in ("traceback", "json", "math"):
        (work / f"{module}.py").write_text(f"open({str(ran)!r}, 'a').write('{module}\\n')\n")
    proc = subprocess.run([sys.executable, "driver.py"], cwd=work, capture_output=True, text=True, timeout=60,
                          env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    assert not ran.exists(), ran.read_text()
    assert proc.returncode == 1 and "usage: yade -n -x driver.py params.json" in proc.stderr


def test_a_checkpoint_directory_inside_a_reused_work_directory_is_kept(tmp_path):
    """Engine.run clears a reused work directory but for the engine's checkpoint directory inside it."""
    from adapters.reference import ReferenceEngine

    work = tmp_path / "work"
    engine = ReferenceEngine(checkpoint_dir=work / "checkpoints")
    first = engine.run(LIGGGHTS.scene(), work)
    (work / "checkpoints").mkdir(exist_ok=True)
    (work / "checkpoints" / "kept.txt").write_text("state")
    (work / "stale.txt").write_text("from the first run")
    second = engine.run(LIGGGHTS.scene(), work)
    assert (work / "checkpoints" / "kept.txt").read_text() == "state" and not (work / "stale.txt").exists()
    np.testing.assert_array_equal(first.timeseries.to_numpy(), second.timeseries.to_numpy())


def test_collide_into_a_users_folder_is_refused_and_a_rerun_is_cleared(tmp_path, capsys):
    """``dragbench collide`` runs its engine in ``--out`` itself: a folder of the user's is refused in one line
    (exit 2, nothing removed); the folder of a previous collide is emptied and run again."""
    from validation.cli import main

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    assert main(["collide", "--engine", "reference", "--out", str(mine)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "was not prepared by an engine run" in err
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]
    out = tmp_path / "collide"
    assert main(["collide", "--engine", "reference", "--out", str(out)]) == 0
    (out / "stale.txt").write_text("old")
    assert main(["collide", "--engine", "reference", "--out", str(out)]) == 0
    assert not (out / "stale.txt").exists() and (out / WORKDIR_MARK).is_file()
