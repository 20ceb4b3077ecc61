"""Paired branches: steady-state engine differences with the sharpness of pairing.

Two engines started from one state track each other only for a decorrelation time (paired.py), so a
long run's paired interval is barely narrower than the unpaired one.  Instead:

1. run the reference engine from the settled bed through the set-up's transient (``DragSetup.transient``),
   then on over ``span`` metres of travel, keeping its whole state (positions, velocities, spins, the pair
   list with its tangential springs, the plane springs) at ``count`` *branch points* ``spacing =
   span / (count − 1) / v`` apart (:class:`BranchPlan`, on the sample grid) — one continuous trajectory:
   the chain's segments continue one another bit for bit (``adapters.reference.ReferenceEngine.run_from``);
2. start every engine from each branch point for a short run, so each branch is a paired comparison on
   one trajectory;
3. per branch k, the window means ā_k, b̄_k of the two engines' drag (:func:`window_mean`); over the K
   branches the ratio R = Σā_k / Σb̄_k with the ratio-estimator error se_R = s(z)/(√K · mean b̄),
   z_k = ā_k − R b̄_k (Cochran, *Sampling Techniques*, 3rd ed., §6.3), Student t on K − 1 degrees of
   freedom; and the mean difference D = ⟨ā_k − b̄_k⟩ ± t s(ā − b̄)/√K.

Contact history (:data:`CONTACT_HISTORY`, also recorded per run in the study's ``contact_history``).
An engine in :data:`HISTORY_ENGINES` starts each branch from the chain's state *with* its springs: it
measures steady state from the first sample, and its window is (0, window] after the restart:

- the reference engine (and its ``reference (<engine> model)`` partners) from the chain's RunState;
- YADE (``YadeEngine.run_from``) from the same RunState: every live spring — the reference engine's stored
  elastic tangential force on j of each grain–grain and grain–plane contact — travels in a checked array file
  beside the scene (adapters/yade/params.py ``history_arrays``) and is preset as that contact's
  ``MindlinPhys.shearElastic`` (signed by YADE's id order, the step-0 increment and twist compensated:
  adapters/yade/driver.py ``preset_history``), and the leap-frog starts from the chain's forces.  The chain's
  springs are those of YADE's realized model — both incremental, an elastic force in the tangent plane; what
  differs is only how each code turns a spring from step to step (YADE's ScGeom::rotate also twists it about
  the normal), which the partner ``reference (yade model)`` runs too (``twist_rotation = true``), from the
  same state.  Measured on two touching, spinning spheres: YADE's first two forces after the hand-over equal
  the reference engine's (twist on) to 4e-16 relative, 3e-13 over the next steps (the two rules of turning a
  spring into a new tangent plane differ at second order); without the springs they differ by 480 %.  On
  ci-tiny (8 branches, 30 ms windows from the restart) YADE's drag at the first samples equals its partner's
  to ≤ 1e-8, the ratio is 0.999993 ± 0.000012, 1.000000 ± 0.000000 in each 5 ms bin to 15 ms (1.000001 ±
  0.000002 at 15–20 ms) — no re-loading transient; reset-then-skip (10 ms skipped) gave 1.00018 ± 0.00018.
  A chain whose law stores a displacement (``tangential_spring = total``) is not carried
  (:func:`carried_engines`: YADE then runs reset-then-skip).

The others cannot take the reference engine's springs: LIGGGHTS and LAMMPS keep them in fix
``contacthistory`` / the granular pair style's history, which only their own binary restart files restore
(``read_restart``; a data file carries positions and velocities only), so a state made by another code
cannot enter.

They run **reset-then-skip**: both partners of such a pair — the engine and a reference-engine run
labelled ``reference (reset)`` — start with zero springs, and the window is (skip, skip + window],
``skip`` at least the measured re-loading time of the springs (:data:`RELOAD_SKIP`), ``window`` near the
engines' decorrelation time.  When any engine runs reset, ``reference (reset)`` is also compared with
``reference`` (history) over the same window: the check that the two kinds of branch measure the same
steady state.

Each study stores its per-branch traces (drag against time since the restart, per run and branch) in
``traces.npz`` beside ``branches.json``, which records the file's SHA-256 (checked by
:func:`load_branch_traces`), and reports every comparison's ratio in bins of :data:`RATIO_BIN` seconds
since the restart (``ratio_by_time``), which shows the re-loading transient.  :func:`shrinkage` gives
the interval as a function of the number of branches; :func:`superseded` says why an older study does
not measure steady state.
"""
from __future__ import annotations

import hashlib
import io
import json
import logging
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from .analysis import pair_verdict
from .bed import drag_scene, prepare_bed
from .presets import DragSetup

log = logging.getLogger(__name__)

__all__ = ["branch_points", "run_branches", "BranchComparison", "compare_branches", "shrinkage",
           "paired_branches", "BranchPlan", "load_branch_study", "PRESET_BRANCHES", "branch_study",
           "load_branch_studies", "branch_comparison_kind", "window_slice", "window_mean", "branch_means",
           "ratio_by_time", "load_branch_traces", "superseded", "partner_models", "HISTORY_ENGINES",
           "CONTACT_HISTORY", "carried_engines", "YADE_TOTAL_SPRING", "RELOAD_SKIP", "RATIO_BIN", "RESET", "TRACES"]

