"""--cluster: resources per batch job from the preset, the SLURM/PBS job scripts, a local cluster run."""
import argparse
import json
import re
import signal
import sys
import time

import pytest

from adapters.factory import batch_engine
from validation import drag_cli
from validation.drag import cluster as clustermod
from validation.drag.cluster import JobResources, build_cluster, format_walltime, job_resources
from validation.drag.presets import preset
from validation.drag.sweep import grid

pytest.importorskip("distributed")


def tiny_setups():
    return grid(preset("ci-tiny"), [0.05], [0.5], [15.0])


def test_resources_follow_the_scene_estimates():
    setups = grid(preset("paper-mini"), [0.075], [1.0, 0.2], [15.0])
    res = job_resources(setups, ["reference"])
    eng = batch_engine("reference")
    drags = [clustermod._scenes(s)[0] for s in setups]
    # the slowest set-up runs longest (the travel cap shortens the fast one): walltime follows it, not the first
    longest = max(eng.run_timeout(d) for d in drags)
    assert eng.run_timeout(drags[1]) > eng.run_timeout(drags[0])     # the slow second set-up is the longest
    assert res.cores == 1
    assert res.walltime == pytest.approx(longest + clustermod.STARTUP_MARGIN)
    assert res.memory >= clustermod.MEMORY_MARGIN * max(eng.memory_estimate(d) for d in drags)
    assert drags[0].particles.count > 2700                      # the whole bed, not only the free grains
    bigger = job_resources([preset("paper")], ["reference"])
    assert bigger.memory > res.memory and bigger.walltime > res.walltime
    timed = job_resources(setups, ["reference"], timeout=50_000.0)
    assert timed.walltime == pytest.approx(50_000.0 + clustermod.STARTUP_MARGIN)


def test_mpi_ranks_set_the_cores():
    res = job_resources(tiny_setups(), ["reference", "liggghts"], mpi=3)
    assert res.cores == 3


def test_walltime_format_rounds_up_to_minutes():
    assert format_walltime(59) == "00:01:00" and format_walltime(3600) == "01:00:00"
    assert format_walltime(3601) == "01:01:00" and format_walltime(36 * 3600) == "36:00:00"


@pytest.mark.parametrize("kind", ["slurm", "pbs"])
def test_job_script_asks_for_the_resources(kind):
    # dask-jobqueue is a declared dependency (the distributed extra): its absence is a failure, not a skip
    handler = signal.getsignal(signal.SIGINT)
    res = JobResources(cores=2, memory=5.2 * 2 ** 30, walltime=7322.0)
    with build_cluster(kind, res, queue="long", account="proj7", host="127.0.0.1") as cluster:
        script = cluster.job_script()
    if kind == "slurm":
        assert "#SBATCH --cpus-per-task=2" in script
        assert "#SBATCH --mem=6G" in script
        assert "#SBATCH -t 02:03:00" in script
        assert "#SBATCH -p long" in script and "#SBATCH -A proj7" in script
    else:
        assert "#PBS -l select=1:ncpus=2:mem=6GB" in script
        assert "#PBS -l walltime=02:03:00" in script
        assert "#PBS -q long" in script and "#PBS -A proj7" in script
    # one drag job at a time per worker: the job's cores belong to the engine's threads or MPI ranks
    assert re.search(r"--nthreads 1\b", script)
    # importing dask_jobqueue (its runner sets SIGINT to sys.exit) must leave Ctrl-C a KeyboardInterrupt
    assert signal.getsignal(signal.SIGINT) is handler


@pytest.mark.parametrize("kind", ["slurm", "pbs"])
def test_the_worker_checkpoints_on_sigterm_with_this_python_and_logs_under_out(kind, tmp_path):
    """A nanny would kill the worker on the batch system's SIGTERM before its run checkpoints; the preload
    installs the sweep's stop handler (dask_setup); the worker is this interpreter (the venv), and the batch
    job's output goes to the given directory, not the submitting one."""
    res = JobResources(cores=1, memory=2 ** 30, walltime=600.0)
    with build_cluster(kind, res, host="127.0.0.1", log_directory=tmp_path / "logs") as cluster:
        script = cluster.job_script()
    assert "--no-nanny" in script and "--preload validation.drag.cluster" in script
    assert re.search(rf"^{re.escape(sys.executable)} -m distributed\.cli\.dask_worker ", script, re.M)
    prefix = "#SBATCH" if kind == "slurm" else "#PBS"
    assert f"{prefix} -e {tmp_path / 'logs'}/" in script and f"{prefix} -o {tmp_path / 'logs'}/" in script
    with pytest.raises(ValueError, match=r"^cluster log_directory = '.*a b/logs' \(OUT/cluster-logs\): must hold no "):
        build_cluster(kind, res, host="127.0.0.1", log_directory=tmp_path / "a b" / "logs")


