"""What accuracy costs in mean drag: each cost knob priced by paired branches on one bed.

One reference-engine chain (:func:`validation.drag.branches.branch_points`) runs the settled bed through the
transient and keeps K branch points; every *setting* of a knob then runs a short branch from each of them,
and so does the study's reference setting (the conservative one).  Per setting, over the K branches:

- the paired ratio r = Σā_k / Σb̄_k of its window means against the reference setting's
  (:func:`validation.drag.branches.compare_branches`: Cochran's ratio estimator, Student t on K − 1), for the
  mean drag, the intruder's contacts n, the bed's coordination Z and κ(n, Z) (paper Eq. 6,
  :func:`validation.drag.measure.kappa` of each branch's n̄_k, Z̄_k), reported as the relative difference
  r − 1 with its 95 % half-width;
- the verdict of :func:`validation.drag.analysis.pair_verdict` (equivalent / different but within / different
  beyond ±2 %);
- its cost: wall and CPU seconds per simulated second of its branch runs (scene to Result, so a short
  branch also pays the system's set-up), the median over its K branches (the first run of a kernel in a
  process loads it from Numba's cache: the median leaves that out), measured in the same run as
  the reference setting — the settings run round robin branch by branch, so the load of a shared machine
  falls on each alike (each branch point starts with the next setting, so no setting always runs first).
  Runs are sequential, so a branch's CPU time is this process's (and its children's).

Contact history: a setting the reference engine can start from the chain's springs (``history``: Δt,
precision, friction; ``ReferenceEngine.run_from`` accepts another precision or Δt from a state) is compared
with the reference setting on (0, window]; one that cannot (threads: the saved pair list is ordered for one
thread; skin: a list built for a smaller skin would miss pairs under a larger one; effects dropped: the state
carries springs or spins the variant does not have) runs reset-then-skip against the reference setting's own
zero-spring partner over (skip, skip + window] (validation/drag/branches.py, module doc).

Engines and MPI ranks (:func:`engine_settings`, :func:`mpi_settings`): a setting may run on another engine
(``engine``), with another contact model (``model``) and be paired with another setting than the reference
(``partner``).  The engines study prices the same answer in each engine: the engine against the reference
engine running the model that engine realizes (:func:`realized_model`; labels and partners as
validation/drag/branches.py's ``_runs_plan``), both reset-then-skip (those engines start with zero springs),
and that partner against the reference's zero-spring run (what the model change itself does); the MPI study
an engine at 1 and 2 ranks.  An external engine's CPU time is its child process's (``cpu_time``:
:func:`adapters.base.cpu_seconds`, this process and its terminated children, user and system time — the
children's system time, mostly start-up, is 15–35 % of their user time on ci-tiny branches); an engine
that is not installed is a setting ``unavailable`` ("not available: <reason>"), a row that runs nothing.  The
machine's load before and after (:func:`machine_load`) goes into every row's notes.

Every branch is cached on its own (:class:`validation.studies.cache.MeasurementCache`, keyed by the engine's
identity, the drag scene, the plan, the branch point and the setting), so a study is resumable: when every
branch of a setting is cached the chain is not run again; otherwise it is rerun (it is deterministic, bit for
bit) and only the missing branches run.

Unpaired knobs (stiffness, bed size, averaging window) are independent runs: :func:`unpaired_difference`
gives their relative difference with the first-order interval of two independent means, labelled unpaired
(validation/studies/cost.py: ``_drag_rows``, ``unpaired_size_rows``).

The price list (:func:`price_list`, :func:`cheapest_within`, :func:`price_figure`): per preset, |Δ mean drag|
with its interval against CPU seconds per simulated second, and the cheapest setting whose *whole* 95 %
interval lies inside ±0.5 % and ±1 %.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

log = logging.getLogger(__name__)

__all__ = ["Setting", "PricedSetting", "price_settings", "unpaired_difference", "steps_per_contact",
           "dt_settings", "precision_settings", "effect_settings", "engine_settings", "mpi_settings",
           "realized_model", "engine_availability", "machine_load", "unpaired_verdict", "FIRST_ORDER_LIMIT",
           "PRICE_TARGETS", "price_list", "cheapest_within", "priced_drag_rows", "price_figure", "price_markdown",
           "PRICE_COLUMNS", "QUANTITIES"]

#: the price list's targets: the whole 95 % interval of the relative difference in mean drag inside ±target
PRICE_TARGETS = (0.005, 0.01)
#: the paired quantities of each setting (branch-trace key or derived)
QUANTITIES = ("mean_drag", "contacts", "coordination", "kappa")
#: the columns a priced row carries beside validation.studies.cost.COLUMNS
PRICE_COLUMNS = ["difference", "difference_ci", "verdict", "paired", "branches", "wall_per_sim_s",
                 "cpu_per_sim_s", "cost_ratio", "cost_ratio_hi"]


@dataclass(frozen=True)
class Setting:
    """One setting of a knob: a scene transform and/or factory options for the reference engine's branches.

    ``label`` names it (and, with ``knob``, ``value`` and ``options``, keys its cached branches: a transform
    is described by those, so two settings with one label must be one setting)."""
    label: str
    knob: str
    value: float
    transform: Callable | None = None
    options: dict = field(default_factory=dict)
    history: bool = True           #: start from the chain's springs (else reset-then-skip)
    notes: str = ""
    engine: str = "reference"      #: the engine its branches run on (one that is not the reference: history False)
    model: dict | None = None      #: ContactModel fields replacing the scene's (a like-for-like partner)
    partner: str | None = None     #: the label of the setting it is paired with (None: the study's reference)
    unavailable: str = ""          #: why its engine cannot run here ('' when it can): a row, nothing runs

    def key(self) -> dict:
        key = {"label": self.label, "knob": self.knob, "value": self.value, "options": self.options,
               "history": self.history}
        # the engine and model enter the key only where they are not the defaults: earlier caches stay valid
        return key if self.engine == "reference" and self.model is None else \
            {**key, "engine": self.engine, "model": self.model}

    def reset(self) -> "Setting":
        """This setting's zero-spring partner."""
        return dataclasses.replace(self, label=f"{self.label} (reset)", history=False)


