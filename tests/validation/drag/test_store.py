"""The results store: a tiny sweep's jobs copied, checked by their seals, reported without rerunning."""
import argparse
import json

import numpy as np
import pandas as pd
import pytest

from validation import drag_cli, store_cli
from validation.drag.presets import preset
from adapters.files import read_sealed_json, seal
from validation import cli
from validation.drag.store import add_jobs, check_store, reduced_series, store_rows
from validation.drag.sweep import grid, load_rows, run_sweep

from damaged import DAMAGES
from damaged import damage as damage_file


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
        assert files == {"job.json", "measurement.json", "timeseries.csv", "metadata.json", "bed.json"}   # no snapshots
        assert (store / "jobs" / key / "bed.json").read_bytes() == (store / "beds" / job["bed_key"] / "bed.json"
                                                                     ).read_bytes()
        full = pd.read_csv(tiny_sweep / "jobs" / key / "result" / "timeseries.csv")
        kept = pd.read_csv(store / "jobs" / key / "result" / "timeseries.csv")
        assert len(kept) == len(full) and len(kept.columns) < len(full.columns)
        col = next(c for c in kept.columns if c.startswith("fx_"))
        assert np.allclose(kept[col], full[col], rtol=1e-6)
    again = add_jobs(tiny_sweep, store)
    assert not again.added and sorted(again.present) == sorted(outcome.added) and not again.repaired
    assert check_store(store) == []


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
    assert "yade vs reference (same model, two codes; `paper`, " in text and "ratio 1.0001" in text
    assert "Fr = 2 (R = 0.1 m, v = 0.99 m/s), θ = 15°" in text          # the verdict line names Fr, not only v


# --- a store that is whole and self-contained -------------------------------------------------------------

def _reseal(path, key, **changes):
    """Rewrite the sealed JSON ``path`` with ``changes``, sealed again for ``key`` (what a crafted file does)."""
    record = {k: v for k, v in json.loads(path.read_text()).items() if k != "checksum"}
    path.write_text(json.dumps(seal({**record, **changes}, key)))


def _moved_sweep(tiny_sweep, tiny_cache, dest):
    """The tiny sweep as it lies after being moved from the machine that ran it: its bed cache in
    ``dest/cache``, its jobs still recording the absolute ``bed_dir`` of that machine (gone)."""
    import shutil
    shutil.copytree(tiny_sweep, dest)
    shutil.copytree(tiny_cache / "beds", dest / "cache" / "beds", ignore=shutil.ignore_patterns(".locks"))
    for d in (dest / "jobs").iterdir():
        bed_key = json.loads((d / "job.json").read_text())["bed_key"]
        _reseal(d / "job.json", d.name, bed_dir=f"/nonexistent/old-machine/out/cache/beds/{bed_key}")
    return dest


def test_an_add_killed_before_the_beds_is_mended_by_the_next_add_of_a_moved_output(tiny_sweep, tiny_cache,
                                                                                    tmp_path):
    moved = _moved_sweep(tiny_sweep, tiny_cache, tmp_path / "moved")
    store = tmp_path / "store"
    first = add_jobs(moved, store)             # the bed found in the moved output's cache, not at bed_dir
    assert len(first.added) == 2 and not first.bedless and check_store(store) == []
    for d in (store / "jobs").iterdir():       # what an add killed between the jobs and their beds left
        (d / "bed.json").unlink()
    import shutil
    shutil.rmtree(store / "beds")
    assert sorted(k for k, why in check_store(store) if why.startswith("bed.json: missing")) == sorted(first.added)
    again = add_jobs(moved, store)
    assert sorted(again.repaired) == sorted(first.added) and sorted(again.present) == sorted(first.added)
    assert check_store(store) == []
    bed_key = json.loads(next((store / "jobs").iterdir()).joinpath("job.json").read_text())["bed_key"]
    assert read_sealed_json(store / "beds" / bed_key / "bed.json", bed_key)
    # `store repair` mends a store whose jobs lost their copies from the store's own beds/
    for d in (store / "jobs").iterdir():
        (d / "bed.json").unlink()
    args = _parser().parse_args(["store", "repair", "--store", str(store)])
    assert args.func(args) == 0 and check_store(store) == []


