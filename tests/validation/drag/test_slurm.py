"""``dragbench drag --cluster slurm`` on a real Slurm: a one-node cluster on this machine
(``scripts/slurm_single_node.sh``, started by a session fixture and stopped after the tests).  A two-job ci-tiny
sweep submitted as batch jobs gives the rows of a local run bit for bit; a batch job cancelled with ``scancel``
mid-run leaves its drag job recorded as interrupted, with a checkpoint, and the batch job submitted in its place
resumes it to the same bits.  Skipped, with the reason, where Slurm is not installed or cannot be started;
CI installs it (``scripts/setup.sh --cluster-test``) and sets ``DRAGBENCH_REQUIRE_SLURM=1``, which makes
that a failure.  The bed is the session's settled ci-tiny bed; the module takes about a minute."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
SCRIPT = ROOT / "scripts" / "slurm_single_node.sh"
#: two jobs (two speeds), short runs, a checkpoint every 0.2 s of wall time (so a cancelled run has one)
ARGS = ["drag", "--preset", "ci-tiny", "--engines", "reference", "--radii", "0.05", "--speeds", "0.5,1.0",
        "--friction", "15", "--branches", "0", "--no-report", "--json", "--set", "total_time=0.3",
        "--checkpoint-every", "0.2"]
#: row fields that measure the machine, not the run (and the seal's checksum, which covers them)
TIMINGS = ("wall_time", "job_time", "checksum")
SLURM_COMMANDS = ("sbatch", "squeue", "scancel", "sinfo", "slurmctld", "slurmd", "munged")


def _unavailable(why: str):
    if os.environ.get("DRAGBENCH_REQUIRE_SLURM") == "1":
        pytest.fail(f"{why} (DRAGBENCH_REQUIRE_SLURM=1)")
    pytest.skip(why)


def _as_root() -> list[str] | None:
    """The prefix that runs a command as root here ([] as root, sudo without a password), else None."""
    if os.geteuid() == 0:
        return []
    if shutil.which("sudo") and subprocess.run(["sudo", "-n", "true"], capture_output=True).returncode == 0:
        return ["sudo", "-n"]
    return None


def _script(action: str, prefix: list[str] = ()) -> subprocess.CompletedProcess:
    return subprocess.run([*prefix, str(SCRIPT), action], capture_output=True, text=True, timeout=180)


@pytest.fixture(scope="session")
def slurm():
    """A one-node Slurm cluster, idle; stopped afterwards unless it was running before the tests."""
    missing = [c for c in SLURM_COMMANDS if shutil.which(c) is None]
    if missing:
        _unavailable(f"Slurm is not installed ({', '.join(missing)} not found; "
                     "scripts/setup.sh --cluster-test installs it)")
    was_running = _script("status").returncode == 0
    root = _as_root()
    if not was_running:
        if root is None:
            _unavailable("starting the one-node Slurm cluster needs root or password-less sudo "
                         "(scripts/slurm_single_node.sh start)")
        started = _script("start", root)
        assert started.returncode == 0, started.stderr
    yield
    if not was_running:
        stopped = _script("stop", root)
        assert stopped.returncode == 0, stopped.stderr
        assert _script("status").returncode != 0, "the Slurm cluster still answers after stop"


def env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def command(out: Path, cache: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "validation.cli", *ARGS, "--out", str(out), "--cache", str(cache), *extra]


def drag(out: Path, cache: Path, *extra: str) -> subprocess.CompletedProcess:
    # run from the output's parent: sbatch starts the batch jobs in the submitting directory
    done = subprocess.run(command(out, cache, *extra), env=env(), cwd=out.parent, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done


def rows(out: Path) -> dict[str, tuple[dict, bytes]]:
    """Each finished job's measurement row (timings left out) and the bytes of its drag series, by key."""
    found = {}
    for job_dir in sorted(d for d in (out / "jobs").iterdir() if not d.name.startswith(".")):
        row = json.loads((job_dir / "measurement.json").read_text())
        found[job_dir.name] = ({k: v for k, v in row.items() if k not in TIMINGS},
                               (job_dir / "result" / "timeseries.csv").read_bytes())
    return found


def printed(done) -> dict[str, str]:
    return {r["key"]: r["status"] for r in map(json.loads, done.stdout.splitlines())}


