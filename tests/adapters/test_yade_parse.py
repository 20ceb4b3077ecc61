"""YADE output parsers (adapters/yade/parse.py) and read_results, on small outputs stored from a real run.

tests/adapters/data/yade/collision_e05/ holds a 150-step, 15-sample head-on collision (e = 0.5) run by
YadeEngine: the driver's timeseries.csv, DONE, contacts.json, params.json, yade.log and the saved scene.
"""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from adapters.base import METADATA_KEYS

from adapters.errors import EngineError
from adapters.scene import Scene
from adapters.yade import YadeEngine, parse

DATA = Path(__file__).parent / "data" / "yade"
RUN = DATA / "collision_e05"


@pytest.fixture(scope="module")
def scene() -> Scene:
    return Scene.load(RUN / "scene")


def test_parse_version_from_stored_banner():
    assert parse.parse_version((DATA / "version.txt").read_text()) == "2023.02a"


def test_parse_version_rejects_other_text():
    with pytest.raises(parse.ParseError, match="no 'Yade version:' line"):
        parse.parse_version("Welcome to something else\n")


def test_parse_done():
    assert parse.parse_done((RUN / "DONE").read_text()) == 150
    with pytest.raises(parse.ParseError, match="DONE marker malformed"):
        parse.parse_done("DONE\n")


def test_timeseries_columns_and_time(scene):
    text = (RUN / "timeseries.csv").read_text()
    ts = parse.parse_timeseries(text, scene.dt, scene.n_steps, scene.sample_every)
    assert scene.n_steps == 150 and scene.sample_every == 10
    assert len(ts) == 15
    np.testing.assert_allclose(ts["time"], np.arange(1, 16) * 10 * scene.dt, rtol=0, atol=1e-18)
    for b in (0, 1):
        assert {f"fx_{b}", f"contacts_{b}", f"x_{b}", f"wz_{b}"} <= set(ts.columns)
        assert ts[f"contacts_{b}"].dtype == np.int64
    assert "step" not in ts.columns
    # Newton's third law in the stored run, and contact at the first sample (spheres start 4 µm apart)
    np.testing.assert_allclose(ts["fx_0"], -ts["fx_1"], rtol=1e-12)
    assert ts["contacts_0"].iloc[0] == 1 and ts["coordination"].iloc[0] == 1.0


def test_truncated_timeseries_is_refused(scene):
    lines = (RUN / "timeseries.csv").read_text().splitlines(keepends=True)
    with pytest.raises(parse.ParseError, match="has 10 samples .* expected 15"):
        parse.parse_timeseries("".join(lines[:11]), scene.dt, scene.n_steps, scene.sample_every)


def test_timeseries_of_another_sampling_is_refused(scene):
    text = (RUN / "timeseries.csv").read_text()
    with pytest.raises(parse.ParseError, match="expected 30 at steps 5, 10"):
        parse.parse_timeseries(text, scene.dt, scene.n_steps, 5)


def test_empty_timeseries_is_refused(scene):
    with pytest.raises(parse.ParseError, match="unreadable"):
        parse.parse_timeseries("", scene.dt, scene.n_steps, scene.sample_every)


def test_parse_contacts_realized_constants(scene):
    contacts = parse.parse_contacts((RUN / "contacts.json").read_text())
    c = contacts["0-0"]
    mat = scene.materials[0]
    e_star = mat.young / (2 * (1 - mat.poisson ** 2))
    assert c["kno"] == pytest.approx(4 / 3 * e_star * math.sqrt(0.0125), rel=1e-12)
    assert c["betan"] == pytest.approx(0.23303, abs=2e-5)


def _copy_run(tmp_path: Path) -> Path:
    work = tmp_path / "run"
    shutil.copytree(RUN, work)
    return work


def test_read_results_builds_result(tmp_path, scene):
    work = _copy_run(tmp_path)
    res = YadeEngine().read_results(scene, work, 1.5, [work / "params.json"])
    assert len(res.timeseries) == 15
    md = res.metadata
    assert md["engine"] == "yade" and md["steps"] == 150 and md["precision"] == "double"
    assert md["scene_hash"] == scene.content_hash and md["deviations"] == []
    assert md["contact_model"]["damping_end"] == "clamped"
    assert set(METADATA_KEYS) <= set(md), set(METADATA_KEYS) - set(md)
    assert md["complete"] is True and md["scene_name"] == scene.name


def test_read_results_without_done_marker_is_engine_error(tmp_path, scene):
    work = _copy_run(tmp_path)
    (work / "DONE").unlink()
    with pytest.raises(EngineError, match="did not finish: DONE missing") as info:
        YadeEngine().read_results(scene, work, 1.0, [])
    assert info.value.workdir == work and "dragbench-driver" in info.value.log_tail


def test_read_results_with_wrong_step_count_is_engine_error(tmp_path, scene):
    work = _copy_run(tmp_path)
    (work / "DONE").write_text("DONE 140\n")
    with pytest.raises(EngineError, match="DONE marker says 140 steps, the scene has 150"):
        YadeEngine().read_results(scene, work, 1.0, [])


def test_read_results_with_truncated_series_is_engine_error(tmp_path, scene):
    work = _copy_run(tmp_path)
    lines = (work / "timeseries.csv").read_text().splitlines(keepends=True)
    (work / "timeseries.csv").write_text("".join(lines[:-1]))
    with pytest.raises(EngineError, match="has 14 samples"):
        YadeEngine().read_results(scene, work, 1.0, [])


def test_parse_snapshots_final_state(scene):
    snaps = parse.parse_snapshots(RUN / "snapshots.npz", 2, scene.n_steps, 0, scene.dt)
    assert set(snaps) == {"final_positions", "final_velocities", "final_angular_velocities"}
    ts = parse.parse_timeseries((RUN / "timeseries.csv").read_text(), scene.dt, scene.n_steps, scene.sample_every)
    # the last sample is at the final step, so the final state equals it
    np.testing.assert_array_equal(snaps["final_positions"][1], ts[["x_1", "y_1", "z_1"]].iloc[-1])
    np.testing.assert_array_equal(snaps["final_velocities"][0], ts[["vx_0", "vy_0", "vz_0"]].iloc[-1])


def test_parse_snapshots_refuses_missing_frames(tmp_path, scene):
    with pytest.raises(parse.ParseError, match="0 snapshots, expected 3 every 50 steps"):
        parse.parse_snapshots(RUN / "snapshots.npz", 2, scene.n_steps, 50, scene.dt)
    with pytest.raises(parse.ParseError, match="final_positions missing or not \\(3, 3\\)"):
        parse.parse_snapshots(RUN / "snapshots.npz", 3, scene.n_steps, 0, scene.dt)
    with pytest.raises(parse.ParseError, match="snapshots.npz missing"):
        parse.parse_snapshots(tmp_path / "snapshots.npz", 2, scene.n_steps, 0, scene.dt)


def test_read_results_without_snapshots_file_is_engine_error(tmp_path, scene):
    work = _copy_run(tmp_path)
    (work / "snapshots.npz").unlink()
    with pytest.raises(EngineError, match="snapshots.npz missing"):
        YadeEngine().read_results(scene, work, 1.0, [])