@dataclass
class PricedSetting:
    """One setting against the reference setting: paired relative differences and the cost."""
    setting: Setting
    partner: str                               #: the label it is compared with
    branches: int
    differences: dict                          #: {quantity: (r − 1, 95 % half-width, verdict)}
    wall_per_sim_s: float
    cpu_per_sim_s: float
    cost_ratio: float                          #: its CPU per simulated second / the partner's (branch by branch)
    cost_ratio_hi: float                       #: the upper end of that ratio's 95 % interval
    window_start: float
    failed: str = ""                           #: why its branches could not run ('' when they ran)


def steps_per_contact(scene, speed: float, intruder_radius: float, dt: float) -> float:
    """t_c/Δt for a grain struck by the intruder at ``speed``: the Hertz contact time
    t_c = 2.9433 δ_max/v (validation.theory.hertz_impact) of a mean grain (the scene's first material,
    median radius) against the kinematic intruder: R* = rR/(r + R), m* = m_grain, E* = E/(2(1 − ν²))."""
    from validation.theory import hertz_impact

    m = scene.materials[0]
    r = float(np.median(scene.particles.radii[scene.particles.radii < intruder_radius]))
    mass = 4.0 / 3.0 * math.pi * r ** 3 * m.density
    e_star = m.young / (2.0 * (1.0 - m.poisson ** 2))
    tc = hertz_impact(e_star, r * intruder_radius / (r + intruder_radius), mass, speed).contact_time
    return tc / dt


def _with_dt(dt: float):
    def transform(scene):
        return scene.with_changes(dt=dt, allow_unstable_dt=True)
    return transform


def dt_settings(scene, sample_interval: float, fractions, limit_fraction: float | None) -> list[Setting]:
    """Δt = f × the scene's Rayleigh time for each fraction f, each rounded to the nearest Δt that makes the
    sample interval a whole number of steps (the branch windows are whole samples), and the scene's own Δt
    (the preset's, labelled so) when it makes whole samples; smallest Δt first (the reference).
    ``limit_fraction``: the largest stable fraction (the stability finder's critical Δt over the Rayleigh
    time), added as a setting and an upper bound of the others (None: no bound)."""
    ray = scene.rayleigh_time_step
    fracs = sorted({float(f) for f in fractions if limit_fraction is None or f <= limit_fraction})
    if limit_fraction is not None and (not fracs or limit_fraction > fracs[-1] * 1.01):
        fracs.append(float(limit_fraction))
    steps: dict[int, str] = {}                     # steps per sample → what the setting is
    for f in fracs:
        n = max(1, round(sample_interval / (f * ray)))
        if limit_fraction is not None and sample_interval / n > limit_fraction * ray * (1 + 1e-9):
            n += 1                                  # rounded above the limit: the next smaller Δt
        steps.setdefault(n, " (stability limit)" if limit_fraction is not None and f == limit_fraction else "")
    own = sample_interval / scene.dt
    if abs(own - round(own)) <= 1e-6 * own and (limit_fraction is None or scene.dt <= limit_fraction * ray):
        steps[int(round(own))] = " (preset)"
    out = []
    for n in sorted(steps, reverse=True):
        dt = sample_interval / n
        out.append(Setting(f"dt {dt / ray:.3g} x Rayleigh{steps[n]}", "dt/rayleigh", dt, _with_dt(dt),
                           notes=f"dt = {dt:.4g} s, {n} steps per sample"))
    return out


def precision_settings() -> list[Setting]:
    """float64 (reference) and float32 on the reference engine; the chain's float64 state seeds both."""
    return [Setting("float64", "precision", 53, options={"precision": "float64"}),
            Setting("float32", "precision", 24, options={"precision": "float32"})]


def _with_materials(**fields):
    def transform(scene):
        return scene.with_changes(materials=tuple(dataclasses.replace(m, **fields) for m in scene.materials))
    return transform


