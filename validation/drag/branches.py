"""Paired branches: steady-state engine differences with the sharpness of pairing.

Two engines started from one state track each other only for a decorrelation time (paired.py), so a
long run's paired interval is barely narrower than the unpaired one.  Instead:

1. run the reference engine from the settled bed through the transient, then on for ``count`` stretches
   of ``spacing`` seconds, keeping the full state (positions, velocities, spins) at the end of each —
   the *branch points*, spaced further apart than the drag's correlation time so branches are independent;
2. start every engine from each branch point for ``window`` seconds (shorter than the measured
   decorrelation time), so each branch is a paired comparison on one trajectory;
3. per branch k, the window means ā_k, b̄_k of the two engines' drag; over the K branches the ratio
   R = Σā_k / Σb̄_k with the ratio-estimator error se_R = s(z)/(√K · mean b̄), z_k = ā_k − R b̄_k
   (Cochran, *Sampling Techniques*, 3rd ed., §6.3), Student t on K − 1 degrees of freedom; and the mean
   difference D = ⟨ā_k − b̄_k⟩ ± t s(ā − b̄)/√K.

Every branch starts with zero tangential springs (a state carries no contact history; saved beds do the
same), identically in every engine, so the branches' short re-loading transient is common to both
traces; the chain of reference runs that generates the branch points restarts the same way, which only
perturbs the generator.  :func:`shrinkage` gives the interval as a function of the number of branches.
"""
from __future__ import annotations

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
           "paired_branches", "BranchPlan", "load_branch_study", "PRESET_BRANCHES", "branch_study", "load_branch_studies",
           "branch_comparison_kind"]


@dataclass(frozen=True)
class BranchPlan:
    """How many branches, how far apart and how long (see :func:`paired_branches`)."""
    count: int = 8             #: branch points K (≥ 2)
    spacing: float = 0.03      #: simulated time between branch points [s] (≥ the drag's correlation time)
    window: float = 0.03       #: each branch's run [s] (shorter than the engines' decorrelation time)
    skip: float = 0.0          #: the start of each window left out of its mean [s]

    def validate(self) -> "BranchPlan":
        if int(self.count) != self.count or self.count < 2:
            raise ValueError(f"branches = {self.count!r}: must be a whole number >= 2 (0: no branches)")
        for name in ("spacing", "window"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"branch {name} = {v!r}: must be a finite time > 0 [s]")
        if not (math.isfinite(self.skip) and 0 <= self.skip < self.window):
            raise ValueError(f"branch skip = {self.skip!r}: must be in [0, window = {self.window})")
        return self


#: the presets whose drag job runs paired branches by default: ci-tiny's engines decorrelate after
#: 0.13–0.18 s (validation/drag/README.md), so 0.03 s windows stay on one trajectory, and 8 branches
#: 0.03 s apart (its drag's correlation time is ≈ 8 samples = 4 ms) give ±0.1 % to ±1 % on the ratios in ≈ 40 s
PRESET_BRANCHES: dict[str, BranchPlan] = {"ci-tiny": BranchPlan(count=8, spacing=0.03, window=0.03)}


def branch_comparison_kind(engine: str, reference: str, models: dict | None) -> str:
    """What differs in a branch comparison: the reference engine running ``engine``'s realized model is
    "same model, two codes"; against the requested model, an engine that ran a closest model is "two codes,
    two models", one that realized it is "same model, two codes"."""
    if reference.startswith("reference (") or engine not in (models or {}):
        return "same model, two codes"
    return "two codes, two models"


def _reference(timeout: float | None = None):
    from .sweep import engine_options, make_engine

    return make_engine("reference", engine_options("reference", timeout=timeout))


