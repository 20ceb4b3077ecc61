"""The critical time step of each engine on each case, by bisection with explicit blow-up detection.

A *probe* runs one case at one Δt on one engine and classifies it:

- **blow-up** when any of: a non-finite value in the time series or snapshots; the kinetic energy above
  ``ke_factor × energy_scale`` of the case (the reference engine stops as soon as it happens, via
  ``stop_if``); an overlap above ``overlap_fraction`` of the smaller radius between recorded bodies or in a
  snapshot; an EngineError whose text says the run diverged (LIGGGHTS "Lost atoms", non-finite or missing
  values, "Out of range atoms"); a run killed by its timeout whose partial output already shows the
  kinetic-energy criterion (a diverging bed makes YADE's and LIGGGHTS' neighbour search crawl, so the
  timeout is how such runs end — see :func:`partial_kinetic_energy`);
- **stable** when the run completed with every sample and none of the above;
- **unknown** when the run was killed by its timeout with no evidence of a blow-up in its partial output
  (a slow machine or a hung engine): never counted as unstable; the search stops there and the result says
  so (``status == "unknown"``, ``unknown_dt``);
- an EngineError that says nothing of divergence is re-raised: it is a failure, not an instability.

:func:`critical_time_step` brackets the threshold by doubling/halving from the case's guess, then bisects
geometrically until the bracket is narrower than ``rel_tol``.  ``critical_dt`` is the largest Δt found
stable, ``unstable_dt`` the smallest found to blow up; both beside the Rayleigh and p-wave estimates of the
case's scene.

Cases (:data:`CASES`): ``pair`` (elastic head-on impact of two paper grains at 0.5 m/s; blow-up: KE above 2 ×
its initial value); ``oblique`` (the same at 45° with μ = 1: the tangential–rotational mode is the stiffest);
``packing`` (the HCP stack of hard_cases resting under gravity for 3000 steps; blow-up: KE above N m̄ g r̄);
``intruder`` (the kinematic intruder at 2.5 m/s through the HCP bed for 1500 steps; blow-up: KE above
N ½ m̄ (2 v)²).
"""
from __future__ import annotations

import logging
import math
import re
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from adapters.errors import EngineDiverged, EngineError, EngineTimeout
from adapters.identity import cache_key
from adapters.result import Result
from adapters.scene import Role, Scene
from validation.collisions import CollisionSpec, collision_scene
from validation.paper import PAPER

from . import hard_cases
from .cache import MeasurementCache

log = logging.getLogger(__name__)

__all__ = ["Criteria", "StabilityCase", "Probe", "StabilityResult", "CASES", "blowup_reason", "diverged_error",
           "partial_kinetic_energy", "probe", "critical_time_step", "overlap_fraction_max"]

DIVERGENCE_PATTERNS = (r"lost atoms", r"out of range atoms", r"non-finite", r"not finite", r"\bnan\b",
                       r"\binf\b", r"missing values", r"diverg", r"blew up")


@dataclass(frozen=True)
class Criteria:
    """Blow-up thresholds: KE above ``ke_factor × energy_scale``; overlap above ``overlap_fraction`` r_min."""
    ke_factor: float = 2.0
    overlap_fraction: float = 0.5


@dataclass(frozen=True)
class StabilityCase:
    name: str
    build: Callable[[float], Scene] = field(repr=False)          #: the scene at a given Δt
    energy_scale: Callable[[Scene], float] = field(repr=False)   #: J
    criteria: Criteria
    guess: Callable[[], float] = field(repr=False)               #: first Δt to try [s]
    description: str = ""


@dataclass(frozen=True)
class Probe:
    dt: float
    stable: bool | None      #: None: unknown (timed out with no evidence of a blow-up)
    reason: str              #: why it is unstable or unknown ("" when stable)
    evidence: str            #: run | engine_error | partial_output | timeout | cached
    wall_time: float
    max_ke_ratio: float      #: max KE / energy scale (nan when unknown)


@dataclass
class StabilityResult:
    case: str
    engine: str
    critical_dt: float | None      #: largest Δt found stable
    unstable_dt: float | None      #: smallest Δt found to blow up
    rayleigh_dt: float
    pwave_dt: float
    rel_tol: float
    unstable_evidence: str
    probes: list[Probe]
    options: dict = field(default_factory=dict)
    unknown_dt: float | None = None   #: a Δt whose probe timed out without evidence: the search stopped there

    @property
    def status(self) -> str:
        """``bracketed`` (critical and unstable Δt found), ``unknown`` (a probe timed out without evidence),
        or ``incomplete`` (the probe budget ran out first)."""
        if self.unknown_dt is not None:
            return "unknown"
        return "bracketed" if self.critical_dt is not None and self.unstable_dt is not None else "incomplete"

    def to_dict(self, probes: bool = True) -> dict:
        d = asdict(self)
        d["status"] = self.status
        if not probes:
            d.pop("probes")
        d["critical_over_rayleigh"] = self.critical_dt / self.rayleigh_dt if self.critical_dt else None
        d["critical_over_pwave"] = self.critical_dt / self.pwave_dt if self.critical_dt else None
        return d