#: the effects a branch can drop through its Scene (whose effects follow from its materials,
#: ``adapters.scene.Scene.effects``): friction with its spring history (μ = 0; tangential damping goes with it)
#: and damping (e = 1: no normal, hence no tangential damping).  Rotation cannot be dropped while friction is
#: on (a frictional scene always rotates), so the reference engine's rotation switch is timed by the effects
#: study's per-step timings only (validation/studies/cost.py, ``effect_timings``)
EFFECT_TRANSFORMS = {"no friction history": ({"friction_angle": 0.0}, ("friction", "tangential_damping")),
                     "no damping": ({"restitution": 1.0}, ("normal_damping", "tangential_damping"))}


def effect_settings(scene, control_friction: float | None = None, threads: tuple[int, ...] = (2,)) -> list[Setting]:
    """The effects study's settings, reference first: all effects at the engine's default skin; each
    effect group of :data:`EFFECT_TRANSFORMS` dropped; the neighbour skin at 0.1 and 0.4 r̄
    and ``threads`` (both expected equivalent within round-off), all reset-then-skip against the reference's
    zero-spring partner "all effects (reset)" (module doc); and, with
    ``control_friction``, a planted difference: the friction angle set to that value (history carried)."""
    r = float(np.median(scene.particles.radii))
    out = [Setting("all effects", "effect", math.nan)]
    out += [Setting(name, "effect", math.nan, _with_materials(**fields), history=False,
                    notes="drops " + ", ".join(drop)) for name, (fields, drop) in EFFECT_TRANSFORMS.items()]
    out += [Setting(f"skin {f:g} r", "skin", f * r, options={"skin": f * r}, history=False) for f in (0.1, 0.4)]
    out += [Setting(f"{n} threads", "threads", n, options={"threads": n}, history=False) for n in threads]
    if control_friction is not None:
        out.append(Setting(f"control: friction {control_friction:g} deg", "friction", control_friction,
                           _with_materials(friction_angle=control_friction), history=True,
                           notes="a planted difference: the method must call it different"))
    return out


def engine_availability(engine: str) -> str:
    """'' when ``engine`` can run here, else "not available: <its reason>" (``Engine.info``)."""
    from adapters.factory import batch_engine

    try:
        info = batch_engine(engine).info()
    except (ImportError, ValueError) as exc:           # not a registered engine, or one that cannot be built
        return f"not available: {str(exc).splitlines()[0]}"
    return "" if info.available else f"not available: {info.reason}"


def realized_model(engine: str, scene) -> dict | None:
    """The ContactModel fields ``engine`` realizes on ``scene`` (the closest model it runs), for its
    like-for-like partner on the reference engine; None when it runs the scene's own model.  YADE:
    :func:`validation.drag.branches.partner_models` (with the twist of its springs); an engine of the LAMMPS
    family: its mapping's ``realized_contact_model``, the model its Result records."""
    from validation.drag.branches import partner_models
    from adapters.factory import batch_engine

    if engine == "reference":
        return None
    if engine == "yade":
        model = partner_models(scene, ["yade"])["yade"]
    else:
        mapping = getattr(batch_engine(engine), "mapping", None)
        realize = getattr(mapping, "realized_contact_model", None)
        model = realize(scene, closest=True)[0] if callable(realize) else None
    return None if model is None or model == scene.contact_model.to_dict() else dict(model)


def engine_settings(scene, engines, mpi: int | None = None) -> list[Setting]:
    """The engines study's settings, reference first: the reference engine (carried springs); per other engine
    of ``engines`` the reference engine running that engine's realized model (:func:`realized_model`,
    ``reference (<engine> model)``, paired with the reference's zero-spring partner: same code, two models)
    and the engine itself paired with it (same model, two codes), both reset-then-skip: the engines start
    with zero springs (validation/drag/branches.py, ``CONTACT_HISTORY``); where the engine realizes the
    scene's model, it is paired with the zero-spring reference directly.  ``mpi``: ranks for the engines that
    take them.  An engine that cannot run here is a setting ``unavailable`` (a row, nothing runs)."""
    from adapters.factory import accepted_options
    from validation.drag.branches import RESET, _runs_plan

    out = [Setting("reference", "engine", math.nan, notes="the reference engine, the scene's own model")]
    reset = f"reference ({RESET})"
    for e in engines:
        if e == "reference":
            continue
        why = engine_availability(e)
        if why:
            out.append(Setting(e, "engine", math.nan, engine=e, history=False, partner=reset, unavailable=why))
            continue
        model = realized_model(e, scene)
        # the labels and partners of validation.drag.branches (the paired engine studies' run plan)
        runs, _ = _runs_plan(["reference", e], "reference", {e: model} if model else {}, True,
                             carried=("reference",))      # this study runs every other engine from zero springs
        partner = reset
        for label, engine, cm, history in runs:
            if engine == "reference" and cm is not None:
                out.append(Setting(label, "model", math.nan, history=history, model=cm.to_dict(), partner=reset,
                                   notes=f"same code, two models: the contact model {e} realizes"))
                partner = label
        options = {"mpi_ranks": int(mpi)} if mpi and mpi > 1 and "mpi_ranks" in accepted_options(e) else {}
        out.append(Setting(e, "engine", math.nan, engine=e, history=False, partner=partner, options=options,
                           notes=f"same model, two codes (against {partner})"
                                 + (f"; {mpi} MPI ranks" if options else "")))
    return out