def branch_points(setup: DragSetup, cache_dir, workdir, *, count: int, spacing: float,
                  start: float | None = None, timeout: float | None = None) -> list[tuple[float, object]]:
    """[(time since the drag started, Scene at that state)] for ``count`` branch points.

    The first is at ``start`` (default: the set-up's transient), the others ``spacing`` apart; each Scene
    is the drag scene with the particles moved to that state (reference engine, adapters.reference's
    ``continued_scene``).  ``timeout``: the longest run of one chain segment [s] (None: the engine's own).
    """
    from adapters.reference import continued_scene

    if count < 2 or not spacing > 0:
        raise ValueError(f"count = {count!r}, spacing = {spacing!r}: need count >= 2 and spacing > 0")
    bed = prepare_bed(setup, cache_dir)
    scene = drag_scene(bed, setup)
    engine = _reference(timeout)
    t = setup.transient if start is None else float(start)
    state = continued_scene(scene, engine.run(scene.with_changes(duration=t), Path(workdir) / "chain-0"))
    points = [(t, state)]
    for k in range(1, count):
        state = continued_scene(state, engine.run(state.with_changes(duration=spacing), Path(workdir) / f"chain-{k}"))
        t += spacing
        points.append((t, state))
    return points


def run_branches(points, engines: list[str], window: float, workdir, intruder: int,
                 models: dict[str, dict] | None = None, threads: int = 2,
                 counts: dict[str, int] | None = None, mpi: int | None = None,
                 timeout: float | None = None) -> dict[str, list[dict]]:
    """{label: [{"time", "drag" (array), "wall_time"} per branch]}: every engine from every branch point.

    ``models``: {engine: realized ContactModel fields} adds a reference-engine run of that model on every
    branch, labelled ``reference (<engine> model)`` (the like-for-like partner, see sweep.like_for_like_jobs).
    ``threads`` engines run at once (one thread each, engines that run as subprocesses first): an external
    engine's process then runs beside the in-process reference engine, on another core; every run is the
    same as when run alone.  ``counts``: {label: K} runs that engine from the first K points only (a slow
    engine, e.g. YADE at ≈ 5× the reference engine's cost).  ``mpi``: ranks for the engines that take them
    (as ``dragbench drag --mpi-ranks``); ``timeout``: the longest branch run [s] of any engine (None: each
    engine's own for the scene, as ``dragbench drag --timeout``).
    """
    from concurrent.futures import ThreadPoolExecutor

    from adapters.scene import ContactModel

    runs_for = [(name, name, None) for name in engines]
    runs_for += [(f"reference ({e} model)", "reference", ContactModel(**m)) for e, m in (models or {}).items()]
    runs_for.sort(key=lambda r: r[1] == "reference")          # stable: subprocess engines start first
    counts = counts or {}
    jobs = [(points[:counts.get(label, len(points))], name, model, label, window, workdir, intruder, mpi, timeout)
            for label, name, model in runs_for]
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


def _engine_branches(points, name: str, model, label: str, window: float, workdir, intruder: int,
                     mpi: int | None = None, timeout: float | None = None) -> list[dict]:
    """One engine (``model``: a ContactModel replacing the scene's, or None) from every branch point."""
    from .sweep import engine_options, make_engine

    engine = make_engine(name, engine_options(name, mpi, timeout))
    runs = []
    for k, (t0, scene) in enumerate(points):
        start = time.perf_counter()
        branch = scene.with_changes(duration=window, name=f"{scene.name}-branch{k}")
        if model is not None:
            branch = branch.with_changes(contact_model=model)
        res = engine.run(branch, Path(workdir) / f"{label.replace(' ', '_')}-{k}")
        wall = float(res.metadata.get("wall_time", time.perf_counter() - start))
        runs.append({"time": t0, "drag": -res.timeseries[f"fx_{intruder}"].to_numpy(float), "wall_time": wall})
    return runs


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