#: engines whose branches start from the chain's state with its contact springs (see the module doc)
HISTORY_ENGINES = ("reference", "yade")
#: how each engine's branches start (see the module doc), recorded per run in a study's ``contact_history``
CONTACT_HISTORY = {
    "reference": "carried: the chain's RunState with its tangential and plane springs (ReferenceEngine.run_from)",
    "liggghts": "reset-then-skip: fix contacthistory is restored only from LIGGGHTS' own binary restart files",
    "lammps": "reset-then-skip: the granular pair style's history is restored only from LAMMPS' own restart files",
    "yade": "carried: the chain's springs preset as MindlinPhys.shearElastic, the leap-frog started from its "
            "forces (YadeEngine.run_from, adapters/yade/driver.py preset_history)",
}
#: why YADE runs reset-then-skip on a chain whose springs are displacements (see :func:`carried_engines`)
YADE_TOTAL_SPRING = ("reset-then-skip: the chain's law stores a displacement (tangential_spring = total), YADE's "
                     "shearElastic the elastic force of an incremental spring")
#: label suffix of the reference engine's zero-spring partner of the engines that run reset-then-skip
RESET = "reset"
#: the part of a zero-spring branch left out of its mean [s]: the springs' re-loading time, measured as the
#: ratio of reference-engine reset to history branches in 5 ms bins since the restart (``reset_check``,
#: ``ratio_by_time``).  ci-tiny, 16 branches 0.025 s apart: 1.0048 ± 0.0064 (0–5 ms), 1.0033 ± 0.0028
#: (5–10 ms), 0.9964 ± 0.0051 (10–15 ms); later bins scatter both ways (0.985 ± 0.004 at 15–20 ms, ± 2–35 %
#: after 20 ms) as the two kinds of branch become different trajectories, and over (25, 55] ms the ratio is
#: 1.025 ± 0.062; the independent re-analysis of results/campaign found on a small bed +0.4–0.75 % per
#: 5 ms, ≈ 0 after 25 ms.  25 ms covers both
RELOAD_SKIP = 0.025
#: bin width [s] of a comparison's ratio against time since the restart (``ratio_by_time``)
RATIO_BIN = 0.005
#: the study's per-branch traces, beside its branches.json
TRACES = "traces.npz"


@dataclass(frozen=True)
class BranchPlan:
    """How many branches, over how much travel, and how long (see the module doc).

    The branch points start at the set-up's transient and are ``spacing(v) = span / (count − 1) / v`` apart
    (rounded to the sample grid).  Each branch runs ``window`` seconds — plus ``skip`` when some engine of
    the study runs reset-then-skip, whose mean leaves out its first ``skip`` seconds."""
    count: int = 8             #: branch points K (≥ 2)
    span: float = 1.0          #: travel from the first to the last branch point [m]
    window: float = 0.03       #: each branch's measured window [s] (near the engines' decorrelation time)
    skip: float = RELOAD_SKIP  #: the start of a zero-spring branch left out of its mean [s]

    def validate(self) -> "BranchPlan":
        if isinstance(self.count, bool) or int(self.count) != self.count or self.count < 2:
            raise ValueError(f"branches = {self.count!r}: must be a whole number >= 2 (0: no branches)")
        for name, unit in (("span", "travel [m]"), ("window", "time [s]")):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"branch {name} = {v!r}: must be a finite {unit} > 0")
        if not (isinstance(self.skip, (int, float)) and math.isfinite(self.skip) and self.skip >= 0):
            raise ValueError(f"branch skip = {self.skip!r}: must be a finite time >= 0 [s]")
        return self

    def spacing(self, speed: float) -> float:
        """Simulated time between two branch points [s]: span / (count − 1) / v."""
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed = {speed!r}: branch points by travel need a finite speed > 0 [m/s]")
        return self.span / (self.count - 1) / speed


#: the presets whose drag job runs paired branches by default.  ci-tiny (v = 0.5 m/s, a 0.4 m periodic box)
#: is a plumbing bed whose run travels 0.035 m: its plan spans 0.105 m of travel (8 points 0.03 s apart,
#: after its 0.02 s transient), not the ≥ 1 m of a steady-state study (the paper presets' default
#: BranchPlan); 0.03 s windows stay on one trajectory (its engines decorrelate after 0.13–0.18 s,
#: validation/drag/README.md) and its drag's correlation time is ≈ 4 ms, so the points are independent;
#: its zero-spring branches skip 10 ms, the re-loading time measured on that bed (:data:`RELOAD_SKIP`)
PRESET_BRANCHES: dict[str, BranchPlan] = {"ci-tiny": BranchPlan(count=8, span=0.105, window=0.03, skip=0.01)}


def _whole_samples(value: float, sample_interval: float, name: str) -> int:
    """``value`` [s] as a whole number of samples; ValueError when it is not one (to 1e-6 of a sample)."""
    x = float(value) / float(sample_interval)
    k = int(round(x))
    if not (math.isfinite(x) and abs(x - k) <= 1e-6 * max(1.0, abs(x)) and k >= 0):
        raise ValueError(f"{name} = {value!r} s: must be a whole number >= 0 of samples "
                         f"(sample interval {sample_interval:g} s)")
    return k