def mpi_settings(engine: str, ranks=(1, 2)) -> list[Setting]:
    """``engine`` at each of ``ranks`` MPI ranks (the first the reference), each paired with the first, all
    reset-then-skip: decomposing the domain changes only the order of the force sums (round-off).  The same
    number twice is an identical setting (the second labelled "again")."""
    why = engine_availability(engine)
    out, seen = [], set()
    for n in ranks:
        label = f"{engine}, {n} rank{'s' if n != 1 else ''}" + (" (again)" if n in seen else "")
        seen.add(n)
        out.append(Setting(label, "mpi_ranks", float(n), options={"mpi_ranks": int(n)}, history=False,
                           engine=engine, unavailable=why,
                           notes=f"{n} MPI rank{'s' if n != 1 else ''}; the ratio is round-off only"))
    return out


def _branch_key(identity, scene_hash, setup, plan, point: int, setting: Setting, duration: float) -> str:
    from adapters.identity import cache_key

    return cache_key("drag-cost-branch", identity, scene=scene_hash, setup=dataclasses.asdict(setup),
                     plan=dataclasses.asdict(plan), point=point, setting=setting.key(), duration=duration)


def _partner_label(s: Setting, ref: Setting) -> str:
    """The label of the run ``s`` is paired with: its own ``partner``, else the study's reference (carried
    springs on both sides) or the reference's zero-spring partner."""
    if s.partner is not None:
        return s.partner
    return ref.label if (s.history and ref.history) or not ref.history else ref.reset().label


#: what a setting's branch may raise and still leave the study running (a failed row): a run that failed,
#: an engine that went missing, a scene or option the engine refuses
def _setting_errors():
    from adapters.errors import EngineError, EngineUnavailable, SceneNotSupported, UnrealizableOption

    return (EngineError, EngineUnavailable, SceneNotSupported, UnrealizableOption)


def machine_load() -> str:
    """The 1-minute load average and the core count (os.getloadavg, os.cpu_count), e.g. "load 1.23 on 2
    cores": the cost columns of a shared machine are read against it."""
    import os

    try:
        load = f"{os.getloadavg()[0]:.2f}"
    except OSError:                                    # no load average on this platform
        load = "unknown"
    return f"load {load} on {os.cpu_count()} cores"


