"""Beds in the results store: their particles kept by `store add`, checked by `store check`, a stored job
rerun from them (`store verify --rerun`) and new points run on them (`drag --bed-from-store`)."""
import argparse
import io
import json
import shutil
import zipfile
from functools import partial

import numpy as np
import pandas as pd
import pytest

from adapters.files import DamagedArtefact, file_digest, seal
from validation import drag_cli, store_cli
from validation.drag.bed import load_bed
from validation.drag.presets import preset
from validation.drag.store import (add_jobs, bed_kinds, check_store, rerun_job, stored_bed, stored_bed_dir)
from validation.drag.sweep import grid, run_sweep


@pytest.fixture(scope="session")
def bed_store(tiny_cache, tmp_path_factory):
    """A store of one ci-tiny reference job (its sweep's bed cache is ``tiny_cache``), that job's key and the
    sweep's output."""
    out = tmp_path_factory.mktemp("beds-sweep")
    res = run_sweep(grid(preset("ci-tiny"), [0.05], [0.5], [15.0]), ["reference"], out, workers=0,
                    cache_dir=tiny_cache, like_for_like=False)
    assert not res.failed and len(res.rows) == 1
    store = tmp_path_factory.mktemp("beds-store") / "store"
    outcome = add_jobs(out, store)
    assert len(outcome.added) == 1 and len(outcome.beds_added) == 1
    return store, outcome.added[0], out


def _copy(bed_store, tmp_path):
    store, key, _ = bed_store
    shutil.copytree(store, tmp_path / "store")
    return tmp_path / "store", key


def _bed_key(store, key):
    return json.loads((store / "jobs" / key / "job.json").read_text())["bed_key"]


def _run(argv, capsys):
    parser = argparse.ArgumentParser(prog="dragbench")
    sub = parser.add_subparsers(dest="command", required=True)
    drag_cli.register(sub)
    store_cli.register(sub)
    args = parser.parse_args(argv)
    rc = args.func(args)
    out, err = capsys.readouterr()
    return rc, out, err


def test_add_keeps_the_beds_particles_compressed_and_check_reads_them(bed_store, tiny_cache, capsys):
    store, key, _ = bed_store
    bed_key = _bed_key(store, key)
    scene = store / "beds" / bed_key / "scene"
    assert {f.name for f in scene.iterdir()} == {"scene.json", "particles.npz"}
    with zipfile.ZipFile(scene / "particles.npz") as z:
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_DEFLATED}
    cached = load_bed(tiny_cache / "beds" / bed_key, bed_key)
    kept = stored_bed(store, bed_key)
    assert kept.scene.content_hash == cached.scene.content_hash == kept.info["scene_hash"]
    assert np.array_equal(kept.scene.particles.positions, cached.scene.particles.positions)
    assert check_store(store) == [] and bed_kinds(store) == {bed_key: "particles"}
    rc, out, _ = _run(["store", "check", "--store", str(store)], capsys)
    assert rc == 0 and "beds: 1 with particles, 0 description only" in out


def test_a_bed_kept_as_a_description_only_is_sound_but_cannot_be_rerun(bed_store, tmp_path, capsys):
    store, key = _copy(bed_store, tmp_path)
    bed_key = _bed_key(store, key)
    shutil.rmtree(store / "beds" / bed_key / "scene")       # the campaign's beds: their grains never kept
    assert check_store(store) == [] and bed_kinds(store) == {bed_key: "description only"}
    rc, out, _ = _run(["store", "check", "--store", str(store)], capsys)
    assert rc == 0 and "0 with particles, 1 description only" in out
    rc, out, err = _run(["store", "verify", "--rerun", key, "--store", str(store)], capsys)
    assert rc == 1 and out == "" and len(err.splitlines()) == 1
    assert key in err and "description only" in err and bed_key in err
    with pytest.raises(ValueError, match="description only"):
        stored_bed_dir(store, preset("ci-tiny"))
    again = add_jobs(bed_store[2], store)          # a later add of the sweep gives the bed its particles
    assert again.beds_added == [bed_key] and bed_kinds(store) == {bed_key: "particles"} and check_store(store) == []