def window_slice(t, start: float, length: float, sample_interval: float) -> np.ndarray:
    """Indices of a branch trace's samples in the window (start, start + length] since the restart.

    A sample at time t since the restart is sample number m = round(t/Δs) (m = 1 is the first sample after
    the restart, m = 0 a sample at the restart itself, which some engines write); the window holds
    m = n₀ + 1 … n₀ + n with n₀ = start/Δs and n = length/Δs, both whole numbers of samples.  ValueError when
    they are not, or when the trace lacks any of those n samples."""
    n0 = _whole_samples(start, sample_interval, "window start")
    n = _whole_samples(length, sample_interval, "window length")
    if n < 1:
        raise ValueError(f"window length = {length!r} s: must hold at least one sample of {sample_interval:g} s")
    m = np.rint(np.asarray(t, float) / sample_interval).astype(np.int64)
    idx = np.flatnonzero((m > n0) & (m <= n0 + n))
    if len(idx) != n or len(np.unique(m[idx])) != n:
        raise ValueError(f"window ({start:g}, {start + length:g}] s: the trace holds {len(idx)} of its {n} samples "
                         f"(it runs to {float(np.max(t)) if len(m) else 0.0:g} s)")
    return idx


def window_mean(t, drag, start: float, length: float, sample_interval: float) -> float:
    """Mean of ``drag`` over the window (start, start + length] since the restart (:func:`window_slice`)."""
    return float(np.mean(np.asarray(drag, float)[window_slice(t, start, length, sample_interval)]))


def branch_means(runs, start: float, length: float, sample_interval: float) -> np.ndarray:
    """Per branch, the :func:`window_mean` of its drag over (start, start + length] since its restart;
    ``runs``: [{"t", "drag"}] (as :func:`run_branches` returns them per label)."""
    return np.array([window_mean(r["t"], r["drag"], start, length, sample_interval) for r in runs])


def _reference(timeout: float | None = None):
    from adapters.factory import batch_engine

    return batch_engine("reference", timeout=timeout)


def branch_points(setup: DragSetup, cache_dir, workdir, *, count: int, spacing: float,
                  start: float | None = None, timeout: float | None = None) -> list[tuple[float, object, object]]:
    """[(time since the drag started, Scene at that state, the reference engine's RunState there)] for
    ``count`` branch points, from one continuous reference run.

    The first is at ``start`` (default: the set-up's transient) rounded up to the sample grid, the others
    ``spacing`` apart rounded to it (at least one sample).  The chain runs in two segments — to the first
    point, then on from its state with its springs (``ReferenceEngine.run_from``, which continues bit for
    bit) — each one sample past its last kept state.  ``timeout``: the longest run of one segment [s]
    (None: the engine's own).

    Each segment checkpoints into ``<workdir>/chain-<i>/checkpoints`` (the engine's ``checkpoint_every``) and
    keeps its branch-point states there as it passes them, so a rerun with the same arguments after a kill
    resumes the chain from its newest checkpoint and reads the points already passed back from disk, bit for
    bit (``ReferenceEngine.run_from``).  The directories stay until the caller removes ``workdir``.
    """
    import copy

    from adapters.reference import scene_at

    if count < 2 or not spacing > 0:
        raise ValueError(f"count = {count!r}, spacing = {spacing!r}: need count >= 2 and spacing > 0")
    bed = prepare_bed(setup, cache_dir)
    scene = drag_scene(bed, setup)
    engine = _reference(timeout)

    def segment(name: str):
        """The chain's engine checkpointing (and keeping its states) under ``workdir/name/checkpoints``."""
        seg = copy.copy(engine)
        seg.checkpoint_dir = Path(workdir) / name / "checkpoints"
        return seg, Path(workdir) / name

    every, dt = scene.sample_every, scene.dt
    t_start = setup.transient if start is None else float(start)
    n0 = max(1, math.ceil(t_start / dt / every - 1e-9)) * every
    ns = max(1, int(round(spacing / dt / every))) * every
    seg, where = segment("chain-0")
    _, kept = seg.run_from(scene.with_changes(duration=(n0 + every) * dt), where, keep_steps=[n0])
    first = kept[n0]
    steps = [k * ns for k in range(1, count)]
    seg, where = segment("chain-1")
    _, kept = seg.run_from(scene_at(scene, first, duration=(steps[-1] + every) * dt), where,
                           start=first, keep_steps=steps)
    states = [first] + [kept[s] for s in steps]
    return [((n0 + k * ns) * dt, scene_at(scene, st), st) for k, st in enumerate(states)]