def price_settings(setup, cache_dir, workdir, settings: list[Setting], plan, cache=None, *,
                   timeout: float | None = None) -> dict:
    """Every setting on every branch point of one chain, round robin; {"settings": [PricedSetting] (all but
    the first, the reference), "reference": the first's label, "reference_cost", "chain_wall_time",
    "branch_times", "duration", "skip", "window", "particles", "cached" (no branch ran), "load" (the machine's
    load before and after, :func:`machine_load`)} (module doc).  A setting is paired with its ``partner``
    (another setting's label), else with the reference setting or its zero-spring partner.
    ``cache``: a MeasurementCache for the branches (None: nothing cached).  A setting whose branch fails
    (EngineError, e.g. a Δt that blows up, or an engine that refuses the scene) is reported with ``failed``,
    and so is one paired with it; one ``unavailable`` is reported so and not run; a failing reference
    setting raises."""
    import time

    from adapters.errors import EngineError
    from adapters.scene import ContactModel
    from validation.drag.analysis import pair_verdict
    from validation.drag.bed import drag_scene, prepare_bed
    from validation.drag.branches import _whole_samples, branch_points, run_branches
    from adapters.factory import batch_engine

    plan = plan.validate()
    if len(settings) < 2:
        raise ValueError(f"settings = {len(settings)}: need the reference and at least one other")
    labels = [s.label for s in settings]
    if len(set(labels)) != len(labels):
        raise ValueError(f"settings: labels must differ, got {labels}")
    ref = settings[0]
    if ref.unavailable:
        raise ValueError(f"settings[0] = {ref.label!r}: the reference setting must run here ({ref.unavailable})")
    runs_of = list(settings)
    if ref.history and ref.reset().label not in labels and \
            any(_partner_label(s, ref) == ref.reset().label for s in settings[1:]):
        runs_of.insert(1, ref.reset())
    by_label = {s.label: s for s in runs_of}
    for s in settings[1:]:
        p = _partner_label(s, ref)
        if p not in by_label or p == s.label:
            raise ValueError(f"settings: {s.label!r} is paired with {p!r}, which is not another setting "
                             f"(settings: {', '.join(by_label)})")
        if s.engine != "reference" and s.history:
            raise ValueError(f"settings: {s.label!r} runs on {s.engine}, which cannot start from the chain's "
                             "springs: history must be False (reset-then-skip)")
    any_reset = any(not s.history for s in runs_of)
    dt_s = setup.sample_interval
    skip = dt_s * _whole_samples(plan.skip, dt_s, "branch skip") if any_reset else 0.0
    window = dt_s * _whole_samples(plan.window, dt_s, "branch window")
    duration = skip + window
    bed = prepare_bed(setup, cache_dir)
    scene = drag_scene(bed, setup)
    identities = {e: batch_engine(e).identity()
                  for e in {s.engine for s in runs_of if not s.unavailable}}
    keys = {s.label: [_branch_key(identities[s.engine], scene.content_hash, setup, plan, k, s, duration)
                      for k in range(plan.count)] for s in runs_of if not s.unavailable}
    found = {label: [cache.get(k) if cache is not None else None for k in ks] for label, ks in keys.items()}
    chain_wall, points = 0.0, None
    failed: dict[str, str] = {s.label: s.unavailable for s in runs_of if s.unavailable}
    load_before = machine_load()
    if any(r is None for rs in found.values() for r in rs):
        start = time.perf_counter()
        points = branch_points(setup, cache_dir, Path(workdir) / "chain", count=plan.count,
                               spacing=plan.spacing(setup.speed), timeout=timeout)
        chain_wall = time.perf_counter() - start
        for k, point in enumerate(points):               # round robin: each branch point, every setting
            # each branch point starts with the next setting: whatever the first run after a branch point pays
            # (a cold file cache, the load the previous one left) falls on every setting alike
            for s in runs_of[k % len(runs_of):] + runs_of[:k % len(runs_of)]:
                if s.label in failed or found[s.label][k] is not None:
                    continue
                variant = {"transform": s.transform, "options": s.options}
                model = ContactModel(**s.model) if s.model is not None else None
                try:
                    rec = run_branches([point], [(s.label, s.engine, model, s.history, variant)], duration,
                                       Path(workdir) / f"p{k}", bed.intruder, threads=1, timeout=timeout)[s.label][0]
                except _setting_errors() as exc:
                    failed[s.label] = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
                    log.warning("drag cost: %s failed at branch %d: %s", s.label, k, failed[s.label])
                    continue
                log.info("drag cost: %s, branch %d of %d: %.2f s wall, %.2f s CPU", s.label, k + 1, len(points),
                         rec["run_wall_time"], rec["cpu_time"])
                found[s.label][k] = cache.put(keys[s.label][k], rec) if cache is not None else rec
    if ref.label in failed:
        raise EngineError(f"drag cost: the reference setting {ref.label!r} failed: {failed[ref.label]}")
    times = [r["time"] for r in found[ref.label] if r is not None]

    def means(label: str, quantity: str, lo: float) -> np.ndarray:
        from validation.drag.branches import branch_means
        from validation.drag.measure import kappa

        rs = found[label]
        if quantity == "kappa":
            n, z = means(label, "contacts", lo), means(label, "coordination", lo)
            return np.array([kappa(a, b, setup.intruder_radius, setup.grain_radius) for a, b in zip(n, z)])
        return branch_means([{"t": r["t"], "drag": r["drag" if quantity == "mean_drag" else quantity]}
                             for r in rs], lo, window, dt_s)

    def cost(label: str, what: str) -> float:
        return statistics.median(r[what] for r in found[label]) / duration

    def cost_ratio(label: str, partner: str) -> tuple[float, float]:
        """Geometric mean of the branch-by-branch CPU ratios and the upper end of its 95 % interval (Student t
        on the K − 1 dof of the log ratios): each pair of runs at one branch point shares the machine's load."""
        from scipy import stats

        x = np.log([a["cpu_time"] / b["cpu_time"] for a, b in zip(found[label], found[partner])])
        t = float(stats.t.ppf(0.975, len(x) - 1))
        return float(np.exp(x.mean())), float(np.exp(x.mean() + t * x.std(ddof=1) / math.sqrt(len(x))))

    from validation.drag.branches import compare_branches

    def missing(label: str) -> str:
        """Why the runs of ``label`` (or of the run it is paired with, recursively) are missing, '' if none."""
        if label in failed:
            return failed[label]
        if label in found and any(r is None for r in found[label]):
            return "branches missing"
        s = by_label[label]
        p = _partner_label(s, ref) if s is not ref else None
        return "" if p is None or p == label else (f"its partner {p!r}: {missing(p)}" if missing(p) else "")

    priced = []
    for s in settings[1:]:
        partner = _partner_label(s, ref)
        why = failed.get(s.label) or missing(s.label)
        if why:
            priced.append(PricedSetting(s, partner, 0, {}, math.nan, math.nan, math.nan, math.nan, math.nan, why))
            continue
        lo = 0.0 if s.history and by_label[partner].history else skip
        diffs = {}
        for q in QUANTITIES:
            try:
                c = compare_branches(means(s.label, q, lo), means(partner, q, lo))
            except (KeyError, ValueError):
                continue
            diffs[q] = (c.ratio - 1.0, c.ratio_ci, pair_verdict(c.ratio, c.ratio_ci, c.branches - 1))
        priced.append(PricedSetting(s, partner, plan.count, diffs, cost(s.label, "run_wall_time"),
                                    cost(s.label, "cpu_time"), *cost_ratio(s.label, partner), lo))
    ref_cost = {"wall_per_sim_s": cost(ref.label, "run_wall_time"), "cpu_per_sim_s": cost(ref.label, "cpu_time")}
    return {"settings": priced, "reference": ref.label, "reference_engine": ref.engine, "reference_cost": ref_cost,
            "chain_wall_time": chain_wall, "branch_times": times, "duration": duration, "skip": skip,
            "window": window, "particles": int(scene.particles.count), "cached": points is None,
            "load": {"before": load_before, "after": machine_load()}}


