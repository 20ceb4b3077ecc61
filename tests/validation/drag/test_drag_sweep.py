"""Sweeps: a real ci-tiny sweep on the reference engine, resume after failures and interruptions, Dask, CLI."""
import argparse
import json
import math
from pathlib import Path

import pandas as pd
import pytest

from adapters import factory
from validation import drag_cli
from validation.drag import sweep as sweepmod
from validation.drag.presets import preset
from validation.drag.report import build_report
from validation.drag.sweep import grid, load_rows, run_sweep

SPEEDS = [0.5, 1.0]


def tiny_setups():
    return grid(preset("ci-tiny"), [0.05], SPEEDS, [15.0])


def test_ci_tiny_sweep_on_the_reference_engine(tiny_cache, tmp_path):
    out = run_sweep(tiny_setups(), ["reference"], tmp_path, workers=0, cache_dir=tiny_cache)
    assert not out.failed and len(out.rows) == 2 and len(out.ran) == 2
    for r in out.rows:
        assert math.isfinite(r["mean_force"]) and r["mean_force"] > 0
        assert r["contacts"] > 0 and r["coordination"] > 0 and math.isfinite(r["kappa"])
        assert r["mean_force_ci"] > 0
    report = build_report(tmp_path)
    text = report.read_text()
    assert "## Paper claims" in text and "reference" in text
    table = pd.read_csv(tmp_path / "report" / "results.csv")
    assert len(table) == 2 and set(table["speed"]) == set(SPEEDS)
    assert (tmp_path / "report" / "fig4_force_frictional.png").stat().st_size > 1000
    assert (tmp_path / "report" / "fig3_force_history.png").exists()
    # a finished sweep is not rerun
    again = run_sweep(tiny_setups(), ["reference"], tmp_path, workers=0, cache_dir=tiny_cache)
    assert again.ran == [] and len(again.cached) == 2


class FailingEngine:
    """Wraps the reference engine and raises for one speed: a crashed job."""

    def __init__(self, inner, bad_speed):
        self.inner, self.bad_speed = inner, bad_speed

    def info(self):
        return self.inner.info()

    def identity(self):
        return self.inner.identity()

    def run(self, scene, workdir):
        if abs(scene.particles.velocities[scene.recording.bodies[0]][0] - self.bad_speed) < 1e-12:
            (workdir / "partial.log").parent.mkdir(parents=True, exist_ok=True)
            (workdir / "partial.log").write_text("engine crashed half way")
            raise RuntimeError("simulated crash")
        return self.inner.run(scene, workdir)


def test_failed_job_is_recorded_and_only_missing_or_failed_jobs_rerun(tiny_cache, tmp_path, monkeypatch):
    real = factory.batch_engine
    monkeypatch.setattr(factory, "batch_engine", lambda name, **opts: FailingEngine(real(name, **opts), 1.0))
    first = run_sweep(tiny_setups(), ["reference"], tmp_path, workers=0, cache_dir=tiny_cache)
    assert len(first.rows) == 1 and len(first.failed) == 1
    record = json.loads(next((tmp_path / "failed").glob("*.json")).read_text())
    assert "simulated crash" in record["error"]
    assert (Path(record["workdir"]) / "partial.log").exists()              # the workdir is kept
    assert Path(record["workdir"]).parent == tmp_path / "work"
    # an interrupted writer leaves only a temporary directory, which never counts as finished
    (tmp_path / "jobs" / f".{record['key']}.x.tmp").mkdir()
    monkeypatch.setattr(factory, "batch_engine", real)
    second = run_sweep(tiny_setups(), ["reference"], tmp_path, workers=0, cache_dir=tiny_cache)
    assert second.ran == [record["key"]] and len(second.cached) == 1
    assert len(second.rows) == 2 and not second.failed
    assert not (tmp_path / "failed" / f"{record['key']}.json").exists()
    assert len(load_rows(tmp_path)) == 2


def test_sweep_on_a_dask_local_cluster(tiny_cache, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp", host="127.0.0.1",
                                  dashboard_address=":0") as cluster:
        out = run_sweep(tiny_setups()[:1], ["reference"], tmp_path, scheduler=cluster.scheduler_address,
                        cache_dir=tiny_cache)
    assert not out.failed and len(out.rows) == 1 and out.rows[0]["mean_force"] > 0


def test_process_pool_sweep(tiny_cache, tmp_path):
    out = run_sweep(tiny_setups()[:1], ["reference"], tmp_path, workers=1, cache_dir=tiny_cache)
    assert not out.failed and out.rows[0]["contacts"] > 0


def _parser():
    parser = argparse.ArgumentParser(prog="dragbench")
    drag_cli.register(parser.add_subparsers(dest="command", required=True))
    return parser


