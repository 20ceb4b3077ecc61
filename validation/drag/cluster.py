"""Drag sweeps beyond one machine: a Dask cluster of batch jobs (SLURM or PBS, through ``dask-jobqueue``).

``dragbench drag --cluster slurm`` runs the same jobs, with the same cache and locks under ``--out``, as
``--scheduler``: :func:`validation.drag.sweep.run_sweep` is given the cluster instead of a scheduler address
and submits each job to it (see :func:`validation.drag.sweep.dask_client`).  Each batch job is one Dask
worker running one drag job at a time; its resources are derived from the set-ups before anything runs
(:func:`job_resources`):

* cores: the largest ``threads`` / ``mpi_ranks`` an engine of the sweep is given (1 when none is);
* memory: ``MEMORY_MARGIN`` × the largest engine memory estimate (:meth:`adapters.base.Engine.memory_estimate`)
  of a drag run or a bed-settling run, plus ``PROCESS_OVERHEAD`` for the worker's interpreter, NumPy, Numba
  and the compiled kernels;
* walltime: the longest engine timeout (:meth:`adapters.base.Engine.run_timeout`: the ``timeout`` option, else
  the engine's default for the scene) of a drag run or a settling run, plus ``STARTUP_MARGIN`` for the
  worker's start-up and a cold Numba compile.  A job cut off by its walltime leaves no finished entry (jobs
  are written atomically), and the next sweep runs it again.

The shared filesystem must hold ``--out`` and the bed cache; the workers must reach the scheduler, which
listens on this host (the login node).  ``kind="local"`` builds a ``distributed.LocalCluster`` with the same
per-job resources on this machine: the same code path, to try a campaign before submitting it.

A batch job ends while the sweep still has work: its walltime runs out (each job is sized for one drag job,
and a worker takes one after another), it is preempted or cancelled (``scancel``).  The batch system sends
SIGTERM first (then SIGKILL, Slurm's ``KillWait`` later): the worker, started without a nanny and with this
module as its preload (:func:`dask_setup`), handles it like a pool worker of the sweep
(:func:`validation.drag.sweep._worker_init`): a reference-engine run stops at its next step, writes its
checkpoint and its ``interrupted/<key>.json`` record, and the worker exits.  The scheduler hands the job to
another worker, and :func:`make_cluster` keeps ``jobs`` batch jobs submitted (a lost one is replaced,
:data:`REPLACE_EVERY`), so the job resumes from its checkpoint on the next batch job, with the bits of an
uninterrupted run.  After ``distributed.scheduler.allowed-failures`` (3) lost workers the job is given up
(KilledWorker), and rerunning the sweep resumes it.  A submission the batch system refuses (an unknown
partition or account, a walltime past the partition's limit) is a one-line error before anything runs
(:func:`submit_now`).  Worker logs: ``log_directory`` (``OUT/cluster-logs`` from ``dragbench drag``).
"""
from __future__ import annotations

import logging
import math
import re
import signal
import sys
from dataclasses import dataclass
from types import SimpleNamespace

from .presets import DragSetup

log = logging.getLogger(__name__)

__all__ = ["KINDS", "JobResources", "job_resources", "build_cluster", "make_cluster", "format_walltime",
           "check_batch_word", "check_directive", "check_cluster_options", "keep_jobs_submitted", "submit_now",
           "dask_setup"]

KINDS = ("slurm", "pbs", "local")
#: memory per job = MEMORY_MARGIN × the engine's estimate + PROCESS_OVERHEAD: the estimate counts the engine's
#: particle and sample arrays only (adapters/base.py), not allocator slack or the Result's pandas copies
MEMORY_MARGIN = 2.0
PROCESS_OVERHEAD = 1.5 * 2 ** 30     #: [bytes] a dask worker with NumPy, pandas and the Numba kernels loaded
STARTUP_MARGIN = 900.0               #: [s] worker start-up, a cold Numba compile (minutes) and writing results
#: [s] between two checks that the cluster still has its batch jobs (a finished, preempted or cancelled one is
#: submitted again); a worker that left the scheduler counts as lost after LOST_WORKER_TIMEOUT
REPLACE_EVERY = 2.0
#: [s] distributed's default (15 s) waits for a worker that may reconnect; a batch job's worker that left is gone
LOST_WORKER_TIMEOUT = 2.0


