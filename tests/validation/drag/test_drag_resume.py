"""A killed ``dragbench drag`` resumes: the CLI on ci-tiny (reference engine, a checkpoint every 0.3 s of wall
time, the adaptive run length on) is SIGKILLed once its first checkpoint is on disk and rerun with the same
arguments; it logs that it resumes, and its measurement row and drag series are those of an uninterrupted
run.  With its checkpoints damaged (truncated, flipped bytes) it warns, starts from scratch and gets the
same result.  The bed is the session's settled ci-tiny bed; each test takes seconds."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from damaged import DAMAGES
from damaged import damage as damage_file

ROOT = Path(__file__).resolve().parents[3]
ARGS = ["drag", "--preset", "ci-tiny", "--engines", "reference", "--workers", "0", "--branches", "0", "--no-report",
        "--json", "--set", "total_time=0.3", "--target-ci", "0.3", "--checkpoint-every", "0.3"]
#: row fields that measure the machine, not the run (and the seal's checksum, which covers them)
TIMINGS = ("wall_time", "job_time", "checksum")


def command(out: Path, cache: Path) -> list[str]:
    return [sys.executable, "-m", "validation.cli", *ARGS, "--out", str(out), "--cache", str(cache)]


def env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def drag(out: Path, cache: Path) -> subprocess.CompletedProcess:
    done = subprocess.run(command(out, cache), env=env(), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return done


def job(out: Path) -> tuple[dict, bytes]:
    """The finished job's measurement row (timings left out) and the bytes of its drag series."""
    (job_dir,) = [d for d in (out / "jobs").iterdir() if not d.name.startswith(".")]
    row = json.loads((job_dir / "measurement.json").read_text())
    return {k: v for k, v in row.items() if k not in TIMINGS}, (job_dir / "result" / "timeseries.csv").read_bytes()


def killed_after_first_checkpoint(out: Path, cache: Path) -> list[Path]:
    """Start the sweep, SIGKILL it as soon as a checkpoint file exists; return the checkpoint files."""
    proc = subprocess.Popen(command(out, cache), env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    try:
        while not list(out.glob("checkpoints/*/step-*.npz")):
            assert proc.poll() is None, "the run ended before its first checkpoint: " + proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no checkpoint within 300 s"
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stderr.close()
    assert not list(out.glob("jobs/*/measurement.json")), "killed before the job finished"
    return sorted(out.glob("checkpoints/*/step-*.npz"))


@pytest.fixture(scope="module")
def uninterrupted(tiny_cache, tmp_path_factory):
    out = tmp_path_factory.mktemp("uninterrupted")
    drag(out, tiny_cache)
    return job(out)


def test_a_killed_drag_run_resumes_with_the_same_result(tiny_cache, tmp_path, uninterrupted):
    out = tmp_path / "out"
    files = killed_after_first_checkpoint(out, tiny_cache)
    step = int(files[-1].name[5:-4])
    key = files[-1].parent.name
    rerun = drag(out, tiny_cache)
    assert f"resuming {key} from step {step} of 30000" in rerun.stderr
    row, series = job(out)
    assert row == uninterrupted[0]
    assert series == uninterrupted[1]
    assert row["key"] == key
    assert not (out / "checkpoints" / key).exists()          # removed once the job is kept
    meta = json.loads((out / "jobs" / key / "result" / "metadata.json").read_text())
    assert meta["resumed_from"] == step


@pytest.mark.parametrize("damage", DAMAGES)
def test_a_damaged_checkpoint_is_refused_and_the_run_starts_over(tiny_cache, tmp_path, uninterrupted, damage):
    out = tmp_path / "out"
    files = killed_after_first_checkpoint(out, tiny_cache)
    for f in files:
        damage_file(f, damage)
    rerun = drag(out, tiny_cache)
    for f in files:
        assert f"checkpoint {f} refused" in rerun.stderr
    assert "resuming" not in rerun.stderr
    row, series = job(out)
    assert row == uninterrupted[0] and series == uninterrupted[1]


def test_the_adaptive_stop_rule_stops_a_resumed_run_where_the_uninterrupted_one_stops():
    """A resumed run gets a fresh stop condition that sees every row, old and new: it must check — and
    stop — at the same sample as the condition that saw the whole run (its cadence is the sample count's)."""
    import numpy as np

    from validation.drag.adaptive import RunTarget, TargetInterval

    rng = np.random.default_rng(4)
    drag = 200 + 20 * rng.standard_normal(20000)
    rows = [{"time": (k + 1) * 1e-3, "fx_3": -f} for k, f in enumerate(drag)]

    def stop_at(condition, first):
        for k in range(first, len(rows) + 1):
            if condition(None, rows[:k]):
                return k
        return None

    whole = stop_at(RunTarget(TargetInterval(3, 0.5, 0.01, cadence=150)), 1)
    assert whole is not None and whole % 150 == 0
    for resumed_at in (whole - 149, whole - 150, whole - 1000 + 7):    # between checks, at one, far before
        assert stop_at(RunTarget(TargetInterval(3, 0.5, 0.01, cadence=150)), resumed_at) == whole