# ------------------------------------------------------------------------------------------- cases
def _pair_scene(dt: float, angle: float = 0.0, friction_angle: float = 0.0) -> Scene:
    spec = CollisionSpec(**PAPER.elastic(), speed=0.5, angle=angle, friction_angle=friction_angle,
                         tangential_damping_ratio=0.0, dt=dt)
    return collision_scene(spec).with_changes(name=f"stability-pair-{angle:g}")


def _pair_contact_time() -> float:
    return CollisionSpec(**PAPER.elastic(), speed=0.5).hertz().contact_time


def initial_kinetic_energy(scene: Scene) -> float:
    return hard_cases.kinetic_energy(scene)


def _intruder_scale(scene: Scene) -> float:
    p = scene.particles
    free = p.role == Role.FREE
    m = 4.0 / 3.0 * math.pi * p.radii[free] ** 3 * scene.materials[0].density
    v = float(np.max(np.linalg.norm(p.velocities[p.role == Role.KINEMATIC], axis=1)))
    return float(np.sum(0.5 * m * (2 * v) ** 2))


PACKING_STEPS = 3000
INTRUDER_STEPS = 1500

CASES: dict[str, StabilityCase] = {
    "pair": StabilityCase(
        "pair", lambda dt: _pair_scene(dt), initial_kinetic_energy, Criteria(2.0), lambda: _pair_contact_time() / 10,
        "elastic head-on impact, paper grains (r = 25 mm, E = 1e9 Pa) at 0.5 m/s"),
    "oblique": StabilityCase(
        "oblique", lambda dt: _pair_scene(dt, 45.0, 45.0), initial_kinetic_energy, Criteria(2.0),
        lambda: _pair_contact_time() / 10, "elastic 45° impact with μ = 1, paper grains at 0.5 m/s"),
    "packing": StabilityCase(
        "packing", lambda dt: hard_cases.packing_scene(dt, PACKING_STEPS * dt, allow_unstable_dt=True,
                                                       sample_interval=50 * dt, name="stability-packing"),
        hard_cases.packing_energy_scale, Criteria(1.0), lambda: hard_cases.packing_scene().rayleigh_time_step,
        f"HCP stack 4×4×(1 frozen + 3 free) layers at rest under gravity, e = 0.5, θ = 15°, {PACKING_STEPS} steps"),
    "intruder": StabilityCase(
        "intruder", lambda dt: hard_cases.fast_intruder(dt=dt, n_steps=INTRUDER_STEPS).scene, _intruder_scale,
        Criteria(1.0), lambda: hard_cases.fast_intruder().scene.dt,
        f"kinematic R = 50 mm intruder at 2.5 m/s through an HCP bed, {INTRUDER_STEPS} steps"),
}


# ------------------------------------------------------------------------------------------- detection
def overlap_fraction_max(scene: Scene, result: Result) -> float:
    """Largest overlap / smaller radius among recorded bodies (body states) and in snapshots (0 if none)."""
    p = scene.particles
    lengths = scene.domain.lengths
    periodic = np.asarray(scene.domain.periodic)
    worst = 0.0

    def frame_max(pos: np.ndarray, idx: np.ndarray) -> float:
        if len(idx) < 2:
            return 0.0
        from scipy.spatial import cKDTree
        pts = pos.copy()
        lo = np.asarray(scene.domain.lower)
        box = np.full(3, 0.0)
        for a in range(3):
            if periodic[a]:
                pts[:, a] = np.mod(pts[:, a] - lo[a], lengths[a])
                box[a] = lengths[a]
            else:
                pts[:, a] = pts[:, a] - pts[:, a].min()
                box[a] = 2 * (pts[:, a].max() + 4 * p.radii.max()) + 1.0
        if not np.all(np.isfinite(pts)):
            return math.inf
        tree = cKDTree(pts, boxsize=box)
        pairs = tree.query_pairs(2 * float(p.radii[idx].max()), output_type="ndarray")
        if len(pairs) == 0:
            return 0.0
        i, j = pairs[:, 0], pairs[:, 1]
        d = pts[j] - pts[i]
        for a in range(3):
            if periodic[a]:
                d[:, a] -= lengths[a] * np.round(d[:, a] / lengths[a])
        ri, rj = p.radii[idx][i], p.radii[idx][j]
        both_fixed = (p.role[idx][i] != Role.FREE) & (p.role[idx][j] != Role.FREE)
        ov = (ri + rj - np.linalg.norm(d, axis=1)) / np.minimum(ri, rj)
        ov[both_fixed] = 0.0
        return float(max(ov.max(), 0.0))

    bodies = np.asarray(scene.recording.bodies, dtype=int)
    ts = result.timeseries
    if scene.recording.body_states and len(bodies) >= 2 and all(f"x_{b}" in ts for b in bodies):
        xyz = np.stack([ts[[f"x_{b}", f"y_{b}", f"z_{b}"]].to_numpy(float) for b in bodies], axis=1)
        for frame in xyz:
            worst = max(worst, frame_max(frame, bodies))
    if "positions" in result.snapshots:
        everyone = np.arange(p.count)
        for frame in np.asarray(result.snapshots["positions"], dtype=float):
            worst = max(worst, frame_max(frame, everyone))
    return worst