def paired_branches(setup: DragSetup, cache_dir, workdir, engines: list[str], *, count: int, spacing: float,
                    window: float, skip: float = 0.0, reference: str = "reference",
                    models: dict[str, dict] | None = None, counts: dict[str, int] | None = None,
                    mpi: int | None = None, timeout: float | None = None) -> dict:
    """Branch points, every engine on every branch (or on the first ``counts[engine]``, see
    :func:`run_branches`; its comparisons then use the partner's first ones), and per engine ≠ ``reference`` the comparison with the
    reference engine and, for engines in ``models`` (see :func:`run_branches`), with the reference engine
    running that engine's realized model (like-for-like).

    ``skip`` [s] drops the first part of each branch window (the common re-loading transient) from the
    means.  Returns a JSON-ready dict: set-up summary, branch times, per-engine CPU time, comparisons with
    their :func:`shrinkage`; also written atomically to ``workdir/branches.json``.
    """
    from adapters.scene import atomic_write_bytes

    if reference not in engines:
        engines = [reference, *engines]
    bed = prepare_bed(setup, cache_dir)
    start = time.perf_counter()
    points = branch_points(setup, cache_dir, workdir, count=count, spacing=spacing, timeout=timeout)
    chain_wall = time.perf_counter() - start
    runs = run_branches(points, engines, window, workdir, bed.intruder, models, counts=counts, mpi=mpi,
                        timeout=timeout)
    n_skip = int(round(skip / setup.sample_interval))
    means = {e: np.array([float(np.mean(r["drag"][n_skip:])) for r in rs]) for e, rs in runs.items()}
    out = {"preset": setup.name, "radius": setup.intruder_radius, "speed": setup.speed, "froude": setup.froude,
           "friction_angle": setup.friction_angle, "count": count, "spacing": spacing, "window": window,
           "skip": skip, "branch_times": [t for t, _ in points], "chain_wall_time": chain_wall,
           "cpu_time": {e: float(sum(r["wall_time"] for r in rs)) for e, rs in runs.items()},
           "branch_means": {e: m.tolist() for e, m in means.items()}, "comparisons": []}
    for e in engines:
        if e == reference:
            continue
        for den in (reference, f"{reference} ({e} model)"):
            if den in means:
                k = min(len(means[e]), len(means[den]))
                c = compare_branches(means[e][:k], means[den][:k])
                out["comparisons"].append({"engine": e, "reference": den, **c.to_dict(),
                                           "comparison": branch_comparison_kind(e, den, models),
                                           "verdict": pair_verdict(c.ratio, c.ratio_ci),
                                           "shrinkage": shrinkage(means[e][:k], means[den][:k])})
    Path(workdir).mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(Path(workdir) / "branches.json", json.dumps(out, indent=2).encode())
    return out


def branch_study(setup: DragSetup, engines: list[str], out, cache_dir, plan: BranchPlan,
                 models: dict[str, dict] | None = None, reference: str = "reference",
                 mpi: int | None = None, timeout: float | None = None) -> dict | None:
    """:func:`paired_branches` of ``setup`` for a sweep's engines, cached in ``out/branches/<key>/``.

    The key is :func:`adapters.identity.cache_key` of every engine's identity (editing an adapter or the
    kernel reruns it), the set-up, the plan and the like-for-like ``models``; the directory is filled in a
    temporary sibling and renamed (engine work directories removed), so an interrupted study leaves none.
    None when the sweep has no pair with the reference engine.  The result carries ``key`` and
    ``wall_time`` (the whole study, chain included).  ``timeout`` [s] bounds every engine run of the study
    (it is not part of the key: a run either finishes, with the same result, or fails).
    """
    import shutil

    from adapters.identity import cache_key
    from adapters.io import atomic_directory
    from adapters.scene import atomic_write_bytes

    from .sweep import _setup_dict, engine_options, make_engine

    plan.validate()
    if reference not in engines or len(engines) < 2:
        return None
    # particle snapshots are exported by the sweep's own job (sweep.export_particles), never by a branch:
    # they must neither be recorded in the branch runs nor make a new study of the same physics
    setup = setup.with_(snapshot_interval=0.0)
    identities = {e: make_engine(e, engine_options(e, mpi)).identity().to_dict() for e in engines}
    key = cache_key("drag-branches", None, engines=identities, setup=_setup_dict(setup), plan=asdict(plan),
                    models=models or {})
    final = Path(out) / "branches" / key
    found = load_branch_study(final, key)
    if found is not None:
        return {**found, "cached": True}

    def fill(tmp: Path):
        start = time.perf_counter()
        result = paired_branches(setup, cache_dir, tmp, [e for e in engines if e != reference],
                                 count=plan.count, spacing=plan.spacing, window=plan.window, skip=plan.skip,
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


def load_branch_studies(out) -> list[dict]:
    """Every finished branch study under ``out/branches`` (sorted by set-up), for the report."""
    root = Path(out) / "branches"
    if not root.exists():
        return []
    found = [load_branch_study(d, d.name) for d in sorted(root.iterdir()) if d.is_dir() and not d.name.startswith(".")]
    return sorted((f for f in found if f is not None), key=lambda f: (f["friction_angle"], f["radius"], f["speed"]))
