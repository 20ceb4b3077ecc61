"""The LAMMPS-family parsers and result reading (adapters/lammps_family/) on the stored outputs of both engines
(tests/adapters/data/liggghts/ and data/lammps/, real LIGGGHTS 3.8.0 and LAMMPS 29 Sep 2021 runs).  No engine
needed."""
from __future__ import annotations

import numpy as np
import pytest

from adapters import get_engine
from adapters.errors import EngineError
from adapters.lammps_family import inputs, parse
from lammps_family import LAMMPS, LIGGGHTS

BOTH = pytest.mark.parametrize("stored", [LIGGGHTS, LAMMPS], ids=["liggghts", "lammps"])


# ----------------------------------------------------------------------------------------- log
@BOTH
def test_completed_run_log(stored):
    log = stored.text("collision.log")
    assert parse.log_errors(log) == []
    assert parse.completed_steps(log, inputs.MARKER) == 40
    assert parse.atom_count(log) == 2
    assert parse.dangerous_builds(log) == 0
    seconds, procs, steps = parse.loop_time(log)
    assert procs == 1 and steps == 40 and seconds > 0


@BOTH
def test_error_log(stored):
    log = stored.text("error.log")
    errors = parse.log_errors(log)
    assert len(errors) == 1 and errors[0].startswith(f"ERROR: {stored.error_match}")
    assert parse.completed_steps(log, inputs.MARKER) is None


@BOTH
def test_lost_atoms_log(stored):
    log = stored.text("lost_atoms.log")
    assert any("Lost atoms" in e for e in parse.log_errors(log))
    assert parse.completed_steps(log, inputs.MARKER) is None


@BOTH
def test_unfinished_log_shows_fewer_steps(stored):
    assert parse.completed_steps(stored.text("unfinished.log"), inputs.MARKER) == 20


@BOTH
def test_mpi_log_reports_two_procs(stored):
    log = stored.text("collision_np2.log")
    assert parse.loop_time(log)[1] == 2
    assert "1 by 2 by 1" not in log and "2 by 1 by 1 MPI processor grid" in log


def test_marker_in_the_echoed_input_does_not_count():
    echoed = 'print "DRAGBENCH_DONE steps ${st}"\n'
    assert parse.completed_steps(echoed, inputs.MARKER) is None
    assert parse.completed_steps(echoed + "DRAGBENCH_DONE steps 12\n", inputs.MARKER) == 12


def test_warnings_deduplicated():
    log = "WARNING: a\nx\nWARNING: a\nWARNING: b (file.cpp:1)\n"
    assert parse.log_warnings(log) == ["WARNING: a", "WARNING: b (file.cpp:1)"]


# ----------------------------------------------------------------------------------------- tables
@pytest.mark.parametrize("bad,match", [
    ("step a\n1 2 3\n", "fields"),
    ("step a\n1 x\n", "non-numeric"),
    ("other a\n1 2\n", "title"),
    ("", "empty"),
])
def test_malformed_tables_raise(bad, match):
    with pytest.raises(parse.ParseError, match=match):
        parse.parse_print_table(bad, ["step", "a"])


@BOTH
def test_print_table_parsed_with_full_precision(stored):
    cols = inputs.body_file_columns(stored.scene(), 1)
    frame = parse.parse_print_table(stored.text("collision_body_1.txt"), cols)
    assert list(frame.columns) == cols and frame["step"].dtype == np.int64
    assert frame["step"].tolist() == list(range(stored.first_row, 41, 4))
    assert frame.set_index("step").loc[4, "fx_1"] == 54.55255689538


def test_first_non_finite_is_the_first_in_row_order():
    assert parse.first_non_finite(np.ones((3, 2))) is None
    values = np.ones((3, 2))
    values[2, 0] = np.inf
    values[1, 1] = np.nan
    assert parse.first_non_finite(values) == (1, 1)


@BOTH
def test_dump_frames_parsed_with_full_precision(stored):
    frames = parse.parse_dump(stored.text("collision_snapshots.dump"), inputs.SNAPSHOT_COLUMNS)
    assert [s for s, _ in frames] == [0, 20, 40]
    step0 = frames[0][1]
    assert step0.shape == (2, 7) and step0[:, 0].tolist() == [1, 2]
    assert step0[0, 1] == -0.025001000000000002 and step0[1, 4] == -0.25


def test_truncated_or_mislabelled_dump_raises():
    dump = LIGGGHTS.text("collision_snapshots.dump")
    with pytest.raises(parse.ParseError, match="atom lines"):
        parse.parse_dump(dump.rstrip().rsplit("\n", 1)[0], inputs.SNAPSHOT_COLUMNS)
    with pytest.raises(parse.ParseError, match="columns"):
        parse.parse_dump(dump, ["id", "x", "y", "z", "vx", "vy", "vz"])


# ----------------------------------------------------------------------------------------- assembly
@BOTH
def test_read_results_refuses_a_truncated_table(tmp_path, stored):
    work = stored.workdir(tmp_path, "collision.log", "unfinished_body_1.txt")
    with pytest.raises(EngineError, match="samples"):
        get_engine(stored.name).read_results(stored.scene(), work, 0.5, [])


@BOTH
def test_read_results_refuses_an_unfinished_log(tmp_path, stored):
    work = stored.workdir(tmp_path, "unfinished.log", "unfinished_body_1.txt")
    with pytest.raises(EngineError, match="did not finish") as err:
        get_engine(stored.name).read_results(stored.scene(), work, 0.5, [])
    assert err.value.workdir == work


@BOTH
@pytest.mark.parametrize("log", ["error.log", "lost_atoms.log"])
def test_read_results_refuses_error_and_lost_atoms_logs(tmp_path, stored, log):
    work = stored.workdir(tmp_path, log, "collision_body_1.txt")
    match = stored.error_match if log == "error.log" else "Lost atoms"
    with pytest.raises(EngineError, match=f"{stored.name} reported: .*{match}"):
        get_engine(stored.name).read_results(stored.scene(), work, 0.5, [])


@BOTH
def test_read_results_refuses_a_missing_or_short_dump(tmp_path, stored):
    work = stored.workdir(tmp_path, "collision.log", "collision_body_1.txt")
    (work / inputs.FINAL_OUTPUT).unlink()
    with pytest.raises(EngineError, match=f"{stored.name} wrote no {inputs.FINAL_OUTPUT}"):
        get_engine(stored.name).read_results(stored.scene(), work, 0.5, [])
    snap = work / inputs.SNAPSHOT_OUTPUT
    snap.write_text(snap.read_text().split("ITEM: TIMESTEP\n40\n")[0])        # the frame at step 40 cut off
    with pytest.raises(EngineError, match="snapshots at steps"):
        get_engine(stored.name).read_results(stored.scene(), work, 0.5, [])