def priced_rows(study: str, priced: dict, setup, extra_notes: str = "") -> list[dict]:
    """Cost-study rows (validation.studies.cost.COLUMNS + :data:`PRICE_COLUMNS`) of :func:`price_settings`:
    the reference setting's own row (difference 0 ± 0), then per setting and quantity its paired difference
    (``engine``: the engine the setting ran on; the machine's load before and after in the notes)."""
    steps = int(round(priced["duration"] / setup.dt))
    ref_label = priced["reference"]
    load = priced.get("load") or {}
    load_note = f"; {load['before']} before, {load['after']} after" if load else ""
    extra_notes = extra_notes + (load_note if not priced.get("cached") else "; cached branches")
    base = dict(study=study, engine=priced.get("reference_engine", "reference"), steps=steps,
                particles=priced.get("particles"), pairs=None, paired=True)
    rows = [dict(base, knob=priced["settings"][0].setting.knob if priced["settings"] else "", setting=ref_label,
                 knob_value=math.nan, quantity="mean_drag", value=math.nan, error=0.0, difference=0.0,
                 difference_ci=0.0, verdict="reference", branches=len(priced["branch_times"]),
                 wall_time=priced["reference_cost"]["wall_per_sim_s"] * priced["duration"],
                 wall_per_sim_s=priced["reference_cost"]["wall_per_sim_s"],
                 cpu_per_sim_s=priced["reference_cost"]["cpu_per_sim_s"], cost_ratio=1.0, cost_ratio_hi=1.0,
                 reference=f"{ref_label} (the study's reference setting)",
                 notes=f"{setup.name}; {len(priced['branch_times'])} branches of {priced['window']:g} s"
                       f"{extra_notes}")]
    for p in priced["settings"]:
        s = p.setting
        if p.failed:
            verdict = p.failed if p.failed.startswith("not available") else f"failed: {p.failed}"
            rows.append(dict(base, engine=s.engine, knob=s.knob, setting=s.label, knob_value=s.value,
                             quantity="mean_drag", value=math.nan, error=math.nan, difference=math.nan,
                             difference_ci=math.nan, verdict=verdict, branches=0, wall_time=math.nan,
                             wall_per_sim_s=math.nan, cpu_per_sim_s=math.nan, cost_ratio=math.nan,
                             cost_ratio_hi=math.nan, reference=p.partner, notes=s.notes))
            continue
        how = "carried springs" if p.window_start == 0 else f"reset-then-skip, window from {p.window_start:g} s"
        own_steps = int(round(priced["duration"] / s.value)) if s.knob == "dt/rayleigh" else steps
        for q, (d, ci, verdict) in p.differences.items():
            rows.append(dict(base, engine=s.engine, steps=own_steps, knob=s.knob, setting=s.label,
                             knob_value=s.value, quantity=q, value=1.0 + d,
                             error=abs(d), difference=d, difference_ci=ci, verdict=verdict, branches=p.branches,
                             wall_time=p.wall_per_sim_s * priced["duration"], wall_per_sim_s=p.wall_per_sim_s,
                             cpu_per_sim_s=p.cpu_per_sim_s, cost_ratio=p.cost_ratio, cost_ratio_hi=p.cost_ratio_hi,
                             reference=f"{p.partner} (paired ratio over {p.branches} branches; value = ratio)",
                             notes="; ".join(x for x in (s.notes, how) if x) + extra_notes))
    return rows


def unpaired_difference(value: float, ci: float, reference: float, reference_ci: float) -> tuple[float, float]:
    """(a/b − 1, its 95 % half-width) of two independent runs: δ(a/b) ≈ √((δa/b)² + (a δb/b²)²), first order
    (nan where the reference is 0 or an interval is not finite)."""
    if not reference:
        return math.nan, math.nan
    spread = math.hypot(ci / reference, value * reference_ci / reference ** 2) \
        if math.isfinite(ci) and math.isfinite(reference_ci) else math.nan
    return value / reference - 1.0, spread


#: the largest relative 95 % half-width of either mean for which :func:`unpaired_difference`'s first-order
#: interval holds: the neglected term of δ(a/b) is of relative order (δb/b)², 1 % at 0.1
FIRST_ORDER_LIMIT = 0.1


