"""Build the driver's parameter JSON from a Scene (pure; no YADE needed).

The JSON is the whole interface between dragbench and ``driver.py`` (which runs in YADE's own Python and
never imports dragbench).  Particle arrays travel separately in ``particles.npz`` (exact float64 values).
"""
from __future__ import annotations

import math

import numpy as np

from reference_engine.damping import alpha_from_restitution

from ..errors import SceneNotSupported
from ..scene import Scene
from . import mapping

__all__ = ["PARAMS_FORMAT", "FILES", "build_params", "wall_materials"]

PARAMS_FORMAT = 1

#: file names the driver reads and writes inside the work directory
FILES = {
    "params": "params.json",
    "particles": "particles.npz",
    "driver": "driver.py",
    "timeseries": "timeseries.csv",
    "done": "DONE",
    "contacts": "contacts.json",
    "log": "yade.log",
}


def _clamped_alpha(e: float) -> float:
    return alpha_from_restitution(float(e), "clamped")


def wall_materials(scene: Scene) -> tuple[list[mapping.YadeMaterial], list[dict]]:
    """One YADE FrictMat and one wall per scene plane (ids follow the scene materials).

    A wall's (E_w, ν_w) depends on the sphere material it meets; every sphere material used must give the
    same wall material, otherwise SceneNotSupported.
    """
    used = sorted(set(np.unique(scene.particles.material).tolist()))
    mats, walls = [], []
    for k, plane in enumerate(scene.planes):
        axis, sense = mapping.plane_axis(plane.normal, k)
        target = scene.materials[plane.material]
        sols = [mapping.wall_material(scene.materials[i], target) for i in used]
        e_w, nu_w = sols[0]
        for (e2, nu2), i in zip(sols[1:], used[1:]):
            if not (math.isclose(e2, e_w, rel_tol=1e-12) and math.isclose(nu2, nu_w, rel_tol=1e-12, abs_tol=1e-15)):
                raise SceneNotSupported(
                    f"planes[{k}]: sphere materials {used[0]} and {i} need different YADE wall materials "
                    "(YADE walls use R = r/2 and carry one material); use one sphere material or frozen spheres")
        mats.append(mapping.YadeMaterial(e_w, nu_w, target.density, math.radians(target.friction_angle),
                                         f"plane{k}:{target.name}"))
        walls.append({"axis": axis, "sense": sense, "position": float(plane.point[axis]),
                      "material": len(scene.materials) + k, "scene_material": plane.material})
    return mats, walls


def build_params(scene: Scene, allow_closest: bool = False) -> tuple[dict, dict, list[mapping.Deviation]]:
    """(params JSON dict, realized contact model, deviations) for ``scene``.

    Raises UnrealizableOption (unless allow_closest) and SceneNotSupported before anything runs.
    """
    realized, devs = mapping.realized_contact_model(scene, allow_closest)
    mapping.check_cell(scene)
    extra_mats, walls = wall_materials(scene)
    yade_mats = [mapping.YadeMaterial(m.young, m.poisson, m.density, math.radians(m.friction_angle), m.name)
                 for m in scene.materials] + extra_mats
    pairs = mapping.pair_table(scene, {w["material"]: w["scene_material"] for w in walls}, _clamped_alpha)
    rec = scene.recording
    params = {
        "format": PARAMS_FORMAT,
        "name": scene.name,
        "dt": scene.dt,
        "n_steps": scene.n_steps,
        "sample_every": scene.sample_every,
        "gravity": list(scene.gravity),
        "cell": mapping.cell_lengths(scene),
        "verlet_dist": mapping.verlet_distance(scene),
        "materials": [{"young": m.young, "poisson": m.poisson, "density": m.density,
                       "friction_angle_rad": m.friction_angle_rad, "label": m.label} for m in yade_mats],
        "walls": walls,
        "pairs": pairs,
        "recording": {"bodies": list(rec.bodies), "body_states": rec.body_states,
                      "kinetic_energy": rec.kinetic_energy, "coordination": rec.coordination},
        "files": {k: v for k, v in FILES.items() if k in ("particles", "timeseries", "done", "contacts")},
    }
    return params, realized, devs