@dataclass(frozen=True)
class JobResources:
    """What one batch job (one Dask worker, one drag job at a time) asks the batch system for."""
    cores: int
    memory: float       #: [bytes]
    walltime: float     #: [s]

    @property
    def memory_gib(self) -> int:
        return int(math.ceil(self.memory / 2 ** 30))

    def describe(self) -> str:
        return f"{self.cores} core(s), {self.memory_gib} GiB, walltime {format_walltime(self.walltime)}"


#: the characters of a queue / partition or account name in a batch script (``#SBATCH -p <queue>``, ``#PBS -A
#: <account>``): no whitespace, newline or shell metacharacter, so the value stays one token of its directive
BATCH_WORD = "A-Za-z0-9_.:@+-"
_BATCH_WORD = re.compile(f"[{BATCH_WORD}]+")
#: an extra directive (``job_extra_directives``, written as ``#SBATCH <directive>`` / ``#PBS <directive>``): an
#: option (``-`` first) and at most one value, each of ``[A-Za-z0-9_.:@+-]`` plus ``=``, ``,``, ``/`` and ``%``
#: (``--gres=gpu:1``, ``--constraint=a,b``, ``-l nodes=1``), one space between them
_DIRECTIVE = re.compile(r"-[A-Za-z0-9_.:@+=,/%-]*(?: [A-Za-z0-9_.:@+=,/%-]+)?")
#: the keyword arguments of the cluster class whose entries are directives
DIRECTIVE_OPTIONS = ("job_extra_directives", "job_extra")


def check_batch_word(flag: str, value) -> str | None:
    """``value`` (None passes) if it is one batch-script word of :data:`BATCH_WORD`; else a one-line ValueError
    naming ``flag`` (a newline would add a shell line to the job script and end sbatch's ``#SBATCH`` parsing:
    the memory, walltime and CPU lines after it would be dropped)."""
    if value is None:
        return None
    if not isinstance(value, str) or _BATCH_WORD.fullmatch(value) is None:
        raise ValueError(f"{flag} = {value!r}: must be one word of [{BATCH_WORD}] (no whitespace, newline or "
                         "shell metacharacter)")
    return value


def check_directive(flag: str, value) -> str:
    """``value`` if it is one extra batch directive (see ``_DIRECTIVE``); else a one-line ValueError naming ``flag``."""
    if not isinstance(value, str) or _DIRECTIVE.fullmatch(value) is None:
        raise ValueError(f"{flag} = {value!r}: must be one batch directive: an option and at most one value of "
                         f"[{BATCH_WORD}] and = , / %, one space between them (no newline or shell metacharacter)")
    return value


def check_cluster_options(queue=None, account=None, extra: dict | None = None) -> None:
    """Refuse, before anything runs, a value that would not stay whole in the generated job script:
    ``queue`` and ``account`` (:func:`check_batch_word`), each directive of :data:`DIRECTIVE_OPTIONS`
    (:func:`check_directive`), and any other text option of ``extra`` holding a newline, carriage return or NUL
    (dask-jobqueue writes options such as ``job_name`` into the script's lines)."""
    check_batch_word("cluster_queue", queue)
    check_batch_word("cluster_account", account)
    for key, value in (extra or {}).items():
        items = value if isinstance(value, (list, tuple)) else [value]
        for i, item in enumerate(items):
            where = f"{key}[{i}]" if isinstance(value, (list, tuple)) else key
            if key in DIRECTIVE_OPTIONS:
                check_directive(where, item)
            elif isinstance(item, str) and any(c in item for c in "\n\r\0"):
                raise ValueError(f"{where} = {item!r}: must be one line (no newline, carriage return or NUL)")


def format_walltime(seconds: float) -> str:
    """HH:MM:SS (rounded up to the minute), as SLURM's ``-t`` and PBS's ``walltime`` take it."""
    minutes = int(math.ceil(seconds / 60.0))
    return f"{minutes // 60:02d}:{minutes % 60:02d}:00"


def _scenes(setup: DragSetup) -> tuple:
    """(drag-run scene, bed-settling scene) of ``setup`` without settling: the drag scene is built on the
    unsettled bed, which has the settled bed's particles (settling drops none in a closed-bottom box)."""
    from .bed import drag_scene, loose_scene

    loose, intruder = loose_scene(setup)
    return drag_scene(SimpleNamespace(scene=loose, intruder=intruder), setup), loose


