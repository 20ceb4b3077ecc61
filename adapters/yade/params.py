"""Build the driver's parameter JSON from a Scene (pure; no YADE needed).

The JSON is the whole interface between dragbench and ``driver.py`` (which runs in YADE's own Python and
never imports dragbench).  Particle arrays travel separately in ``particles.npz`` (exact float64 values).
"""
from __future__ import annotations

import dataclasses
import hashlib
import io
import logging
import math

import numpy as np

from reference_engine.damping import alpha_from_restitution

from ..progress import progress_every
from ..errors import SceneNotSupported
from ..policy import divergence_limits
from ..scene import Scene
from . import mapping

log = logging.getLogger(__name__)

__all__ = ["PARAMS_FORMAT", "FILES", "build_params", "wall_materials", "snapshot_every", "history_arrays",
           "encode_history", "history_entry", "HISTORY_ARRAYS"]

PARAMS_FORMAT = 1

#: file names the driver reads and writes inside the work directory
FILES = {
    "params": "params.json",
    "particles": "particles.npz",
    "driver": "driver.py",
    "timeseries": "timeseries.csv",
    "done": "DONE",
    "contacts": "contacts.json",
    "snapshots": "snapshots.npz",
    "log": "yade.log",
    "diverged": "DIVERGED",
    "history": "history.npz",
}

#: the arrays of a contact-history hand-over file (:func:`history_arrays`), which the driver checks by name
HISTORY_ARRAYS = ("ids", "shear", "force", "torque")


def _clamped_alpha(e: float) -> float:
    return alpha_from_restitution(float(e), "clamped")


def wall_materials(scene: Scene) -> tuple[list[mapping.YadeMaterial], list[dict], bool]:
    """YADE FrictMats and walls for the scene's planes (material ids follow the scene materials), and whether
    the walls need Ig2_Wall_Sphere_ScGeom(hertzian=True).

    Exact mode (hertzian False): each plane gets its own wall material from :func:`mapping.wall_material`,
    which turns YADE's R = r/2 into the reference K_n, K_t exactly.  It needs one solution valid for every
    sphere material used, and a plane not much stiffer than the spheres.  Otherwise every wall keeps its
    plane's scene material and YADE's ``hertzian`` wall radius 1e8·r is used: R = r(1 − 1e-8), so K_n and
    K_t are low by 5e-9 (relative).
    """
    used = sorted(set(np.unique(scene.particles.material).tolist()))
    axes = [mapping.plane_axis(plane.normal, k) for k, plane in enumerate(scene.planes)]
    exact: list[mapping.YadeMaterial] | None = []
    for k, plane in enumerate(scene.planes):
        target = scene.materials[plane.material]
        try:
            sols = [mapping.wall_material(scene.materials[i], target) for i in used]
        except SceneNotSupported as exc:
            log.info("planes[%d]: %s; using YADE's hertzian wall radius instead", k, str(exc).split(";")[0])
            exact = None
            break
        e_w, nu_w = sols[0]
        if not all(math.isclose(e2, e_w, rel_tol=1e-12) and math.isclose(nu2, nu_w, rel_tol=1e-12, abs_tol=1e-15)
                   for e2, nu2 in sols[1:]):
            log.info("planes[%d]: sphere materials need different wall materials; using YADE's hertzian wall radius", k)
            exact = None
            break
        exact.append(mapping.YadeMaterial(e_w, nu_w, target.density, math.radians(target.friction_angle),
                                          f"plane{k}"))
    hertzian = exact is None
    mats = exact if exact is not None else [
        mapping.YadeMaterial(scene.materials[pl.material].young, scene.materials[pl.material].poisson,
                             scene.materials[pl.material].density,
                             math.radians(scene.materials[pl.material].friction_angle), f"plane{k}")
        for k, pl in enumerate(scene.planes)]
    walls = [{"axis": axis, "sense": sense, "position": float(plane.point[axis]),
              "material": len(scene.materials) + k, "scene_material": plane.material}
             for k, (plane, (axis, sense)) in enumerate(zip(scene.planes, axes))]
    return mats, walls, hertzian