@pytest.fixture
def lost_worker_timeout():
    """keep_jobs_submitted shortens distributed's lost-worker timeout for the process: restored after the test."""
    import dask
    import distributed  # noqa: F401 - its defaults enter dask's config at import

    key = "distributed.deploy.lost-worker-timeout"
    before = dask.config.get(key)
    yield
    dask.config.set({key: before})


def test_a_lost_worker_is_submitted_again(lost_worker_timeout):
    """A batch job that ends (walltime, preemption, scancel) is replaced while the cluster is open: without
    keep_jobs_submitted a SpecCluster forgets the lost worker and starts none in its place."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        clustermod.keep_jobs_submitted(cluster, every=0.2)
        cluster.scale(1)
        with Client(cluster) as client:
            client.wait_for_workers(1, timeout=30)
            (first,) = client.scheduler_info()["workers"]
            client.retire_workers([first])
            deadline = time.monotonic() + 30
            while set(client.scheduler_info()["workers"]) in (set(), {first}):
                assert time.monotonic() < deadline, "the lost worker was not replaced within 30 s"
                time.sleep(0.1)
            assert len(client.scheduler_info()["workers"]) == 1


def test_the_drag_command_sizes_the_walltime_by_its_timeout(tiny_cache, tmp_path, monkeypatch):
    """--timeout is the longest engine run: the batch job's walltime follows it (plus the start-up margin)."""
    asked = {}

    def fake_make_cluster(kind, resources, **kw):
        asked.update(kind=kind, resources=resources, **kw)
        raise RuntimeError("no cluster in this test")

    monkeypatch.setattr(clustermod, "make_cluster", fake_make_cluster)
    args = _args(tmp_path, tiny_cache, "--cluster", "slurm", "--timeout", "50000")
    with pytest.raises(RuntimeError, match="no cluster"):
        args.func(args)
    assert asked["resources"].walltime == pytest.approx(50_000.0 + clustermod.STARTUP_MARGIN)
    assert asked["log_directory"] == tmp_path / "cluster-logs"


def test_unknown_kind_and_bad_job_counts_are_refused():
    res = JobResources(1, 2 ** 30, 600.0)
    with pytest.raises(ValueError, match="cluster = 'sge'"):
        build_cluster("sge", res)
    with pytest.raises(ValueError, match="cluster_jobs = 0"):
        clustermod.make_cluster("local", res, jobs=0)


def _parser():
    parser = argparse.ArgumentParser(prog="dragbench")
    drag_cli.register(parser.add_subparsers(dest="command", required=True))
    return parser


def _args(tmp_path, tiny_cache, *extra):
    return _parser().parse_args(["drag", "--preset", "ci-tiny", "--engines", "reference", "--radii", "0.05",
                                 "--speeds", "0.5", "--friction", "15", "--out", str(tmp_path), "--cache",
                                 str(tiny_cache), "--json", "--no-report", *extra])


def test_local_cluster_runs_the_same_jobs_and_cache(tiny_cache, tmp_path, capsys):
    args = _args(tmp_path, tiny_cache, "--cluster", "local", "--cluster-jobs", "1")
    assert args.func(args) == 0
    captured = capsys.readouterr()
    (job,) = [json.loads(line) for line in captured.out.splitlines()]
    assert job["status"] == "done" and job["mean_force"] > 0
    assert "local cluster: 1 job(s), 1 core(s)" in captured.err
    # the in-process executor finds the cluster's job finished: same keys, same cache
    again = _args(tmp_path, tiny_cache, "--workers", "0")
    assert again.func(again) == 0
    (cached,) = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert cached["status"] == "cached" and cached["key"] == job["key"]