def run_branches(points, runs_for, duration: float, workdir, intruder: int, threads: int = 2,
                 counts: dict[str, int] | None = None, mpi: int | None = None,
                 timeout: float | None = None) -> dict[str, list[dict]]:
    """{label: [{"time" (branch point), "t" (times since the restart), "drag" (array), "wall_time"} per
    branch]}: every run of ``runs_for`` — (label, engine, ContactModel or None, history) — from every branch
    point for ``duration`` seconds; with ``history`` from the point's RunState (the reference engine's
    ``run_from``), else from its Scene (zero springs).

    ``threads`` runs at once (one thread each, engines that run as subprocesses first): an external
    engine's process then runs beside the in-process reference engine, on another core; every run is the
    same as when run alone.  ``counts``: {label: K} runs that engine from the first K points only (a slow
    engine, e.g. YADE at ≈ 5× the reference engine's cost).  ``mpi``: ranks for the engines that take them
    (as ``dragbench drag --mpi-ranks``); ``timeout``: the longest branch run [s] of any engine (None: each
    engine's own for the scene, as ``dragbench drag --timeout``).

    Each finished branch run's record is kept in ``workdir/records/<label>-<k>.json`` (sealed, the scalars
    and the SHA-256 of its arrays) beside ``.npz`` (the arrays), keyed by :func:`branch_record_key` (label,
    point index, the branch scene's content hash, the start state, the engine's identity): a rerun after a
    kill reads those back and runs only the branches that had not finished; a damaged record is moved aside
    (``adapters.files.quarantine``) and its branch run again.
    """
    from concurrent.futures import ThreadPoolExecutor

    runs_for = sorted(runs_for, key=lambda r: r[1] == "reference")     # stable: subprocess engines start first
    counts = counts or {}
    # an optional fifth field {"transform": Scene -> Scene, "options": factory options} branches with another
    # setting (validation/studies/drag_cost.py: Δt, precision, skin, effects, threads on one chain)
    jobs = [(points[:counts.get(label, len(points))], name, model, label, duration, workdir, intruder, mpi, timeout,
             history, *variant[:1])
            for label, name, model, history, *variant in runs_for]
    if threads <= 1:
        return {job[3]: _engine_branches(*job) for job in jobs}
    from adapters.base import stop_live_engines

    pool = ThreadPoolExecutor(max_workers=int(threads))
    try:
        futures = {job[3]: pool.submit(_engine_branches, *job) for job in jobs}
        return {label: f.result() for label, f in futures.items()}
    except BaseException:
        # Ctrl-C, SIGTERM or a failed engine: stop the engines still running rather than wait for them
        pool.shutdown(wait=False, cancel_futures=True)
        stop_live_engines()
        raise
    finally:
        pool.shutdown(wait=True)


def _engine_branches(points, name: str, model, label: str, duration: float, workdir, intruder: int,
                     mpi: int | None = None, timeout: float | None = None, history: bool = False,
                     variant: dict | None = None) -> list[dict]:
    """One engine (``model``: a ContactModel replacing the scene's, or None) from every branch point;
    ``variant``: {"transform": Scene -> Scene applied to each branch's scene, "options": factory options
    beside the drag runs' own} (see :func:`run_branches`).  Each branch records the engine's wall time, and
    over its whole run (scene to Result) the wall time (``run_wall_time``) and the CPU time of this process
    and its children (``cpu_time``: that run's alone when runs do not overlap)."""
    from adapters.base import cpu_seconds
    from adapters.scene import as_name

    from adapters.factory import batch_engine, batch_options

    variant = variant or {}
    engine = batch_engine(name, **{**batch_options(name, mpi_ranks=mpi, timeout=timeout), **variant.get("options", {})})
    if history and not callable(getattr(engine, "run_from", None)):
        raise ValueError(f"engine = {name!r}: cannot start a branch from a state with contact history "
                         f"(engines that can: {', '.join(HISTORY_ENGINES)})")
    runs = []
    identity = engine.identity().to_dict()
    slug = label.replace(' ', '_').replace('(', '').replace(')', '')
    for k, (t0, scene, state) in enumerate(points):
        start = time.perf_counter()
        branch = scene.with_changes(duration=duration, name=as_name(scene.name, f"-branch{k}"))
        if model is not None:
            branch = branch.with_changes(contact_model=model)
        if variant.get("transform") is not None:
            branch = variant["transform"](branch)
        key = branch_record_key(label, k, branch, state if history else None, identity, intruder)
        record = Path(workdir) / "records" / f"{slug}-{k}.json"
        found = _read_branch_record(record, key)
        if found is not None:
            log.info("branch %d of %s: finished before, read back from %s", k, label, record)
            runs.append(found)
            continue
        where = Path(workdir) / f"{slug}-{k}"
        cpu0 = cpu_seconds()
        res = engine.run_from(branch, where, start=state)[0] if history else engine.run(branch, where)
        cpu = cpu_seconds() - cpu0
        span = time.perf_counter() - start
        wall = float(res.metadata.get("wall_time", span))
        ts = res.timeseries
        runs.append({"time": t0, "t": ts["time"].to_numpy(float), "drag": -ts[f"fx_{intruder}"].to_numpy(float),
                     "wall_time": wall, "cpu_time": cpu, "run_wall_time": span,
                     **{key: ts[col].to_numpy(float) for key, col in (("contacts", f"contacts_{intruder}"),
                                                                      ("coordination", "coordination"))
                        if col in ts.columns}})
        _write_branch_record(record, key, runs[-1])
    return runs


#: the array entries of a branch run's record (the rest are JSON scalars)
_RECORD_ARRAYS = ("t", "drag", "contacts", "coordination")


def branch_record_key(label: str, k: int, branch, state, identity: dict, intruder: int) -> str:
    """SHA-256 naming a finished branch run: its label, point index ``k``, the branch scene's content hash
    (state, duration, model and any variant's change), the digest of the RunState it starts from with its
    springs (``adapters.reference.state_digest``; None for a zero-spring branch), the engine's identity and
    the intruder whose drag it records."""
    from adapters.reference import state_digest

    body = {"label": label, "point": int(k), "scene_hash": branch.content_hash,
            "start": None if state is None else state_digest(state), "engine": identity, "intruder": int(intruder)}
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()