def snapshot_every(scene: Scene) -> int:
    """Steps between snapshots (0: none), rounded like the reference engine: round(snapshot_interval / dt)."""
    interval = scene.recording.snapshot_interval
    return int(round(interval / scene.dt)) if interval else 0


def build_params(scene: Scene, closest: bool = False) -> tuple[dict, dict, list[mapping.Deviation]]:
    """(params JSON dict, realized contact model, deviations) for ``scene``.

    Raises UnrealizableOption (unless closest) and SceneNotSupported before anything runs.
    """
    realized, devs = mapping.realized_contact_model(scene, closest=closest)
    mapping.check_cell(scene)
    extra_mats, walls, wall_hertzian = wall_materials(scene)
    # fixed labels: no name reaches an engine file (adapters.scene.check_name)
    yade_mats = [mapping.YadeMaterial(m.young, m.poisson, m.density, math.radians(m.friction_angle), f"material{i}")
                 for i, m in enumerate(scene.materials)] + extra_mats
    pairs = mapping.pair_table(scene, {w["material"]: w["scene_material"] for w in walls}, _clamped_alpha)
    rec = scene.recording
    params = {
        "format": PARAMS_FORMAT,
        "scene_hash": scene.content_hash,
        "dt": scene.dt,
        "n_steps": scene.n_steps,
        "sample_every": scene.sample_every,
        "snapshot_every": snapshot_every(scene),
        "progress_every": progress_every(scene.n_steps),     # the driver's progress lines (parse.latest_step)
        "domain_lower": list(scene.domain.lower),
        "domain_lengths": [float(x) for x in scene.domain.lengths],
        "periodic": list(scene.domain.periodic),
        "gravity": list(scene.gravity),
        "cell": mapping.cell_lengths(scene),
        "verlet_dist": mapping.verlet_distance(scene),
        "materials": [{"young": m.young, "poisson": m.poisson, "density": m.density,
                       "friction_angle_rad": m.friction_angle_rad, "label": m.label} for m in yade_mats],
        "walls": walls,
        "wall_hertzian": wall_hertzian,
        "pairs": pairs,
        "recording": {"bodies": list(rec.bodies), "body_states": rec.body_states,
                      "kinetic_energy": rec.kinetic_energy, "coordination": rec.coordination},
        "files": {k: v for k, v in FILES.items() if k in ("particles", "timeseries", "done", "contacts", "snapshots",
                                                          "diverged")},
        "divergence": dataclasses.asdict(divergence_limits(scene)),
    }
    return params, realized, devs