def _far_bed(real, dest, bed_key):
    """A sound-looking bed description of ``bed_key`` (sealed) whose intruder lies 1 m deeper than in ``real``."""
    info = json.loads(real.read_text())
    dest.mkdir(parents=True)
    (dest / "bed.json").write_text(json.dumps(seal({k: v for k, v in info.items() if k != "checksum"}
                                                   | {"intruder_depth": info["intruder_depth"] + 1.0}, bed_key)))
    return dest


def test_the_store_report_reads_no_bed_dir_outside_the_store(tiny_sweep, tmp_path):
    """A store whose bed descriptions are gone: the report must not fall back on the absolute bed_dir its jobs
    record (here a bed that would put every run into another bed size)."""
    import shutil
    store = tmp_path / "store"
    add_jobs(tiny_sweep, store)
    keys = [d.name for d in (store / "jobs").iterdir()]
    bed_key = json.loads((store / "jobs" / keys[0] / "job.json").read_text())["bed_key"]
    elsewhere = _far_bed(store / "beds" / bed_key / "bed.json", tmp_path / "elsewhere" / bed_key, bed_key)
    shutil.rmtree(store / "beds")
    for k in keys:
        (store / "jobs" / k / "bed.json").unlink(missing_ok=True)
        _reseal(store / "jobs" / k / "job.json", k, bed_dir=str(elsewhere))
    args = _parser().parse_args(["report", "--store", str(store)])
    assert args.func(args) == 0
    sizes = set(pd.read_csv(store / "report" / "results.csv")["bed_size"])
    assert sizes and not any("intended" in s for s in sizes)
    assert f"no sound description of bed {bed_key}" in (store / "report" / "report.md").read_text()


def test_an_edited_bed_description_is_flagged_and_never_regroups_the_report(tiny_sweep, tmp_path, caplog):
    store = tmp_path / "store"
    add_jobs(tiny_sweep, store)
    args = _parser().parse_args(["report", "--store", str(store)])
    assert args.func(args) == 0
    sizes = set(pd.read_csv(store / "report" / "results.csv")["bed_size"])
    keys = sorted(d.name for d in (store / "jobs").iterdir())
    bed_key = json.loads((store / "jobs" / keys[0] / "job.json").read_text())["bed_key"]
    index = store / "beds" / bed_key / "bed.json"
    info = json.loads(index.read_text())
    index.write_text(json.dumps({**info, "intruder_depth": info["intruder_depth"] + 1.0}))      # seal now wrong
    assert check_store(store) == [(f"beds/{bed_key}/bed.json", "checksum mismatch (edited or damaged)")]
    assert args.func(args) == 0
    assert set(pd.read_csv(store / "report" / "results.csv")["bed_size"]) == sizes      # the jobs' copies used
    for k in keys:                                            # every copy edited: the report has no description
        own = store / "jobs" / k / "bed.json"
        own.write_text(own.read_text().replace('"intruder_depth": ', '"intruder_depth": 1', 1))
    assert sorted(k for k, why in check_store(store) if why.startswith("bed.json: checksum mismatch")) == keys
    with caplog.at_level("WARNING"):
        assert args.func(args) == 0
    for path in [index] + [store / "jobs" / k / "bed.json" for k in keys]:
        assert f"bed description {path} left out: checksum mismatch" in caplog.text
    assert set(pd.read_csv(store / "report" / "results.csv")["bed_size"]) == sizes
    assert f"no sound description of bed {bed_key}" in (store / "report" / "report.md").read_text()
    chk = _parser().parse_args(["store", "check", "--store", str(store)])
    assert chk.func(chk) == 1


