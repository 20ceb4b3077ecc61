"""What accuracy costs: one knob varied at a time, per engine, error against a stated reference vs wall time.

Every measurement is one engine run, cached by :func:`adapters.identity.cache_key` (the engine's identity —
name, version, options, source fingerprint — the scene hash and what is measured) under ``<out>/cache`` and written atomically; rerunning a study reuses finished runs.  A study
returns tidy rows (:data:`COLUMNS`): one per (engine, setting, quantity), with the error, the reference it
is measured against, the wall time of the run and, where it matters, the neighbour-pair count (memory).

Studies (``run_study(name, ...)``):

``dt``
    Collisions (paper grains r = 25 mm, E = 1e9 Pa, ν = 0.3, ρ = 2700 kg/m³, 0.5 m/s head-on): Δt a
    fraction of the Rayleigh and of the p-wave bound; elastic peak force, max overlap and contact time
    against the Hertz closed form, restitution (elastic, and e = 0.5 with the clamped end rule) against its
    target.  Mean drag by paired branches (validation/studies/drag_cost.py) on the preset's bed: Δt from
    0.025 of the Rayleigh time (the reference) to the largest stable fraction the stability finder gives on
    the ``intruder`` case (validation/studies/stability.py), with the steps per contact at the intruder's
    speed; reference engine only (its branches carry the chain's springs).
``precision``
    The same collisions at t_c/200 on reference float32/float64 and YADE double/longdouble/float128/mpfr150:
    error against closed form, and against the engine's most precise build at the same Δt (round-off alone).
    Mean drag: reference float32 against float64 by paired branches.
``stiffness``
    E, E/10, E/100 with Δt scaled by (E₀/E)^{2/5} (the Hertz contact time's scaling): collision quantities
    against the closed form at the *true* E (what softening changes), and mean drag on ``ci-tiny`` at E/10 and
    E/30 (each with its own settled bed; E/100 beds settle with 7 % overlaps, above the bed builder's 5 %
    limit) against the true-E run: **unpaired** (another bed is another realization), the difference with
    the first-order interval of two independent means, and also for n and κ.
``size``
    The interval on mean drag (95 % half-width / mean, block averaging) against the simulated averaging
    window and the wall time it costs — windows cut from one long ``ci-tiny`` run — for two bed sizes
    (box 0.4 m and 0.6 m; ``--quick``: 0.4 m only).  Priced in mean drag, **unpaired**
    (:func:`unpaired_size_rows`): each shorter window of the largest box against its longest, and the smaller
    box against the largest at that window, with the same cost columns.
``drag-size``
    What bed size costs: mean drag, κ and the slope of F̄ against Fr at θ = 15°, R = 0.1 m, Fr = 0.5, 1 and 2
    on the ``paper-small`` (0.6 × 0.6 m), ``paper-half`` (1 × 1 m) and ``paper`` (2 × 2 m) beds, which differ
    only in lateral size, and on ``paper-mini`` (fewest grains, shallower) where it holds the intruder
    (validation/drag/presets.py; beds fewest grains first; ``--quick``: the smallest of them that holds the
    intruder), each against the largest bed measured, with the wall time per run.  R = 0.1 m is the
    campaign's radius (Fig. 2 and 3 of the paper), so the campaign's paper-scale points are the largest bed
    of this study; a bed whose preset refuses the point (e.g. ``paper-mini``: its 0.5 m transverse period is
    too short for R = 0.1 m, see :meth:`DragSetup.validate`) is skipped and named.
    The runs are ordinary drag-sweep jobs (validation/drag/sweep.py) under ``<out>/drag-size/<preset>`` with
    the bed cache ``<out>/cache``: a ``dragbench drag`` sweep with that --out and --cache is reused, and its
    jobs can go into the results store (``dragbench store add``), whose report builds the same table from
    the stored rows (validation/drag/finite_size.py: :func:`size_beds`, :func:`size_rows`).
``effects``
    Reference engine only, the same settled ``ci-tiny`` bed and intruder: wall time per step with friction
    history, normal damping, rotation each switched off, and the neighbour-list skin from 0.05 to 0.8 r̄;
    the change in mean drag against the full-physics run is the "error" of dropping the effect.  Then, by
    paired branches, the drag-level price of dropping friction (with its spring history) or damping, of the
    skin at 0.1 and 0.4 r̄ and of 2 threads (both round-off only), and a planted control (friction +1°).
``engines``
    The cost of the same answer in each engine, by paired branches on the preset's bed: every chosen engine
    against the reference engine running the model it realizes (both reset-then-skip), in one round robin
    (validation/studies/drag_cost.py, ``engine_settings``); an engine not installed is a row "not
    available: <reason>".
``mpi``
    Each chosen engine that takes MPI ranks (LIGGGHTS, LAMMPS) at 1 and 2 ranks, paired (round-off only:
    the ratio); the machine's load in the notes.

Drag rows of the paired and unpaired knobs carry :data:`validation.studies.drag_cost.PRICE_COLUMNS`: the
signed relative difference with its 95 % half-width, the verdict, ``paired``, the cost in wall and CPU seconds
per simulated second and its ratio to the reference setting's; :func:`cheapest` adds, per study, the cheapest
setting whose whole interval lies inside ±0.5 % and ±1 % (:func:`validation.studies.drag_cost.cheapest_within`).
``preset`` (``run_study``): the bed of the drag rows, ``ci-tiny`` (default), ``paper-half`` or ``paper``;
every branch is cached, so a study at paper size resumes where it stopped.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import shutil
import time
from pathlib import Path

import numpy as np
import pandas as pd

from adapters.scene import Scene
from validation.collisions import CollisionSpec, analyse_collision, collision_scene
from validation.paper import PAPER as PAPER_TABLE1

from adapters.identity import cache_key

from .cache import MeasurementCache

log = logging.getLogger(__name__)

__all__ = ["COLUMNS", "STUDIES", "TARGETS", "EFFECT_VARIANTS", "run_study", "collision_errors",
           "drag_measurement", "windowed_intervals", "effect_timings", "cheapest", "DRAG_PRESETS",
           "DRAG_DT_FRACTIONS", "stable_fraction", "drag_dt_rows", "JOINT_STUDIES", "MPI_RANKS", "window_measurements",
           "unpaired_size_rows"]

COLUMNS = ["study", "engine", "knob", "setting", "knob_value", "quantity", "value", "error", "reference",
           "wall_time", "steps", "particles", "pairs", "notes", "difference", "difference_ci", "verdict", "paired",
           "branches", "wall_per_sim_s", "cpu_per_sim_s", "cost_ratio", "cost_ratio_hi"]
#: the presets a cost study's drag rows run on (``--preset``)
DRAG_PRESETS = ("ci-tiny", "paper-half", "paper")

#: target error per quantity for the "cheapest setting" summary
TARGETS = {"peak_force": 1e-2, "max_overlap": 1e-2, "contact_time": 1e-2, "restitution_elastic": 1e-3,
           "restitution_damped": 1e-3, "mean_drag": 2e-2, "drag_interval": 2e-2, "kappa": 2e-2, "fit_slope": 5e-2}

PAPER = dict(**PAPER_TABLE1.elastic(), radius=PAPER_TABLE1.grain_radius, speed=0.5)
STUDIES = ("dt", "precision", "stiffness", "size", "drag-size", "effects", "engines", "mpi")
#: studies that price every engine in one run of paired branches (round robin): run_study calls their runner once
JOINT_STUDIES = ("engines", "mpi")
DRAG_SOFTENING = (1, 10, 30)


def precisions_of(engine: str) -> tuple[str, ...]:
    """The precision builds engine ``engine`` states (``adapters.base.EngineConventions.precisions``)."""
    from adapters.base import engine_conventions
    from adapters.factory import engine_class

    return engine_conventions(engine_class(engine)).precisions


def _run_cached(cache: MeasurementCache, work: Path, kind: str, scene: Scene, engine_name: str, measure,
                precision: str | None = None, options: dict | None = None, measured: dict | None = None) -> dict:
    """Run ``scene`` once (cached): ``measure(result) -> dict`` plus wall_time, steps, particles, pairs.

    The key is :func:`cache_key` of ``kind``, the engine's identity, the scene's content hash and
    ``measured`` (whatever else shapes the numbers ``measure`` returns, e.g. the closed form it compares to).
    """
    from adapters.factory import batch_engine

    options = dict(options or {})
    # the closest realizable contact model, no progress bar (adapters.factory.batch_options)
    engine = batch_engine(engine_name, precision=precision, **options)
    info = engine.info()
    if not info.available:
        from adapters.errors import EngineUnavailable
        raise EngineUnavailable(f"{engine_name}: {info.reason}")
    key = cache_key(kind, engine.identity(), scene=scene.content_hash, measured=measured or {})
    hit = cache.get(key)
    if hit is not None:
        return hit
    from adapters.base import cpu_seconds

    workdir = work / key
    if workdir.exists():
        shutil.rmtree(workdir)
    start = time.perf_counter()
    cpu0 = cpu_seconds()
    result = engine.run(scene, workdir)
    elapsed = time.perf_counter() - start
    cpu = cpu_seconds() - cpu0
    expected = scene.n_steps // scene.sample_every
    if len(result.timeseries) != expected or result.metadata.get("complete") is False:
        from adapters.errors import EngineError
        raise EngineError(f"{engine_name}: run incomplete: {len(result.timeseries)} of {expected} samples", workdir)
    out = dict(measure(result))
    out.update(wall_time=float(result.metadata.get("wall_time") or elapsed), steps=int(scene.n_steps),
               particles=int(scene.particles.count), pairs=result.metadata.get("pairs"),
               rebuilds=result.metadata.get("neighbour_rebuilds"), version=info.version, cpu_time=cpu,
               simulated_time=float(scene.n_steps * scene.dt))
    shutil.rmtree(workdir, ignore_errors=True)
    return cache.put(key, out)


# ------------------------------------------------------------------------------------------- collisions
def collision_errors(spec: CollisionSpec, timeseries: pd.DataFrame, scene: Scene, truth=None) -> dict:
    """Measured collision quantities and their errors against the closed form (``truth``: another spec's
    Hertz result, e.g. the unsoftened material; default the spec's own)."""
    out = analyse_collision(spec, scene, timeseries)
    h = (truth or spec).hertz()
    res = {"peak_force": out.peak_force, "max_overlap": out.max_overlap, "contact_time": out.contact_time,
           "restitution": out.restitution}
    if spec.restitution == 1.0:
        res["err_peak_force"] = abs(out.peak_force / h.peak_force - 1)
        res["err_max_overlap"] = abs(out.max_overlap / h.max_overlap - 1)
        res["err_contact_time"] = abs(out.contact_time / h.contact_time - 1)
    res["err_restitution"] = abs(out.restitution - spec.restitution)
    return res


def _collision_rows(study, engine, knob, setting, value, spec, meas, notes="", reference=None) -> list[dict]:
    rows = []
    common = dict(study=study, engine=engine, knob=knob, setting=setting, knob_value=value,
                  wall_time=meas["wall_time"], steps=meas["steps"], particles=meas["particles"],
                  pairs=meas.get("pairs"), notes=notes)
    if spec.restitution == 1.0:
        for q in ("peak_force", "max_overlap", "contact_time"):
            rows.append({**common, "quantity": q, "value": meas[q], "error": meas[f"err_{q}"],
                         "reference": reference or "Hertz closed form (relative error)"})
        rows.append({**common, "quantity": "restitution_elastic", "value": meas["restitution"],
                     "error": meas["err_restitution"], "reference": "e = 1 (absolute error)"})
    else:
        rows.append({**common, "quantity": "restitution_damped", "value": meas["restitution"],
                     "error": meas["err_restitution"], "reference": f"e = {spec.restitution} target (absolute error)"})
    return rows


def _collision(cache, work, spec: CollisionSpec, engine: str, precision=None, truth=None, options=None) -> dict:
    scene = collision_scene(spec)
    return _run_cached(cache, work, "collision", scene, engine,
                       lambda r: collision_errors(spec, r.timeseries, scene, truth), precision, options,
                       measured={"spec": dataclasses.asdict(spec),
                                 "truth": dataclasses.asdict(truth) if truth is not None else None})


# ------------------------------------------------------------------------------------------- drag
def _bed(setup, cache_dir: Path):
    from validation.drag.bed import prepare_bed

    return prepare_bed(setup, cache_dir)


def drag_measurement(timeseries: pd.DataFrame, intruder: int, setup) -> dict:
    """Mean drag and its 95 % interval (block averaging) after the transient, as plain numbers."""
    from validation.drag.measure import measure_run

    m = measure_run(timeseries, intruder, t_start=setup.settle_time, intruder_radius=setup.intruder_radius,
                    speed=setup.speed, grain_radius=setup.grain_radius, density=setup.density, gravity=setup.gravity)
    return {"mean_drag": m.mean_force, "ci95": m.mean_force_ci, "samples": m.samples, "window": m.window,
            "contacts": m.contacts, "contacts_ci": m.contacts_ci, "coordination": m.coordination, "kappa": m.kappa}


def _drag(cache, work, bed_dir: Path, setup, engine: str, dt: float | None = None, precision=None,
          options=None) -> dict:
    from validation.drag.bed import drag_scene

    bed = _bed(setup, bed_dir)
    scene = drag_scene(bed, setup)
    if dt is not None and dt != scene.dt:
        scene = scene.with_changes(dt=dt, allow_unstable_dt=True)
    keep_ts = {}

    def measure(result):
        d = drag_measurement(result.timeseries, bed.intruder, setup)
        keep_ts["ts"] = result.timeseries
        return {**d, "drag_series": (-result.timeseries[f"fx_{bed.intruder}"]).tolist(),
                "time_series": result.timeseries["time"].tolist()}

    return _run_cached(cache, work, "drag", scene, engine, measure, precision, options,
                       measured={"setup": dataclasses.asdict(setup), "intruder": bed.intruder})


def _drag_setup(quick: bool, preset_name: str = "ci-tiny", **changes):
    """The drag rows' set-up: ``preset_name`` (:data:`DRAG_PRESETS`); ci-tiny runs 0.07 s (``quick``) or 0.22 s
    for its unpaired runs, a paper preset its own duration."""
    from validation.drag.presets import preset

    if preset_name not in DRAG_PRESETS:
        raise ValueError(f"preset = {preset_name!r}: allowed: {', '.join(DRAG_PRESETS)}")
    base = ({"total_time": 0.07} if quick else {"total_time": 0.22}) if preset_name == "ci-tiny" else {}
    return preset(preset_name, **{**base, **changes})


def _branch_plan(setup):
    """The preset's branch plan (validation/drag/branches.py ``PRESET_BRANCHES``; the paper presets: 8 points
    over 1 m of travel, the default BranchPlan)."""
    from validation.drag.branches import PRESET_BRANCHES, BranchPlan

    return PRESET_BRANCHES.get(setup.name, BranchPlan())


def _priced(study: str, setup, bed_dir: Path, work: Path, cache, settings, options=None, notes: str = "",
            tag: str = ""):
    """The paired rows of ``settings`` (the first the reference) on the preset's bed (drag_cost.price_settings);
    ``tag`` names the work directory of one of a study's several price lists."""
    from .drag_cost import price_settings, priced_rows

    priced = price_settings(setup, bed_dir, work / f"priced-{study}{tag}", settings, _branch_plan(setup), cache,
                            timeout=(options or {}).get("timeout"))
    return priced_rows(study, priced, setup, notes)


def _reference_row(study, engine, knob, setting, value, ref) -> dict:
    """The unpaired study's reference run as a priced row (difference 0 ± 0): the price list's cheapest is
    never worse than the reference, and its cost is in the same columns."""
    sim = ref.get("simulated_time") or math.nan
    return dict(study=study, engine=engine, knob=knob, setting=setting, knob_value=value, quantity="mean_drag",
                value=ref["mean_drag"], error=0.0, difference=0.0, difference_ci=0.0, paired=False, branches=0,
                verdict="reference", reference=f"{ref['label']} (the study's reference setting)",
                wall_time=ref["wall_time"], steps=ref["steps"], particles=ref["particles"], pairs=ref.get("pairs"),
                wall_per_sim_s=ref["wall_time"] / sim, cpu_per_sim_s=(ref.get("cpu_time") or math.nan) / sim,
                cost_ratio=1.0, cost_ratio_hi=1.0, notes=f"this run ±{ref['ci95'] / ref['mean_drag']:.2%}" if ref["mean_drag"] else "")


def _drag_rows(study, engine, knob, setting, value, meas, ref, notes="") -> list[dict]:
    """Unpaired rows of one independent run against the reference run: mean drag, and n and κ where measured,
    each with the relative difference and its first-order interval (drag_cost.unpaired_difference); cost per
    simulated second from the run's own wall and CPU time."""
    from validation.drag.analysis import pair_verdict

    from .drag_cost import unpaired_difference, unpaired_verdict

    sim = meas.get("simulated_time") or math.nan
    cost = dict(wall_per_sim_s=meas["wall_time"] / sim, cpu_per_sim_s=(meas.get("cpu_time") or math.nan) / sim,
                cost_ratio=((meas.get("cpu_time") or math.nan) / sim) / ((ref.get("cpu_time") or math.nan)
                                                                         / (ref.get("simulated_time") or math.nan)),
                cost_ratio_hi=math.nan)          # one run each: no interval on the cost ratio
    rows = []
    for q, ci_key in (("mean_drag", "ci95"), ("contacts", "contacts_ci"), ("kappa", None)):
        if meas.get(q) is None or ref.get(q) is None:
            continue
        d, dci = unpaired_difference(meas[q], meas.get(ci_key, math.nan) if ci_key else math.nan, ref[q],
                                     ref.get(ci_key, math.nan) if ci_key else math.nan)
        rel_ci = f"; reference 95 % interval ±{ref[ci_key] / ref[q]:.2%}" if ci_key and ref[q] else ""
        rows.append(dict(study=study, engine=engine, knob=knob, setting=setting, knob_value=value, quantity=q,
                         value=meas[q], error=abs(d), difference=d, difference_ci=dci, paired=False, branches=0,
                         verdict=unpaired_verdict(meas[q], meas.get(ci_key, math.nan) if ci_key else math.nan,
                                                  ref[q], ref.get(ci_key, math.nan) if ci_key else math.nan),
                         reference=f"{ref['label']} (unpaired relative difference{rel_ci})",
                         wall_time=meas["wall_time"], steps=meas["steps"], particles=meas["particles"],
                         pairs=meas.get("pairs"), **cost,
                         notes=f"unpaired: independent runs; {notes}" + (f"; this run ±{meas[ci_key] / meas[q]:.2%}"
                                                                         if ci_key and meas[q] else "")))
    return rows


# ------------------------------------------------------------------------------------------- studies
def study_dt(engines, cache, work, bed_dir, quick: bool, options=None, preset: str = "ci-tiny") -> list[dict]:
    rows = []
    base = CollisionSpec(**PAPER)
    tc = base.hertz().contact_time
    probe = collision_scene(base)
    bounds = {"rayleigh": probe.rayleigh_time_step, "pwave": probe.stability_time_step}
    fractions = {"rayleigh": (0.05, 0.1, 0.2, 0.4, 0.8) if not quick else (0.1, 0.4),
                 "pwave": (0.5, 1.0, 2.0, 4.0) if not quick else (1.0, 4.0)}
    for engine in engines:
        for bound, fracs in fractions.items():
            for f in fracs:
                dt = f * bounds[bound]
                for e in (1.0, 0.5):
                    spec = dataclasses.replace(base, restitution=e, dt=dt)
                    meas = _collision(cache, work, spec, engine, options=options)
                    rows += _collision_rows("dt", engine, f"dt/{bound}", f"{f:g} x {bound}", dt, spec, meas,
                                            notes=f"{tc / dt:.1f} steps per contact")
    if "reference" in engines:
        rows += drag_dt_rows(cache, work, bed_dir, quick, options, preset)
    return rows


#: Δt fractions of the Rayleigh time priced in mean drag (the first, the most conservative, is the reference),
#: beside the preset's own Δt (1e-5 s = 0.049 of the Rayleigh time of the paper grains) and the stable limit
DRAG_DT_FRACTIONS = {True: (0.025, 0.1, 0.2), False: (0.025, 0.1, 0.2, 0.3, 0.4)}


def stable_fraction(cache, work, options=None) -> float:
    """The largest stable Δt over the Rayleigh time of the reference engine on the stability finder's
    ``intruder`` case (validation/studies/stability.py, cached): the upper end of the Δt knob."""
    from .stability import CASES, critical_time_step

    res = critical_time_step(CASES["intruder"], "reference", Path(work) / "stability", cache=cache,
                             options={k: v for k, v in (options or {}).items() if k != "timeout"})
    if res.critical_dt is None:
        raise ValueError("stability finder: no stable dt found on the intruder case (reference engine)")
    return res.critical_dt / res.rayleigh_dt


def drag_dt_rows(cache, work, bed_dir, quick: bool, options=None, preset: str = "ci-tiny") -> list[dict]:
    """Mean drag against Δt by paired branches (reference engine, carried springs), the steps per contact
    at the intruder's speed in each row's notes."""
    from validation.drag.bed import drag_scene

    from .drag_cost import dt_settings, steps_per_contact

    setup = _drag_setup(quick, preset)
    scene = drag_scene(_bed(setup, bed_dir), setup)
    limit = stable_fraction(cache, work, options)
    settings = dt_settings(scene, setup.sample_interval, DRAG_DT_FRACTIONS[bool(quick)], limit)
    settings = [dataclasses.replace(
        s, notes=f"{s.notes}; {steps_per_contact(scene, setup.speed, setup.intruder_radius, s.value):.0f} steps per "
                 f"contact at {setup.speed:g} m/s; stable limit {limit:.3g} x Rayleigh (intruder case)")
        for s in settings]
    return _priced("dt", setup, bed_dir, work, cache, settings, options)


def study_precision(engines, cache, work, bed_dir, quick: bool, options=None, preset: str = "ci-tiny") -> list[dict]:
    rows = []
    for engine in engines:
        precisions = precisions_of(engine)
        if len(precisions) < 2:
            log.info("precision: %s has one precision build (%s); skipped", engine, ", ".join(precisions))
            continue
        available = _available_precisions(engine)
        for e in (1.0, 0.5):
            spec = CollisionSpec(**PAPER, restitution=e, steps_per_contact=200.0)
            meas = {p: _collision(cache, work, spec, engine, precision=p, options=options)
                    for p in precisions if p in available}
            best = _most_precise(engine, list(meas))
            for p, m in meas.items():
                rows += _collision_rows("precision", engine, "precision", p, _bits(p), spec, m, notes="t_c/200")
                if best is not None and p != best:
                    key = "restitution"
                    rows.append(dict(study="precision", engine=engine, knob="precision", setting=p, knob_value=_bits(p),
                                     quantity=f"roundoff_{'elastic' if e == 1 else 'damped'}", value=m[key],
                                     error=abs(m[key] - meas[best][key]),
                                     reference=f"{engine} {best} at the same dt (absolute difference in e)",
                                     wall_time=m["wall_time"], steps=m["steps"], particles=m["particles"],
                                     pairs=m.get("pairs"), notes="round-off alone"))
    if "reference" in engines:
        from .drag_cost import precision_settings

        rows += _priced("precision", _drag_setup(True, preset), bed_dir, work, cache, precision_settings(), options)
    return rows


def _available_precisions(engine: str) -> tuple[str, ...]:
    """The precision builds the engine finds installed (EngineInfo.precisions)."""
    from adapters import get_engine
    return get_engine(engine).info().precisions or ("double",)


def _bits(precision: str) -> int:
    """Mantissa bits of each precision build."""
    return {"float32": 24, "float64": 53, "double": 53, "longdouble": 64, "float128": 113, "mpfr150": 150}[precision]


def _most_precise(engine: str, available: list[str]) -> str | None:
    return max(available, key=_bits) if available else None


def study_stiffness(engines, cache, work, bed_dir, quick: bool, options=None, preset: str = "ci-tiny") -> list[dict]:
    rows = []
    softening = (1, 10, 100)
    for engine in engines:
        for e in (1.0, 0.5):
            true = CollisionSpec(**PAPER, restitution=e, steps_per_contact=100.0)
            for s in softening:
                spec = dataclasses.replace(true, young=true.young / s)     # steps per contact fixed: dt ∝ E^{-2/5}
                meas = _collision(cache, work, spec, engine, truth=true, options=options)
                rows += _collision_rows("stiffness", engine, "E/E0", f"E/{s}", 1.0 / s, spec, meas,
                                        notes=f"dt = {spec.time_step:.3g} s (x{s ** 0.4:.2f})",
                                        reference="Hertz closed form at the true E (relative error)")
    setup0 = _drag_setup(quick, preset)
    # E/100 beds settle with overlaps of ~7 % r (static overlap ∝ E^{-2/3}), above the 5 % the bed builder
    # allows, so the drag part softens to E/10 and E/30 only
    for engine in engines:
        runs = {}
        for s in DRAG_SOFTENING:
            setup = setup0.with_(young=setup0.young / s, dt=setup0.dt * s ** 0.4).validate()
            runs[s] = _drag(cache, work, bed_dir, setup, engine, options=options)
        ref = {**runs[1], "label": f"{engine} {setup0.name} at the true E"}
        rows.append(_reference_row("stiffness", engine, "E/E0", "E/1", 1.0, ref))
        for s in DRAG_SOFTENING[1:]:
            rows += _drag_rows("stiffness", engine, "E/E0", f"E/{s}", 1.0 / s, runs[s], ref,
                               notes=f"own settled bed, dt x{s ** 0.4:.2f}")
    return rows


def windowed_intervals(time: np.ndarray, drag: np.ndarray, t_start: float, windows) -> list[dict]:
    """For each window T: mean drag over (t_start, t_start + T] and its 95 % half-width (block averaging)."""
    from validation.drag.measure import block_average

    time, drag = np.asarray(time, float), np.asarray(drag, float)
    out = []
    for w in windows:
        keep = (time > t_start) & (time <= t_start + w + 1e-12)
        if np.count_nonzero(keep) < 8:
            continue
        est = block_average(drag[keep])
        out.append({"window": float(w), "mean": est.mean, "ci95": est.ci95, "samples": int(np.count_nonzero(keep)),
                    "converged": est.converged})
    return out


def study_size(engines, cache, work, bed_dir, quick: bool, options=None, preset: str = "ci-tiny") -> list[dict]:
    rows = []
    # run length per box: both to 0.52 s (T up to 0.5 s); the 0.6 m box ran stable once ci-tiny's intruder sat
    # 2 grain diameters above the frozen base (DragSetup.base_clearance: at 1 it crushed a grain, t = 0.27 s)
    totals = {0.4: 0.22} if quick else {0.4: 0.52, 0.6: 0.52}
    for engine in engines:
        cuts = {}
        for box, total in totals.items():
            setup = _drag_setup(quick, total_time=total, box_x=box, box_y=box)     # ci-tiny boxes (module doc)
            meas = _drag(cache, work, bed_dir, setup, engine, options=options)
            t = np.asarray(meas["time_series"])
            windows = [w for w in (0.025, 0.05, 0.1, 0.2, 0.5) if w <= setup.average_time + 1e-9]
            per_step = meas["wall_time"] / meas["steps"]
            for iv in windows_intervals(t, np.asarray(meas["drag_series"]), setup.settle_time, windows):
                steps = int(round((setup.settle_time + iv["window"]) / setup.dt))
                rows.append(dict(study="size", engine=engine, knob="window", setting=f"box {box:g} m, T = {iv['window']:g} s",
                                 knob_value=iv["window"], quantity="drag_interval", value=iv["mean"],
                                 error=iv["ci95"] / abs(iv["mean"]) if iv["mean"] else math.nan,
                                 reference="95 % half-width / mean drag (block averaging)",
                                 wall_time=per_step * steps, steps=steps, particles=meas["particles"],
                                 pairs=meas.get("pairs"), wall_per_sim_s=per_step / setup.dt,
                                 cpu_per_sim_s=(meas.get("cpu_time") or math.nan) / meas["steps"] / setup.dt,
                                 paired=False,
                                 notes=f"box {box:g} m; {iv['samples']} samples; blocking "
                                       f"{'converged' if iv['converged'] else 'not converged (interval a lower bound)'}; "
                                       "wall time pro rata of one long run"))
            cuts[box] = window_measurements(meas, setup, windows)
        rows += unpaired_size_rows(engine, cuts)
    return rows


def window_measurements(meas: dict, setup, windows) -> dict[float, dict]:
    """{T: the measurement of mean drag over the averaging window T} cut from one run ``meas`` (``_drag``):
    mean and 95 % half-width by block averaging (:func:`windowed_intervals`), and the wall and CPU time of a
    run to the end of that window, pro rata of the run's (a run is deterministic: a shorter run is the long
    one's beginning, bit for bit)."""
    per_step = meas["wall_time"] / meas["steps"]
    cpu_per_step = (meas.get("cpu_time") or math.nan) / meas["steps"]
    out = {}
    for iv in windowed_intervals(np.asarray(meas["time_series"]), np.asarray(meas["drag_series"]), setup.settle_time,
                                 windows):
        steps = int(round((setup.settle_time + iv["window"]) / setup.dt))
        out[iv["window"]] = {"mean_drag": iv["mean"], "ci95": iv["ci95"], "wall_time": per_step * steps,
                             "cpu_time": cpu_per_step * steps, "steps": steps, "particles": meas["particles"],
                             "pairs": meas.get("pairs"), "simulated_time": steps * setup.dt,
                             "converged": iv["converged"]}
    return out


def unpaired_size_rows(engine: str, cuts: dict[float, dict[float, dict]]) -> list[dict]:
    """The unpaired price rows of the averaging window and the bed size (``cuts``: {box: {T: measurement}},
    :func:`window_measurements`) against one reference, the largest box at its longest window: each shorter
    window of that box, and each smaller box at the same window, by :func:`_drag_rows` (the first-order
    interval of two independent means, labelled unpaired).  A window's cost is its run's CPU and wall time
    per simulated second *of the reference's run*, so that the price list ranks what the shorter run saves.
    The window rows are cut from one run, so their two means overlap: the interval of two independent means
    is an upper bound there (nested means of a stationary series: Var(a − b) = Var(a) − Var(b) to first order)."""
    if not cuts or not cuts[max(cuts)]:
        return []
    big = max(cuts)
    t_ref = max(cuts[big])
    ref = {**cuts[big][t_ref], "label": f"{engine} box {big:g} m, T = {t_ref:g} s"}
    rows = [_reference_row("size", engine, "window", f"box {big:g} m, T = {t_ref:g} s", t_ref, ref)]
    for t, m in sorted(cuts[big].items()):
        if t != t_ref:
            rows += _drag_rows("size", engine, "window", f"box {big:g} m, T = {t:g} s", t,
                               {**m, "simulated_time": ref["simulated_time"]}, ref,
                               notes=f"window cut from the reference's run; cost per simulated second of the "
                                     f"reference's {ref['simulated_time']:g} s run")
    for box in sorted(b for b in cuts if b != big):
        if t_ref in cuts[box]:
            rows += _drag_rows("size", engine, "box", f"box {box:g} m, T = {t_ref:g} s", box, cuts[box][t_ref], ref,
                               notes=f"its own settled bed ({box:g} m box)")
    return rows


windows_intervals = windowed_intervals


#: effect variants of the effects study: the effects each drops (a variant also may set the neighbour skin)
EFFECT_VARIANTS = {"all effects": (), "no friction history": ("friction", "tangential_damping"),
                   "no damping": ("normal_damping", "tangential_damping"), "no rotation": ("rotation",)}


def effect_timings(scene: Scene, steps: int, variants: dict[str, dict], repeats: int = 3) -> dict[str, dict]:
    """Wall time per step of ``scene`` on the reference engine for each variant.

    A variant is ``{"drop": (effect names...), "skin": m}``: the System is the adapter's
    ``system_from_scene`` with those effects switched off (friction off: no tangential spring history and
    μ = 0; damping off: α = 0; rotation off: no rotational degrees of freedom) and the given neighbour skin.
    Each variant is compiled and warmed up on 10 steps first, so compile time is excluded; then every variant
    runs ``repeats`` times, round robin, and the fastest run counts (the usual estimator on a shared machine).
    """
    from adapters.reference import system_from_scene
    from adapters.scene import Effect
    from reference_engine.simulation import simulate

    def build(variant):
        drop = {Effect(e) for e in variant.get("drop", ())}
        return system_from_scene(scene, skin=variant.get("skin"), effects=scene.effects - drop)

    bodies = scene.recording.bodies
    b = bodies[0]
    for variant in variants.values():
        simulate(build(variant), 10, sample_every=10, record_ke=False, record_coordination=False,
                 progress=False)       # compile + warm up
    out: dict[str, dict] = {}
    for _ in range(repeats):          # round robin, so that load on a shared machine hits every variant alike
        for name, variant in variants.items():
            rows, _, stats = simulate(build(variant), steps, sample_every=scene.sample_every, bodies=bodies,
                                      record_ke=False, record_coordination=False, progress=False)
            entry = {"wall_per_step": stats["wall_time"] / steps, "wall_time": stats["wall_time"],
                     "steps": steps, "pairs": stats["pairs"], "rebuilds": stats["rebuilds"],
                     "mean_drag": float(-np.mean([r[f"fx_{b}"] for r in rows[len(rows) // 4:]])),
                     "particles": int(scene.particles.count), "repeats": repeats}
            if name not in out or entry["wall_time"] < out[name]["wall_time"]:
                out[name] = entry
    return out


def study_effects(engines, cache, work, bed_dir, quick: bool, options=None, preset: str = "ci-tiny") -> list[dict]:
    from adapters.factory import batch_engine
    from validation.drag.bed import drag_scene

    if "reference" not in engines:
        log.info("effects: the effect switches exist on the reference engine only; skipped for %s", engines)
        return []
    setup = _drag_setup(True)
    bed = _bed(setup, bed_dir)
    scene = drag_scene(bed, setup)
    r_med = float(np.median(scene.particles.radii))
    steps, repeats = (300, 2) if quick else (3000, 3)
    variants = {name: {"drop": drop} for name, drop in EFFECT_VARIANTS.items()}
    for f in (0.05, 0.1, 0.2, 0.4, 0.8):
        variants[f"skin {f:g} r"] = {"skin": f * r_med}
    key = cache_key("effects", batch_engine("reference").identity(), scene=scene.content_hash, steps=steps,
                    variants=variants, repeats=repeats)
    timings = cache.get(key) or cache.put(key, effect_timings(scene, steps, variants, repeats=repeats))
    base = timings["all effects"]
    rows = []
    for name, t in timings.items():
        err = abs(t["mean_drag"] / base["mean_drag"] - 1) if base["mean_drag"] else math.nan
        rows.append(dict(study="effects", engine="reference", knob="effect" if not name.startswith("skin") else "skin",
                         setting=name, knob_value=variants[name].get("skin", math.nan),
                         quantity="wall_per_step", value=t["wall_per_step"], error=err,
                         reference="mean drag change vs all effects (relative; skin must give 0)",
                         wall_time=t["wall_time"], steps=t["steps"], particles=t["particles"], pairs=t["pairs"],
                         notes=f"{t['rebuilds']} neighbour rebuilds; {t['pairs']} pairs listed; "
                               f"{t['wall_per_step'] * 1e6:.1f} us/step"))
    from .drag_cost import effect_settings

    dsetup = _drag_setup(True, preset)
    dscene = drag_scene(_bed(dsetup, bed_dir), dsetup)
    # --quick leaves out the 2-thread setting: on a loaded machine (more runnable processes than cores) the
    # reference engine's 2-thread kernel of this 423-grain bed ran 35-800x slower than one thread (ci-tiny,
    # measured beside other test runs on 2 cores), so its price is measured by the full study only
    rows += _priced("effects", dsetup, bed_dir, work, cache,
                    effect_settings(dscene, control_friction=dsetup.friction_angle + 1.0,
                                    threads=() if quick else (2,)), options)
    return rows


def study_engines(engines, cache, work, bed_dir, quick: bool, options=None, preset: str = "ci-tiny") -> list[dict]:
    """The ``engines`` study: the cost of the same answer in each engine, by paired branches on one chain
    (drag_cost.engine_settings: each engine against the reference engine running the model it realizes,
    reset-then-skip), every engine of ``engines`` in one round robin; an engine not installed is a row
    "not available: <reason>".  ``options["mpi_ranks"]``: ranks for the engines that take them."""
    from validation.drag.bed import drag_scene

    from .drag_cost import engine_settings

    if not [e for e in engines if e != "reference"]:
        raise ValueError(f"engines = {','.join(engines)}: the engines study needs an engine beside the reference "
                         "(e.g. --engines reference,liggghts)")
    setup = _drag_setup(True, preset)
    scene = drag_scene(_bed(setup, bed_dir), setup)
    return _priced("engines", setup, bed_dir, work, cache,
                   engine_settings(scene, engines, mpi=(options or {}).get("mpi_ranks")), options)


#: MPI ranks of the ``mpi`` study (the first the reference)
MPI_RANKS = (1, 2)


def study_mpi(engines, cache, work, bed_dir, quick: bool, options=None, preset: str = "ci-tiny",
              ranks=MPI_RANKS) -> list[dict]:
    """The ``mpi`` study: each engine of ``engines`` that takes MPI ranks at each of ``ranks``, paired against
    its first (drag_cost.mpi_settings, round-off only: the ratio), one chain per engine; an engine not
    installed is a row "not available: <reason>"; the machine's load is in each row's notes (two ranks on
    a loaded two-core machine wait for each other)."""
    from adapters.factory import accepted_options

    from .drag_cost import mpi_settings

    takes = [e for e in engines if "mpi_ranks" in accepted_options(e)]
    if not takes:
        raise ValueError(f"engines = {','.join(engines)}: the mpi study needs an engine that takes MPI ranks "
                         "(liggghts, lammps)")
    setup = _drag_setup(True, preset)
    rows = []
    for engine in engines:
        if "mpi_ranks" not in accepted_options(engine):
            log.info("mpi: %s takes no MPI ranks; skipped", engine)
            continue
        settings = mpi_settings(engine, ranks)
        if settings[0].unavailable:
            rows += [dict(study="mpi", engine=engine, knob=s.knob, setting=s.label, knob_value=s.value,
                          quantity="mean_drag", verdict=s.unavailable, paired=True, branches=0,
                          notes=s.notes) for s in settings]
            continue
        rows += _priced("mpi", setup, bed_dir, work, cache, settings, options, tag=f"-{engine}")
    return rows


def study_drag_size(engines, cache, work, bed_dir, quick: bool, options=None, preset: str = "ci-tiny") -> list[dict]:
    """The ``drag-size`` study (module doc): one drag sweep per bed, then
    :func:`validation.drag.finite_size.size_rows` (its beds are its own: ``preset`` is not used)."""
    from adapters.errors import EngineError
    from validation.drag import finite_size as fs
    from validation.drag.presets import speed_for_froude
    from validation.drag.sweep import grid, run_sweep

    names = []
    for name in fs.SIZE_BEDS:
        why = fs.size_point_refused(name)
        if why:
            log.warning("drag-size: %s cannot run R = %g m, θ = %g°: %s; skipped", name, fs.SIZE_RADIUS,
                        fs.SIZE_FRICTION, why)
        else:
            names.append(name)
    if not names:
        raise ValueError(f"drag-size: no bed of {', '.join(fs.SIZE_BEDS)} holds R = {fs.SIZE_RADIUS:g} m "
                         "(each preset refuses it; see the warnings)")
    names = names[:1] if quick else names
    rows = []
    for engine in engines:
        found = []
        for name in names:
            base = fs.SIZE_BEDS[name]
            speeds = [speed_for_froude(fr, fs.SIZE_RADIUS, base.gravity) for fr in fs.SIZE_FROUDE]
            setups = grid(base, [fs.SIZE_RADIUS], speeds, [fs.SIZE_FRICTION])
            res = run_sweep(setups, [engine], Path(bed_dir).parent / "drag-size" / name, workers=0,
                            cache_dir=bed_dir, like_for_like=False, timeout=(options or {}).get("timeout"))
            for f in res.failed:
                log.warning("drag-size: %s on %s, v = %g failed: %s", engine, name, f["speed"], f["error"].splitlines()[0])
            found += res.rows
        beds = fs.size_beds(found, names=names)
        if not any(beds.values()):
            raise EngineError(f"{engine}: every drag-size run failed")
        rows += fs.size_rows(engine, beds)
    return rows


_RUNNERS = {"dt": study_dt, "precision": study_precision, "stiffness": study_stiffness, "size": study_size,
            "drag-size": study_drag_size, "effects": study_effects, "engines": study_engines, "mpi": study_mpi}


def run_study(name: str, engines, out: str | Path, quick: bool = False, on_record=None,
              engine_options: dict | None = None, preset: str = "ci-tiny") -> pd.DataFrame:
    """Run one study on ``engines``; return the tidy table (also cached run by run under ``out/cache``).

    ``on_record(row)`` gets each row as soon as its engine's part of the study has run (the engines' parts are
    independent: each engine is measured against its own converged or most precise run).  An engine that
    fails (unavailable, a failed or timed-out run, a scene it cannot hold) is recorded in
    ``frame.attrs["failures"]`` (study, engine, error type, one-line message) and the study goes on with the
    other engines.  ``engine_options``: factory options for every engine run beside the study's own (e.g.
    ``timeout``; an engine gets those it takes), which do not change the cached results' keys.
    """
    from adapters.errors import EngineError, EngineUnavailable, SceneNotSupported, UnrealizableOption
    from adapters.factory import accepted_options

    if name not in _RUNNERS:
        raise ValueError(f"study = {name!r}: allowed: {', '.join(STUDIES)}")
    if preset not in DRAG_PRESETS:
        raise ValueError(f"preset = {preset!r}: allowed: {', '.join(DRAG_PRESETS)}")
    out = Path(out)
    cache = MeasurementCache(out / "cache" / "measurements")
    work = out / "work"
    rows, failures = [], []
    # a joint study prices every engine in one round robin (an engine that fails there is a row of its own)
    groups = [list(engines)] if name in JOINT_STUDIES else [[e] for e in engines]
    for group in groups:
        engine = ",".join(group)
        try:
            options = {k: v for k, v in (engine_options or {}).items() if any(k in accepted_options(e) for e in group)}
            part = pd.DataFrame(_RUNNERS[name](group, cache, work, out / "cache", quick, options, preset=preset),
                                columns=COLUMNS)
        except (EngineError, EngineUnavailable, SceneNotSupported, UnrealizableOption) as exc:
            first = str(exc).splitlines()[0]
            log.warning("cost study %s: %s failed (%s: %s); going on with the other engines", name, engine,
                        type(exc).__name__, first)
            failures.append({"study": name, "engine": engine, "error_type": type(exc).__name__, "error": first})
            continue
        rows += part.to_dict(orient="records")
        for row in part.to_dict(orient="records") if on_record else ():
            on_record(row)
    frame = pd.DataFrame(rows, columns=COLUMNS)
    frame.attrs["failures"] = failures
    return frame


#: studies whose knob changes the number of steps at a fixed cost per step: ranked by particle-steps (wall
#: times of sub-second runs are dominated by process start-up and by the load on a shared machine)
RANK_BY_WORK = ("dt", "stiffness", "size", "drag-size")


def cheapest(frame: pd.DataFrame, targets: dict | None = None) -> pd.DataFrame:
    """Per (study, engine, quantity): the cheapest setting whose error meets the target.

    Cheapest: fewest particle-steps for the studies in :data:`RANK_BY_WORK`, least wall time otherwise.
    ``resolved`` is False where the reference's own 95 % interval is wider than the target (the noted
    ``reference 95 % interval ±x %`` of a drag reference): the comparison cannot resolve the target there.

    Mean-drag rows priced with an interval (``paired`` set: paired branches or unpaired runs) follow the price
    list's rule instead (:func:`validation.studies.drag_cost.cheapest_within`): per study and engine, for
    ±0.5 % and ±1 %, the setting of least CPU per simulated second whose whole 95 % interval lies inside the
    band (``error``: |Δ| + its half-width, ``wall_time``: wall seconds per simulated second).
    """
    from .drag_cost import cheapest_within, priced_drag_rows

    targets = {**TARGETS, **(targets or {})}
    out = []
    # every row priced with an interval (mean drag and its n, Z, κ) leaves the per-quantity rule: the drag is
    # ranked by the interval rule below, n, Z and κ are reported beside it
    priced = priced_drag_rows(frame, quantity=None)
    rest = frame.drop(index=priced.index) if len(priced) else frame
    for (study, engine, quantity), g in rest.groupby(["study", "engine", "quantity"], sort=True):
        target = targets.get(quantity)
        if quantity.startswith("roundoff"):
            target = 1e-6
        if target is None:
            continue
        g = g.assign(work=g["steps"].astype(float) * g["particles"].astype(float))
        # softening: at equal steps per collision, the softer material is cheaper in a bed of fixed duration
        order = (["work", "knob_value", "wall_time"] if study == "stiffness" else
                 ["work", "wall_time"] if study in RANK_BY_WORK else ["wall_time"])
        ok = g[g["error"].astype(float) <= target].sort_values(order)
        best = ok.iloc[0] if len(ok) else None
        ref_ci = _reference_interval(str(g["reference"].iloc[0]))
        out.append({"study": study, "engine": engine, "quantity": quantity, "target": target,
                    "cheapest_setting": best["setting"] if best is not None else "none met",
                    "error": best["error"] if best is not None else float(g["error"].min()),
                    "wall_time": best["wall_time"] if best is not None else math.nan,
                    "particle_steps": best["work"] if best is not None else math.nan,
                    "ranked_by": "particle-steps" if study in RANK_BY_WORK else "wall time",
                    "reference_interval": ref_ci,
                    "resolved": not (math.isfinite(ref_ci) and ref_ci > target),
                    "settings_tried": len(g)})
    for c in cheapest_within(frame):
        out.append({**c, "error": abs(c["difference"]) + c["difference_ci"], "wall_time": c["wall_per_sim_s"],
                    "particle_steps": math.nan, "reference_interval": math.nan, "resolved": True})
    return pd.DataFrame(out)


def _reference_interval(text: str) -> float:
    """The relative 95 % interval quoted in a reference description ("... interval ±12.5%)"), else nan."""
    import re

    m = re.search(r"interval ±([0-9.]+)%", text)
    return float(m.group(1)) / 100 if m else math.nan