def test_cli_json_lists_one_object_per_job_and_report_rebuilds(tiny_cache, tmp_path, capsys):
    args = _parser().parse_args(["drag", "--preset", "ci-tiny", "--engines", "reference", "--radii", "0.05",
                                 "--speeds", "0.5", "--friction", "15", "--workers", "0", "--out", str(tmp_path),
                                 "--cache", str(tiny_cache), "--json"])
    assert args.func(args) == 0
    jobs = [json.loads(line) for line in capsys.readouterr().out.splitlines()]     # JSON Lines
    assert len(jobs) == 1 and jobs[0]["status"] == "done"
    assert set(jobs[0]) >= {"engine", "radius", "speed", "friction_angle", "froude", "mean_force", "mean_force_ci",
                            "contacts", "coordination", "kappa"}
    assert jobs[0]["mean_force"] > 0
    again = _parser().parse_args(["drag", "--preset", "ci-tiny", "--engines", "reference", "--radii", "0.05",
                                  "--speeds", "0.5", "--friction", "15", "--workers", "0", "--out", str(tmp_path),
                                  "--cache", str(tiny_cache), "--json", "--no-report"])
    assert again.func(again) == 0
    (cached,) = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert cached["status"] == "cached" and cached["key"] == jobs[0]["key"]
    (tmp_path / "report" / "report.md").unlink()
    rep = _parser().parse_args(["report", str(tmp_path)])
    assert rep.func(rep) == 0 and (tmp_path / "report" / "report.md").exists()


def test_cli_froude_flag_sets_speeds_per_radius():
    args = _parser().parse_args(["drag", "--preset", "ci-tiny", "--radii", "0.05", "--froude", "1,2"])
    setups = drag_cli.setups_from_args(args)
    assert [round(s.froude, 9) for s in setups] == [1.0, 2.0]


def test_cli_rejects_unknown_engine():
    with pytest.raises(SystemExit):
        _parser().parse_args(["drag", "--engines", "nonesuch"])


def test_editing_an_adapter_changes_its_jobs_keys(tiny_cache, tmp_path, monkeypatch):
    """The job key carries the adapter's source fingerprint: an edited copy of the YADE adapter gives new
    keys for YADE jobs (and leaves the bed alone)."""
    import shutil

    from adapters.yade import YadeEngine

    setups = tiny_setups()
    copy = tmp_path / "yade-src"
    shutil.copytree(YadeEngine().source_paths()[0], copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(YadeEngine, "source_paths", lambda self: (copy,))
    before = sweepmod.plan(setups, ["yade"], tmp_path, tiny_cache)
    assert sweepmod.plan(setups, ["yade"], tmp_path, tiny_cache) == before
    with open(copy / "parse.py", "a") as fh:
        fh.write("\n# edited\n")
    after = sweepmod.plan(setups, ["yade"], tmp_path, tiny_cache)
    assert [j.bed_key for j in after] == [j.bed_key for j in before]
    assert not {j.key for j in after} & {j.key for j in before}
    assert all(a.identity.source_fingerprint != b.identity.source_fingerprint for a, b in zip(after, before))


def test_on_result_sees_each_job_as_it_finishes_then_cached_ones_first(tiny_cache, tmp_path):
    seen = []

    def on_result(row):
        # called before the sweep returns, once per job, with the finished job already on disk
        seen.append(row)
        if row["status"] == "done":
            assert (tmp_path / "jobs" / row["key"] / "measurement.json").exists()

    first = run_sweep(tiny_setups(), ["reference"], tmp_path, workers=0, cache_dir=tiny_cache, on_result=on_result)
    assert [r["key"] for r in seen] == first.ran and [r["cached"] for r in seen] == [False, False]
    assert all(math.isfinite(r["mean_force"]) for r in seen)
    seen.clear()
    run_sweep(tiny_setups(), ["reference"], tmp_path, workers=0, cache_dir=tiny_cache, on_result=on_result)
    assert sorted(r["key"] for r in seen) == sorted(first.ran) and all(r["cached"] for r in seen)


def test_in_process_jobs_run_one_by_one_as_results_are_taken():
    order = []
    ex = sweepmod._Executor(0, None)
    futures = [ex.submit(lambda i: order.append(i) or i, i) for i in range(3)]
    assert order == []
    for i, fut in enumerate(ex.as_completed(futures)):
        assert fut.result() == i and order == list(range(i + 1))
    ex.close()


@pytest.mark.parametrize("workers", [-1, 1.5, None])
def test_bad_worker_counts_are_refused_before_anything_runs(tmp_path, workers):
    with pytest.raises(ValueError, match=r"^workers = "):
        run_sweep(tiny_setups(), ["reference"], tmp_path, workers=workers)
    assert not (tmp_path / "cache").exists()
