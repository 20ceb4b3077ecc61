"""LAMMPS output parsers and result assembly on stored outputs (tests/adapters/data/lammps/, made by
regenerate.py there from real LAMMPS 29 Sep 2021 update 2 runs).  No LAMMPS needed."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from adapters.errors import EngineError
from adapters.lammps import LOG_NAME, LammpsEngine, inputs, parse
from adapters.scene import ContactModel, Domain, Material, Particles, Recording, Scene

DATA = Path(__file__).parent / "data" / "lammps"
MARKER = inputs.MARKER


def text(name: str) -> str:
    return (DATA / name).read_text(errors="replace")


def stored_scene(n_steps=40) -> Scene:
    """The scene regenerate.py ran: a clamped e = 0.5 pair, 40 steps, body 1 recorded every 4 steps,
    snapshots every 20."""
    r, dt = 0.025, 1e-5
    return Scene(materials=(Material(1e9, 0.3, 2700.0, restitution=0.5),),
                 particles=Particles(np.array([[-r - 1e-6, 0, 0], [r + 1e-6, 0, 0]]), np.array([r, r]),
                                     velocities=np.array([[0.25, 0, 0], [-0.25, 0, 0]])),
                 domain=Domain((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1)), dt=dt, duration=n_steps * dt,
                 contact_model=ContactModel("clamped", "total", "total", 1.0),
                 recording=Recording(bodies=(1,), body_states=True, sample_interval=4 * dt,
                                     snapshot_interval=20 * dt))


# ----------------------------------------------------------------------------------------- log
def test_version_from_header():
    assert parse.parse_version(text("collision.log")) == "29 Sep 2021 update 2"
    assert parse.parse_version("LAMMPS (2 Aug 2023)\n") == "2 Aug 2023"
    assert parse.parse_version(text("../liggghts/collision.log")) is None


def test_completed_run_log():
    log = text("collision.log")
    assert parse.log_errors(log) == []
    assert parse.completed_steps(log, MARKER) == 40
    assert parse.atom_count(log) == 2
    assert parse.dangerous_builds(log) == 0
    seconds, procs, steps = parse.loop_time(log)
    assert procs == 1 and steps == 40 and seconds > 0


def test_error_log():
    log = text("error.log")
    errors = parse.log_errors(log)
    assert len(errors) == 1 and errors[0].startswith("ERROR: Unrecognized fix style 'no_such_fix_style'")
    assert parse.completed_steps(log, MARKER) is None


def test_lost_atoms_log():
    log = text("lost_atoms.log")
    assert parse.log_errors(log) == ["ERROR: Lost atoms: original 1 current 0 (src/thermo.cpp:439)"]
    assert parse.completed_steps(log, MARKER) is None


def test_unfinished_log_shows_fewer_steps():
    assert parse.completed_steps(text("unfinished.log"), MARKER) == 20


def test_mpi_log_reports_two_procs():
    log = text("collision_np2.log")
    assert parse.loop_time(log)[1] == 2 and "2 by 1 by 1 MPI processor grid" in log


def test_non_finite_names_the_first_bad_column_and_row():
    assert parse.non_finite(np.ones((3, 2)), ["a", "b"]) is None
    values = np.ones((3, 2))
    values[2, 1] = np.inf
    values[1, 1] = np.nan
    assert parse.non_finite(values, ["a", "b"]) == "b at row 1"


# ----------------------------------------------------------------------------------------- tables
def test_print_table_parsed_with_full_precision_including_the_setup_row():
    cols = inputs.body_file_columns(stored_scene(), 1)
    frame = parse.parse_print_table(text("collision_body_1.txt"), cols)
    assert list(frame.columns) == cols and len(frame) == 11          # LAMMPS also prints at step 0
    assert frame["step"].tolist() == list(range(0, 41, 4)) and frame["step"].dtype == np.int64
    assert frame["fx_1"].iloc[1] == 54.55255689538


def test_dump_frames_parsed_with_full_precision():
    frames = parse.parse_dump(text("collision_snapshots.dump"), ["id", "xu", "yu", "zu", "vx", "vy", "vz"])
    assert [s for s, _ in frames] == [0, 20, 40]
    step0 = frames[0][1]
    assert step0.shape == (2, 7) and step0[:, 0].tolist() == [1, 2]
    assert step0[0, 1] == -0.025001000000000002 and step0[1, 4] == -0.25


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
    result = LammpsEngine().read_results(scene, work, 0.5, [work / inputs.INPUT_NAME])
    expected = pd.read_csv(DATA / "collision_expected.csv")
    pd.testing.assert_frame_equal(result.timeseries, expected, check_dtype=False, rtol=1e-14)
    assert result.timeseries["time"].iloc[0] == pytest.approx(4e-5)      # the step-0 setup row is dropped
    meta = result.metadata
    assert meta["engine"] == "lammps" and meta["log_version"] == "29 Sep 2021 update 2" and meta["steps"] == 40
    assert meta["complete"] and meta["input_files"] == [inputs.INPUT_NAME]
    assert meta["contact_model"] == {"damping_end": "clamped", "tangential_spring": "total",
                                     "coulomb_cap": "total", "tangential_damping_ratio": 1.0}
    assert meta["deviations"] == [] and meta["known_differences"] == []     # frictionless
    assert meta["lammps_pair_coeff"]["1 1"]["damping_model"] == "tsuji"
    snaps = result.snapshots
    np.testing.assert_allclose(snaps["times"], [2e-4, 4e-4], rtol=1e-15)
    assert snaps["positions"].shape == (2, 2, 3)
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
        LammpsEngine().read_results(stored_scene(), work, 0.5, [])


def test_read_results_refuses_an_unfinished_log(tmp_path):
    work = workdir_from(tmp_path, "unfinished.log", "unfinished_body_1.txt")
    with pytest.raises(EngineError, match="did not finish") as err:
        LammpsEngine().read_results(stored_scene(), work, 0.5, [])
    assert err.value.workdir == work


@pytest.mark.parametrize("log,match", [("error.log", "Unrecognized fix style"), ("lost_atoms.log", "Lost atoms")])
def test_read_results_refuses_error_and_lost_atoms_logs(tmp_path, log, match):
    work = workdir_from(tmp_path, log, "collision_body_1.txt")
    with pytest.raises(EngineError, match=match):
        LammpsEngine().read_results(stored_scene(), work, 0.5, [])


def test_read_results_refuses_nan_output_of_a_completed_run(tmp_path):
    log = text("nan.log")
    assert parse.completed_steps(log, MARKER) == 40 and parse.log_errors(log) == []   # LAMMPS saw no problem
    work = workdir_from(tmp_path, "nan.log", "nan_body_1.txt")
    with pytest.raises(EngineError, match=r"non-finite value \(x_1 at row 0\)"):
        LammpsEngine().read_results(stored_scene(), work, 0.5, [])