def blowup_reason(scene: Scene, result: Result, energy_scale: float, criteria: Criteria) -> str:
    """Why ``result`` shows a blow-up, or "" if it does not (see the module docstring)."""
    fails = hard_cases.finite_failures(result)
    if fails:
        return fails[0]
    stopped = result.metadata.get("stopped")
    if stopped:
        return f"stopped: {stopped}"
    ts = result.timeseries
    expected = scene.n_steps // scene.sample_every
    if len(ts) != expected:
        return f"incomplete: {len(ts)} of {expected} samples"
    if "kinetic_energy" in ts and len(ts):
        ke = float(ts["kinetic_energy"].max())
        if ke > criteria.ke_factor * energy_scale:
            return f"kinetic energy {ke:.3g} J > {criteria.ke_factor:g} × {energy_scale:.3g} J"
    ov = overlap_fraction_max(scene, result)
    if ov > criteria.overlap_fraction:
        return f"overlap {ov:.3g} r_min > {criteria.overlap_fraction:g} r_min"
    return ""


def diverged_error(exc: EngineError) -> bool:
    """Whether an EngineError's message or log tail says that the run diverged."""
    lines = [str(exc).splitlines()[0].lower()] if str(exc) else []
    lines += [ln.lower() for ln in getattr(exc, "log_tail", "").splitlines()
              if re.search(r"error|lost|warning", ln, re.IGNORECASE)]
    return any(re.search(p, ln) for p in DIVERGENCE_PATTERNS for ln in lines)


def partial_kinetic_energy(engine, workdir: Path) -> np.ndarray | None:
    """The kinetic-energy samples ``engine`` had written in ``workdir`` before it was killed (None if none).

    Parsing is the engine's own (:meth:`Engine.partial_timeseries`; an incomplete last line is dropped);
    whether the values show a blow-up is the caller's decision.
    """
    frame = engine.partial_timeseries(Path(workdir))
    if frame is None or "kinetic_energy" not in frame:
        return None
    return frame["kinetic_energy"].to_numpy(dtype=float)


# ------------------------------------------------------------------------------------------- probing
def probe(case: StabilityCase, engine_name: str, dt: float, workdir: Path, *, timeout: float = 60.0,
          options: dict | None = None, cache: MeasurementCache | None = None) -> Probe:
    """Run ``case`` at ``dt`` on one engine and classify it (see the module docstring)."""
    options = dict(options or {})
    scene = case.build(dt)
    scale = case.energy_scale(scene)
    limit = case.criteria.ke_factor * scale

    def stop_if(system, samples):
        from reference_engine.simulation import kinetic_energy
        ke = kinetic_energy(system)
        if not math.isfinite(ke):
            return "non-finite kinetic energy"
        if ke > limit:
            return f"kinetic energy {ke:.3g} J > {case.criteria.ke_factor:g} × {scale:.3g} J"
        return ""

    from adapters.factory import batch_engine

    # the closest contact model, a timeout, the blow-up stop where the engine takes one (the reference engine)
    engine = batch_engine(engine_name, timeout=timeout, stop_if=stop_if, **options)
    key = cache_key("stability-probe", engine.identity(), scene=scene.content_hash,
                    criteria=asdict(case.criteria), scale=scale)
    if cache is not None and (hit := cache.get(key)) is not None:
        return Probe(**hit)
    workdir = Path(workdir)
    if workdir.exists():
        shutil.rmtree(workdir)
    start = time.perf_counter()
    try:
        result = engine.run(scene, workdir)
    except EngineError as exc:
        wall = time.perf_counter() - start
        first = str(exc).splitlines()[0]
        if isinstance(exc, EngineTimeout):
            ke = partial_kinetic_energy(engine, workdir)
            ratio = float(np.nanmax(ke)) / scale if ke is not None and len(ke) and np.any(np.isfinite(ke)) else math.nan
            if ke is not None and (not np.all(np.isfinite(ke)) or ratio > case.criteria.ke_factor):
                pr = Probe(dt, False, f"timed out after {timeout:g} s; partial output: KE {ratio:.3g} × scale "
                           f"(or non-finite)", "partial_output", wall, ratio)
            else:
                # a slow machine or a hung engine: no evidence either way, so the outcome is unknown
                pr = Probe(dt, None, f"timed out after {timeout:g} s with no blow-up in the partial output: "
                           "stability unknown", "timeout", wall, ratio)
        elif isinstance(exc, EngineDiverged) or diverged_error(exc):
            pr = Probe(dt, False, first, "engine_error", wall, math.nan)
        else:
            raise
    else:
        wall = time.perf_counter() - start
        reason = blowup_reason(scene, result, scale, case.criteria)
        ke = result.timeseries["kinetic_energy"].to_numpy(float) if "kinetic_energy" in result.timeseries else []
        ratio = float(np.nanmax(ke)) / scale if len(ke) and np.any(np.isfinite(ke)) else math.nan
        pr = Probe(dt, not reason, reason, "run", wall, ratio)
        shutil.rmtree(workdir, ignore_errors=True)
    log.info("stability %s/%s dt=%.4g: %s%s", case.name, engine_name, dt,
             {True: "stable", False: "BLOW-UP ", None: "UNKNOWN "}[pr.stable], pr.reason)
    if cache is not None and pr.evidence != "timeout":
        cache.put(key, asdict(pr))
    return pr