def test_verify_rerun_reproduces_the_stored_series(bed_store, capsys):
    store, key, _ = bed_store
    rc, out, _ = _run(["store", "verify", "--rerun", key, "--steps", "600", "--store", str(store), "--json"], capsys)
    rec = json.loads(out)
    assert rc == 0 and rec["key"] == key and rec["identical"] and rec["same_arithmetic"]
    assert rec["steps"] == 600 and rec["samples"] == 12 and rec["first_divergence"] is None     # t = 0.5 … 6 ms
    rc, out, _ = _run(["store", "verify", "--rerun", key, "--steps", "600", "--store", str(store)], capsys)
    assert rc == 0 and len(out.splitlines()) == 1 and "identical to 7 significant digits" in out


def test_a_planted_change_in_the_stored_series_is_the_first_divergence(bed_store, tmp_path, capsys):
    store, key = _copy(bed_store, tmp_path)
    d = store / "jobs" / key
    path = d / "result" / "timeseries.csv"
    ts = pd.read_csv(path, dtype=str)
    col = next(c for c in ts.columns if c.startswith("fx_"))
    ts.loc[5, col] = repr(float(ts.loc[5, col]) * 1.001 + 1e-3)
    path.write_text(ts.to_csv(index=False))
    job = json.loads((d / "job.json").read_text())               # sealed again: the change is not damage
    job["files"]["result/timeseries.csv"] = file_digest(path)
    (d / "job.json").write_text(json.dumps(seal({k: v for k, v in job.items() if k != "checksum"}, key)))
    assert check_store(store) == []
    rec = rerun_job(store, key, 600)
    assert not rec["identical"] and rec["same_arithmetic"]
    div = rec["first_divergence"]
    assert div["sample"] == 5 and div["column"] == col and div["stored"] == ts.loc[5, col]
    rc, out, _ = _run(["store", "verify", "--rerun", key, "--steps", "600", "--store", str(store)], capsys)
    assert rc == 1 and "first divergence at sample 5" in out and col in out


@pytest.mark.parametrize("how", ["truncate", "positions", "stray"])
def test_a_damaged_bed_archive_is_refused_by_check_and_verify(bed_store, tmp_path, how):
    store, key = _copy(bed_store, tmp_path)
    bed_key = _bed_key(store, key)
    scene = store / "beds" / bed_key / "scene"
    npz = scene / "particles.npz"
    if how == "truncate":
        npz.write_bytes(npz.read_bytes()[:200])
    elif how == "positions":           # a sound archive of other grains: the content hash catches it
        with np.load(npz) as f:
            arrays = {k: f[k] for k in f.files}
        arrays["positions"] = arrays["positions"] + 1e-9
        np.savez_compressed(npz, **arrays)
    else:
        (scene / "extra.npz").write_bytes(b"x")
    bad = check_store(store)
    assert [entry for entry, _ in bad] == [f"beds/{bed_key}/scene"]
    with pytest.raises(DamagedArtefact):
        stored_bed(store, bed_key)
    assert bed_kinds(store) == {bed_key: "damaged"}
    with pytest.raises(ValueError, match=key):
        rerun_job(store, key, 100)


