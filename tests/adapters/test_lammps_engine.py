"""Real LAMMPS runs through LammpsEngine, checked against the reference engine's same options (each a
fraction of a second to a few seconds)."""
from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from adapters import get_engine
from adapters.errors import EngineError, EngineTimeout, EngineUnavailable, UnrealizableOption
from adapters.lammps import LOG_NAME, LammpsEngine, inputs
from adapters.reference import ReferenceEngine
from adapters.scene import ContactModel
from lammps_family import check_free_fall, free_fall, shortened_run, small_bed
from validation.collisions import CollisionSpec, run_collision

pytestmark = pytest.mark.lammps            # skipped with the engine's reason when lmp is missing (conftest)

ROOT = Path(__file__).resolve().parents[2]
#: C_t = C_n, total spring, cap on the total force; contact-point velocity with the full radii, as LAMMPS has it
PAPER = ContactModel("clamped", "total", "total", 1.0, velocity_arm="radius")


def both(spec: CollisionSpec, tmp_path: Path):
    """(reference outcome, LAMMPS outcome, LAMMPS result) of one collision."""
    ref, _ = run_collision(spec, ReferenceEngine(), tmp_path / "reference")
    lmp, result = run_collision(spec, LammpsEngine(), tmp_path / "lammps")
    return ref.to_dict(), lmp.to_dict(), result


def assert_agree(ref: dict, lmp: dict, rel: float, keys=None):
    for key in keys or ref:
        assert lmp[key] == pytest.approx(ref[key], rel=rel), key


# ----------------------------------------------------------------------------------------- profile
def test_info_reports_the_debian_version_and_the_factory_builds_it():
    info = LammpsEngine().info()
    assert info.available and info.version == "29 Sep 2021 update 2" and info.precisions == ("double",)
    engine = get_engine("lammps", closest=True, timeout=30, mpi_ranks=2)
    assert isinstance(engine, LammpsEngine) and engine.closest and engine.mpi_ranks == 2
    assert engine.identity().version == info.version
    with pytest.raises(ValueError, match="precision = 'float128'"):
        get_engine("lammps", precision="float128")


def test_missing_binary_is_unavailable_with_install_hint(tmp_path, monkeypatch):
    monkeypatch.setenv("DRAGBENCH_LAMMPS", "lmp-not-installed-here")
    engine = LammpsEngine()
    info = engine.info()
    assert not info.available and "apt-get install -y lammps" in info.reason
    with pytest.raises(EngineUnavailable, match="apt-get install -y lammps"):
        run_collision(CollisionSpec(), engine, tmp_path)


# ----------------------------------------------------------------------------------------- vs reference
@pytest.mark.parametrize("case", [
    dict(restitution=1.0),
    dict(restitution=0.5),
    dict(restitution=0.5, damping_end="free"),
    dict(restitution=0.1),                    # α = 2.78 > α_poly(0): a negative Tsuji-fit input
    dict(restitution=0.9999),                 # α = 6.6e-5 < α_poly(1): a Tsuji-fit input just above 1
    dict(restitution=0.5, frozen_partner=True),
    dict(restitution=0.5, radius2=0.01),
    dict(restitution=0.5, plane=True),
], ids=["e1", "e0.5-clamped", "e0.5-free", "e0.1-clamped", "e0.9999-clamped", "frozen-partner", "unequal-radii", "plane"])
def test_head_on_collisions_agree_with_the_reference_engine(tmp_path, case):
    ref, lmp, result = both(CollisionSpec(**case), tmp_path)
    assert_agree(ref, lmp, rel=1e-6)
    assert lmp["restitution"] == pytest.approx(case["restitution"], abs=2e-3)
    assert result.metadata["deviations"] == []