def critical_time_step(case: StabilityCase, engine_name: str, workdir: str | Path, *, rel_tol: float = 0.05,
                       max_probes: int = 20, timeout: float = 60.0, options: dict | None = None,
                       cache: MeasurementCache | None = None) -> StabilityResult:
    """Bracket and bisect (geometrically) the largest stable Δt of ``case`` on ``engine_name``."""
    if not 0 < rel_tol < 1:
        raise ValueError(f"rel_tol = {rel_tol!r}: allowed range is (0, 1)")
    workdir = Path(workdir)
    probes: list[Probe] = []

    def run(dt: float) -> Probe:
        # a diverging run crawls (exploded neighbour lists): allow 8 × the slowest stable run, at least 15 s
        stable_walls = [p.wall_time for p in probes if p.stable and p.evidence == "run"]
        limit = max(15.0, 8.0 * max(stable_walls)) if stable_walls else timeout
        pr = probe(case, engine_name, dt, workdir / f"dt-{dt:.6e}", timeout=min(limit, timeout), options=options,
                   cache=cache)
        probes.append(pr)
        return pr

    dt0 = case.guess()
    lo = hi = None
    lo_probe = hi_probe = None
    unknown = None
    try:
        first = run(dt0)
        if first.stable is None:
            raise _Unknown(first)
        if first.stable:
            lo, lo_probe = dt0, first
            dt = dt0
            while len(probes) < max_probes:
                dt *= 2.0
                pr = _known(run(dt))
                if pr.stable:
                    lo, lo_probe = dt, pr
                else:
                    hi, hi_probe = dt, pr
                    break
        else:
            hi, hi_probe = dt0, first
            dt = dt0
            while len(probes) < max_probes:
                dt /= 2.0
                pr = _known(run(dt))
                if pr.stable:
                    lo, lo_probe = dt, pr
                    break
                hi, hi_probe = dt, pr
        while lo is not None and hi is not None and hi / lo > 1 + rel_tol and len(probes) < max_probes:
            mid = math.sqrt(lo * hi)
            pr = _known(run(mid))
            if pr.stable:
                lo, lo_probe = mid, pr
            else:
                hi, hi_probe = mid, pr
    except _Unknown as stop:
        unknown = stop.probe.dt
        log.warning("stability %s/%s: %s at dt = %.4g s; search stopped (the result is unknown there)",
                    case.name, engine_name, stop.probe.reason, stop.probe.dt)
    ref_scene = case.build(lo if lo is not None else dt0)
    return StabilityResult(case.name, engine_name, lo, hi, ref_scene.rayleigh_time_step,
                           ref_scene.stability_time_step, rel_tol, hi_probe.evidence if hi_probe else "",
                           probes, dict(options or {}), unknown)


class _Unknown(Exception):
    """A probe whose outcome is unknown (timed out without evidence) ends the search."""

    def __init__(self, probe: Probe):
        self.probe = probe
        super().__init__(probe.reason)


def _known(pr: Probe) -> Probe:
    if pr.stable is None:
        raise _Unknown(pr)
    return pr
