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

from .bed import drag_scene, prepare_bed
from .presets import DragSetup

log = logging.getLogger(__name__)

__all__ = ["branch_points", "run_branches", "BranchComparison", "compare_branches", "shrinkage",
           "paired_branches"]


def _reference():
    from .sweep import engine_options, make_engine

    return make_engine("reference", engine_options("reference"))


def branch_points(setup: DragSetup, cache_dir, workdir, *, count: int, spacing: float,
                  start: float | None = None) -> list[tuple[float, object]]:
    """[(time since the drag started, Scene at that state)] for ``count`` branch points.

    The first is at ``start`` (default: the set-up's transient), the others ``spacing`` apart; each Scene
    is the drag scene with the particles moved to that state (reference engine, adapters.reference's
    ``continued_scene``).
    """
    from adapters.reference import continued_scene

    if count < 2 or not spacing > 0:
        raise ValueError(f"count = {count!r}, spacing = {spacing!r}: need count >= 2 and spacing > 0")
    bed = prepare_bed(setup, cache_dir)
    scene = drag_scene(bed, setup)
    engine = _reference()
    t = setup.transient if start is None else float(start)
    state = continued_scene(scene, engine.run(scene.with_changes(duration=t), Path(workdir) / "chain-0"))
    points = [(t, state)]
    for k in range(1, count):
        state = continued_scene(state, engine.run(state.with_changes(duration=spacing), Path(workdir) / f"chain-{k}"))
        t += spacing
        points.append((t, state))
    return points


def run_branches(points, engines: list[str], window: float, workdir, intruder: int,
                 models: dict[str, dict] | None = None) -> dict[str, list[dict]]:
    """{label: [{"time", "drag" (array), "wall_time"} per branch]}: every engine from every branch point.

    ``models``: {engine: realized ContactModel fields} adds a reference-engine run of that model on every
    branch, labelled ``reference (<engine> model)`` (the like-for-like partner, see sweep.like_for_like_jobs).
    """
    from adapters.scene import ContactModel

    from .sweep import engine_options, make_engine

    runs_for = [(name, name, None) for name in engines]
    runs_for += [(f"reference ({e} model)", "reference", ContactModel(**m)) for e, m in (models or {}).items()]
    out = {}
    for label, name, model in runs_for:
        engine = make_engine(name, engine_options(name))
        runs = []
        for k, (t0, scene) in enumerate(points):
            start = time.perf_counter()
            branch = scene.with_changes(duration=window, name=f"{scene.name}-branch{k}")
            if model is not None:
                branch = branch.with_changes(contact_model=model)
            res = engine.run(branch, Path(workdir) / f"{label.replace(' ', '_')}-{k}")
            wall = float(res.metadata.get("wall_time", time.perf_counter() - start))
            runs.append({"time": t0, "drag": -res.timeseries[f"fx_{intruder}"].to_numpy(float), "wall_time": wall})
        out[label] = runs
    return out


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
                    models: dict[str, dict] | None = None) -> dict:
    """Branch points, every engine on every branch, and per engine ≠ ``reference`` the comparison with the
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
    points = branch_points(setup, cache_dir, workdir, count=count, spacing=spacing)
    chain_wall = time.perf_counter() - start
    runs = run_branches(points, engines, window, workdir, bed.intruder, models)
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
                c = compare_branches(means[e], means[den])
                out["comparisons"].append({"engine": e, "reference": den, **c.to_dict(),
                                           "shrinkage": shrinkage(means[e], means[den])})
    Path(workdir).mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(Path(workdir) / "branches.json", json.dumps(out, indent=2).encode())
    return out