def test_a_crafted_bed_key_never_names_a_path(tiny_sweep, tiny_cache, tmp_path):
    """bed_key = "../../x", sealed again: store add leaves the job out (nothing written outside the store),
    store check flags it in a store, and a named bed with that key is refused."""
    import shutil

    from adapters.files import DamagedArtefact
    from validation.drag.bed import load_bed

    copy = tmp_path / "sweep"
    shutil.copytree(tiny_sweep, copy)
    victim = sorted((copy / "jobs").iterdir())[0]
    _reseal(victim / "job.json", victim.name, bed_key="../../x")
    (copy / "jobs" / "notakey").mkdir()
    store = tmp_path / "a" / "b" / "store"
    outcome = add_jobs(copy, store)
    assert sorted(outcome.damaged) == sorted([victim.name, "notakey"]) and len(outcome.added) == 1
    assert not (tmp_path / "a" / "b" / "x").exists() and not (tmp_path / "a" / "x").exists()
    stored = next((store / "jobs").iterdir())
    _reseal(stored / "job.json", stored.name, bed_key="../../x")
    assert check_store(store) == [(stored.name, "job.json: bed_key = '../../x' is not a cache key (24 lowercase "
                                                "hex digits)")]
    named = tmp_path / "named"
    bed_dir = next(d for d in (tiny_cache / "beds").iterdir() if not d.name.startswith("."))
    shutil.copytree(bed_dir, named)
    _reseal(named / "bed.json", "../../x")
    with pytest.raises(DamagedArtefact, match="is not a cache key"):
        load_bed(named)


