"""The finite-size study: what the bed's lateral size does to mean drag, κ and the slope of F̄ against Fr.

One point set — θ = :data:`SIZE_FRICTION`, R = :data:`SIZE_RADIUS`, Fr in :data:`SIZE_FROUDE` — on the beds of
:data:`SIZE_BEDS`, which differ only in lateral size (validation/drag/presets.py; smallest first), each bed
compared with the largest one measured (:func:`size_rows`).  The rows come from ordinary drag-sweep jobs: a
fresh sweep's (``dragbench cost --study drag-size``, validation/studies/cost.py) or a results store's
(``dragbench report --store``, validation/drag/report/tables.py); :func:`size_beds` picks the point set out of any
rows, so both build the same table.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["SIZE_BEDS", "SIZE_FROUDE", "SIZE_RADIUS", "SIZE_FRICTION", "size_point_refused", "size_beds",
           "fit_slope", "size_rows"]


def _size_beds() -> dict:
    from .presets import PRESETS

    return {name: PRESETS[name] for name in ("paper-mini", "paper-small", "paper-half", "paper")}


#: the drag-size study's beds (smallest first), point and friction angle
SIZE_BEDS = _size_beds()
SIZE_FROUDE = (0.5, 1.0, 2.0)
SIZE_RADIUS = 0.1
SIZE_FRICTION = 15.0


def size_point_refused(name: str, radius: float | None = None) -> str | None:
    """Why the bed ``name`` cannot run the drag-size point (its preset's one-line refusal), None when it can."""
    from .presets import speed_for_froude

    base = SIZE_BEDS[name]
    r = SIZE_RADIUS if radius is None else radius
    try:
        base.with_(intruder_radius=r, speed=speed_for_froude(SIZE_FROUDE[0], r, base.gravity),
                   friction_angle=SIZE_FRICTION).validate()
    except ValueError as exc:
        return str(exc)
    return None


def size_beds(rows, radius: float | None = None, names=None) -> dict[str, list[dict]]:
    """The drag-size point set among finished sweep rows (a fresh sweep's or the results store's): per bed of
    :data:`SIZE_BEDS` (smallest first; ``names``: those beds only), its rows at θ = SIZE_FRICTION, R = ``radius``
    (default SIZE_RADIUS) and Fr in SIZE_FROUDE, each with ``box_area`` (its own box when the row carries
    ``box_x``/``box_y``, else its preset's) — the input of :func:`size_rows`.  A bed with none maps to []."""
    r0 = SIZE_RADIUS if radius is None else radius
    out = {name: [] for name in (SIZE_BEDS if names is None else names)}
    for r in rows:
        name = r.get("preset")
        if name not in out or not math.isclose(float(r["radius"]), r0, rel_tol=1e-9) \
                or not math.isclose(float(r["friction_angle"]), SIZE_FRICTION, abs_tol=1e-9) \
                or not any(math.isclose(float(r["froude"]), fr, rel_tol=1e-6) for fr in SIZE_FROUDE):
            continue
        box = (r.get("box_x"), r.get("box_y"))
        area = (float(box[0]) * float(box[1]) if all(b is not None and b == b for b in box)
                else SIZE_BEDS[name].box_x * SIZE_BEDS[name].box_y)
        out[name].append({**r, "box_area": area})
    return out


def fit_slope(froude, force) -> float:
    """Least-squares slope b of F̄ = a + b Fr over the points given (the paper's linear law above Fr = 1, Fig. 4);
    nan with fewer than two distinct Fr."""
    fr, f = np.asarray(froude, float), np.asarray(force, float)
    if len(np.unique(fr)) < 2:
        return math.nan
    return float(np.polyfit(fr, f, 1)[0])


def size_rows(engine: str, beds: dict[str, list[dict]]) -> list[dict]:
    """The drag-size table of one engine from its finished sweep rows per bed (name → rows, smallest bed first).

    Per bed and Fr: mean drag F [N] and κ, each with its relative difference from the largest bed measured at
    that Fr (nan where only one bed was measured: nothing to compare) — ``error`` its magnitude, as every cost
    study's, ``difference`` signed (F/F_largest − 1) with ``difference_ci`` its 95 % half-width for the drag,
    ``is_reference`` on the largest bed's own rows; per bed: the fit slope dF̄/dFr over its
    points that the largest bed also ran (``fit_points``), against the largest bed's over the same points, and the
    bed's total wall time.  Wall time and steps are per run.
    """
    measured = [b for b, rows in beds.items() if rows]
    if not measured:
        return []
    ref_bed = measured[-1]
    ref = {round(r["froude"], 6): r for r in beds[ref_bed]}
    alone = len(measured) == 1
    out = []

    def rel(value, reference):
        return abs(value / reference - 1) if not alone and reference else math.nan

    def signed(value, ci, reference, reference_ci):
        """(a/b − 1, its 95 % half-width) of two independent runs (different beds are independent
        realizations): δ(a/b) ≈ √((δa/b)² + (a δb/b²)²), first order; nan where nothing is compared."""
        if alone or not reference:
            return math.nan, math.nan
        spread = math.hypot(ci / reference, value * reference_ci / reference ** 2) \
            if math.isfinite(ci) and math.isfinite(reference_ci) else math.nan
        return value / reference - 1, spread

    for bed in measured:
        rows = sorted(beds[bed], key=lambda r: r["froude"])
        for r in rows:
            base = ref.get(round(r["froude"], 6))
            area = r["box_area"]
            common = dict(study="drag-size", engine=engine, knob="bed", setting=f"{bed}, Fr = {r['froude']:.3g}",
                          knob_value=area, wall_time=r["wall_time"], steps=r["steps"],
                          particles=r["particle_count"], pairs=r.get("pairs"),
                          # beside COLUMNS, for a report's table (run_study keeps COLUMNS only)
                          bed=bed, froude=r["froude"], source_fingerprint=r.get("source_fingerprint", ""),
                          converged=bool(r.get("converged", True)))
            note = (f"{bed} ({area:g} m² box, {r['particle_count']} particles); Fr = {r['froude']:.3g}, "
                    f"v = {r['speed']:.4g} m/s; this run ±{r['mean_force_ci'] / r['mean_force']:.2%}, "
                    f"{'converged' if r.get('converged', True) else 'unconverged'}")
            label = f"{ref_bed} at the same Fr (largest bed measured)"
            for quantity, value in (("mean_drag", r["mean_force"]), ("kappa", r["kappa"])):
                rb = base[{"mean_drag": "mean_force", "kappa": "kappa"}[quantity]] if base else math.nan
                rci = (base["mean_force_ci"] / base["mean_force"]) if base and quantity == "mean_drag" else math.nan
                ci = r["mean_force_ci"] if quantity == "mean_drag" else math.nan
                diff, diff_ci = signed(value, ci, rb, base["mean_force_ci"] if quantity == "mean_drag" else math.nan) \
                    if base else (math.nan, math.nan)
                out.append(dict(common, quantity=quantity, value=value, error=rel(value, rb) if base else math.nan,
                                interval=ci, difference=diff, difference_ci=diff_ci, is_reference=bed == ref_bed,
                                reference=f"{label} (relative difference; reference 95 % interval ±{rci:.2%})"
                                if quantity == "mean_drag" else f"{label} (relative difference)", notes=note))
        # both slopes over the Fr values both beds ran: a slope over other points is another quantity
        shared = {round(r["froude"], 6) for r in rows} & set(ref)
        mine = [r for r in rows if round(r["froude"], 6) in shared] if not alone else rows
        theirs = [ref[f] for f in sorted(shared)]
        slope = fit_slope([r["froude"] for r in mine], [r["normalised_force"] for r in mine])
        ref_slope = fit_slope([r["froude"] for r in theirs], [r["normalised_force"] for r in theirs])
        points = ", ".join(f"{r['froude']:.3g}" for r in mine)
        out.append(dict(study="drag-size", engine=engine, knob="bed", setting=f"{bed}, fit over Fr",
                        knob_value=rows[0]["box_area"], quantity="fit_slope", value=slope, fit_points=points,
                        error=rel(slope, ref_slope), difference=signed(slope, math.nan, ref_slope, math.nan)[0]
                        if math.isfinite(slope) and math.isfinite(ref_slope) else math.nan, difference_ci=math.nan,
                        is_reference=bed == ref_bed, reference=f"{ref_bed} slope dF̄/dFr (relative difference)",
                        wall_time=float(sum(r["wall_time"] for r in rows)), steps=int(sum(r["steps"] for r in rows)),
                        particles=rows[0]["particle_count"], pairs=None, bed=bed, froude=math.nan, interval=math.nan,
                        source_fingerprint=", ".join(sorted({str(r.get("source_fingerprint", "")) for r in rows})),
                        converged=all(bool(r.get("converged", True)) for r in rows),
                        notes=f"F̄ = a + b Fr least squares over Fr = {points}; "
                              "wall time: all the bed's runs"))
    return out