def history_arrays(scene: Scene, state) -> dict[str, np.ndarray]:
    """The contact state of a reference-engine ``state`` (``reference_engine.checkpoint.RunState`` of
    ``scene``'s particles, ``scene.contact_model`` the law that made it) as the YADE driver takes it
    (``driver.py`` ``preset_history``), one row per live spring:

    - ``ids`` (M, 2) int64: the contact's bodies (a, b) in YADE's numbering — body id = particle index, the
      wall of scene plane q is body N + q (``build_params``' walls follow the planes) — b the body the spring
      acts on: the pair's j, or the plane of a grain–plane contact ("the plane plays j",
      reference_engine/forces.py ``plane_forces_on``; plane history row i·Q + q);
    - ``shear`` (M, 3) float64: that spring, the elastic tangential force on b (forces.py: the incremental
      spring's stored state is the elastic force and belongs to j).  YADE's ``MindlinPhys.shearElastic`` is
      the same quantity on its id2: ``Law2_ScGeom_MindlinPhys_Mindlin::go`` applies −normalForce − shearForce
      to id1 and the opposite to id2 and increments shearElastic by −k_s v_t Δt, v_t the velocity of id2's
      contact point relative to id1's (pkg/dem/HertzMindlin.cpp; ``ScGeom::getIncidentVel``,
      pkg/dem/ScGeom.cpp, yade/trunk) — the reference's definitions with (i, j) = (id1, id2).  So
      shearElastic = +shear when YADE orders the contact (a, b) and −shear when it orders it (b, a);
    - ``force``, ``torque`` (N, 3): the contact force and torque on every body at the state (the accumulators
      the reference's next half kick uses; zero torque without rotation): the driver starts its leap-frog
      from them, v(−Δt/2) = v₀ − ½Δt (F/m + g), ω(−Δt/2) = ω₀ − ½Δt T/I, the chain's own half-step velocities.

    The realized Hertz–Mindlin law keeps nothing else that changes its force: ``usElastic``/``usTotal`` feed
    only its energy tally (``calcEnergy``, off), and its moments (``includeMoment``, off) are not used.
    Rows whose spring is zero (pairs apart: their state is forgotten) are left out.  ValueError when the
    state is not of the scene's particles, or when the scene's law stores a displacement (``total`` spring)."""
    n = scene.particles.count
    pos = np.asarray(state.pos)
    if pos.shape != (n, 3):
        raise ValueError(f"start state: positions of shape {pos.shape}, the scene has {n} particles")
    if state.history is not None and scene.contact_model.tangential_spring != "incremental":
        raise ValueError(f"contact_model.tangential_spring = {scene.contact_model.tangential_spring!r}: the state's "
                         "springs are displacements, YADE's shearElastic takes the elastic force of an "
                         "incremental spring (allowed: 'incremental')")
    ids, shear = [np.zeros((0, 2), np.int64)], [np.zeros((0, 3), np.float64)]
    if state.history is not None:
        h = np.asarray(state.history, np.float64)
        live = np.flatnonzero(np.any(h != 0.0, axis=1))
        ids.append(np.stack([np.asarray(state.pair_i, np.int64)[live], np.asarray(state.pair_j, np.int64)[live]], 1))
        shear.append(h[live])
    if state.plane_history is not None and scene.planes:
        q = len(scene.planes)
        h = np.asarray(state.plane_history, np.float64)
        if h.shape != (n * q, 3):
            raise ValueError(f"start state: plane history of shape {h.shape}, the scene needs ({n * q}, 3)")
        live = np.flatnonzero(np.any(h != 0.0, axis=1))
        ids.append(np.stack([live // q, n + live % q], 1).astype(np.int64))
        shear.append(h[live])
    ids_all = np.concatenate(ids)
    if len(ids_all) and (ids_all.min() < 0 or ids_all.max() >= n + len(scene.planes)):
        raise ValueError(f"start state: a contact names body {int(ids_all.max())}, the scene has {n} particles and "
                         f"{len(scene.planes)} planes")
    force = np.asarray(state.force, np.float64).reshape(n, 3)
    torque = (np.zeros((n, 3)) if state.torque is None else np.asarray(state.torque, np.float64).reshape(n, 3))
    out = {"ids": ids_all, "shear": np.concatenate(shear), "force": force, "torque": torque}
    for name, a in out.items():
        if not np.all(np.isfinite(a)):
            raise ValueError(f"start state: non-finite values in its {name}")
    return out


def encode_history(arrays: dict[str, np.ndarray]) -> bytes:
    """The ``history.npz`` bytes of :func:`history_arrays` (uncompressed; the driver checks its SHA-256)."""
    buf = io.BytesIO()
    np.savez(buf, **{k: arrays[k] for k in HISTORY_ARRAYS})
    return buf.getvalue()


def history_entry(data: bytes, arrays: dict[str, np.ndarray]) -> dict:
    """``params["history"]``: the hand-over file, its SHA-256 and sizes, which the driver checks before use."""
    ids = arrays["ids"]
    return {"file": FILES["history"], "sha256": hashlib.sha256(data).hexdigest(), "springs": int(len(ids)),
            "bodies": int(len(arrays["force"]))}