def _write_branch_record(path: Path, key: str, run: dict) -> None:
    """Keep a finished branch run: its arrays as ``<path>.npz``, then the sealed JSON of the rest and of the
    arrays' SHA-256 at ``path`` (both atomic; the JSON last, so a record is complete or absent)."""
    from adapters.files import atomic_write_bytes, atomic_write_json, npz_bytes, seal

    arrays = {name: np.asarray(run[name], np.float64) for name in _RECORD_ARRAYS if name in run}
    data = npz_bytes(arrays)
    atomic_write_bytes(path.with_suffix(".npz"), data)
    scalars = {name: value for name, value in run.items() if name not in arrays}
    atomic_write_json(path, seal({"run": scalars, "arrays": sorted(arrays),
                                  "arrays_sha256": hashlib.sha256(data).hexdigest()}, key))


def _read_branch_record(path: Path, key: str) -> dict | None:
    """The branch run kept at ``path`` for ``key`` (:func:`_write_branch_record`); None when there is none, or
    when it fails its check (moved aside with ``adapters.files.quarantine``: the branch runs again)."""
    from adapters.files import DamagedArtefact, quarantine, read_sealed_json

    if not path.exists():
        return None
    arrays_path = path.with_suffix(".npz")
    try:
        record = read_sealed_json(path, key)
        try:
            data = arrays_path.read_bytes()
        except OSError as exc:
            raise DamagedArtefact(arrays_path, f"unreadable ({exc.strerror or exc})") from None
        if hashlib.sha256(data).hexdigest() != record.get("arrays_sha256"):
            raise DamagedArtefact(arrays_path, "SHA-256 differs from the one its record holds")
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            if sorted(npz.files) != record.get("arrays"):
                raise DamagedArtefact(arrays_path, f"holds {sorted(npz.files)}, not {record.get('arrays')}")
            return {**record["run"], **{name: npz[name] for name in npz.files}}
    except DamagedArtefact as exc:
        for p in (path, arrays_path):
            if p.exists():
                quarantine(p, exc.why, then="the branch runs again")
        return None


@dataclass(frozen=True)
class BranchComparison:
    """Steady-state paired comparison of engine a against b over K independent branches."""
    branches: int
    ratio: float
    ratio_ci: float              #: 95 % half-width, t_{0.975, K−1} · se
    difference: float            #: ⟨ā_k − b̄_k⟩ [N]
    difference_ci: float
    mean_force: float            #: ⟨ā_k⟩ [N]
    reference_force: float       #: ⟨b̄_k⟩ [N]
    unpaired_ratio_ci: float     #: the same branches treated as independent samples of each engine

    def to_dict(self) -> dict:
        return asdict(self)


def compare_branches(a_means, b_means) -> BranchComparison:
    """Ratio and difference of per-branch window means (see the module docstring), K ≥ 2."""
    a, b = np.asarray(a_means, float), np.asarray(b_means, float)
    k = len(a)
    if k < 2 or len(b) != k:
        raise ValueError(f"branches = {k} and {len(b)}: need the same number, at least 2")
    t = float(stats.t.ppf(0.975, k - 1))
    r = float(a.sum() / b.sum())
    z = a - r * b
    se_r = float(np.std(z, ddof=1)) / math.sqrt(k) / abs(float(b.mean()))
    d = a - b
    rel = math.hypot(np.std(a, ddof=1) / math.sqrt(k) / a.mean(), np.std(b, ddof=1) / math.sqrt(k) / b.mean())
    return BranchComparison(k, r, t * se_r, float(d.mean()), t * float(np.std(d, ddof=1)) / math.sqrt(k),
                            float(a.mean()), float(b.mean()), t * abs(r) * rel)


def shrinkage(a_means, b_means) -> list[dict]:
    """[{"branches": K, "ratio", "ratio_ci"}] for the first K = 2 … N branches: how the interval narrows."""
    return [{"branches": k, **{f: getattr(c, f) for f in ("ratio", "ratio_ci")}}
            for k in range(2, len(a_means) + 1) for c in [compare_branches(a_means[:k], b_means[:k])]]


def ratio_by_time(a_runs, b_runs, duration: float, sample_interval: float, width: float = RATIO_BIN) -> list[dict]:
    """[{"t_start", "t_end", "ratio", "ratio_ci"}]: :func:`compare_branches` of the branch means in each bin
    (t_start, t_end] of ``width`` seconds since the restart (rounded to whole samples), over ``duration``:
    the ratio against time since the restart (e.g. the re-loading of zero springs).  ``a_runs``/``b_runs``:
    per-branch {"t", "drag"}, the first min(len) of each."""
    k = min(len(a_runs), len(b_runs))
    n = max(1, int(round(width / sample_interval)))
    bins = int(round(duration / sample_interval)) // n
    out = []
    for j in range(bins):
        lo, length = j * n * sample_interval, n * sample_interval
        try:
            a = branch_means(a_runs[:k], lo, length, sample_interval)
            b = branch_means(b_runs[:k], lo, length, sample_interval)
        except ValueError:                       # a run that stopped short: no such bin
            break
        c = compare_branches(a, b)
        out.append({"t_start": lo, "t_end": lo + length, "ratio": c.ratio, "ratio_ci": c.ratio_ci})
    return out