def job_resources(setups: list[DragSetup], engines: list[str], *, mpi: int | None = None,
                  timeout: float | None = None) -> JobResources:
    """The resources one job of the sweep needs: the largest over set-ups and engines (see the module doc)."""
    from .bed import settling_engine
    from adapters.factory import batch_engine, batch_options

    if not setups or not engines:
        raise ValueError("job_resources: needs at least one set-up and one engine")
    options = {e: batch_options(e, mpi_ranks=mpi, timeout=timeout) for e in engines}
    made = {e: (batch_engine(e, **opts), opts) for e, opts in options.items()}
    settler = settling_engine()
    cores = max(int(opts.get("mpi_ranks") or opts.get("threads") or getattr(eng, "threads", 1) or 1)
                for eng, opts in made.values())
    memory = walltime = 0.0
    for setup in setups:
        drag, settle = _scenes(setup)
        memory = max(memory, settler.memory_estimate(settle), *(eng.memory_estimate(drag) for eng, _ in made.values()))
        walltime = max(walltime, settler.run_timeout(settle), *(eng.run_timeout(drag) for eng, _ in made.values()))
    return JobResources(cores, MEMORY_MARGIN * memory + PROCESS_OVERHEAD, walltime + STARTUP_MARGIN)


def make_cluster(kind: str, resources: JobResources, *, jobs: int = 1, queue: str | None = None,
                 account: str | None = None, host: str | None = None, **extra):
    """:func:`build_cluster` scaled to ``jobs`` workers (batch jobs submitted), a context manager: close it.
    A slurm/pbs cluster keeps ``jobs`` batch jobs submitted while it is open (:func:`keep_jobs_submitted`)."""
    if isinstance(jobs, bool) or int(jobs) != jobs or jobs < 1:
        raise ValueError(f"cluster_jobs = {jobs!r}: must be an integer >= 1")
    check_cluster_options(queue, account, extra)
    cluster = build_cluster(kind, resources, queue=queue, account=account, host=host, **extra)
    log.info("%s cluster: %d job(s), %s each", kind, jobs, resources.describe())
    if kind != "local":
        log.info("batch job script:\n%s", cluster.job_script())
        keep_jobs_submitted(cluster)
    cluster.scale(int(jobs))
    if kind != "local":
        submit_now(cluster, kind)
    return cluster


def submit_now(cluster, kind: str) -> None:
    """Wait for the submissions ``scale`` asked for; a refusal by the batch system (an unknown partition or
    account, a walltime past the partition's limit, more memory than a node has) is a one-line ValueError
    quoting its error lines, and the cluster is closed, instead of a sweep waiting for workers that never
    come.  dask's SpecCluster keeps a job whose submission failed among its workers (no job id) and only
    logs the error, so each such job is submitted once more here, which raises it."""
    from distributed.core import Status

    cluster.sync(cluster._correct_state)
    for job in list(cluster.workers.values()):
        if getattr(job, "job_id", "") is not None:
            continue
        try:
            cluster.sync(job.start)
        except RuntimeError as exc:       # dask-jobqueue: "Command exited with non-zero exit code" + its stderr
            said = [line.strip() for line in str(exc).splitlines() if "error" in line.lower()]
            for other, unsubmitted in list(cluster.workers.items()):    # close() asserts on never-started jobs
                if getattr(unsubmitted, "job_id", "") is None:
                    unsubmitted.status = Status.failed
                    del cluster.workers[other]
            cluster.close()
            raise ValueError(f"cluster = {kind!r}: the batch system refused the job: "
                             f"{'; '.join(said) or str(exc).splitlines()[0]}") from None


def keep_jobs_submitted(cluster, every: float = REPLACE_EVERY) -> None:
    """Every ``every`` seconds, submit again the batch jobs of ``cluster`` whose worker left the scheduler
    (walltime, preemption, ``scancel``): dask's SpecCluster forgets a lost worker's job (after
    ``distributed.deploy.lost-worker-timeout``, set to :data:`LOST_WORKER_TIMEOUT` for this process) but keeps
    its spec, and only ``_correct_state`` starts the missing ones; neither ``scale`` nor ``adapt`` does it by
    itself (the plan is unchanged), so without this a sweep with more drag jobs than one walltime holds waits
    for ever."""
    import dask
    from tornado.ioloop import PeriodicCallback

    dask.config.set({"distributed.deploy.lost-worker-timeout": f"{LOST_WORKER_TIMEOUT}s"})

    def install():
        pc = PeriodicCallback(cluster._correct_state, every * 1000.0)
        cluster.periodic_callbacks["dragbench-keep-jobs"] = pc     # stopped by the cluster's close
        pc.start()

    cluster.loop.add_callback(install)