@pytest.mark.parametrize("spring", ["total", "incremental"])
def test_oblique_collision_total_cap_agrees_with_the_reference_engine(tmp_path, spring):
    """LAMMPS evaluates the contact point's velocity with the full radii (pair_granular.cpp: r_i ω_i + r_j ω_j):
    with the reference engine on the same arms (velocity_arm = radius) every output agrees to 1e-6; with its
    default r − δ/2 the tangential ones differ by ~1e-3, and LAMMPS refuses that request."""
    spec = CollisionSpec(restitution=0.5, angle=30.0, friction_angle=16.7, coulomb_cap="total",
                         tangential_spring=spring, tangential_damping_ratio=1.0, velocity_arm="radius")
    ref, lmp, result = both(spec, tmp_path)
    assert_agree(ref, lmp, rel=1e-6)
    assert abs(lmp["angular_velocity"]) > 1.0
    meta = result.metadata
    assert meta["contact_model"]["tangential_spring"] == spring and meta["deviations"] == []
    assert meta["contact_model"]["velocity_arm"] == "radius"
    assert len(meta["known_differences"]) == (1 if spring == "total" else 0)
    deformed, _ = run_collision(dataclasses.replace(spec, velocity_arm="deformed"), ReferenceEngine(),
                                tmp_path / "deformed")
    assert deformed.to_dict()["angular_velocity"] != pytest.approx(lmp["angular_velocity"], rel=5e-4)
    with pytest.raises(UnrealizableOption, match="velocity_arm = 'deformed'"):
        run_collision(dataclasses.replace(spec, velocity_arm="deformed"), LammpsEngine(), tmp_path / "refused")
    coeff = meta["lammps_pair_coeff"]["1 1"]
    assert coeff["tangential_model"] == ("mindlin" if spring == "total" else "mindlin/force")
    assert coeff["ratio"] == 1.0 and coeff["limit_damping"]