def branch_comparison_kind(engine: str, reference: str, models: dict | None) -> str:
    """What differs in a branch comparison: the reference engine running ``engine``'s realized model is
    "same model, two codes" (with the partner's ``twist_rotation = true`` named, YADE's twist of the springs);
    against the reference engine's own model, an engine that ran another model is "two codes, two models",
    one that realized it is "same model, two codes"; ``reference (reset)`` against ``reference`` is "one code,
    zero springs against carried springs"."""
    if engine == f"reference ({RESET})":
        return "one code, zero springs against carried springs"
    model = (models or {}).get(engine)
    if reference.startswith("reference (") and reference != f"reference ({RESET})":
        return "same model, two codes" + (" (reference with twist_rotation = true)"
                                          if model and model.get("twist_rotation") else "")
    if model is None:
        return "same model, two codes"
    return "two codes, two models"


def partner_models(scene, engines, models: dict | None = None) -> dict[str, dict]:
    """``models`` with YADE's like-for-like partner when ``engines`` runs YADE: the model given for it (e.g.
    the one its sweep job realized), else ``adapters.yade.partner_contact_model``'s realized model, and in
    both cases that function's ``twist_rotation`` (true wherever friction is on: YADE always turns its shear
    force about the normal, which the reference engine does only with that option)."""
    out = dict(models or {})
    if "yade" in engines:
        from adapters.yade import partner_contact_model

        partner = partner_contact_model(scene)
        out["yade"] = ({**out["yade"], "twist_rotation": bool(partner.get("twist_rotation", False))}
                       if out.get("yade") is not None else partner)
    return out


def carried_engines(scene) -> tuple[str, ...]:
    """The engines of :data:`HISTORY_ENGINES` that can start from a chain of ``scene``'s law with its springs:
    YADE only where the chain's spring is incremental — its stored state is then the elastic force, the
    quantity ``MindlinPhys.shearElastic`` holds; a ``total`` spring stores a displacement ξ, whose force
    −k_t(δ)ξ an incremental spring would carry on differently (:data:`YADE_TOTAL_SPRING`)."""
    if scene.contact_model.tangential_spring == "incremental":
        return HISTORY_ENGINES
    return tuple(e for e in HISTORY_ENGINES if e != "yade")


def _runs_plan(engines: list[str], reference: str, models: dict, reset_check: bool,
               carried: tuple[str, ...] = HISTORY_ENGINES):
    """(runs: [(label, engine, ContactModel or None, history)], reset label or None); ``carried``: the
    engines that start from the chain's springs (:func:`carried_engines`)."""
    from adapters.scene import ContactModel

    history = {e: e in carried for e in engines}
    reset = f"{reference} ({RESET})" if reset_check or not all(history.values()) else None
    runs = [(reference, reference, None, history.get(reference, False))]
    if reset is not None:
        runs.append((reset, reference, None, False))
    runs += [(e, e, None, history[e]) for e in engines if e != reference]
    runs += [(f"{reference} ({e} model)", reference, ContactModel(**m), history.get(e, False))
             for e, m in models.items() if e in engines]
    return runs, reset


def _history_note(label: str, engine: str, history: bool) -> str:
    """How the run ``label`` of ``engine`` starts its branches, and why (:data:`CONTACT_HISTORY`)."""
    if history:
        return CONTACT_HISTORY.get(engine, f"carried ({engine})")
    if engine == "yade":
        return YADE_TOTAL_SPRING
    if engine != "reference":
        return CONTACT_HISTORY.get(engine, f"reset-then-skip: {engine} cannot start from another code's springs")
    return "reset-then-skip: zero springs, the partner of the engines that cannot take the chain's springs"


