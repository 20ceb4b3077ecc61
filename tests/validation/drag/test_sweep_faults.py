"""Sweep fault injection: hung, interrupted, terminated and killed sweeps, damaged caches, concurrent
sweeps, NaN engines and errors crossing process boundaries.  Fake engines are shell scripts named by
DRAGBENCH_YADE; the beds come from the session's settled ci-tiny bed.  Each test takes seconds."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from adapters.errors import EngineDiverged
from validation.drag import sweep as sweepmod
from validation.drag.presets import preset
from validation.drag.sweep import grid, load_rows, run_sweep

ROOT = Path(__file__).resolve().parents[3]
YADE_VERSION = "Yade version: 2023.02a"


def setups(n=2):
    return grid(preset("ci-tiny"), [0.05], [0.5, 1.0][:n], [15.0])


def fake_yade(tmp_path: Path, body: str) -> str:
    path = tmp_path / "bin" / "yade"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"#!/bin/sh\ncase \"$*\" in *--version*) echo '{YADE_VERSION}'; exit 0;; esac\n"
                    + textwrap.dedent(body))
    path.chmod(0o755)
    return str(path)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except (ProcessLookupError, FileNotFoundError):
        return False


def wait_dead(pids, seconds=10.0) -> list[int]:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and any(alive(p) for p in pids):
        time.sleep(0.05)
    return [p for p in pids if alive(p)]


def hang_recording_pids(marks: Path) -> str:
    return f"""\
        echo $$ >> {marks}/engine.pids
        echo $PPID >> {marks}/parent.pids
        sleep 300 &
        echo $! >> {marks}/child.pids
        wait
        """


def pids(path: Path) -> list[int]:
    return [int(x) for x in path.read_text().split()] if path.exists() else []


# ------------------------------------------------------------------------------------------- hangs
def test_a_hung_engine_fails_its_job_and_the_sweep_goes_on(tiny_cache, tmp_path, monkeypatch):
    marks = tmp_path / "marks"
    marks.mkdir()
    monkeypatch.setenv("DRAGBENCH_YADE", fake_yade(tmp_path, hang_recording_pids(marks)))
    start = time.monotonic()
    out = run_sweep(setups(2), ["yade"], tmp_path / "out", workers=0, cache_dir=tiny_cache, timeout=1.0)
    assert time.monotonic() - start < 60
    assert out.rows == [] and [f["error_type"] for f in out.failed] == ["EngineTimeout"] * 2   # both jobs tried
    assert len(pids(marks / "engine.pids")) == 2
    assert not wait_dead(pids(marks / "child.pids") + pids(marks / "engine.pids"))


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), float("inf")])
def test_bad_timeouts_are_refused_before_anything_runs(tmp_path, bad):
    with pytest.raises(ValueError, match=r"^timeout = "):
        run_sweep(setups(1), ["reference"], tmp_path, workers=0, timeout=bad)


@pytest.fixture
def python_sigint():
    """SIGINT handled as an interactive Python handles it (KeyboardInterrupt) for the test, whatever handler
    the process holds before it (a shell without job control starts background commands with SIGINT
    ignored; an ignored SIGINT rightly stays ignored through an engine run: adapters/base.py _HeldSignals)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_ctrl_c_stops_an_in_process_sweep_at_once(tiny_cache, tmp_path, monkeypatch, python_sigint):
    """The engine's parent gets SIGINT (a Ctrl-C): KeyboardInterrupt reaches the caller, the engine's whole
    group is stopped, nothing is recorded as finished or failed, and a rerun cleans the work directory."""
    marks = tmp_path / "marks"
    marks.mkdir()
    monkeypatch.setenv("DRAGBENCH_YADE", fake_yade(tmp_path, hang_recording_pids(marks).replace(
        "sleep 300 &", "sleep 300 &\n        kill -INT $PPID")))
    out = tmp_path / "out"
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        run_sweep(setups(2), ["yade"], out, workers=0, cache_dir=tiny_cache)
    assert time.monotonic() - start < 30
    assert not wait_dead(pids(marks / "child.pids") + pids(marks / "engine.pids"))
    assert len(pids(marks / "engine.pids")) == 1                      # the second job never started
    assert load_rows(out) == [] and not (out / "failed").exists()
    # the interrupted attempt's work directory belongs to this (live) process: a later process removes it
    leftovers = list((out / "work").iterdir())
    assert len(leftovers) == 1
    os.rename(leftovers[0], leftovers[0].with_name(leftovers[0].name.replace(f"-{os.getpid()}-", "-999999999-")))
    sweepmod.clean_leftovers(out)
    assert list((out / "work").iterdir()) == []


SWEEP_SCRIPT = """\
import sys
from validation.drag.presets import preset
from validation.drag.sweep import grid, run_sweep
setups = grid(preset("ci-tiny"), [0.05], [0.5, 1.0], [15.0])
try:
    run_sweep(setups, ["yade"], sys.argv[1], workers=1, cache_dir=sys.argv[2])
except KeyboardInterrupt:
    sys.exit(130)
"""


