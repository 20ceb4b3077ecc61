"""scripts/paper_branches.py: refuses bad Froude numbers before anything runs, and hands each point's set-up,
LIGGGHTS' realized model and the branch plan to validation.drag.branches.paired_branches."""
import importlib.util
import json
import math
from pathlib import Path

import pytest

from validation.drag.branches import RELOAD_SKIP, BranchPlan

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "paper_branches.py"


def load_script():
    spec = importlib.util.spec_from_file_location("paper_branches", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("froude", ["2,x", "-1", "nan", "0"])
def test_a_bad_froude_number_is_refused_in_one_line_before_anything_runs(froude, capsys, monkeypatch):
    script = load_script()
    monkeypatch.setattr(script, "paired_branches", lambda *a, **k: pytest.fail("ran"))
    monkeypatch.setattr(script, "liggghts_model", lambda *a, **k: pytest.fail("ran"))
    with pytest.raises(SystemExit) as stop:
        script.main(["--froude", froude])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--froude" in err and repr(froude) in err


def test_each_point_gets_its_speed_liggghts_model_and_plan(tmp_path, capsys, monkeypatch):
    script = load_script()
    calls = []

    def fake_branches(setup, cache, work, engines, **plan):
        calls.append((setup, Path(cache), Path(work), engines, plan))
        return {"comparisons": [{"engine": "yade", "reference": "reference", "branches": 4, "ratio": 1.0,
                                 "ratio_ci": 0.001, "unpaired_ratio_ci": 0.3, "verdict": "same"}]}

    monkeypatch.setattr(script, "paired_branches", fake_branches)
    monkeypatch.setattr(script, "liggghts_model", lambda setup, cache: {"tangential_spring": "total"})
    assert script.main(["--froude", "2,0.5", "--cache", str(tmp_path / "c"), "--out", str(tmp_path / "o"),
                        "--yade-branches", "3"]) == 0
    assert [round(2 * s.speed / math.sqrt(s.gravity * s.intruder_radius), 12) for s, *_ in calls] == [2.0, 0.5]
    setup, cache, work, engines, plan = calls[1]
    assert (setup.friction_angle, setup.intruder_radius, cache) == (15.0, 0.1, tmp_path / "c")
    assert work == tmp_path / "o" / "work" / "paper-R0.1-th15-fr0.5"
    assert engines == ["reference", "liggghts", "yade"]
    assert plan["models"] == {"liggghts": {"tangential_spring": "total"}} and plan["counts"] == {"yade": 3}
    assert plan["plan"] == BranchPlan(count=8, span=1.0, window=0.03, skip=RELOAD_SKIP)
    assert plan["reset_check"] is False
    study = json.loads((tmp_path / "o" / "branches" / "paper-R0.1-th15-fr0.5-steady" / "branches.json").read_text())
    assert study["key"] == "paper-R0.1-th15-fr0.5-steady" and study["wall_time"] >= 0     # the store's layout
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [x["froude"] for x in lines] == [2.0, 0.5] and lines[0]["verdict"] == "same"


def test_mpi_ranks_reach_the_engines_and_name_the_study(tmp_path, monkeypatch):
    script = load_script()
    seen = {}

    def fake_branches(setup, cache, work, engines, **plan):
        seen.update(work=Path(work), mpi=plan["mpi"], engines=engines, models=plan["models"])
        return {"comparisons": []}

    monkeypatch.setattr(script, "paired_branches", fake_branches)
    monkeypatch.setattr(script, "liggghts_model", lambda setup, cache: {})
    assert script.main(["--froude", "0.5", "--engines", "reference,liggghts", "--mpi-ranks", "2",
                        "--out", str(tmp_path)]) == 0
    assert seen == {"work": tmp_path / "work" / "paper-R0.1-th15-fr0.5-mpi2", "mpi": 2,
                    "engines": ["reference", "liggghts"], "models": {"liggghts": {}}}
    assert (tmp_path / "branches" / "paper-R0.1-th15-fr0.5-mpi2-steady" / "branches.json").is_file()


@pytest.mark.parametrize("flag, value", [("--span", "0"), ("--window", "nan"), ("--skip", "-0.01"), ("--count", "1")])
def test_a_bad_branch_plan_is_refused_in_one_line_before_anything_runs(flag, value, capsys, monkeypatch):
    script = load_script()
    monkeypatch.setattr(script, "paired_branches", lambda *a, **k: pytest.fail("ran"))
    monkeypatch.setattr(script, "liggghts_model", lambda *a, **k: pytest.fail("ran"))
    with pytest.raises(SystemExit) as stop:
        script.main(["--froude", "1", flag, value])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert value in err and ("branch" in err)


def test_the_study_directory_gets_the_traces_beside_branches_json(tmp_path, monkeypatch):
    script = load_script()

    def fake_branches(setup, cache, work, engines, **plan):
        Path(work).mkdir(parents=True, exist_ok=True)
        (Path(work) / "traces.npz").write_bytes(b"traces")
        return {"comparisons": [], "traces": {"file": "traces.npz"}}

    monkeypatch.setattr(script, "paired_branches", fake_branches)
    monkeypatch.setattr(script, "liggghts_model", lambda setup, cache: {})
    assert script.main(["--froude", "1", "--engines", "reference,liggghts", "--out", str(tmp_path),
                        "--reset-check"]) == 0
    study = tmp_path / "branches" / "paper-R0.1-th15-fr1-steady"
    assert (study / "traces.npz").read_bytes() == b"traces" and (study / "branches.json").is_file()