def test_drag_into_a_results_store_is_refused_before_anything_runs(tiny_sweep, tiny_cache, tmp_path, capsys):
    store = tmp_path / "store"
    add_jobs(tiny_sweep, store)
    before = sorted(p.relative_to(store) for p in store.rglob("*"))
    assert cli.main(["drag", "--preset", "ci-tiny", "--engines", "reference", "--speeds", "0.5", "--no-report",
                     "--cache", str(tiny_cache), "--out", str(store)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"dragbench drag: error: --out = '{store}': is a results store (it holds store.json); give a "
                   "sweep its own output directory and copy the finished jobs in with dragbench store add")
    with pytest.raises(ValueError, match=r"^out = .*: is a results store"):
        run_sweep(grid(preset("ci-tiny"), [0.05], [0.5], [15.0]), ["reference"], store, workers=0,
                  cache_dir=tiny_cache)
    assert sorted(p.relative_to(store) for p in store.rglob("*")) == before


def test_check_flags_jobs_without_provenance_stray_entries_and_temporary_files(tiny_sweep, tmp_path, capsys):
    """What a sweep written straight into the store leaves: a job without provenance, its cache and locks, a
    temporary directory of a killed write — each flagged, and the store is not called intact."""
    import shutil
    store = tmp_path / "store"
    add_jobs(tiny_sweep, store)
    plain = sorted((tiny_sweep / "jobs").iterdir())[0]
    shutil.rmtree(store / "jobs" / plain.name)
    shutil.copytree(plain, store / "jobs" / plain.name)         # the sweep's own job: no provenance
    shutil.copy(store / "beds" / json.loads((plain / "job.json").read_text())["bed_key"] / "bed.json",
                store / "jobs" / plain.name / "bed.json")
    (store / "cache" / "beds").mkdir(parents=True)
    (store / "locks").mkdir()
    tmp_job = store / "jobs" / f".{plain.name}.host-1.abc.tmp"
    tmp_job.mkdir()
    (store / "jobs" / "README").write_text("x")
    other = next(d for d in (store / "jobs").iterdir() if d.name not in (plain.name, tmp_job.name, "README"))
    (other / "snapshot.npz").write_bytes(b"")
    bad = {}
    for entry, why in check_store(store):
        bad.setdefault(entry, []).append(why)
    mine = bad.pop(plain.name)              # the sweep's job: no provenance, and its full series' extras
    assert mine[0].startswith("job.json: no provenance") and all("stray entry" in w for w in mine[1:])
    assert [w.split(":")[0] for w in bad.pop(other.name)] == ["snapshot.npz"]
    assert bad.pop(f"jobs/{tmp_job.name}")[0].startswith("temporary file of an interrupted write")
    assert all(bad.pop(k)[0].startswith("stray entry") for k in ("cache", "locks", "jobs/README"))
    assert bad == {}
    chk = _parser().parse_args(["store", "check", "--store", str(store)])
    assert chk.func(chk) == 1
    assert "0 of 2 stored jobs intact; 4 other entries not sound" in capsys.readouterr().out


@pytest.mark.parametrize("how", DAMAGES)
def test_a_damaged_bed_copy_of_a_job_is_flagged_and_mended_from_the_store(tiny_sweep, tmp_path, how, capsys):
    store = tmp_path / "store"
    add_jobs(tiny_sweep, store)
    key = sorted(d.name for d in (store / "jobs").iterdir())[0]
    damage_file(store / "jobs" / key / "bed.json", how)
    bad = check_store(store)
    assert [k for k, _ in bad] == [key] and bad[0][1].startswith("bed.json: ")
    chk = _parser().parse_args(["store", "check", "--store", str(store)])
    assert chk.func(chk) == 1 and "1 of 2 stored jobs intact" in capsys.readouterr().out
    rep = _parser().parse_args(["store", "repair", "--store", str(store)])
    assert rep.func(rep) == 0
    assert "1 stored jobs given back their bed description" in capsys.readouterr().out
    assert check_store(store) == []


def _traces_study(directory, key):
    """A branch study with its traces.npz as validation/drag/branches.py stores them."""
    import hashlib

    from validation.drag.branches import _encode_traces

    labels = ["reference", "yade"]
    data = _encode_traces({label: [{"t": np.linspace(0.01, 0.05, 5), "drag": np.ones(5)}] for label in labels})
    directory.mkdir(parents=True)
    (directory / "traces.npz").write_bytes(data)
    meta = {"file": "traces.npz", "sha256": hashlib.sha256(data).hexdigest(), "labels": labels}
    (directory / "branches.json").write_text(json.dumps({**_study(key), "traces": meta}))


def test_check_reads_stored_branch_studies_their_traces_and_their_notes(tiny_sweep, tmp_path):
    """A stored study may keep its traces and the campaign's provenance.json note; traces that fail their
    SHA-256, anything else in its directory, and a study whose key is not its directory's are flagged."""
    store = tmp_path / "store"
    add_jobs(tiny_sweep, store)
    study = store / "branches" / "paper-R0.1-th15-fr2"
    _traces_study(study, study.name)
    (study / "provenance.json").write_text('{"what": "paired branches"}')
    assert check_store(store) == []
    damage_file(study / "traces.npz", "flipped")
    (study / "work.log").write_text("x")
    (store / "branches" / "other").mkdir()
    (store / "branches" / "other" / "branches.json").write_text(json.dumps(_study("paper-R0.1-th15-fr2")))
    assert dict(check_store(store)) == {
        "branches/paper-R0.1-th15-fr2/traces.npz": "SHA-256 differs from the one branches.json records (damaged or "
                                                   "another study's)",
        "branches/paper-R0.1-th15-fr2/work.log": "stray entry (not part of a results store: jobs enter one only by "
                                                 "dragbench store add)",
        "branches/other": "no readable branches.json with this key"}


def test_renormalising_an_old_row_in_a_store_never_reads_the_jobs_bed_dir(tiny_sweep, tiny_cache, tmp_path,
                                                                            monkeypatch):
    """A row stored before its bed's mean grain weight was recorded is renormalised from the store's own bed
    description; the bed_dir its job records (an existing bed cache here) is not opened."""
    import validation.drag.bed as bed_mod
    from validation.drag.report import by_mean_grain_weight

    store = tmp_path / "store"
    add_jobs(tiny_sweep, store)
    row = {**store_rows(store)[0], "weight_grains": 0}
    job = json.loads((store / "jobs" / row["key"] / "job.json").read_text())
    assert job["bed_dir"] and (tiny_cache / "beds").is_dir()
    opened = []
    monkeypatch.setattr(bed_mod, "load_bed", lambda *a, **k: opened.append(a) or pytest.fail("bed_dir read"))
    mended = by_mean_grain_weight(store, row)
    assert not opened and mended["weight_grains"] > 0 and mended["grain_weight"] > 0