def unpaired_verdict(value: float, ci: float, reference: float, reference_ci: float) -> str:
    """The verdict of an unpaired difference (:func:`validation.drag.analysis.pair_verdict` of
    :func:`unpaired_difference`, normal quantiles), or why there is none: no interval, or an interval of either
    mean wider than :data:`FIRST_ORDER_LIMIT` of it, where the first-order interval of the ratio does not hold
    (e.g. a ci-tiny window whose mean is dominated by a few spikes)."""
    from validation.drag.analysis import pair_verdict

    d, dci = unpaired_difference(value, ci, reference, reference_ci)
    if not math.isfinite(dci):
        return "unpaired, no interval"
    rel = (abs(ci / value) if value else math.inf, abs(reference_ci / reference))
    if max(rel) > FIRST_ORDER_LIMIT:
        return (f"unresolved: first order needs intervals within ±{FIRST_ORDER_LIMIT:.0%} of the means "
                f"(this ±{rel[0]:.1%}, reference ±{rel[1]:.1%})")
    return pair_verdict(1.0 + d, dci, math.inf)


# ------------------------------------------------------------------------------------------- price list
def priced_drag_rows(frame, quantity: str | None = "mean_drag"):
    """The rows of ``frame`` priced with an interval (``paired`` set, a finite ``difference_ci``) of
    ``quantity`` (None: every quantity)."""
    import pandas as pd

    if "paired" not in frame.columns or "difference_ci" not in frame.columns:
        return frame.iloc[0:0]
    g = frame[frame["paired"].isin([True, False])]
    if quantity is not None:
        g = g[g["quantity"] == quantity]
    return g[pd.to_numeric(g["difference_ci"], errors="coerce").notna()]


def price_list(frame):
    """The price list: per priced mean-drag setting, |Δ| and its 95 % half-width, the cost per simulated
    second (wall, CPU, against the reference setting's) and whether its whole interval lies inside each band
    of :data:`PRICE_TARGETS` (``within_0.5%``, ``within_1%``)."""
    import pandas as pd

    g = priced_drag_rows(frame)
    out = []
    for _, r in g.iterrows():
        d, ci = float(r["difference"]), float(r["difference_ci"])
        row = {"study": r["study"], "engine": r["engine"], "setting": r["setting"], "paired": bool(r["paired"]),
               "difference": d, "abs_difference": abs(d), "difference_ci": ci, "verdict": r["verdict"],
               "wall_per_sim_s": float(r["wall_per_sim_s"]), "cpu_per_sim_s": float(r["cpu_per_sim_s"]),
               "cost_ratio": float(r["cost_ratio"]),
               "cost_ratio_hi": float(r["cost_ratio_hi"]) if r.get("cost_ratio_hi") is not None else math.nan,
               # what it is measured against: its partner (paired) or the reference run (unpaired)
               "against": str(r.get("reference") or "").rsplit(" (", 1)[0]}
        for t in PRICE_TARGETS:
            row[f"within_{100 * t:g}%"] = bool(abs(d) + ci <= t)
        out.append(row)
    return pd.DataFrame(out)


def cheapest_within(frame, targets=PRICE_TARGETS) -> list[dict]:
    """Per (study, engine) and target: the setting of least CPU seconds per simulated second whose whole 95 %
    interval on the relative difference in mean drag lies inside ±target, among the reference setting (0 ± 0)
    and the settings shown to be cheaper than it — the upper end of the 95 % interval of their CPU ratio to
    it below 1 (``cost_ratio_hi``; a row without that interval, an unpaired run, by its ``cost_ratio`` < 1):
    a saving within the timing noise of a shared machine is not named.  Records for ``--json``."""
    prices = price_list(frame)
    out = []
    if prices.empty:
        return out
    # a setting on an engine without a reference row of its own in its study (the engines study: each engine
    # against the reference engine) competes with the settings of the study's reference engine
    own = set(map(tuple, prices.loc[prices["verdict"] == "reference", ["study", "engine"]].to_numpy()))
    refs = prices[prices["verdict"] == "reference"].groupby("study")["engine"].first().to_dict()
    prices = prices.assign(group=[e if (st, e) in own or st not in refs else refs[st]
                                  for st, e in zip(prices["study"], prices["engine"])])
    for (study, engine), g in prices.groupby(["study", "group"], sort=True):
        ref = g[g["verdict"] == "reference"]
        ref_cost = float(ref["cpu_per_sim_s"].iloc[0]) if len(ref) else math.nan
        for t in targets:
            hi = g["cost_ratio_hi"].where(np.isfinite(g["cost_ratio_hi"]), g["cost_ratio"])
            cheaper = (g["verdict"] == "reference") | (hi < 1.0)
            ok = g[(g["abs_difference"] + g["difference_ci"] <= t) & np.isfinite(g["cpu_per_sim_s"]) & cheaper]
            best = ok.sort_values("cpu_per_sim_s").iloc[0] if len(ok) else None
            out.append({"study": study, "engine": engine, "quantity": "mean_drag", "target": t,
                        "rule": "whole 95 % interval of the relative difference inside ±target",
                        "cheapest_setting": best["setting"] if best is not None else "none met",
                        "cheapest_engine": best["engine"] if best is not None else None,
                        "paired": bool(best["paired"]) if best is not None else None,
                        "difference": float(best["difference"]) if best is not None else math.nan,
                        "difference_ci": float(best["difference_ci"]) if best is not None else math.nan,
                        "cpu_per_sim_s": float(best["cpu_per_sim_s"]) if best is not None else math.nan,
                        "wall_per_sim_s": float(best["wall_per_sim_s"]) if best is not None else math.nan,
                        "speedup": ref_cost / float(best["cpu_per_sim_s"]) if best is not None else math.nan,
                        "ranked_by": "CPU seconds per simulated second", "settings_tried": len(g)})
    return out