def paired_branches(setup: DragSetup, cache_dir, workdir, engines: list[str], plan: BranchPlan, *,
                    reference: str = "reference", models: dict[str, dict] | None = None,
                    counts: dict[str, int] | None = None, mpi: int | None = None, timeout: float | None = None,
                    reset_check: bool = False) -> dict:
    """Branch points over ``plan.span`` metres of travel after the transient, every engine on every branch
    (or on the first ``counts[engine]``, see :func:`run_branches`; its comparisons then use the partner's
    first ones), and per engine ≠ ``reference`` the comparison with the reference engine and, for engines
    in ``models`` ({engine: realized ContactModel fields}, plus YADE's partner, :func:`partner_models`), with
    the reference engine running that model, labelled ``reference (<engine> model)`` (like-for-like).

    An engine in :data:`HISTORY_ENGINES` and its partners start from the chain's states with their springs
    and are averaged over (0, window]; the others and their partners (``reference (reset)`` for the
    reference engine itself) from zero springs, averaged over (skip, skip + window]; with any reset run (or
    ``reset_check``) ``reference (reset)`` is also compared with ``reference`` over that window.  Returns a
    JSON-ready dict: set-up summary, plan, branch times, per-run CPU time and branch means, the comparisons
    with their window, :func:`shrinkage` and :func:`ratio_by_time`, and ``traces`` (the file and SHA-256 of
    the per-branch traces, :func:`load_branch_traces`); written atomically to ``workdir/branches.json`` and
    ``workdir/traces.npz``.
    """
    from adapters.files import atomic_write_bytes

    plan = plan.validate()
    if reference not in engines:
        engines = [reference, *engines]
    bed = prepare_bed(setup, cache_dir)
    scene = drag_scene(bed, setup)
    models = partner_models(scene, engines, models)
    runs_for, reset = _runs_plan(engines, reference, models, reset_check, carried_engines(scene))
    dt_s = setup.sample_interval
    skip = dt_s * _whole_samples(plan.skip, dt_s, "branch skip") if reset is not None else 0.0
    window = dt_s * _whole_samples(plan.window, dt_s, "branch window")
    duration = skip + window
    start = time.perf_counter()
    points = branch_points(setup, cache_dir, workdir, count=plan.count, spacing=plan.spacing(setup.speed),
                           timeout=timeout)
    chain_wall = time.perf_counter() - start
    runs = run_branches(points, runs_for, duration, workdir, bed.intruder, counts=counts, mpi=mpi, timeout=timeout)
    history = {label: h for label, _, _, h in runs_for}

    def means(label: str, lo: float) -> np.ndarray:
        return branch_means(runs[label], lo, window, dt_s)

    times = [t for t, _, _ in points]
    out = {"preset": setup.name, "radius": setup.intruder_radius, "speed": setup.speed, "froude": setup.froude,
           "friction_angle": setup.friction_angle, "count": plan.count, "span": plan.span,
           "spacing": times[1] - times[0], "window": window, "skip": skip, "transient": setup.transient,
           "travel": [setup.speed * times[0], setup.speed * times[-1]], "branch_times": times,
           "history": history,
           "contact_history": {label: _history_note(label, name, h) for label, name, _, h in runs_for},
           "chain_wall_time": chain_wall,
           "cpu_time": {e: float(sum(r["wall_time"] for r in rs)) for e, rs in runs.items()},
           # each run's own window: (0, window] with carried springs, (skip, skip + window] without; a
           # comparison of a history run with a reset one uses the later window for both (its window_start)
           "branch_window_start": {e: 0.0 if history[e] else skip for e in runs},
           "branch_means": {e: means(e, 0.0 if history[e] else skip).tolist() for e in runs}, "comparisons": []}
    pairs = []
    for e in engines:
        if e == reference:
            continue
        base = reference if history[e] else reset
        pairs += [(e, den) for den in (base, f"{reference} ({e} model)") if den in runs]
    if reset is not None:
        pairs.append((reset, reference))
    for num, den in pairs:
        lo = 0.0 if history[num] and history[den] else skip
        a, b = means(num, lo), means(den, lo)
        k = min(len(a), len(b))
        c = compare_branches(a[:k], b[:k])
        out["comparisons"].append({"engine": num, "reference": den, **c.to_dict(),
                                   "comparison": branch_comparison_kind(num, den, models),
                                   "history": bool(history[num] and history[den]), "window_start": lo,
                                   "verdict": pair_verdict(c.ratio, c.ratio_ci, c.branches - 1),
                                   "shrinkage": shrinkage(a[:k], b[:k]),
                                   "ratio_by_time": ratio_by_time(runs[num][:k], runs[den][:k], duration, dt_s)})
    Path(workdir).mkdir(parents=True, exist_ok=True)
    data = _encode_traces(runs)
    atomic_write_bytes(Path(workdir) / TRACES, data)
    out["traces"] = {"file": TRACES, "sha256": hashlib.sha256(data).hexdigest(), "labels": list(runs)}
    atomic_write_bytes(Path(workdir) / "branches.json", json.dumps(out, indent=2).encode())
    return out


def _encode_traces(runs: dict[str, list[dict]]) -> bytes:
    """The ``.npz`` bytes of every run's per-branch traces: ``t.<j>.<k>`` and ``drag.<j>.<k>`` for run j
    (in the order of ``labels``, a JSON array stored as UTF-8) and branch k."""
    arrays = {"labels": np.frombuffer(json.dumps(list(runs)).encode(), np.uint8)}
    for j, rs in enumerate(runs.values()):
        for k, r in enumerate(rs):
            arrays[f"t.{j}.{k}"] = np.asarray(r["t"], np.float64)
            arrays[f"drag.{j}.{k}"] = np.asarray(r["drag"], np.float64)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def load_branch_traces(directory, study: dict) -> dict[str, list[dict]]:
    """{label: [{"t", "drag"} per branch]} of a study's ``traces.npz`` (times since the restart), checked
    against the SHA-256 and labels its ``branches.json`` records; ValueError naming the file and why when it
    is missing, damaged or not this study's (a study made before traces were stored has none)."""
    meta = study.get("traces")
    path = Path(directory) / (meta or {}).get("file", TRACES)
    if not meta:
        raise ValueError(f"{path}: this study stores no traces (made before branch traces were stored)")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"{path}: unreadable ({exc.strerror or exc})") from None
    if hashlib.sha256(data).hexdigest() != meta.get("sha256"):
        raise ValueError(f"{path}: SHA-256 differs from the one branches.json records (damaged or another study's)")
    with np.load(io.BytesIO(data), allow_pickle=False) as npz:
        labels = json.loads(npz["labels"].tobytes().decode())
        if labels != meta.get("labels"):
            raise ValueError(f"{path}: runs {labels} differ from branches.json's {meta.get('labels')}")
        out = {}
        for j, label in enumerate(labels):
            k, rows = 0, []
            while f"t.{j}.{k}" in npz.files:
                rows.append({"t": npz[f"t.{j}.{k}"], "drag": npz[f"drag.{j}.{k}"]})
                k += 1
            out[label] = rows
    return out


