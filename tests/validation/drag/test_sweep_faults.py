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

from adapters import factory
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


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return any(alive(int(p)) for p in os.listdir("/proc") if p.isdigit() and _pgid(int(p)) == pgid)


def _pgid(pid: int) -> int:
    try:
        return os.getpgid(pid)
    except ProcessLookupError:
        return -1


def test_ctrl_c_stops_a_pool_sweep_whose_workers_are_inside_reference_runs(tiny_cache, tmp_path):
    """``dragbench drag --workers 2``, both workers stepping reference-engine runs (each has written a
    checkpoint), SIGINT to the whole process group as a Ctrl-C sends it: the parent and both workers stop
    within seconds, each run writes its checkpoint and is recorded as interrupted (not failed), the command
    ends with one line and status 130, and a rerun resumes both runs from those checkpoints.  The command is
    started with SIGINT ignored, as a shell without job control starts a background command."""
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "validation.cli", "drag", "--preset", "ci-tiny", "--engines", "reference",
            "--radii", "0.05", "--speeds", "0.05,0.1", "--friction", "15", "--workers", "2",
            "--cache", str(tiny_cache), "--out", str(out), "--no-report", "--checkpoint-every", "1",
            "--set", "total_time=3"]                                   # minutes of work: never done in the test
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    ignore_sigint = lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)   # noqa: E731
    proc = subprocess.Popen(argv, env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, preexec_fn=ignore_sigint)
    try:
        _interrupt_and_check(proc, argv, env, out)
    finally:
        if _group_alive(proc.pid):                                   # a failed check: leave nothing running
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)


def _interrupt_and_check(proc, argv, env, out: Path) -> None:
    deadline = time.monotonic() + 120
    while len(list(out.glob("checkpoints/*/step-*.npz"))) < 2 or \
            len({p.parent for p in out.glob("checkpoints/*/step-*.npz")}) < 2:
        assert proc.poll() is None, proc.communicate()[1].decode()
        assert time.monotonic() < deadline, "the two runs never wrote a checkpoint"
        time.sleep(0.1)
    seen = {p.parent.name: int(p.name[5:-4]) for p in out.glob("checkpoints/*/step-*.npz")}
    start = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    stopped = time.monotonic() - start
    err = err.decode()
    assert proc.returncode == 130, err
    assert stopped < 15, f"took {stopped:.1f} s to stop"
    assert err.strip().splitlines()[-1] == "dragbench drag: interrupted" and "Traceback" not in err, err
    deadline = time.monotonic() + 10
    while _group_alive(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _group_alive(proc.pid), "a worker outlived the sweep"
    assert not (out / "failed").exists() and not list(out.glob("jobs/*/measurement.json"))
    records = {p.stem: json.loads(p.read_text()) for p in (out / "interrupted").glob("*.json")}
    assert sorted(records) == sorted(seen)
    for key, record in records.items():
        assert record["status"] == "interrupted" and record["step"] > seen[key]     # written at the stop
        assert Path(record["checkpoint"]) == out / "checkpoints" / key / f"step-{record['step']:012d}.npz"
        assert Path(record["checkpoint"]).exists()
    # the rerun resumes both runs from those steps (a 1 s timeout ends it soon after)
    again = subprocess.run(argv + ["--timeout", "1"], env=env, cwd=ROOT, capture_output=True, timeout=120)
    text = again.stderr.decode()
    for key, record in records.items():
        assert f"resuming {key} from step {record['step']} of" in text, text
    assert not list((out / "interrupted").glob("*.json"))            # superseded by the rerun's outcome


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
    real = factory.batch_engine

    class Counting:
        def __init__(self, inner):
            self.inner = inner

        def __getattr__(self, name):
            return getattr(self.inner, name)

        def run(self, scene, workdir):
            runs.append(scene.content_hash)
            return self.inner.run(scene, workdir)

    monkeypatch.setattr(factory, "batch_engine", lambda name, **opts: Counting(real(name, **opts)))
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
    real = factory.batch_engine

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

    monkeypatch.setattr(factory, "batch_engine", lambda name, **opts: NaNForces(real(name, **opts)))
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


# ------------------------------------------------------------------------------------------- disk faults
def _disk_full(path) -> OSError:
    import errno

    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))


def test_a_failure_record_the_disk_refuses_never_masks_the_jobs_own_error(tiny_cache, tmp_path, monkeypatch,
                                                                          caplog):
    """The job fails (its timeout), then failed/<key>.json cannot be written: the sweep goes on and reports
    the job's own error; the record's write is one warning naming its path."""
    real = sweepmod.atomic_write_json

    def write(path, obj):
        if Path(path).parent.name == "failed":
            raise _disk_full(path)
        real(path, obj)

    monkeypatch.setattr(sweepmod, "atomic_write_json", write)
    out = tmp_path / "out"
    with caplog.at_level("WARNING", logger="validation.drag.sweep"):
        outcome = run_sweep(setups(2), ["reference"], out, workers=0, cache_dir=tiny_cache, timeout=1e-3)
    assert [f["error_type"] for f in outcome.failed] == ["EngineTimeout"] * 2     # both jobs tried, own errors
    refused = [r.getMessage() for r in caplog.records if "could not be written" in r.getMessage()]
    assert len(refused) == 2 and all("No space left on device" in m and "the sweep goes on" in m for m in refused)
    assert str(out / "failed" / f"{outcome.failed[0]['key']}.json") in refused[0]
    assert not (out / "failed").exists() or not list((out / "failed").glob("*.json"))