def _start_sweep(tmp_path, tiny_cache, marks) -> subprocess.Popen:
    env = {**os.environ, "DRAGBENCH_YADE": fake_yade(tmp_path, hang_recording_pids(marks)),
           "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", SWEEP_SCRIPT, str(tmp_path / "out"), str(tiny_cache)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 120
    while not (marks / "child.pids").exists():
        assert proc.poll() is None, proc.stdout.read().decode()
        assert time.monotonic() < deadline, "the fake engine never started"
        time.sleep(0.1)
    return proc


def test_sigterm_stops_a_pool_sweep_and_leaves_no_process(tiny_cache, tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    proc = _start_sweep(tmp_path, tiny_cache, marks)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=20) == 130, proc.stdout.read().decode()
    workers = pids(marks / "parent.pids")
    assert workers and all(w != proc.pid for w in workers)              # the engine ran in a pool worker
    assert not wait_dead(workers + pids(marks / "engine.pids") + pids(marks / "child.pids"))
    assert not list((tmp_path / "out").glob("jobs/*/measurement.json"))


def test_killing_the_sweep_leaves_no_orphaned_worker_or_engine(tiny_cache, tmp_path):
    """SIGKILL of the main process: each worker gets SIGTERM from the kernel (parent-death signal) and stops
    its engine's process group."""
    marks = tmp_path / "marks"
    marks.mkdir()
    proc = _start_sweep(tmp_path, tiny_cache, marks)
    proc.kill()
    proc.wait(timeout=10)
    survivors = wait_dead(pids(marks / "parent.pids") + pids(marks / "engine.pids") + pids(marks / "child.pids"))
    assert not survivors, f"orphans: {survivors}"


# ------------------------------------------------------------------------------------------- cache
@pytest.fixture
def finished(tiny_cache, tmp_path):
    out = tmp_path / "out"
    first = run_sweep(setups(2), ["reference"], out, workers=0, cache_dir=tiny_cache)
    assert len(first.rows) == 2 and not first.failed
    return out, first


@pytest.mark.parametrize("damage", ["truncate", "edit", "delete", "misplace", "result"])
def test_a_damaged_job_is_reported_moved_aside_and_recomputed(finished, tiny_cache, damage, caplog):
    out, first = finished
    key = first.rows[0]["key"]
    job = out / "jobs" / key
    m = job / "measurement.json"
    if damage == "truncate":
        m.write_text(m.read_text()[:50])
    elif damage == "edit":
        m.write_text(m.read_text().replace(f'"mean_force": {first.rows[0]["mean_force"]!r}', '"mean_force": 1e9'))
        assert "1e9" in m.read_text()
    elif damage == "delete":
        m.unlink()
    elif damage == "misplace":
        other = out / "jobs" / first.rows[1]["key"] / "measurement.json"
        m.write_text(other.read_text())
    else:
        (job / "result" / "timeseries.csv").write_text("time,fx_0\n0,1\n")
    with caplog.at_level("WARNING"):
        rows = load_rows(out)                    # a report: the damaged job is left out, never fatal
    assert [r["key"] for r in rows] == [first.rows[1]["key"]]
    assert str(job) in caplog.text and "moved to" in caplog.text
    assert not job.exists() and list((out / "jobs").glob(f"{key}.damaged-*"))
    again = run_sweep(setups(2), ["reference"], out, workers=0, cache_dir=tiny_cache)
    assert again.ran == [key] and len(again.rows) == 2
    assert {r["key"]: r["mean_force"] for r in again.rows} == {r["key"]: r["mean_force"] for r in first.rows}


def test_a_sweep_finds_a_job_damaged_after_it_was_planned(finished, tiny_cache, caplog):
    """Damage seen by run_sweep itself (not by a report first): recomputed and stored, never lost."""
    out, first = finished
    key = first.rows[0]["key"]
    (out / "jobs" / key / "measurement.json").unlink()
    with caplog.at_level("WARNING"):
        again = run_sweep(setups(2), ["reference"], out, workers=0, cache_dir=tiny_cache)
    assert again.ran == [key] and (out / "jobs" / key / "measurement.json").exists()
    assert len(load_rows(out)) == 2


def test_temporary_directories_never_count_and_stale_ones_are_removed(finished, tiny_cache):
    out, first = finished
    key = first.rows[0]["key"]
    stale = out / "jobs" / f".{key}.{os.uname().nodename}-999999999.abc.tmp"
    import shutil
    shutil.copytree(out / "jobs" / key, stale)                # killed between writing and renaming
    assert len(load_rows(out)) == 2
    run_sweep(setups(2), ["reference"], out, workers=0, cache_dir=tiny_cache)
    assert not stale.exists() and len(load_rows(out)) == 2


def test_a_damaged_bed_is_settled_again(tiny_cache, tmp_path, caplog):
    import shutil

    from validation.drag.bed import bed_cache_key, prepare_bed

    cache = tmp_path / "cache"
    key = bed_cache_key(preset("ci-tiny"))
    shutil.copytree(tiny_cache / "beds" / key, cache / "beds" / key)
    info = cache / "beds" / key / "bed.json"
    info.write_text(info.read_text().replace('"intruder_depth": ', '"intruder_depth": 1'))
    with caplog.at_level("WARNING"):
        bed = prepare_bed(preset("ci-tiny"), cache)
    assert "checksum mismatch" in caplog.text and str(cache / "beds" / key) in caplog.text
    assert bed.info["intruder_depth"] < 1.0


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])