def branch_study(setup: DragSetup, engines: list[str], out, cache_dir, plan: BranchPlan,
                 models: dict[str, dict] | None = None, reference: str = "reference",
                 mpi: int | None = None, timeout: float | None = None) -> dict | None:
    """:func:`paired_branches` of ``setup`` for a sweep's engines, cached in ``out/branches/<key>/``.

    The key is :func:`adapters.identity.cache_key` of every engine's identity (editing an adapter or the
    kernel reruns it), the set-up, the plan and the like-for-like ``models`` (YADE's partner included,
    :func:`partner_models`); the directory is filled in a temporary sibling and renamed (engine work
    directories removed; ``branches.json`` and ``traces.npz`` kept), so an interrupted study leaves none.
    None when the sweep has no pair with the reference engine.  The result carries ``key`` and
    ``wall_time`` (the whole study, chain included).  ``timeout`` [s] bounds every engine run of the study
    (it is not part of the key: a run either finishes, with the same result, or fails).
    """
    import shutil

    from adapters.identity import cache_key
    from adapters.files import atomic_directory
    from adapters.files import atomic_write_bytes

    from adapters.factory import batch_engine

    from .sweep import _setup_dict

    plan.validate()
    if reference not in engines or len(engines) < 2:
        return None
    # particle snapshots are exported by the sweep's own job (sweep.export_particles), never by a branch:
    # they must neither be recorded in the branch runs nor make a new study of the same physics
    setup = setup.with_(snapshot_interval=0.0)
    if "yade" in engines:
        models = partner_models(drag_scene(prepare_bed(setup, cache_dir), setup), engines, models)
    identities = {e: batch_engine(e, mpi_ranks=mpi).identity().to_dict() for e in engines}
    key = cache_key("drag-branches", None, engines=identities, setup=_setup_dict(setup), plan=asdict(plan),
                    models=models or {})
    final = Path(out) / "branches" / key
    found = load_branch_study(final, key)
    if found is not None:
        return {**found, "cached": True}

    def fill(tmp: Path):
        start = time.perf_counter()
        result = paired_branches(setup, cache_dir, tmp, [e for e in engines if e != reference], plan,
                                 reference=reference, models=models, mpi=mpi, timeout=timeout)
        for child in tmp.iterdir():                    # engine inputs and logs: not part of the result
            if child.is_dir():
                shutil.rmtree(child, ignore_errors=True)
        result = {**result, "key": key, "engines": list(engines), "wall_time": time.perf_counter() - start}
        atomic_write_bytes(tmp / "branches.json", json.dumps(result, indent=2).encode())

    atomic_directory(final, fill, complete=lambda d: load_branch_study(d, key) is not None)
    return {**load_branch_study(final, key), "cached": False}


def load_branch_study(directory: Path, key: str) -> dict | None:
    """The study in ``directory/branches.json`` when it is readable and its ``key`` is ``key``; None otherwise."""
    try:
        data = json.loads((Path(directory) / "branches.json").read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("key") == key else None


def superseded(study: dict) -> str:
    """Why a branch study does not measure steady state ('' when it does), by two rules:

    - its first branch point lies before the transient of its preset by travel (``DragSetup.transient`` of
      ``validation.drag.presets.preset(study["preset"])`` at its R, v and θ; the preset as defined now), so
      its windows sat inside the transient;
    - its branches started with zero springs and no part of the window was skipped (a study made before
      branches carried contact history records no ``history``): its ratios are those of young springs.
    """
    from .presets import PRESETS

    why = []
    times = study.get("branch_times") or []
    name = study.get("preset")
    if times and name in PRESETS:
        try:
            setup = PRESETS[name].with_(intruder_radius=float(study["radius"]), speed=float(study["speed"]),
                                        friction_angle=float(study["friction_angle"]))
            transient = setup.transient
        except (KeyError, TypeError, ValueError):
            transient = None
        if transient is not None and min(times) < transient * (1 - 1e-9):
            why.append(f"branch points from t = {min(times):.3g} s, inside the {name} transient "
                       f"({transient:.3g} s, {setup.speed * transient:.3g} m of travel)")
    history = study.get("history")
    reset = [label for label, h in (history or {}).items() if not h] if history is not None else ["every run"]
    if reset and not (study.get("skip") or 0) > 0:
        why.append("branches started with zero springs and no re-loading time skipped")
    return "; ".join(why)


def load_branch_studies(out) -> list[dict]:
    """Every finished branch study under ``out/branches`` (sorted by set-up), for the report; each with
    ``superseded`` (:func:`superseded`: '' for a study that measures steady state)."""
    root = Path(out) / "branches"
    if not root.exists():
        return []
    found = [load_branch_study(d, d.name) for d in sorted(root.iterdir()) if d.is_dir() and not d.name.startswith(".")]
    return sorted(({**f, "superseded": superseded(f)} for f in found if f is not None),
                  key=lambda f: (f["friction_angle"], f["radius"], f["speed"]))