def test_cluster_and_scheduler_together_are_refused(tiny_cache, tmp_path):
    args = _args(tmp_path, tiny_cache, "--cluster", "local", "--scheduler", "tcp://127.0.0.1:1")
    with pytest.raises(ValueError, match="--cluster or --scheduler"):
        args.func(args)


@pytest.mark.parametrize("flags, field", [(["--cluster-queue", "long"], "cluster_queue"),
                                          (["--cluster-jobs", "4"], "cluster_jobs")])
def test_cluster_flags_without_cluster_are_refused(tiny_cache, tmp_path, flags, field):
    args = _args(tmp_path, tiny_cache, *flags)
    with pytest.raises(ValueError, match=f"{field} = .*needs --cluster"):
        args.func(args)
    assert not (tmp_path / "jobs").exists()


# ------------------------------------------------------------------ values written into the job script
BAD_WORDS = ["long\ntouch X", "a; touch X", "a b", "$(id)", "`id`", "a|b", "a&", "a>b", "", "q\r"]


@pytest.mark.parametrize("kind", ["slurm", "pbs"])
@pytest.mark.parametrize("field", ["queue", "account"])
@pytest.mark.parametrize("value", BAD_WORDS)
def test_a_queue_or_account_that_is_not_one_word_is_refused(kind, field, value):
    """issue row: --cluster-queue $'long\\ntouch X' added a bare shell line to the SLURM/PBS script."""
    res = JobResources(1, 2 ** 30, 600.0)
    with pytest.raises(ValueError, match=rf"^cluster_{field} = .*: must be one word of \[") as err:
        build_cluster(kind, res, host="127.0.0.1", **{field: value})
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("kind", ["slurm", "pbs"])
def test_the_job_script_has_only_the_lines_it_asks_for(kind):
    """Each accepted value stays one token of its own directive: no line is added to the script."""
    res = JobResources(cores=2, memory=2 ** 30, walltime=600.0)
    with build_cluster(kind, res, queue="gpu.long-2", account="proj_7+x@site", host="127.0.0.1") as plain:
        base = plain.job_script().splitlines()
    extra = {"job_extra_directives": ["--gres=gpu:1" if kind == "slurm" else "-l nodes=1"]}
    with build_cluster(kind, res, queue="gpu.long-2", account="proj_7+x@site", host="127.0.0.1", **extra) as c:
        lines = c.job_script().splitlines()
    prefix = "#SBATCH" if kind == "slurm" else "#PBS"
    assert len(lines) == len(base) + 1 and f"{prefix} {extra['job_extra_directives'][0]}" in lines
    assert f"{prefix} {'-p' if kind == 'slurm' else '-q'} gpu.long-2" in lines
    assert f"{prefix} -A proj_7+x@site" in lines
    # the directives come first, then the shell lines: no directive after the first non-# line
    first_shell = next(i for i, line in enumerate(lines[1:], 1) if line.strip() and not line.startswith("#"))
    assert not any(line.startswith(prefix) for line in lines[first_shell:])


@pytest.mark.parametrize("directive", ["--gres=gpu:1\ntouch X", "--mail-user=a;touch X", "-l a b c", "touch X",
                                       "--x=$(id)"])
def test_an_extra_directive_that_is_not_one_option_is_refused(directive):
    res = JobResources(1, 2 ** 30, 600.0)
    with pytest.raises(ValueError, match=r"^job_extra_directives\[0\] = .*must be one batch directive"):
        build_cluster("slurm", res, host="127.0.0.1", job_extra_directives=[directive])
    with pytest.raises(ValueError, match=r"^job_name = .*must be one line"):
        build_cluster("slurm", res, host="127.0.0.1", job_name="a\ntouch X")


@pytest.mark.parametrize("flag, field", [("--cluster-queue", "cluster_queue"), ("--cluster-account", "cluster_account")])
def test_the_drag_command_refuses_a_bad_queue_before_anything_runs(tiny_cache, tmp_path, flag, field):
    args = _args(tmp_path, tiny_cache, "--cluster", "slurm", flag, "long\ntouch X")
    with pytest.raises(ValueError, match=rf"^{field} = 'long\\ntouch X': must be one word"):
        args.func(args)
    assert not (tmp_path / "jobs").exists()
