"""LIGGGHTS output parsers and result assembly on stored outputs (tests/adapters/data/liggghts/, made by
regenerate.py there from real LIGGGHTS 3.8.0 runs).  No LIGGGHTS needed."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from adapters.base import METADATA_KEYS

from adapters.errors import EngineError
from adapters.liggghts import LOG_NAME, LiggghtsEngine, inputs, parse
from adapters.scene import ContactModel, Domain, Material, Particles, Recording, Scene

DATA = Path(__file__).parent / "data" / "liggghts"
MARKER = inputs.MARKER


def text(name: str) -> str:
    return (DATA / name).read_text(errors="replace")   # LIGGGHTS writes stray bytes after an ERROR line


def stored_scene(n_steps=40) -> Scene:
    """The scene regenerate.py ran: a clamped e = 0.5 pair, 40 steps, body 1 recorded every 4 steps,
    snapshots every 20."""
    r, dt = 0.025, 1e-5
    return Scene(materials=(Material(1e9, 0.3, 2700.0, restitution=0.5),),
                 particles=Particles(np.array([[-r - 1e-6, 0, 0], [r + 1e-6, 0, 0]]), np.array([r, r]),
                                     velocities=np.array([[0.25, 0, 0], [-0.25, 0, 0]])),
                 domain=Domain((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1)), dt=dt, duration=n_steps * dt,
                 contact_model=ContactModel("clamped", "total", "elastic", 0.9075),
                 recording=Recording(bodies=(1,), body_states=True, sample_interval=4 * dt,
                                     snapshot_interval=20 * dt))


# ----------------------------------------------------------------------------------------- log
def test_version_from_header():
    assert parse.parse_version(text("collision.log")) == "3.8.0"
    assert parse.parse_version("LAMMPS (29 Sep 2021)\n") is None


def test_completed_run_log():
    log = text("collision.log")
    assert parse.log_errors(log) == []
    assert parse.completed_steps(log, MARKER) == 40
    assert parse.atom_count(log) == 2
    assert parse.dangerous_builds(log) == 0
    seconds, procs, steps = parse.loop_time(log)
    assert procs == 1 and steps == 40 and seconds > 0


def test_marker_in_the_echoed_input_does_not_count():
    echoed = 'print "DRAGBENCH_DONE steps ${st}"\n'
    assert parse.completed_steps(echoed, MARKER) is None
    assert parse.completed_steps(echoed + "DRAGBENCH_DONE steps 12\n", MARKER) == 12


def test_error_log():
    log = text("error.log")
    errors = parse.log_errors(log)
    assert len(errors) == 1 and errors[0].startswith("ERROR: Invalid fix style")
    assert parse.completed_steps(log, MARKER) is None


def test_lost_atoms_log():
    errors = parse.log_errors(text("lost_atoms.log"))
    assert any("Lost atoms" in e for e in errors)


def test_unfinished_log_shows_fewer_steps():
    assert parse.completed_steps(text("unfinished.log"), MARKER) == 20


def test_mpi_log_reports_two_procs():
    log = text("collision_np2.log")
    assert parse.loop_time(log)[1] == 2
    assert "1 by 2 by 1" not in log and "2 by 1 by 1 MPI processor grid" in log


def test_warnings_deduplicated():
    log = "WARNING: a\nx\nWARNING: a\nWARNING: b (file.cpp:1)\n"
    assert parse.log_warnings(log) == ["WARNING: a", "WARNING: b (file.cpp:1)"]


# ----------------------------------------------------------------------------------------- tables
def test_print_table_parsed_with_full_precision():
    cols = inputs.body_file_columns(stored_scene(), 1)
    frame = parse.parse_print_table(text("collision_body_1.txt"), cols)
    assert list(frame.columns) == cols and len(frame) == 10
    assert frame["step"].tolist() == list(range(4, 41, 4)) and frame["step"].dtype == np.int64
    assert frame["fx_1"].iloc[0] == 54.55255689538


@pytest.mark.parametrize("bad,match", [
    ("step a\n1 2 3\n", "fields"),
    ("step a\n1 x\n", "non-numeric"),
    ("other a\n1 2\n", "title"),
    ("", "empty"),
])
def test_malformed_tables_raise(bad, match):
    with pytest.raises(parse.ParseError, match=match):
        parse.parse_print_table(bad, ["step", "a"])


DUMP_COLUMNS = ["id", "xu", "yu", "zu", "vx", "vy", "vz"]


def test_dump_frames_parsed_with_full_precision():
    frames = parse.parse_dump(text("collision_snapshots.dump"), DUMP_COLUMNS)
    assert [s for s, _ in frames] == [0, 20, 40]
    step0 = frames[0][1]
    assert step0.shape == (2, 7) and step0[:, 0].tolist() == [1, 2]
    assert step0[0, 1] == -0.025001000000000002 and step0[1, 4] == -0.25


def test_truncated_or_mislabelled_dump_raises():
    dump = text("collision_snapshots.dump")
    with pytest.raises(parse.ParseError, match="atom lines"):
        parse.parse_dump(dump.rstrip().rsplit("\n", 1)[0], DUMP_COLUMNS)
    with pytest.raises(parse.ParseError, match="columns"):
        parse.parse_dump(dump, ["id", "x", "y", "z", "vx", "vy", "vz"])


# ----------------------------------------------------------------------------------------- assembly
def workdir_from(tmp_path: Path, log: str, body: str) -> Path:
    work = tmp_path / "work"
    work.mkdir()
    shutil.copy(DATA / log, work / LOG_NAME)
    shutil.copy(DATA / "collision_global.txt", work / inputs.GLOBAL_OUTPUT)
    shutil.copy(DATA / body, work / inputs.body_output_name(1))
    shutil.copy(DATA / "collision_snapshots.dump", work / inputs.SNAPSHOT_OUTPUT)
    shutil.copy(DATA / "collision_final.dump", work / inputs.FINAL_OUTPUT)
    return work


def test_read_results_builds_the_result_from_stored_outputs(tmp_path):
    scene = stored_scene()
    work = workdir_from(tmp_path, "collision.log", "collision_body_1.txt")
    result = LiggghtsEngine().read_results(scene, work, 0.5, [work / inputs.INPUT_NAME])
    expected = pd.read_csv(DATA / "collision_expected.csv")
    pd.testing.assert_frame_equal(result.timeseries, expected, check_dtype=False, rtol=1e-14)
    meta = result.metadata
    assert meta["version"] == "3.8.0" and meta["steps"] == 40 and meta["wall_time"] == 0.5
    assert meta["contact_model"]["damping_end"] == "clamped"
    assert set(METADATA_KEYS) <= set(meta), set(METADATA_KEYS) - set(meta)
    assert meta["complete"] is True and meta["scene_name"] == scene.name
    assert meta["effects"] == sorted(e.value for e in scene.effects)
    assert meta["source_fingerprint"] == LiggghtsEngine().identity().source_fingerprint
    assert result.timeseries["contacts_1"].dtype == np.int64
    snaps = result.snapshots
    np.testing.assert_allclose(snaps["times"], [2e-4, 4e-4], rtol=1e-15)
    assert snaps["positions"].shape == (2, 2, 3) and snaps["velocities"].shape == (2, 2, 3)
    assert snaps["positions"][1, 1, 0] == pytest.approx(result.timeseries["x_1"].iloc[-1], rel=1e-14)
    # the final state, as every engine returns it: the last sample of body 1 and the last snapshot
    assert snaps["final_positions"].shape == snaps["final_velocities"].shape == (2, 3)
    np.testing.assert_allclose(snaps["final_positions"], snaps["positions"][-1], rtol=1e-15)
    np.testing.assert_allclose(snaps["final_velocities"], snaps["velocities"][-1], rtol=1e-15)
    assert snaps["final_velocities"][1, 0] == pytest.approx(result.timeseries["vx_1"].iloc[-1], rel=1e-14)
    np.testing.assert_array_equal(snaps["final_angular_velocities"], np.zeros((2, 3)))


def test_read_results_refuses_a_truncated_table(tmp_path):
    work = workdir_from(tmp_path, "collision.log", "unfinished_body_1.txt")
    with pytest.raises(EngineError, match="samples"):
        LiggghtsEngine().read_results(stored_scene(), work, 0.5, [])


def test_read_results_refuses_an_unfinished_log(tmp_path):
    work = workdir_from(tmp_path, "unfinished.log", "unfinished_body_1.txt")
    with pytest.raises(EngineError, match="did not finish") as err:
        LiggghtsEngine().read_results(stored_scene(), work, 0.5, [])
    assert err.value.workdir == work


def test_read_results_refuses_an_error_log(tmp_path):
    work = workdir_from(tmp_path, "error.log", "collision_body_1.txt")
    with pytest.raises(EngineError, match="Invalid fix style"):
        LiggghtsEngine().read_results(stored_scene(), work, 0.5, [])