@pytest.mark.parametrize("damage", ["truncated bed.json", "edited bed.json", "truncated scene file"])
def test_a_sweep_on_a_damaged_cached_bed_settles_it_again_and_runs(tiny_cache, tmp_path, caplog, damage):
    """The sweep's own plan meets the damaged bed first (it loads the cached beds to build the drag scenes)."""
    import shutil

    from validation.drag.bed import bed_cache_key

    cache = tmp_path / "cache"
    key = bed_cache_key(preset("ci-tiny"))
    shutil.copytree(tiny_cache / "beds" / key, cache / "beds" / key)
    bed_dir = cache / "beds" / key
    if damage == "truncated bed.json":
        _truncate(bed_dir / "bed.json")
    elif damage == "edited bed.json":
        info = bed_dir / "bed.json"
        info.write_text(info.read_text().replace('"intruder_depth": ', '"intruder_depth": 1'))
    else:
        _truncate(max((p for p in (bed_dir / "scene").rglob("*") if p.is_file()), key=lambda p: p.stat().st_size))
    out = tmp_path / "out"
    with caplog.at_level("WARNING"):
        outcome = run_sweep(setups(1), ["reference"], out, workers=0, cache_dir=cache)
    assert outcome.failed == [] and len(load_rows(out)) == 1
    assert f"damaged cache entry {bed_dir}" in caplog.text
    assert list((cache / "beds").glob(f"{key}.damaged-*")), "the damaged bed is kept aside, not deleted"


# ------------------------------------------------------------------------------------------- concurrency
def test_concurrent_sweeps_compute_each_job_once(tiny_cache, tmp_path, monkeypatch):
    runs = []
    real = sweepmod.make_engine

    class Counting:
        def __init__(self, inner):
            self.inner = inner

        def __getattr__(self, name):
            return getattr(self.inner, name)

        def run(self, scene, workdir):
            runs.append(scene.content_hash)
            return self.inner.run(scene, workdir)

    monkeypatch.setattr(sweepmod, "make_engine", lambda name, opts: Counting(real(name, opts)))
    out = tmp_path / "out"
    results = []
    threads = [threading.Thread(target=lambda: results.append(
        run_sweep(setups(2), ["reference"], out, workers=0, cache_dir=tiny_cache))) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert len(results) == 2 and all(len(r.rows) == 2 for r in results)
    assert len(runs) == 2 and len(set(runs)) == 2            # 2 jobs, each computed once


# ------------------------------------------------------------------------------------------- bad numbers
def test_an_engine_writing_nan_is_a_failed_job_never_a_result(tiny_cache, tmp_path, monkeypatch):
    real = sweepmod.make_engine

    class NaNForces:
        def __init__(self, inner):
            self.inner = inner

        def __getattr__(self, name):
            return getattr(self.inner, name)

        def run(self, scene, workdir):
            result = self.inner.run(scene, workdir)
            col = f"fx_{scene.recording.bodies[0]}"
            result.timeseries.loc[len(result.timeseries) // 2, col] = float("nan")
            return result

    monkeypatch.setattr(sweepmod, "make_engine", lambda name, opts: NaNForces(real(name, opts)))
    out = run_sweep(setups(1), ["reference"], tmp_path / "out", workers=0, cache_dir=tiny_cache)
    assert out.rows == [] and out.failed[0]["error_type"] == EngineDiverged.__name__
    assert "non-finite fx_" in out.failed[0]["error"]
    record = json.loads(next((tmp_path / "out" / "failed").glob("*.json")).read_text())
    assert record["key"] == out.failed[0]["key"] and "checksum" in record


def test_a_scene_error_in_a_worker_arrives_as_the_same_error(tmp_path):
    """An unsettleable bed (friction angle 90°) fails in the worker; the caller gets the SceneError."""
    from adapters.scene import SceneError

    bad = [preset("ci-tiny").with_(friction_angle=90.0)]
    with pytest.raises(SceneError, match=r"^material.friction_angle = 90.0"):
        run_sweep(bad, ["reference"], tmp_path / "out", workers=1)