def test_drag_on_a_stored_bed_runs_the_stored_jobs_scene_and_settles_nothing(bed_store, tmp_path, capsys):
    store, key, _ = bed_store
    cache = tmp_path / "cache"
    res = run_sweep(grid(preset("ci-tiny"), [0.05], [0.5, 1.0], [15.0]), ["reference"], tmp_path / "out",
                    workers=0, cache_dir=cache, stored_bed=partial(stored_bed_dir, store), like_for_like=False)
    assert not res.failed and len(res.rows) == 2
    assert key in [r["key"] for r in res.rows]                  # the stored point: the same drag scene, bit for bit
    assert not (cache / "beds").exists()                        # no bed was settled
    for r in res.rows:                                          # the new point (v = 1 m/s) on the stored bed too
        job = json.loads((tmp_path / "out" / "jobs" / r["key"] / "job.json").read_text())
        assert job["bed_key"] == _bed_key(store, key) and job["bed_dir"] == str(store / "beds" / job["bed_key"])
    with pytest.raises(ValueError, match="no stored bed with particles for set-up 'ci-tiny'.*θ = 0°"):
        run_sweep(grid(preset("ci-tiny"), [0.05], [0.5], [0.0]), ["reference"], tmp_path / "out0", workers=0,
                  cache_dir=cache, stored_bed=partial(stored_bed_dir, store))
    with pytest.raises(ValueError, match="give one of them"):
        run_sweep(grid(preset("ci-tiny"), [0.05], [0.5], [15.0]), ["reference"], tmp_path / "out1", workers=0,
                  cache_dir=cache, stored_bed=partial(stored_bed_dir, store), bed=store / "beds" / job["bed_key"])
    parser = argparse.ArgumentParser(prog="dragbench")
    drag_cli.register(parser.add_subparsers(dest="command"))
    assert parser.parse_args(["drag", "--bed-from-store", str(store)]).bed_from_store == store


def test_a_block_averaged_series_is_reduced_again_with_its_own_block():
    """A series longer than MAX_SAMPLES is stored in blocks; the rerun's first samples, reduced with the block
    read off the stored times, print as the stored rows do (so `verify --rerun` compares like with like)."""
    from validation.drag.store import _stored_block, reduced_series, series_csv

    rng = np.random.default_rng(3)
    dt = 5e-4
    full = pd.DataFrame({"time": dt * np.arange(1, 1001), "fx_7": rng.normal(size=1000),
                         "contacts_7": rng.integers(0, 20, 1000), "coordination": rng.uniform(3, 5, 1000)})
    stored = pd.read_csv(io.BytesIO(series_csv(reduced_series(full, 7, max_samples=300))), dtype=str)
    block = _stored_block(stored["time"].astype(float).to_numpy(), dt)
    assert block == 4 and len(stored) == 250
    head = reduced_series(full.iloc[:130], 7, block=block)          # 32 whole blocks of the first 130 samples
    again = pd.read_csv(io.BytesIO(series_csv(head)), dtype=str)
    assert len(again) == 32 and again.equals(stored.iloc[:32].reset_index(drop=True))


def test_drag_cli_on_a_stored_bed_refuses_branch_studies_before_anything_runs(bed_store, tmp_path, capsys):
    store, key, _ = bed_store
    with pytest.raises(ValueError, match="branches = 4: paired branches run on a bed they settle"):
        _run(["drag", "--preset", "ci-tiny", "--engines", "reference", "--bed-from-store", str(store),
              "--branches", "4", "--out", str(tmp_path / "out")], capsys)
    assert not (tmp_path / "out").exists()
    rc, out, _ = _run(["drag", "--preset", "ci-tiny", "--engines", "reference", "--radii", "0.05", "--speeds", "0.5",
                       "--friction", "15", "--bed-from-store", str(store), "--skip-stored", str(store), "--no-report",
                       "--json", "--out", str(tmp_path / "out")], capsys)
    rows = [json.loads(line) for line in out.splitlines()]
    assert rc == 0 and [r["key"] for r in rows] == [key]        # the stored job, found on its own bed
    assert not (tmp_path / "out" / "branches").exists()


def test_a_killed_copy_of_a_beds_particles_is_flagged_then_removed_by_repair(bed_store, tmp_path, capsys):
    import socket

    store, key = _copy(bed_store, tmp_path)
    bed_key = _bed_key(store, key)
    left = store / "beds" / bed_key / f".scene.{socket.gethostname()}-999999999.x1.tmp"
    left.mkdir()
    (left / "particles.npz").write_bytes(b"half")
    assert [e for e, _ in check_store(store)] == [f"beds/{bed_key}/{left.name}"]
    rc, _, _ = _run(["store", "repair", "--store", str(store)], capsys)
    assert rc == 0 and not left.exists() and check_store(store) == []