def dask_setup(worker) -> None:
    """Dask preload hook, run in each batch job's worker (``--preload validation.drag.cluster``): SIGTERM from the
    batch system stops a reference-engine run with a checkpoint and an interrupted record, then the worker exits
    (:func:`validation.drag.sweep._worker_init`, the handler of the sweep's pool workers); without it the
    worker would die mid-step and leave no record.  Signal handlers are set in the main thread only, where a
    worker started without a nanny runs its event loop."""
    import threading

    from .sweep import _worker_init

    if threading.current_thread() is not threading.main_thread():
        log.warning("worker %s: not in the main thread, SIGTERM stays dask's (no checkpoint on scancel)",
                    worker.name)
        return
    _worker_init()
    # the batch job's log (OUT/cluster-logs/<job>.err) says what the CLI says on stderr (validation/cli.py,
    # configure_logging): warnings, a kernel compile, a run resuming from its checkpoint; dask's own loggers
    # have their handler and do not propagate
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    for name in ("reference_engine", "adapters.checkpoints", __name__):
        logging.getLogger(name).setLevel(logging.INFO)
    log.info("worker %s: SIGTERM checkpoints the running drag job and exits", worker.name)


def build_cluster(kind: str, resources: JobResources, *, queue: str | None = None, account: str | None = None,
                  host: str | None = None, log_directory: str | None = None, **extra):
    """A Dask cluster with no workers yet whose workers get ``resources`` each (``cluster.job_script()`` shows
    a batch job's script).

    ``kind``: ``slurm`` (dask_jobqueue.SLURMCluster), ``pbs`` (dask_jobqueue.PBSCluster) or ``local``
    (distributed.LocalCluster on 127.0.0.1).  ``host``: the scheduler's listening address (none: this host's
    default interface for slurm/pbs).  ``log_directory``: where the batch jobs write their output (none: the
    batch system's default, the submitting directory).  ``extra``: more keyword arguments for the cluster class.
    ``queue``, ``account`` and the text options of ``extra`` are checked first (:func:`check_cluster_options`).
    The workers run this interpreter (``sys.executable``: the venv's), without a nanny (a nanny would kill the
    worker on SIGTERM before its run checkpoints) and with :func:`dask_setup` preloaded.
    """
    if kind not in KINDS:
        raise ValueError(f"cluster = {kind!r}: allowed: {', '.join(KINDS)}")
    check_cluster_options(queue, account, extra)
    if log_directory is not None and re.search(r"\s", str(log_directory)):
        # dask-jobqueue writes it unquoted into the #SBATCH -o/-e (#PBS -o/-e) lines, where a space ends the path
        raise ValueError(f"cluster log_directory = {str(log_directory)!r} (OUT/cluster-logs): must hold no whitespace "
                         "(it is written into the batch script's output lines); give an --out without spaces")
    mem = resources.memory_gib
    if kind == "local":
        from distributed import LocalCluster

        return LocalCluster(n_workers=0, threads_per_worker=1, processes=True, host=host or "127.0.0.1",
                            memory_limit=f"{mem}GiB", dashboard_address=None, **extra)
    # dask_jobqueue's runner module replaces the SIGINT handler with sys.exit at import; keep ours, so that
    # Ctrl-C stays a KeyboardInterrupt that the sweep turns into a clean stop (validation/drag/sweep.py)
    handler = signal.getsignal(signal.SIGINT)
    try:
        import dask_jobqueue
    except ImportError as exc:
        from adapters.errors import EngineUnavailable

        raise EngineUnavailable(f"cluster = {kind!r} needs dask-jobqueue (pip install 'dragbench[distributed]')") from exc
    finally:
        if handler is not None and signal.getsignal(signal.SIGINT) is not handler:
            signal.signal(signal.SIGINT, handler)
    import dask

    # the site's own worker arguments (dask config jobqueue.<kind>.worker-extra-args) are kept after the preload
    preload = ["--preload", __name__, *extra.pop("worker_extra_args",
                                                 dask.config.get(f"jobqueue.{kind}.worker-extra-args", []))]
    # one task at a time per worker (nthreads 1): the drag job itself uses the job's cores (threads or MPI ranks)
    common = dict(cores=1, processes=1, memory=f"{mem}GiB", walltime=format_walltime(resources.walltime),
                  queue=queue, account=account, scheduler_options={"host": host} if host else {},
                  job_name="dragbench", nanny=False, worker_extra_args=preload, python=sys.executable,
                  log_directory=None if log_directory is None else str(log_directory), **extra)
    if kind == "slurm":
        return dask_jobqueue.SLURMCluster(job_cpu=resources.cores, **common)
    return dask_jobqueue.PBSCluster(resource_spec=f"select=1:ncpus={resources.cores}:mem={mem}GB", **common)
