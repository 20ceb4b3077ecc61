"""The drag report's results table: one row per finished job, measured under today's rules.

:func:`results_table` reads every finished job of a sweep output or results store (validation/drag/sweep.py
``load_rows``; nothing is rerun), measures a store's runs again over today's steady-state window
(:func:`remeasure`, validation/drag/report/steady.py ``steady_window_start``), normalises each by its bed's
mean grain weight (:func:`by_mean_grain_weight`), adds its bed size, steps and whether its bed was at rest,
and keeps apart the runs that must not be pooled (validation/drag/report/origins.py ``separate_origins``).
"""
from __future__ import annotations

import json
import logging
import math
import os
from pathlib import Path

import pandas as pd

from ..sweep import load_rows
from .origins import separate_origins
from .steady import steady_window_start

log = logging.getLogger(__name__)

__all__ = ["results_table", "remeasure", "by_mean_grain_weight", "bed_size_label"]


def remeasure(out: str | os.PathLike, row: dict, force: bool = False) -> dict:
    """A job row measured again from its saved drag series with the current statistics, over the window
    today's steady-state rule gives (:func:`steady_window_start`): done for a row written before the current
    measurement fields (no ``dof``) and, with ``force``, for any row (a results store, whose runs were
    averaged under earlier rules).  The row's stored mean and window start stay beside the new ones as
    ``stored_mean_force``, ``stored_mean_force_ci`` and ``stored_window_start``; a run too short for the
    new window (fewer than 8 samples after it) keeps its stored measurement, with a warning."""
    from ..measure import measure_run
    from ..sweep import setup_from_dict

    job = Path(out) / "jobs" / row["key"]
    try:
        setup = setup_from_dict(json.loads((job / "job.json").read_text())["setup"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        if "dof" not in row:
            raise
        # a row whose set-up cannot be read again keeps its measurement (load_rows checked it with its job)
        log.warning("report: job %s keeps its stored measurement (its set-up: %s)", row.get("key"), exc)
        return row
    start = steady_window_start(setup)
    stored = {"stored_mean_force": row.get("mean_force", math.nan),
              "stored_mean_force_ci": row.get("mean_force_ci", math.nan), "stored_window_start": setup.transient,
              "window_start": start}
    if "dof" in row and not force:
        return row
    ts = pd.read_csv(job / "result" / "timeseries.csv")
    try:
        m = measure_run(ts, int(row["intruder"]), t_start=start, intruder_radius=setup.intruder_radius,
                        speed=setup.speed, grain_radius=setup.grain_radius, density=setup.density,
                        gravity=setup.gravity)
    except ValueError as exc:
        # the run ended inside today's transient: it has no steady window, and is left out of every fit
        log.warning("report: job %s has no steady window under today's rule (%s): left out of the fits",
                    row["key"], exc)
        return {**row, **stored, "steady_window": False}
    log.info("report: job %s measured again with the current statistics from t = %.3g s", row["key"], start)
    # the new measurement is normalised by m(r̄)g; by_mean_grain_weight renormalises it by ⟨m⟩g
    return {"code": row["engine"], **row, **m.to_dict(), **stored}


def by_mean_grain_weight(out: str | os.PathLike, row: dict) -> dict:
    """A row normalised by m(r̄) g (``weight_grains`` 0 or absent: stored before the bed's mean grain weight
    was recorded) renormalised by ⟨m⟩ g over its bed's grains (validation/drag/measure.py ``renormalised``):
    in a sweep output the bed's scene where the job's bed directory still holds it, else the radii drawn
    again from its bed.json (validation.drag.store.bed_description, seal checked; validation/drag/bed.py
    ``recorded_grain_radii``).  A results store is self-contained: the job's ``bed_dir`` (a path of the
    machine that ran it) is never read there.  The row unchanged (and a warning) when neither is found."""
    from adapters.files import DamagedArtefact
    from ..bed import grain_radii, load_bed, recorded_grain_radii
    from ..measure import renormalised
    from ..store import bed_description
    from ..sweep import setup_from_dict

    if row.get("weight_grains"):
        return row
    try:
        job = json.loads((Path(out) / "jobs" / row["key"] / "job.json").read_text())
        setup = setup_from_dict(job["setup"])
        try:
            if (Path(out) / "store.json").exists() or not job.get("bed_dir"):
                raise FileNotFoundError("no bed directory to read")
            radii = grain_radii(load_bed(Path(job["bed_dir"]), row["bed_key"]))
        except (DamagedArtefact, OSError):
            info, why = bed_description(out, row["bed_key"], [row["key"]])
            if info is None:
                raise ValueError(why) from None
            radii = recorded_grain_radii(setup, info)
    except (DamagedArtefact, OSError, KeyError, TypeError, ValueError) as exc:
        log.warning("report: job %s stays normalised by m(r̄)g (its bed's grains not found: %s)", row.get("key"), exc)
        return row
    return renormalised(row, radii, setup.grain_radius, setup.density, setup.gravity)


def results_table(out: str | os.PathLike, pool: bool | None = None) -> pd.DataFrame:
    """The tidy table: one row per finished job, sorted by engine, θ, R, v (older rows re-measured), with its
    bed size (``box_x``, ``box_y``, ``box_area`` from its job's set-up and the label ``bed_size``).

    Rows of one engine made by different engine identities (binary version or adapter sources), or rows of
    one engine and set-up point on different beds, are never pooled silently: see :func:`separate_origins`
    (``pool``: its point-by-point rule; default True for a results store, which holds a campaign whose kernel
    changed while it ran, False for a sweep output).
    """
    out = Path(out)
    # a results store's runs were averaged under the rules of their day: measured again under today's
    # steady-state rule (their stored means kept beside, for the before/after table)
    in_store = (out / "store.json").exists()
    rows = [remeasure(out, r, force=in_store) if in_store or "dof" not in r else r for r in load_rows(out)]
    rows = [by_mean_grain_weight(out, r) for r in rows]
    if not rows:
        return pd.DataFrame()
    rows = [{**r, **_bed_size(out, r), **_steps_run(out, r), **_bed_rest(out, r)} for r in rows]
    df = pd.DataFrame(rows).drop(columns=["status"], errors="ignore")
    pool = (out / "store.json").exists() if pool is None else pool
    df = separate_origins(df, finished=pd.Series([_finished_at(out, r) for r in rows], index=df.index), pool=pool)
    df = df.sort_values(["engine", "friction_angle", "radius", "speed"]).reset_index(drop=True)
    attrs = dict(df.attrs)
    if "steady_window" in df:
        short = df["steady_window"].eq(False)
        attrs["no_steady_window"] = [
            f"{r.engine} {r.preset} θ = {r.friction_angle:g}°, Fr = {r.froude:.3g} (job {r.key}): the run ended "
            f"before today's window start {r.window_start:.3g} s" for r in df[short].itertuples()]
        df = df[~short].drop(columns=["steady_window"]).reset_index(drop=True)
    df.attrs.update(attrs)
    return df


def bed_size_label(preset: str, box_x: float, box_y: float, depth: float, intended: float | None = None) -> str:
    """A bed size as the report names it: preset, periodic box and the intruder's depth below the surface —
    the intended depth, or (``intended`` given) the depth the settled bed reached where it missed that."""
    if intended is None:
        return f"{preset} ({box_x:g} × {box_y:g} m, depth {depth:g} m)"
    return f"{preset} ({box_x:g} × {box_y:g} m, depth {depth:.3f} m, intended {intended:g} m)"


def _bed_info(out: Path, job: dict, key: str = "") -> dict | None:
    """The bed.json of job ``key``'s bed, sealed for its bed key (validation.drag.store.bed_description): in a
    results store the job's own copy or ``out/beds/<bed key>``, never a path a file records; in a sweep output
    also its bed cache and the job's ``bed_dir``."""
    from ..store import bed_description

    return bed_description(out, job.get("bed_key"), [key] if key else [], bed_dir=job.get("bed_dir"))[0]


def _bed_size(out: Path, row: dict) -> dict:
    """The bed-size columns of a row, from its job's set-up (job.json; checked with the row by load_rows).

    A bed whose intruder missed the intended depth by more than validation.drag.bed.depth_tolerance (beds of
    BED_FORMAT < 3, settled once from one packing guess) is another bed size, labelled by its real depth:
    drag grows with depth, so its runs are never fitted with those of a bed at the intended depth."""
    from ..bed import misses_depth
    from ..presets import DragSetup

    try:
        job = json.loads((out / "jobs" / str(row.get("key", "")) / "job.json").read_text())
        setup = job["setup"]
        bx, by, depth = float(setup["box_x"]), float(setup["box_y"]), float(setup["intruder_depth"])
    except (OSError, KeyError, TypeError, ValueError):
        return {}
    name = str(row.get("preset") or setup.get("name") or "unnamed")
    label = bed_size_label(name, bx, by, depth)
    bed = _bed_info(out, job, str(row.get("key", "")))
    try:
        settled = float(bed["intruder_depth"])
        intended = DragSetup(intruder_depth=depth, grain_radius=float(setup.get("grain_radius", DragSetup.grain_radius)))
        if misses_depth(intended, settled):
            label = bed_size_label(name, bx, by, settled, intended=depth)
    except (TypeError, KeyError, ValueError):
        pass
    return {"box_x": bx, "box_y": by, "box_area": bx * by, "bed_size": label}


def _bed_rest(out: Path, row: dict) -> dict:
    """``bed_at_rest``: whether the row's bed ended settling below its kinetic-energy threshold (its sealed
    description, :func:`_bed_info`; validation/drag/bed.py ``bed_at_rest``); {} when no description is found."""
    try:
        job = json.loads((out / "jobs" / str(row["key"]) / "job.json").read_text())
    except (OSError, ValueError, KeyError):
        return {}
    info = _bed_info(out, {**job, "bed_key": row.get("bed_key", job.get("bed_key"))}, str(row["key"]))
    if not info or "ke_per_grain" not in info or "ke_threshold" not in info:
        return {}
    return {"bed_at_rest": bool(info["ke_per_grain"] < info["ke_threshold"])}


def _steps_run(out: Path, row: dict) -> dict:
    """``steps``: the steps the engine ran, from the job's run metadata (checked by its digest in load_rows).
    Rows written before the sweep recorded them carry the scene's planned steps, which an adaptive run
    (``--target-ci``) stopped short of."""
    try:
        meta = json.loads((out / "jobs" / str(row.get("key", "")) / "result" / "metadata.json").read_text())
        return {"steps": int(meta["steps"])}
    except (OSError, KeyError, TypeError, ValueError):
        return {}


def _finished_at(out, row) -> float:
    """When a job finished: the modification time of its sealed job directory (0 when unknown)."""
    try:
        return (Path(out) / "jobs" / str(row.get("key", ""))).stat().st_mtime
    except OSError:
        return 0.0
