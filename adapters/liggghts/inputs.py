"""Write a Scene as a LIGGGHTS 3.8.0 input script (``in.dragbench``) and data file (``particles.data``).

The run follows the LAMMPS-family recipe of :mod:`adapters.lammps_family.inputs` (data file, atom types per
material and holding mode, fix freeze / fix move / gravity on free grains, ``fix print`` tables, dumps,
completion marker); LIGGGHTS adds:
- per-type youngsModulus/poissonsRatio and per-type-pair coefficientRestitution/coefficientFriction
  (``fix property/global``) and ``pair_style gran model hertz tangential history``;
- axis-aligned planes: ``fix wall/gran ... primitive type T xplane|yplane|zplane`` (R* = r, m* = m_grain);
- a divergence guard: the run stops with an error once the kinetic energy passes the divergence limit
  (see :func:`_guard_lines`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adapters.lammps_family import inputs as family
# The output names, column layout, data-file writer and the shared script parts are the LAMMPS family's.
from adapters.lammps_family.inputs import (DATA_NAME, FINAL_COLUMNS, FINAL_OUTPUT, GLOBAL_OUTPUT, INPUT_NAME,
                                           MARKER, MAX_MOVE_GROUPS, SNAPSHOT_OUTPUT, Layout, body_file_columns,
                                           body_output_name, data_file_text, global_columns, snapshot_every)
from adapters.lammps_family.inputs import fmt as _g
from adapters.lammps_family.mapping import AXES
from adapters.scene import Scene

from . import mapping

__all__ = ["INPUT_NAME", "DATA_NAME", "GLOBAL_OUTPUT", "SNAPSHOT_OUTPUT", "FINAL_OUTPUT", "FINAL_COLUMNS",
           "MARKER", "MAX_MOVE_GROUPS", "GUARD_OUTPUT", "GUARD_ERROR", "snapshot_every", "Plan", "make_plan",
           "data_file_text", "input_script", "body_output_name", "global_columns", "body_file_columns"]

GUARD = "dragbench_guard"           #: the divergence guard's variable and fix
GUARD_OUTPUT = "dragbench_guard.txt"
GUARD_ERROR = "Sqrt of negative value in variable formula"   #: LIGGGHTS' error when the guard trips
LABEL = "LIGGGHTS"


@dataclass(kw_only=True)
class Plan(Layout):
    """The atom-type layout and LIGGGHTS' per-type-pair tables, derived once from the scene."""
    restitution: np.ndarray                     #: (T, T) coefficientRestitution e_L
    friction: np.ndarray                        #: (T, T) coefficientFriction μ


def make_plan(scene: Scene, processors: tuple[int, int, int] | None = None) -> Plan:
    mapping.check_supported(scene)
    lay = family.layout(scene, mapping.holding_modes(scene), processors, LABEL)
    mats = scene.materials
    t = lay.ntypes
    e_l = np.ones((t, t))
    mu = np.zeros((t, t))
    for a in range(t):
        for b in range(t):
            ma, mb = mats[lay.type_material[a]], mats[lay.type_material[b]]
            e_pair = mapping.pair_restitution(ma, mb)
            if "free" in (lay.type_holding[a], lay.type_holding[b]):
                e_l[a, b] = mapping.liggghts_restitution(e_pair, scene.contact_model.damping_end)
            else:  # two non-free bodies never interact (excluded, walls act on free grains only)
                e_l[a, b] = 1.0
            mu[a, b] = mapping.pair_friction(ma, mb)
    return Plan(**lay.fields(), restitution=e_l, friction=mu)


# ----------------------------------------------------------------------------------------- script
def _matrix(values: np.ndarray) -> str:
    return " ".join(_g(x) for x in values.ravel())


def _plane_lines(scene: Scene, plan: Plan, model: str) -> list[str]:
    out = []
    for k, plane in enumerate(scene.planes):
        axis = mapping.plane_axis(plane.normal)
        out.append(f"fix wall{k} free wall/gran {model} primitive type {plan.plane_type[k]} "
                   f"{AXES[axis]}plane {_g(plane.point[axis])} {_model_settings(scene)}")
    return out


def _model_settings(scene: Scene) -> str:
    return " ".join(f"{k} {v}" for k, v in mapping.model_settings(scene).items())


def _guard_lines(scene: Scene) -> list[str]:
    """The divergence guard (adapters.policy.divergence_limits): every ``every`` steps ``fix print`` evaluates
    √(limit − KE); once the free grains' kinetic energy passes the limit LIGGGHTS stops with "ERROR: Sqrt
    of negative value in variable formula" (LIGGGHTS 3.8.0 has no ``fix halt``; splitting the run into
    checked chunks would re-run the force set-up and change the contact histories).  Lost atoms already
    stop a run (``thermo_modify lost error``)."""
    from adapters.policy import divergence_limits

    limits = divergence_limits(scene)
    return [f"variable {GUARD} equal sqrt({_g(limits.kinetic_energy)}-v_ke)",
            f'fix {GUARD} all print {limits.every} "${{{GUARD}}}" file {GUARD_OUTPUT} screen no']


def input_script(scene: Scene, plan: Plan) -> str:
    lines = family.preamble_lines(scene, plan, "LIGGGHTS 3.8.0", atom_style="granular",
                                  comm="communicate single vel yes", before_read=mapping.particle_flags(scene))
    mats = scene.materials
    t = plan.ntypes
    lines += [
        "fix m1 all property/global youngsModulus peratomtype "
        + " ".join(_g(mats[m].young) for m in plan.type_material),
        "fix m2 all property/global poissonsRatio peratomtype "
        + " ".join(_g(mats[m].poisson) for m in plan.type_material),
        f"fix m3 all property/global coefficientRestitution peratomtypepair {t} {_matrix(plan.restitution)}",
        f"fix m4 all property/global coefficientFriction peratomtypepair {t} {_matrix(plan.friction)}",
    ]
    model = "model hertz tangential history"
    lines += [f"pair_style gran {model} {_model_settings(scene)}", "pair_coeff * *"]
    lines += family.holding_lines(scene, plan, walls=_plane_lines(scene, plan, model))
    lines += family.measurement_lines(scene, plan, LABEL)
    lines += family.dump_lines(scene, format_keyword="")
    lines += _guard_lines(scene)
    lines += family.run_lines(scene)
    return "\n".join(lines) + "\n"
