"""``dragbench drag --snapshots DT``: each job's particles (reference engine, LIGGGHTS, YADE) exported into its
directory, read back with the real VTK reader (and MDAnalysis for the dump) and checked against the job's
Result; the bed is not re-settled."""
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from adapters import Result
from adapters.files import read_sealed_json
from validation.cli import main
from validation.drag.bed import bed_cache_key, drag_scene, load_bed
from validation.drag.presets import preset
from validation.drag.sweep import load_rows, plan, run_sweep, setup_from_dict

pytest.importorskip("vtkmodules", reason="pip install vtk (the test extra)")
pytest.importorskip("MDAnalysis", reason="pip install MDAnalysis (the test extra)")

_spec = importlib.util.spec_from_file_location("particle_readers",
                                               Path(__file__).parents[2] / "adapters" / "particle_readers.py")
readers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(readers)

DT = 0.01            #: snapshot interval [s]: 1000 steps of ci-tiny's Δt = 1e-5 s
TOTAL = 0.03         #: ci-tiny's 0.02 s transient + 0.01 s of averaging (20 samples): 3000 steps, 4 frames


def short_setup(**changes):
    return preset("ci-tiny", total_time=TOTAL, **changes)


def check_job_export(out: Path, row: dict) -> None:
    """The job's particles/ (drag.pvd + .vtu, drag.dump) hold its drag scene's initial state, every snapshot
    of its Result and its final state: positions, velocities and radii exact, the frame count DT's."""
    job_dir = out / "jobs" / row["key"]
    assert row["particles_dir"] == f"jobs/{row['key']}/particles" and (out / row["particles_dir"]).is_dir()
    job = read_sealed_json(job_dir / "job.json", row["key"])
    setup = setup_from_dict(job["setup"])
    scene = drag_scene(load_bed(Path(job["bed_dir"])), setup)
    assert scene.content_hash == row["scene_hash"] and scene.recording.snapshot_interval == DT
    result = Result.load(job_dir / "result")
    snaps = result.snapshots
    series = readers.read_pvd(job_dir / "particles" / "drag.pvd")
    every = round(DT / scene.dt)
    assert scene.n_steps == 3000 and result.metadata["steps"] == scene.n_steps
    assert [round(t / scene.dt) for t, _ in series] == list(range(0, scene.n_steps + 1, every)) == [0, 1000, 2000, 3000]
    assert len(snaps["times"]) == scene.n_steps // every == len(series) - 1    # the final state is the last snapshot
    np.testing.assert_array_equal(series[0][1]["points"], scene.particles.positions)
    for (t, frame), x, v in zip(series[1:], snaps["positions"], snaps["velocities"]):
        assert frame["step"] == round(t / scene.dt) and frame["cells"] == scene.particles.count
        np.testing.assert_array_equal(frame["points"], x)
        np.testing.assert_array_equal(frame["velocity"], v)
        np.testing.assert_array_equal(frame["radius"], scene.particles.radii)
    last = series[-1][1]
    np.testing.assert_array_equal(last["points"], snaps["final_positions"])
    np.testing.assert_array_equal(last["angular_velocity"], snaps["final_angular_velocities"])
    assert last["role"].tolist() == scene.particles.role.tolist()
    intruder = row["intruder"]                      # the geometric count is the engine's own count
    assert last["contacts"][intruder] == result.timeseries[f"contacts_{intruder}"].iloc[-1]
    dump = readers.read_dump(job_dir / "particles" / "drag.dump", scene.domain.lower)
    assert [f["step"] for f in dump] == [0, 1000, 2000, 3000]
    np.testing.assert_allclose(dump[-1]["positions"], snaps["final_positions"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(dump[-1]["radius"], scene.particles.radii, rtol=1e-7)


def test_drag_snapshots_flag_exports_every_job_and_reuses_the_bed(tiny_cache, tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["drag", "--preset", "ci-tiny", "--engines", "reference", "--set", f"total_time={TOTAL}",
                 "--snapshots", str(DT), "--branches", "0", "--workers", "0", "--no-report", "--json",
                 "--out", str(out), "--cache", str(tiny_cache)]) == 0
    (job,) = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert job["status"] == "done"
    (row,) = load_rows(out)
    # the snapshot interval is not a bed field: the job ran on the session's cached ci-tiny bed
    assert row["bed_key"] == bed_cache_key(short_setup(snapshot_interval=DT)) == bed_cache_key(preset("ci-tiny"))
    assert not (out / "cache").exists()
    # ... but it is part of the job key: a job with snapshots is another artefact
    (plain,) = plan([short_setup()], ["reference"], out, tiny_cache)
    assert row["key"] == job["key"] and plain.key != row["key"]
    check_job_export(out, row)
    # the exported frames are sealed with the job: an edited frame makes the job damaged (moved aside)
    frame = out / "jobs" / row["key"] / "particles" / "drag_001000.vtu"
    frame.write_text(frame.read_text().replace("TimeValue", "TimeValuf"))
    assert load_rows(out) == []


@pytest.mark.parametrize("engine", [pytest.param("liggghts", marks=pytest.mark.liggghts),
                                    pytest.param("yade", marks=pytest.mark.yade)])
def test_external_engine_drag_job_exports_its_snapshots(tiny_cache, tmp_path, engine):
    out = run_sweep([short_setup(snapshot_interval=DT)], [engine], tmp_path, workers=0, cache_dir=tiny_cache,
                    like_for_like=False)
    assert not out.failed, out.failed
    (row,) = out.rows
    assert row["engine"] == engine and row["bed_key"] == bed_cache_key(preset("ci-tiny"))
    check_job_export(tmp_path, row)


def test_snapshots_reach_the_setup_through_the_flag_set_and_sweep_files(tmp_path):
    from validation.drag_cli import register, setups_from_args

    import argparse

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    by_flag = setups_from_args(parser.parse_args(["drag", "--preset", "ci-tiny", "--snapshots", "0.02"]))
    by_set = setups_from_args(parser.parse_args(["drag", "--preset", "ci-tiny", "--set", "snapshot_interval=0.02"]))
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('preset = "ci-tiny"\n[setup]\nsnapshot_interval = 0.02\n')
    by_file = setups_from_args(parser.parse_args(["drag", "--config", str(sweep)]))
    assert by_flag == by_set == by_file and by_flag[0].snapshot_interval == 0.02
    assert setups_from_args(parser.parse_args(["drag", "--preset", "ci-tiny"]))[0].snapshot_interval == 0


@pytest.mark.parametrize("value, why", [("-0.01", "must be a time >= 0 s"), ("nan", "must be a time >= 0 s"),
                                        ("1e-6", "must be between dt = 1e-05 s"),
                                        ("0.5", "and the drag run's duration 0.07 s")])
def test_bad_snapshot_interval_is_refused_before_anything_runs(tmp_path, capsys, value, why):
    assert main(["drag", "--preset", "ci-tiny", "--snapshots", value, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"snapshot_interval = {float(value)!r}: " in err and why in err
    assert not (tmp_path / "out").exists()


def test_branch_studies_ignore_the_snapshot_interval(tmp_path, monkeypatch):
    """Snapshots are the sweep job's export: a branch study neither records them nor is keyed by them."""
    from adapters import factory, get_engine
    from validation.drag import branches

    seen = []

    def fake_paired_branches(setup, *args, **kwargs):
        seen.append(setup)
        return {}

    monkeypatch.setattr(branches, "paired_branches", fake_paired_branches)
    # identities without an engine binary: every engine reports the reference engine's identity here
    monkeypatch.setattr(factory, "batch_engine", lambda name, **options: get_engine("reference"))
    engines, plan = ["reference", "liggghts"], branches.PRESET_BRANCHES["ci-tiny"]
    plain = branches.branch_study(short_setup(), engines, tmp_path, tmp_path, plan)
    snapped = branches.branch_study(short_setup(snapshot_interval=DT), engines, tmp_path, tmp_path, plan)
    assert snapped["key"] == plain["key"] and snapped["cached"] and len(seen) == 1
    assert seen[0].snapshot_interval == 0
