"""Write a Scene as a LAMMPS input script (``in.dragbench``) and data file (``particles.data``).

The run follows the LAMMPS-family recipe of :mod:`adapters.lammps_family.inputs` (the data file LIGGGHTS
reads too, atom types per material and holding mode, fix freeze — so m* = the free grain's mass in their
contacts, pair_granular.cpp —, fix move, gravity on free grains, ``fix print`` tables, dumps, completion
marker) in LAMMPS syntax (``atom_style sphere``, ``comm_modify vel yes``, ``dump_modify ... format line``);
LAMMPS adds:
- ``pair_style granular`` with one ``pair_coeff i j`` per type pair (:func:`adapters.lammps.mapping.pair_coeff`:
  every coefficient explicit, no LAMMPS mixing);
- axis-aligned planes as ``fix wall/gran granular`` on the free grains, one per (plane, free type).
"""
from __future__ import annotations

from dataclasses import dataclass

from adapters.lammps_family import inputs as family
# The output names, column layout, data-file writer and the shared script parts are the LAMMPS family's:
# LAMMPS reads the same data format and prints the same tables as LIGGGHTS.
from adapters.lammps_family.inputs import (DATA_NAME, FINAL_OUTPUT, GLOBAL_OUTPUT, INPUT_NAME, MARKER,
                                           MAX_MOVE_GROUPS, SNAPSHOT_OUTPUT, Layout, body_file_columns,
                                           body_output_name, data_file_text, global_columns, snapshot_every,
                                           types_of)
from adapters.lammps_family.inputs import fmt as _g
from adapters.lammps_family.mapping import AXES
from adapters.scene import Scene

from . import mapping

__all__ = ["INPUT_NAME", "DATA_NAME", "GLOBAL_OUTPUT", "SNAPSHOT_OUTPUT", "FINAL_OUTPUT", "MARKER",
           "MAX_MOVE_GROUPS", "snapshot_every", "Plan", "make_plan", "data_file_text", "input_script",
           "body_output_name", "global_columns", "body_file_columns"]

LABEL = "LAMMPS"


@dataclass(kw_only=True)
class Plan(Layout):
    """The atom-type layout and one ``pair_coeff`` per type pair, derived once from the scene."""
    coeffs: dict                                #: (a, b) 1-based types, a <= b → mapping.PairCoeff


def make_plan(scene: Scene, processors: tuple[int, int, int] | None = None) -> Plan:
    mapping.check_supported(scene)
    lay = family.layout(scene, mapping.holding_modes(scene), processors, LABEL)
    mats = scene.materials
    kinds = lay.type_material
    coeffs = {(a + 1, b + 1): mapping.pair_coeff(scene, mats[kinds[a]], mats[kinds[b]])
              for a in range(lay.ntypes) for b in range(a, lay.ntypes)}
    notes = list(lay.notes)
    tsuji = sorted({round(c.damping_input, 12) for c in coeffs.values() if c.damping_model == "tsuji"})
    if tsuji:
        notes.append("damping tsuji restitution inputs " + ", ".join(f"{x:.6g}" for x in tsuji)
                     + " = alpha_poly^-1(alpha) for the reference engine's alpha")
    return Plan(**{**lay.fields(), "notes": notes}, coeffs=coeffs)


# ----------------------------------------------------------------------------------------- script
def _plane_lines(scene: Scene, plan: Plan) -> list[str]:
    """One ``fix wall/gran granular`` per (plane, free atom type), with that pair's contact law: a wall fix
    holds one law, so each free type gets its own group and fix.

    A plane facing +axis at q holds grains above it (``lo = q``), one facing −axis grains below (``hi = q``).
    """
    free_t = types_of(plan, "free")
    out = [f"group wt{t} type {t}" for t in free_t] if len(free_t) > 1 else []
    for k, plane in enumerate(scene.planes):
        axis = mapping.plane_axis(plane.normal)
        q = _g(plane.point[axis])
        lo_hi = f"{q} NULL" if plane.normal[axis] > 0 else f"NULL {q}"
        for t in free_t:
            a, b = sorted((t, plan.plane_type[k]))
            coeff = mapping.wall_coeff(plan.coeffs[(a, b)])
            fix, group = (f"wall{k}", "free") if len(free_t) == 1 else (f"wall{k}t{t}", f"wt{t}")
            out.append(f"fix {fix} {group} wall/gran granular {coeff.args(_g)} {AXES[axis]}plane {lo_hi}")
    return out


def input_script(scene: Scene, plan: Plan) -> str:
    lines = family.preamble_lines(scene, plan, "LAMMPS pair_style granular", atom_style="sphere",
                                  comm="comm_modify vel yes")
    lines.append("pair_style granular")
    for (a, b), coeff in sorted(plan.coeffs.items()):
        lines.append(f"pair_coeff {a} {b} {coeff.args(_g)}")
    lines += family.holding_lines(scene, plan, walls=_plane_lines(scene, plan))
    lines += family.measurement_lines(scene, plan, LABEL)
    lines += family.dump_lines(scene, format_keyword="line ")
    lines += family.run_lines(scene)
    return "\n".join(lines) + "\n"
