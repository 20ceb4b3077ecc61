"""Build the driver's parameter JSON from a Scene (pure; no YADE needed).

The JSON is the whole interface between dragbench and ``driver.py`` (which runs in YADE's own Python and
never imports dragbench).  Particle arrays travel separately in ``particles.npz`` (exact float64 values).
"""
from __future__ import annotations

import dataclasses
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

__all__ = ["PARAMS_FORMAT", "FILES", "build_params", "wall_materials", "snapshot_every"]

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
}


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
    realized, devs = mapping.realized_contact_model(scene, closest)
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