def test_a_checkpoint_the_disk_refuses_never_fails_the_job_or_the_sweep(tiny_cache, tmp_path, monkeypatch, caplog):
    """Disk full at every checkpoint (``checkpoint_every`` below a sample): each is skipped with a warning and
    both jobs are done, with the forces of a sweep that wrote no checkpoint."""
    import adapters.checkpoints as ck

    plain = run_sweep(setups(2), ["reference"], tmp_path / "plain", workers=0, cache_dir=tiny_cache)

    def refuse(path, data):
        raise _disk_full(path)

    monkeypatch.setattr(ck, "atomic_write_bytes", refuse)
    with caplog.at_level("WARNING", logger="adapters.checkpoints"):
        outcome = run_sweep(setups(2), ["reference"], tmp_path / "out", workers=0, cache_dir=tiny_cache,
                            checkpoint_every=1e-9)
    assert outcome.failed == [] and len(outcome.rows) == 2
    skipped = [r.getMessage() for r in caplog.records if "not written" in r.getMessage()]
    assert skipped and all("No space left on device" in m and "the run goes on" in m for m in skipped)
    assert {r["key"]: r["mean_force"] for r in outcome.rows} == {r["key"]: r["mean_force"] for r in plain.rows}


def _files(directory: Path) -> dict[str, bytes]:
    return {str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}


def test_a_report_is_swapped_in_whole_and_a_planted_link_is_replaced(finished, tiny_cache, tmp_path, monkeypatch):
    """Disk full while rebuilding the report (at its Fig. 4, after results.csv and Fig. 3 were written): the
    old report stays whole and no temporary directory is left; a symlink planted at report/fig3_force_history.png
    is then replaced by the figure, its target untouched."""
    from validation.drag import report as reportmod
    from validation.drag.report import figures

    out, _ = finished
    report = out / "report"
    reportmod.build_report(out, tiny_cache)
    (report / "results.csv").write_text("the old report's table\n")      # tell the old report from a new one
    before = _files(report)
    real = figures.write_figure

    def figure(fig, path, **options):
        if Path(path).name == "fig4_force_frictional.png":
            raise _disk_full(path)
        return real(fig, path, **options)

    monkeypatch.setattr(figures, "write_figure", figure)          # the one writer of every figure
    with pytest.raises(OSError, match="No space left on device") as info:
        reportmod.build_report(out, tiny_cache)
    assert info.value.filename == str(report / "fig4_force_frictional.png")
    assert _files(report) == before                                     # never a new csv beside an old report.md
    assert not [p.name for p in out.iterdir() if p.name.startswith(".report.")]
    monkeypatch.undo()

    precious = tmp_path / "precious.txt"
    precious.write_text("precious\n")
    (report / "fig3_force_history.png").unlink()
    (report / "fig3_force_history.png").symlink_to(precious)
    reportmod.build_report(out, tiny_cache)
    fig3 = report / "fig3_force_history.png"
    assert not fig3.is_symlink() and fig3.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert precious.read_text() == "precious\n"
    assert (report / "results.csv").read_text() != "the old report's table\n"


def test_a_full_disk_in_a_command_is_one_line_naming_the_path(finished, tiny_cache, monkeypatch, capsys):
    """ENOSPC from fsync (which names no file), while ``dragbench report`` writes: exit status 5 and one line
    naming the report's file, no traceback."""
    import errno

    from validation.cli import main

    out, _ = finished

    def fsync(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", fsync)
    assert main(["report", str(out), "--cache", str(tiny_cache)]) == 5
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"dragbench report: error: {out / 'report' / 'results.csv'}: No space left on device (ENOSPC)"]
    assert not (out / "report").exists()


def test_a_read_only_output_stops_the_sweep_with_one_line_naming_the_path(tiny_cache, tmp_path, monkeypatch,
                                                                           capsys):
    """EROFS when the first job is stored: the sweep stops there (every further job would be refused the
    same way) with exit status 5 and one line naming the file; the job is not recorded as failed."""
    import errno

    from validation.cli import main

    real = sweepmod.atomic_write_json

    def write(path, obj):
        if Path(path).name == "job.json":
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        real(path, obj)

    monkeypatch.setattr(sweepmod, "atomic_write_json", write)
    out = tmp_path / "out"
    code = main(["drag", "--preset", "ci-tiny", "--engines", "reference", "--radii", "0.05", "--speeds", "0.5,1.0",
                 "--friction", "15", "--workers", "0", "--cache", str(tiny_cache), "--out", str(out), "--no-report"])
    err = [line for line in capsys.readouterr().err.strip().splitlines() if "dragbench drag:" in line]
    assert code == 5, err
    assert len(err) == 1 and err[0].startswith(f"dragbench drag: error: {out / 'jobs'}") and \
        err[0].endswith("job.json: Read-only file system (EROFS)"), err
    assert not (out / "failed").exists() and not list((out / "jobs").glob("*/job.json"))
