"""LAMMPS output parsers and result assembly on stored outputs (tests/adapters/data/lammps/, made by
regenerate.py there from real LAMMPS 29 Sep 2021 update 2 runs).  No LAMMPS needed.  What both LAMMPS-family
engines share is tested on both engines' outputs in test_lammps_family.py."""
from __future__ import annotations

import pytest

from adapters.errors import EngineDiverged
from adapters.lammps import LammpsEngine, inputs, parse
from adapters.lammps_family.parse import completed_steps, log_errors
from lammps_family import LAMMPS

MARKER = inputs.MARKER


def test_version_from_header():
    assert parse.parse_version(LAMMPS.text("collision.log")) == "29 Sep 2021 update 2"
    assert parse.parse_version("LAMMPS (2 Aug 2023)\n") == "2 Aug 2023"
    assert parse.parse_version(LAMMPS.text("../liggghts/collision.log")) is None


def test_lost_atoms_log_names_the_error():
    assert log_errors(LAMMPS.text("lost_atoms.log")) == [
        "ERROR: Lost atoms: original 1 current 0 (src/thermo.cpp:439)"]


def test_read_results_builds_the_result_from_stored_outputs(tmp_path):
    meta = LAMMPS.result(tmp_path).metadata
    assert meta["engine"] == "lammps" and meta["log_version"] == "29 Sep 2021 update 2" and meta["steps"] == 40
    assert meta["complete"] and meta["input_files"] == [inputs.INPUT_NAME]
    assert meta["contact_model"] == {"damping_end": "clamped", "tangential_spring": "total",
                                     "coulomb_cap": "total", "tangential_damping_ratio": 1.0}
    assert meta["deviations"] == [] and meta["known_differences"] == []     # frictionless
    assert meta["lammps_pair_coeff"]["1 1"]["damping_model"] == "tsuji"


def test_read_results_refuses_nan_output_of_a_completed_run(tmp_path):
    log = LAMMPS.text("nan.log")
    assert completed_steps(log, MARKER) == 40 and log_errors(log) == []   # LAMMPS saw no problem
    work = LAMMPS.workdir(tmp_path, "nan.log", "nan_body_1.txt")
    with pytest.raises(EngineDiverged, match=r"non-finite x_1 = nan at step 4"):
        LammpsEngine().read_results(LAMMPS.scene(), work, 0.5, [])