def our_batch_jobs(cwd: Path) -> list[str]:
    """Ids of the queued or running dragbench batch jobs submitted from ``cwd`` (squeue's %Z: their directory)."""
    listed = subprocess.run(["squeue", "-h", "-n", "dragbench", "-t", "PENDING,RUNNING", "-o", "%i %Z"],
                            capture_output=True, text=True,
                            check=True, timeout=30).stdout.splitlines()
    return [line.split()[0] for line in listed if line.strip() and line.split(maxsplit=1)[1] == str(cwd)]


def batch_logs(out: Path) -> dict[str, str]:
    """The batch jobs' stderr logs (dask-jobqueue's ``<job name>-<job id>.err``), by Slurm job id."""
    return {p.stem.rsplit("-", 1)[1]: p.read_text() for p in (out / "cluster-logs").glob("dragbench-*.err")}


@pytest.fixture(scope="module")
def local(tiny_cache, tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "out"
    out.parent.mkdir(exist_ok=True)
    drag(out, tiny_cache, "--workers", "0")
    found = rows(out)
    assert len(found) == 2
    return found


def test_a_slurm_sweep_gives_the_rows_of_a_local_run(slurm, local, tiny_cache, tmp_path):
    out = tmp_path / "out"
    done = drag(out, tiny_cache, "--cluster", "slurm", "--cluster-queue", "debug")
    assert "slurm cluster: 1 job(s), 1 core(s)" in done.stderr
    assert printed(done) == {key: "done" for key in local}
    assert rows(out) == local                      # same keys, same means, the same drag series bit for bit
    logs = batch_logs(out)
    assert len(logs) == 1, f"expected one batch job, got logs {sorted(logs)}"
    assert not our_batch_jobs(tmp_path), "the sweep left its batch job queued"


def test_a_partition_slurm_refuses_is_one_line_before_anything_runs(slurm, tiny_cache, tmp_path):
    """sbatch refuses the job (no such partition): dask only logs it and would wait for workers for ever."""
    out = tmp_path / "out"
    done = subprocess.run(command(out, tiny_cache, "--cluster", "slurm", "--cluster-queue", "nosuch"), env=env(),
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("dragbench drag: error: cluster = 'slurm': the batch system refused the job: sbatch: "
                           "error: invalid partition specified: nosuch"), last
    assert not (out / "jobs").exists() and not our_batch_jobs(tmp_path)


def test_a_cancelled_batch_job_is_recorded_and_resumed_by_the_next(slurm, local, tiny_cache, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen(command(out, tiny_cache, "--cluster", "slurm"), env=env(), cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        # a drag job's checkpoint, not a bed's (checkpoints/bed-<key>: a bed settled first, were it not cached)
        while not [f for f in out.glob("checkpoints/*/step-*.npz") if not f.parent.name.startswith("bed-")]:
            assert proc.poll() is None, "the sweep ended before its first checkpoint: " + proc.communicate()[1]
            assert time.monotonic() < deadline, "no drag-job checkpoint within 120 s"
            time.sleep(0.02)
        (killed,) = our_batch_jobs(tmp_path)
        subprocess.run(["scancel", killed], check=True, timeout=30)
        # the worker's SIGTERM handler stops the run at its next step and records it (until it is resumed)
        deadline = time.monotonic() + 30
        while not list(out.glob("interrupted/*.json")):
            assert time.monotonic() < deadline, "no interrupted record within 30 s of scancel"
            time.sleep(0.02)
        (path,) = out.glob("interrupted/*.json")
        record = json.loads(path.read_text())
        assert record["status"] == "interrupted" and record["key"] == path.stem and record["checkpoint"]
        stdout, stderr = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr
    key, step = record["key"], int(Path(record["checkpoint"]).stem[5:])
    assert printed(subprocess.CompletedProcess([], 0, stdout, stderr)) == {k: "done" for k in local}
    assert rows(out) == local
    assert not list(out.glob("interrupted/*.json")), "the resumed job's record was not removed"
    logs = batch_logs(out)
    assert f"job {key} " in logs[killed] and f"interrupted at step {record['step']}" in logs[killed]
    # the next batch job took the job over and went on from the checkpoint, not from the start
    (resumed_in,) = [i for i, text in logs.items() if f"resuming {key} from step {step} " in text]
    assert resumed_in != killed
    assert not our_batch_jobs(tmp_path), "the sweep left its batch job queued"