def test_collide_cli_runs_lammps_with_the_papers_options(tmp_path):
    """The acceptance run: LAMMPS and the reference engine with the same options agree to 1e-6 on every output."""
    args = ["collide", "--coulomb-cap", "total", "--tangential", "total", "--tangential-damping-ratio", "1",
            "--velocity-arm", "radius", "--angle", "30", "--restitution", "0.5", "--friction-angle", "16.7", "--json"]
    out = {}
    for engine in ("lammps", "reference"):
        proc = subprocess.run([sys.executable, "-m", "validation.cli", *args, "--engine", engine], cwd=ROOT,
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        out[engine] = json.loads(proc.stdout.strip().splitlines()[-1])
    numbers = [k for k, v in out["reference"].items() if isinstance(v, float)]
    assert {"peak_force", "restitution", "tangential_restitution", "angular_velocity"} <= set(numbers)
    assert_agree(out["reference"], out["lammps"], rel=1e-6, keys=numbers)


# ----------------------------------------------------------------------------------------- scene features
def test_small_bed_agrees_with_the_reference_engine(tmp_path):
    """Same bed, same law, the reference engine on LAMMPS' contact-point arms (velocity_arm = radius): every
    column agrees to 1e-6 of its largest value (measured 8e-7 at worst, a single impulsive force; with the
    reference engine's default arms r − δ/2 this chaotic 48-grain bed differs by tens of per cent in single
    forces after 0.02 s), and the kinematic intruder's path is exact."""
    scene = small_bed(PAPER)
    lmp = LammpsEngine().run(scene, tmp_path / "lammps")
    ref = ReferenceEngine().run(scene, tmp_path / "reference")
    a, b = lmp.timeseries, ref.timeseries
    assert list(a.columns) == list(b.columns) and len(a) == len(b)
    intruder = scene.particles.count - 1
    assert a[f"contacts_{intruder}"].max() >= 1 and a["coordination"].max() > 0
    np.testing.assert_allclose(a[f"x_{intruder}"], b[f"x_{intruder}"], atol=1e-12)   # kinematic: exact path
    for col in a.columns:
        scale = max(float(b[col].abs().max()), 1e-300)
        np.testing.assert_allclose(a[col], b[col], atol=1e-6 * scale, rtol=0, err_msg=col)
    for key in ("times", "positions", "velocities"):
        np.testing.assert_allclose(lmp.snapshots[key], ref.snapshots[key],
                                   atol=1e-6 * np.abs(ref.snapshots[key]).max(), err_msg=key)


def test_free_fall_force_excludes_gravity(tmp_path):
    check_free_fall(LammpsEngine().run(free_fall(PAPER), tmp_path / "run").timeseries)


# ----------------------------------------------------------------------------------------- options
def test_elastic_cap_refused_before_anything_runs_and_closest_records_it(tmp_path):
    spec = CollisionSpec(restitution=0.5, angle=30.0, friction_angle=16.7, coulomb_cap="elastic",
                         velocity_arm="radius")
    with pytest.raises(UnrealizableOption, match="coulomb_cap = 'elastic'"):
        run_collision(spec, LammpsEngine(), tmp_path / "refused")
    assert not (tmp_path / "refused" / inputs.INPUT_NAME).exists()
    _, result = run_collision(spec, LammpsEngine(closest=True), tmp_path / "closest")
    meta = result.metadata
    assert len(meta["deviations"]) == 1 and "coulomb_cap" in meta["deviations"][0]
    assert meta["contact_model"]["coulomb_cap"] == "total"


# ----------------------------------------------------------------------------------------- failures
def test_failing_run_raises_with_the_error_line_and_keeps_workdir(tmp_path):
    engine = LammpsEngine()
    scene = small_bed(PAPER, duration=1e-4)
    work = tmp_path / "fail"
    work.mkdir()
    files = engine.write_input(scene, work)
    script = work / inputs.INPUT_NAME
    script.write_text(script.read_text().replace("timestep", "fix bad all no_such_fix_style\ntimestep"))
    with pytest.raises(EngineError, match="Unrecognized fix style") as err:
        engine.execute(scene, work)
    assert err.value.workdir == work and "ERROR" in err.value.log_tail
    assert files == [script, work / inputs.DATA_NAME] and (work / LOG_NAME).exists()


def test_unfinished_run_never_looks_complete(tmp_path):
    engine = LammpsEngine()
    scene = small_bed(PAPER, duration=2e-4)
    work = tmp_path / "short"
    files, wall = shortened_run(engine, scene, work)
    with pytest.raises(EngineError, match="did not finish"):
        engine.read_results(scene, work, wall, files)


def test_timeout_raises_and_keeps_workdir_with_the_partial_samples(tmp_path):
    engine = LammpsEngine(timeout=1.0)
    with pytest.raises(EngineTimeout, match="timed out") as err:
        engine.run(small_bed(PAPER, duration=2.0), tmp_path / "slow")
    assert (err.value.workdir / inputs.INPUT_NAME).exists() and (err.value.workdir / LOG_NAME).exists()
    partial = engine.partial_timeseries(err.value.workdir)
    assert partial is not None and list(partial.columns) == ["step", "kinetic_energy", "coordination"]
    assert 0 < partial["step"].iloc[-1] < small_bed(PAPER, duration=2.0).n_steps
    assert engine.partial_timeseries(tmp_path) is None


@pytest.mark.lammps(mpi_ranks=2)
def test_two_rank_mpi_matches_serial(tmp_path):
    scene = small_bed(PAPER, duration=4e-3)
    serial = LammpsEngine().run(scene, tmp_path / "np1")
    parallel = LammpsEngine(mpi_ranks=2).run(scene, tmp_path / "np2")
    assert parallel.metadata["processors"] == [2, 1, 1] and parallel.metadata["mpi_ranks"] == 2
    a, b = serial.timeseries, parallel.timeseries
    for col in a.columns:
        scale = max(float(a[col].abs().max()), 1e-12)
        np.testing.assert_allclose(b[col], a[col], atol=1e-6 * scale, err_msg=col)
