"""The ci-tiny sweep on YADE and LIGGGHTS, on the same settled bed as the reference engine.

Skipped (tests/conftest.py) only when the engine itself is unavailable; an adapter that cannot be imported
fails.
"""
import json
import math

import pytest

from validation.drag.analysis import cross_engine
from validation.drag.presets import preset
from validation.drag.report import build_report, results_table
from validation.drag.sweep import grid, run_sweep


def _json_objects(text: str) -> list[dict]:
    """The CLI's --json output: JSON Lines (one object per job), or one JSON array."""
    text = text.strip()
    return json.loads(text) if text.startswith("[") else [json.loads(x) for x in text.splitlines() if x.strip()]


@pytest.mark.parametrize("engine", [pytest.param("yade", marks=pytest.mark.yade),
                                    pytest.param("liggghts", marks=pytest.mark.liggghts)])
def test_ci_tiny_sweep_matches_the_reference_on_the_same_bed(engine, tiny_cache, tmp_path):
    setups = grid(preset("ci-tiny"), [0.05], [0.5], [15.0])
    out = run_sweep(setups, ["reference", engine], tmp_path, workers=0, cache_dir=tiny_cache)
    assert not out.failed, out.failed
    rows = {r["engine"]: r for r in out.rows}
    assert rows[engine]["bed_key"] == rows["reference"]["bed_key"]
    assert rows[engine]["scene_hash"] == rows["reference"]["scene_hash"]     # the identical scene
    r = rows[engine]
    assert math.isfinite(r["mean_force"]) and r["mean_force"] > 0 and r["contacts"] > 0
    cross = cross_engine(results_table(tmp_path))
    cross = cross[cross["reference"] == "reference"]    # LIGGGHTS also gets a like-for-like reference run
    assert len(cross) == (2 if engine == "liggghts" else 1)
    cross = cross[cross["engine"] == engine]
    # same bed, same parameters: the engines must agree within their intervals (drag) and closely (contacts)
    assert bool(cross["overlap"].iloc[0]), cross.to_dict("records")
    assert r["contacts"] == pytest.approx(rows["reference"]["contacts"], rel=0.25)
    text = build_report(tmp_path).read_text()
    assert "## Cross-engine comparison" in text and engine in text


@pytest.mark.liggghts(mpi_ranks=2)
def test_mpi_flag_runs_liggghts_on_two_ranks(tiny_cache, tmp_path, capsys):
    import argparse

    from validation import drag_cli

    parser = argparse.ArgumentParser(prog="dragbench")
    drag_cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["drag", "--preset", "ci-tiny", "--engines", "reference,liggghts", "--mpi", "2",
                              "--radii", "0.05", "--speeds", "0.5", "--friction", "15", "--workers", "0",
                              "--out", str(tmp_path), "--cache", str(tiny_cache), "--no-report", "--json"])
    assert args.func(args) == 0
    records = _json_objects(capsys.readouterr().out)
    jobs = {j["engine"]: j for j in records if "status" in j}
    metas = [json.loads(p.read_text()) for p in (tmp_path / "jobs").glob("*/job.json")]
    (study,) = (tmp_path / "branches").iterdir()         # ci-tiny runs its paired branches too
    assert json.loads((study / "branches.json").read_text())["comparisons"]
    assert {(r["engine"], r["reference"]) for r in records if r.get("record") == "branch_pair"} == {
        ("liggghts", "reference (reset)"), ("liggghts", "reference (liggghts model)"), ("reference (reset)", "reference")}
    assert {m["engine"]: m["options"].get("mpi_ranks") for m in metas}["liggghts"] == 2
    ref, lig = jobs["reference"], jobs["liggghts"]
    assert lig["mean_force"] > 0
    assert abs(lig["mean_force"] - ref["mean_force"]) <= lig["mean_force_ci"] + ref["mean_force_ci"]
