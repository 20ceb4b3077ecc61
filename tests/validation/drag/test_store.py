"""The results store: a tiny sweep's jobs copied, checked by their seals, reported without rerunning."""
import argparse
import json

import numpy as np
import pandas as pd
import pytest

from validation import drag_cli, store_cli
from validation.drag.presets import preset
from validation.drag.store import add_jobs, check_store, reduced_series, store_rows
from validation.drag.sweep import grid, load_rows, run_sweep


@pytest.fixture(scope="module")
def tiny_sweep(tiny_cache, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    res = run_sweep(grid(preset("ci-tiny"), [0.05], [0.5, 1.0], [15.0]), ["reference"], out, workers=0,
                    cache_dir=tiny_cache)
    assert not res.failed and len(res.rows) == 2
    return out


def _parser():
    parser = argparse.ArgumentParser(prog="dragbench")
    sub = parser.add_subparsers(dest="command", required=True)
    drag_cli.register(sub)
    store_cli.register(sub)
    return parser


def test_add_copies_measurements_series_bed_and_provenance(tiny_sweep, tmp_path):
    store = tmp_path / "store"
    outcome = add_jobs(tiny_sweep, store)
    assert len(outcome.added) == 2 and not outcome.damaged
    assert {r["key"]: r["mean_force"] for r in store_rows(store)} == {r["key"]: r["mean_force"]
                                                                        for r in load_rows(tiny_sweep)}
    for key in outcome.added:
        job = json.loads((store / "jobs" / key / "job.json").read_text())
        prov = job["provenance"]
        assert prov["engine"] == "reference" and prov["source_fingerprint"] == job["identity"]["source_fingerprint"]
        assert prov["command"].startswith("dragbench drag --preset ci-tiny --engines reference")
        assert prov["finished"].endswith("Z") and prov["machine"]["host"] and prov["version"]
        assert (store / "beds" / job["bed_key"] / "bed.json").exists()
        files = {p.name for p in (store / "jobs" / key).rglob("*") if p.is_file()}
        assert files == {"job.json", "measurement.json", "timeseries.csv", "metadata.json"}   # no snapshots
        full = pd.read_csv(tiny_sweep / "jobs" / key / "result" / "timeseries.csv")
        kept = pd.read_csv(store / "jobs" / key / "result" / "timeseries.csv")
        assert len(kept) == len(full) and len(kept.columns) < len(full.columns)
        col = next(c for c in kept.columns if c.startswith("fx_"))
        assert np.allclose(kept[col], full[col], rtol=1e-6)
    again = add_jobs(tiny_sweep, store)
    assert not again.added and sorted(again.present) == sorted(outcome.added)


def test_report_from_the_store_matches_the_sweeps(tiny_sweep, tmp_path):
    store = tmp_path / "store"
    add_jobs(tiny_sweep, store)
    args = _parser().parse_args(["report", "--store", str(store)])
    assert args.func(args) == 0
    stored = pd.read_csv(store / "report" / "results.csv")
    from validation.drag.report import build_report
    build_report(tiny_sweep)
    direct = pd.read_csv(tiny_sweep / "report" / "results.csv")
    assert np.allclose(stored.sort_values("key")["mean_force"], direct.sort_values("key")["mean_force"])
    text = (store / "report" / "report.md").read_text()
    assert "(bed not in" not in text and "## Paper claims" in text


def test_damaged_jobs_are_left_out_and_reported(tiny_sweep, tmp_path, capsys):
    copy = tmp_path / "sweep"
    import shutil
    shutil.copytree(tiny_sweep, copy)
    victim = sorted((copy / "jobs").iterdir())[0]
    ts = victim / "result" / "timeseries.csv"
    ts.write_text(ts.read_text().replace("0.", "1.", 1))                 # an edited series fails its digest
    args = _parser().parse_args(["store", "add", str(copy), "--store", str(tmp_path / "store")])
    assert args.func(args) == 1
    assert "1 added, 0 already stored, 1 damaged" in capsys.readouterr().out
    stored = next((tmp_path / "store" / "jobs").iterdir())
    assert not check_store(tmp_path / "store")
    m = stored / "measurement.json"
    m.write_text(m.read_text().replace('"mean_force": ', '"mean_force": 1', 1))
    assert [k for k, _ in check_store(tmp_path / "store")] == [stored.name]
    chk = _parser().parse_args(["store", "check", "--store", str(tmp_path / "store")])
    assert chk.func(chk) == 1


def test_reduced_series_averages_blocks_past_the_limit():
    t = np.arange(1, 11) * 1e-3
    ts = pd.DataFrame({"time": t, "kinetic_energy": 0.0, "coordination": np.arange(10.0),
                       "fx_7": -np.arange(10.0), "fy_7": 0.0, "contacts_7": 3})
    small = reduced_series(ts, 7, max_samples=5)
    assert list(small.columns) == ["time", "fx_7", "contacts_7", "coordination"]
    assert np.allclose(small["fx_7"], [-0.5, -2.5, -4.5, -6.5, -8.5]) and np.allclose(small["time"], t[1::2])
    assert len(reduced_series(ts, 7, max_samples=20)) == 10
    with pytest.raises(ValueError, match="fx_3"):
        reduced_series(ts, 3)


def test_bad_inputs_are_one_line_errors(tmp_path):
    with pytest.raises(ValueError, match="no jobs/ or branches/ directory"):
        add_jobs(tmp_path, tmp_path / "store")
    args = _parser().parse_args(["report", "--store", str(tmp_path)])
    with pytest.raises(ValueError, match="not a results store"):
        args.func(args)


@pytest.mark.parametrize("content, message", [
    ('{"format": 1', r"store.json unreadable \(JSONDecodeError\)"),
    ("[1, 2]", r"store.json unreadable \(AttributeError\)"),
    ('{"format": 99}', r"format 99, this dragbench reads format 1"),
])
def test_a_damaged_store_json_is_a_one_line_error_for_add_check_and_report(tiny_sweep, tmp_path, content, message):
    store = tmp_path / "store"
    add_jobs(tiny_sweep, store)
    (store / "store.json").write_text(content)
    for argv in (["store", "add", str(tiny_sweep), "--store", str(store)], ["store", "check", "--store", str(store)],
                 ["report", "--store", str(store)]):
        args = _parser().parse_args(argv)
        with pytest.raises(ValueError, match=rf"^store = '{store}': {message}"):
            args.func(args)


def test_a_damaged_stored_job_is_left_out_of_the_store_report_and_said_so(tiny_sweep, tmp_path, caplog):
    store = tmp_path / "store"
    add_jobs(tiny_sweep, store)
    victim = sorted((store / "jobs").iterdir())[0]
    (victim / "job.json").write_text("{")
    args = _parser().parse_args(["report", "--store", str(store)])
    with caplog.at_level("WARNING"):
        assert args.func(args) == 0
    assert f"damaged cache entry {victim}" in caplog.text and "left out" in caplog.text
    assert "recomputed" not in caplog.text.split("left out")[0]
    assert len(pd.read_csv(store / "report" / "results.csv")) == 1


def test_a_sweep_on_another_kernel_takes_what_the_store_measured_and_runs_the_rest(tiny_sweep, tmp_path,
                                                                                   monkeypatch, caplog):
    """A campaign resumed on a new machine by a changed kernel: its bed is settled again (a new key, the same
    bits), the two stored points are copied from the store instead of run, the new point runs, and a stored job
    that is damaged is left out (said so) and run again."""
    import shutil

    import reference_engine
    from adapters.reference import ReferenceEngine
    from validation.drag import sweep as sweep_mod

    store = tmp_path / "store"
    add_jobs(tiny_sweep, store)
    stored = {r["speed"]: r for r in store_rows(store)}
    copy = tmp_path / "reference_engine"
    shutil.copytree(reference_engine.__path__[0], copy, ignore=shutil.ignore_patterns("__pycache__"))
    with open(copy / "forces.py", "a") as fh:
        fh.write("\n# a kernel edit\n")
    own = ReferenceEngine().source_paths()[0]
    monkeypatch.setattr(ReferenceEngine, "source_paths", lambda self: (own, copy))
    setups = grid(preset("ci-tiny"), [0.05], [0.5, 1.0, 1.5], [15.0])
    out = tmp_path / "resumed"
    res = run_sweep(setups, ["reference"], out, workers=0, stored=store)
    assert not res.failed and len(res.ran) == 1 and len(res.cached) == 2 and len(res.rows) == 3
    rows = {r["speed"]: r for r in res.rows}
    for v in (0.5, 1.0):
        assert rows[v]["key"] == stored[v]["key"] and rows[v]["mean_force"] == stored[v]["mean_force"]
        assert (out / "jobs" / stored[v]["key"] / "measurement.json").exists()
    assert rows[1.5]["key"] not in {r["key"] for r in stored.values()}
    assert rows[1.5]["source_fingerprint"] != stored[0.5]["source_fingerprint"]      # run by the edited kernel
    # again: nothing runs; the sweep's own output now holds all three
    assert run_sweep(setups, ["reference"], out, workers=0, stored=store).ran == []
    assert len(load_rows(out)) == 3
    # a damaged stored job is not taken: it runs
    victim = store / "jobs" / stored[0.5]["key"] / "measurement.json"
    victim.write_text(victim.read_text().replace('"mean_force": ', '"mean_force": 1', 1))
    with caplog.at_level("WARNING"):
        again = run_sweep(setups[:1], ["reference"], tmp_path / "third", workers=0, stored=store)
    assert len(again.ran) == 1 and "left out" in caplog.text and not again.failed
    assert sweep_mod.measured_point("reference", "abc", {"a": 1}, None, {"closest": True, "progress": False}) == \
        sweep_mod.measured_point("reference", "abc", {"a": 1}, None, {"closest": True, "checkpoint_every": 5.0})


def test_skip_stored_must_be_a_store(tmp_path):
    args = _parser().parse_args(["drag", "--preset", "ci-tiny", "--engines", "reference", "--skip-stored",
                                 str(tmp_path / "nowhere"), "--out", str(tmp_path / "out")])
    with pytest.raises(ValueError, match=r"^skip_stored = '.*nowhere': no jobs/ directory there"):
        args.func(args)
    assert not (tmp_path / "out").exists()


def _study(key, ratio=1.0001):
    """A finished branch study as validation/drag/branches.py writes it (the fields the report reads)."""
    return {"key": key, "preset": "paper", "radius": 0.1, "speed": 0.99, "friction_angle": 15.0, "froude": 2.0,
            "count": 8, "spacing": 0.05, "window": 0.03, "skip": 0.0, "chain_wall_time": 10.0, "wall_time": 20.0,
            "cpu_time": {"reference": 1.0, "yade": 5.0},
            "comparisons": [{"engine": "yade", "reference": "reference", "branches": 8, "ratio": ratio,
                             "ratio_ci": 0.001, "unpaired_ratio_ci": 0.3, "comparison": "same model, two codes",
                             "verdict": "same"}]}


def test_branch_studies_are_stored_checked_and_reported(tiny_sweep, tmp_path, capsys):
    """A branch-study output (no jobs/) adds its studies, once; a damaged one is left out and said so; the
    store's report lists the stored studies with the cross-engine verdicts."""
    import shutil
    out = tmp_path / "branch-out"
    for key in ("paper-R0.1-th15-fr2", "paper-R0.1-th15-fr0.5"):
        (out / "branches" / key).mkdir(parents=True)
        (out / "branches" / key / "branches.json").write_text(json.dumps(_study(key)))
    (out / "work" / "engine-run").mkdir(parents=True)                       # engine work: never copied
    (out / "branches" / "paper-R0.1-th15-fr0.5" / "branches.json").write_text('{"key": "paper-R0.1-th1')
    store = tmp_path / "store"
    shutil.copytree(tiny_sweep, tmp_path / "sweep")
    add_jobs(tmp_path / "sweep", store)
    args = _parser().parse_args(["store", "add", str(out), "--store", str(store)])
    assert args.func(args) == 1
    captured = capsys.readouterr()
    assert "1 branch studies added" in captured.out
    assert f"damaged: {out / 'branches' / 'paper-R0.1-th15-fr0.5'}" in captured.err
    assert sorted(p.name for p in (store / "branches").iterdir()) == ["paper-R0.1-th15-fr2"]
    assert [p.name for p in (store / "branches" / "paper-R0.1-th15-fr2").iterdir()] == ["branches.json"]
    assert not (store / "work").exists()
    (out / "branches" / "paper-R0.1-th15-fr2" / "branches.json").write_text(
        json.dumps(_study("paper-R0.1-th15-fr2", ratio=2.0)))                # a stored study is left as it is
    again = add_jobs(out, store)
    assert again.branches_added == [] and again.branches_damaged == ["paper-R0.1-th15-fr0.5"]
    assert json.loads((store / "branches" / "paper-R0.1-th15-fr2" / "branches.json").read_text())[
        "comparisons"][0]["ratio"] == 1.0001
    report = _parser().parse_args(["report", "--store", str(store)])
    assert report.func(report) == 0
    text = (store / "report" / "report.md").read_text()
    assert "yade vs reference (same model, two codes; `paper`, R = 0.1 m" in text and "ratio 1.0001" in text