def price_figure(frame, path: Path) -> Path | None:
    """The Pareto figure of the price list: |Δ mean drag| with its 95 % interval (error bars) against CPU
    seconds per simulated second, one marker per setting (filled: paired, open: unpaired), the ±0.5 % and
    ±1 % bands; None when nothing is priced."""
    prices = price_list(frame)
    if prices.empty:
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from adapters.files import write_figure

    fig, ax = plt.subplots(figsize=(6.0, 4.2))
    for t, style in zip(PRICE_TARGETS, (":", "--")):
        ax.axhspan(0, 100 * t, color="C2", alpha=0.12)
        ax.axhline(100 * t, color="C2", ls=style, lw=0.8, label=f"±{100 * t:g} %")
    for j, (study, g) in enumerate(prices.groupby("study")):
        for paired, h in g.groupby("paired"):
            # the interval of |Δ|: [max(0, |Δ| − ci), |Δ| + ci]
            low = np.minimum(h["difference_ci"], h["abs_difference"])
            ax.errorbar(h["cpu_per_sim_s"], 100 * h["abs_difference"], yerr=[100 * low, 100 * h["difference_ci"]],
                        fmt="o",
                        color=f"C{j}", mfc=f"C{j}" if paired else "none", capsize=2,
                        label=f"{study} ({'paired' if paired else 'unpaired'})")
        for _, r in g.iterrows():
            ax.annotate(str(r["setting"]), (r["cpu_per_sim_s"], 100 * r["abs_difference"]), fontsize=6,
                        xytext=(3, 3), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_yscale("symlog", linthresh=1.0, linscale=2.0)     # the ±0.5 % and ±1 % bands stay readable
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("CPU seconds per simulated second")
    ax.set_ylabel("|Δ mean drag| [%] (95 % interval)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    out = write_figure(fig, Path(path), format="png", dpi=110)
    plt.close(fig)
    return out


def price_markdown(frame) -> str:
    """The price list's Markdown section ('' when nothing is priced): the table and the cheapest settings."""
    import pandas as pd

    prices = price_list(frame)
    if prices.empty:
        return ""
    f = lambda x, p=3: "—" if not math.isfinite(x) else f"{x:.{p}g}"      # noqa: E731
    lines = ["## Price list: what accuracy costs in mean drag", "",
             "Relative difference in mean drag against the study's reference setting or the setting's partner "
             "(*against*) with its 95 % interval (paired: branches on one chain; unpaired: independent runs), and "
             "the cost per simulated second.", "",
             "| study | setting | paired | Δ mean drag | 95 % | verdict | wall s/sim s | CPU s/sim s | CPU ratio "
             "(95 % upper) | within ±0.5 % | within ±1 % | against |", "|" + "---|" * 12]
    for _, r in prices.iterrows():
        lines.append(f"| {r['study']} | {r['setting']} | {'yes' if r['paired'] else 'no'} | "
                     f"{100 * r['difference']:+.3f} % | ±{100 * r['difference_ci']:.3f} % | {r['verdict']} | "
                     f"{f(r['wall_per_sim_s'])} | {f(r['cpu_per_sim_s'])} | {f(r['cost_ratio'])} "
                     f"({f(r['cost_ratio_hi'])}) | "
                     f"{'yes' if r['within_0.5%'] else 'no'} | {'yes' if r['within_1%'] else 'no'} | "
                     f"{'—' if r['verdict'] == 'reference' else r['against']} |")
    lines += ["", "| study | target | cheapest setting | Δ ± 95 % | CPU s/sim s | speed-up |", "|---|---|---|---|---|---|"]
    for c in cheapest_within(frame):
        lines.append(f"| {c['study']} | ±{100 * c['target']:g} % | {c['cheapest_setting']} | "
                     f"{100 * c['difference']:+.3f} ± {100 * c['difference_ci']:.3f} % | {f(c['cpu_per_sim_s'])} | "
                     f"{f(c['speedup'])} |")
    lines += ["", "Cheapest: the least CPU per simulated second whose whole 95 % interval lies inside the band, among "
              "the reference and the settings whose CPU ratio to it is below 1 at 95 % (paired: branch by branch)."]
    if "verdict" in frame.columns and "paired" in frame.columns:
        unpriced = frame[frame["paired"].isin([True, False]) & (frame["quantity"] == "mean_drag")
                         & pd.to_numeric(frame["difference_ci"], errors="coerce").isna()]
        if len(unpriced):
            lines += ["", "Not priced: " + "; ".join(f"{r['study']} {r['setting']} ({r['verdict']})"
                                                      for _, r in unpriced.iterrows()) + "."]
    return "\n".join(lines) + "\n"
