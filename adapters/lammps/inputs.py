"""Write a Scene as a LAMMPS input script (``in.dragbench``) and data file (``particles.data``).

Layout of the run (the recipe of the LIGGGHTS adapter, in LAMMPS syntax):
- ``atom_style sphere``; one atom type per (material, how the particle is held) actually present, plus one
  type per plane material no particle carries; ``pair_style granular`` with one ``pair_coeff i j`` per type
  pair (:func:`adapters.lammps.mapping.pair_coeff`: every coefficient explicit, no LAMMPS mixing);
- ``read_data`` of the exact particles (the data file format is the LIGGGHTS one: ``id type diameter density
  x y z ix iy iz`` and ``id vx vy vz wx wy wz``), so both engines start from the scene's state;
- frozen grains in ``fix freeze`` (so m* = the free grain's mass in their contacts, pair_granular.cpp);
  kinematic bodies (and recorded frozen bodies) moved by ``fix move linear`` with density × 1e12;
  ``fix nve/sphere`` and gravity on the free grains only; pairs of non-free bodies excluded from the
  neighbour list; axis-aligned planes as ``fix wall/gran granular`` on the free grains;
- every ``sample_every`` steps ``fix print`` writes one global file (kinetic energy, coordination) and one
  file per recorded body (force − m g for a free body, contact count, unwrapped position, velocity, ω);
- snapshots: ``dump custom`` of id, unwrapped position and velocity, sorted by id, 17 significant digits;
- the final state: ``dump custom`` of id, unwrapped position, velocity and ω at the last step
  (:func:`adapters.liggghts.inputs.final_state_lines`);
- after ``run n_steps`` the completion marker ``DRAGBENCH_DONE steps <n>``; ``thermo_modify lost error``
  turns a lost atom into an ERROR.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from adapters.errors import SceneNotSupported
from adapters.scene import Role, Scene
# The output file names, the column layout and the data-file writer are the LIGGGHTS adapter's: LAMMPS reads
# the same data format and prints the same tables, so the parsers are shared too.
from adapters.liggghts.inputs import (DATA_NAME, FINAL_OUTPUT, GLOBAL_OUTPUT, INPUT_NAME, MARKER,
                                      SNAPSHOT_OUTPUT, body_file_columns, body_output_name, data_file_text,
                                      final_state_lines, global_columns, snapshot_every)

from . import mapping

__all__ = ["INPUT_NAME", "DATA_NAME", "GLOBAL_OUTPUT", "SNAPSHOT_OUTPUT", "MARKER", "snapshot_every", "Plan",
           "make_plan", "data_file_text", "input_script", "body_output_name", "global_columns",
           "body_file_columns"]

MAX_MOVE_GROUPS = 20          # LAMMPS allows 32 groups in all
_AXES = "xyz"


def _g(x: float) -> str:
    """A float written so LAMMPS reads back the same double."""
    return repr(float(x))


@dataclass
class Plan:
    """Everything the two files need, derived once from the scene."""
    atom_type: np.ndarray                       #: (N,) LAMMPS type (1-based) of each particle
    holding: np.ndarray                         #: (N,) 'free' | 'frozen' | 'moved'
    type_material: list[int]                    #: material index of each type (index 0 = type 1)
    type_holding: list[str]                     #: 'free' | 'frozen' | 'moved' | 'plane' per type
    plane_type: list[int]                       #: LAMMPS type of each plane's material
    coeffs: dict                                #: (a, b) 1-based types, a <= b → mapping.PairCoeff
    move_groups: list[tuple[tuple[float, float, float], list[int]]] = field(default_factory=list)
    processors: tuple[int, int, int] | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def ntypes(self) -> int:
        return len(self.type_material)


def make_plan(scene: Scene, processors: tuple[int, int, int] | None = None) -> Plan:
    mapping.check_supported(scene)
    p = scene.particles
    holding = mapping.holding_modes(scene)
    keys: list[tuple[int, str]] = []
    atom_type = np.empty(p.count, dtype=np.int64)
    for i in range(p.count):
        key = (int(p.material[i]), str(holding[i]))
        if key not in keys:
            keys.append(key)
        atom_type[i] = keys.index(key) + 1
    plane_type = []
    for plane in scene.planes:
        match = [k for k, (m, _) in enumerate(keys) if m == plane.material]
        if not match:
            keys.append((plane.material, "plane"))
            match = [len(keys) - 1]
        plane_type.append(match[0] + 1)
    mats = scene.materials
    coeffs = {}
    for a in range(len(keys)):
        for b in range(a, len(keys)):
            coeffs[(a + 1, b + 1)] = mapping.pair_coeff(scene, mats[keys[a][0]], mats[keys[b][0]])
    groups: dict[tuple[float, float, float], list[int]] = {}
    for i in np.flatnonzero(holding == "moved"):
        v = tuple(float(x) for x in p.velocities[i]) if p.role[i] == Role.KINEMATIC else (0.0, 0.0, 0.0)
        groups.setdefault(v, []).append(int(i))
    if len(groups) > MAX_MOVE_GROUPS:
        raise SceneNotSupported(f"kinematic velocities: {len(groups)} distinct vectors, the LAMMPS input allows "
                                f"at most {MAX_MOVE_GROUPS} (one fix move group each)")
    notes = []
    if np.any(holding == "moved"):
        notes.append(f"kinematic bodies (and recorded frozen bodies) moved by fix move linear with density x "
                     f"{mapping.HEAVY_DENSITY_FACTOR:g}, so m* = m_grain to 1e-12 in their contacts")
    tsuji = sorted({round(c.damping_input, 12) for c in coeffs.values() if c.damping_model == "tsuji"})
    if tsuji:
        notes.append("damping tsuji restitution inputs " + ", ".join(f"{x:.6g}" for x in tsuji)
                     + " = alpha_poly^-1(alpha) for the reference engine's alpha")
    return Plan(atom_type=atom_type, holding=holding, type_material=[k[0] for k in keys],
                type_holding=[k[1] for k in keys], plane_type=plane_type, coeffs=coeffs,
                move_groups=sorted(groups.items(), key=lambda kv: min(kv[1])), processors=processors, notes=notes)


# ----------------------------------------------------------------------------------------- script
def _skin(scene: Scene) -> float:
    """Neighbour skin: half the smallest radius (rebuilds are checked every step, delay 0)."""
    return 0.5 * float(np.min(scene.particles.radii))


def _types_of(plan: Plan, holding: str) -> list[int]:
    return [k + 1 for k, h in enumerate(plan.type_holding) if h == holding]


def _plane_lines(scene: Scene, plan: Plan) -> list[str]:
    """One ``fix wall/gran granular`` per (plane, free atom type), with that pair's contact law: a wall fix
    holds one law, so each free type gets its own group and fix.

    A plane facing +axis at q holds grains above it (``lo = q``), one facing −axis grains below (``hi = q``).
    """
    free_t = _types_of(plan, "free")
    out = [f"group wt{t} type {t}" for t in free_t] if len(free_t) > 1 else []
    for k, plane in enumerate(scene.planes):
        axis = mapping.plane_axis(plane.normal)
        q = _g(plane.point[axis])
        lo_hi = f"{q} NULL" if plane.normal[axis] > 0 else f"NULL {q}"
        for t in free_t:
            a, b = sorted((t, plan.plane_type[k]))
            coeff = mapping.wall_coeff(plan.coeffs[(a, b)])
            fix, group = (f"wall{k}", "free") if len(free_t) == 1 else (f"wall{k}t{t}", f"wt{t}")
            out.append(f"fix {fix} {group} wall/gran granular {coeff.args(_g)} {_AXES[axis]}plane {lo_hi}")
    return out


def _plane_contact_expr(scene: Scene, atom: str | None) -> str:
    """Number of planes touched: Σ_k (|q − q_k| < r) per plane, for one atom ID or per atom."""
    terms = []
    for plane in scene.planes:
        axis = mapping.plane_axis(plane.normal)
        q = f"{_AXES[axis]}[{atom}]" if atom else _AXES[axis]
        r = f"c_rad[{atom}]" if atom else "c_rad"
        terms.append(f"(abs({q}-({_g(plane.point[axis])}))<{r})")
    return "+".join(terms)


def input_script(scene: Scene, plan: Plan) -> str:
    lines = [f"# dragbench -> LAMMPS pair_style granular: scene {scene.name!r}, hash {scene.content_hash}",
             "units si", "atom_style sphere", "atom_modify map array",
             "boundary " + " ".join("p" if per else "m" for per in scene.domain.periodic),
             "newton off", "comm_modify vel yes"]
    if plan.processors:
        lines.append("processors " + " ".join(str(n) for n in plan.processors))
    lines.append(f"read_data {DATA_NAME}")
    non_free = [t for t in range(1, plan.ntypes + 1) if plan.type_holding[t - 1] in ("frozen", "moved")]
    excl = " ".join(f"exclude type {a} {b}" for i, a in enumerate(non_free) for b in non_free[i:])
    lines += [f"neighbor {_g(_skin(scene))} bin", f"neigh_modify delay 0 every 1 check yes {excl}".rstrip()]
    lines.append("pair_style granular")
    for (a, b), coeff in sorted(plan.coeffs.items()):
        lines.append(f"pair_coeff {a} {b} {coeff.args(_g)}")
    lines.append(f"timestep {_g(scene.dt)}")
    free_t, frozen_t = _types_of(plan, "free"), _types_of(plan, "frozen")
    has_free = bool(free_t)
    if has_free:
        lines.append("group free type " + " ".join(map(str, free_t)))
    if frozen_t:
        lines += ["group frozen type " + " ".join(map(str, frozen_t)), "fix frz frozen freeze"]
    for k, (v, ids) in enumerate(plan.move_groups):
        lines += [f"group mv{k} id " + " ".join(str(i + 1) for i in ids),
                  f"fix mv{k} mv{k} move linear {_g(v[0])} {_g(v[1])} {_g(v[2])}"]
    g = np.asarray(scene.gravity)
    gmag = float(np.linalg.norm(g))
    gravity_on = has_free and gmag > 0
    if has_free:
        lines.append("fix integr free nve/sphere")
        if gravity_on:
            lines.append(f"fix grav free gravity {_g(gmag)} vector {_g(g[0] / gmag)} {_g(g[1] / gmag)} "
                         f"{_g(g[2] / gmag)}")
        lines += _plane_lines(scene, plan)
    # ------------------------------------------------------------------ measurements
    lines += ["compute nc all contact/atom", "compute rad all property/atom radius",
              "compute pu all property/atom xu yu zu", "compute om all property/atom omegax omegay omegaz",
              "variable st equal step"]
    if has_free:
        lines += ["compute ket free ke", "compute ker free erotate/sphere", "variable ke equal c_ket+c_ker",
                  "compute ncs free reduce sum c_nc"]
        if scene.planes:
            lines += [f"variable pcn atom {_plane_contact_expr(scene, None)}", "compute pcs free reduce sum v_pcn",
                      "variable coord equal (c_ncs+c_pcs)/count(free)"]
        else:
            lines.append("variable coord equal c_ncs/count(free)")
    else:
        lines += ["variable ke equal 0.0", "variable coord equal 0.0"]
    every = scene.sample_every
    gcols = global_columns(scene)
    gvals = {"step": "${st}", "kinetic_energy": "${ke}", "coordination": "${coord}"}
    lines.append(f'fix outg all print {every} "{" ".join(gvals[c] for c in gcols)}" file {GLOBAL_OUTPUT} '
                 f'screen no title "{" ".join(gcols)}"')
    for b in scene.recording.bodies:
        a = b + 1
        is_free = plan.holding[b] == "free"
        grav = [f"-mass[{a}]*({_g(g[k])})" if (is_free and gravity_on and g[k] != 0) else "" for k in range(3)]
        lines += [f"variable fx{b} equal fx[{a}]{grav[0]}", f"variable fy{b} equal fy[{a}]{grav[1]}",
                  f"variable fz{b} equal fz[{a}]{grav[2]}"]
        planes = _plane_contact_expr(scene, str(a)) if (is_free and scene.planes) else ""
        lines.append(f"variable nc{b} equal c_nc[{a}]" + (f"+{planes}" if planes else ""))
        vals = [f"${{fx{b}}}", f"${{fy{b}}}", f"${{fz{b}}}", f"${{nc{b}}}"]
        if scene.recording.body_states:
            lines += [f"variable x{b} equal c_pu[{a}][1]", f"variable y{b} equal c_pu[{a}][2]",
                      f"variable z{b} equal c_pu[{a}][3]",
                      f"variable vx{b} equal vx[{a}]", f"variable vy{b} equal vy[{a}]",
                      f"variable vz{b} equal vz[{a}]",
                      f"variable wx{b} equal c_om[{a}][1]", f"variable wy{b} equal c_om[{a}][2]",
                      f"variable wz{b} equal c_om[{a}][3]"]
            vals += [f"${{{q}{b}}}" for q in ("x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz")]
        cols = body_file_columns(scene, b)
        lines.append(f'fix outb{b} all print {every} "${{st}} {" ".join(vals)}" file {body_output_name(b)} '
                     f'screen no title "{" ".join(cols)}"')
    snap = snapshot_every(scene)
    if snap:
        lines += [f"dump snap all custom {snap} {SNAPSHOT_OUTPUT} id xu yu zu vx vy vz",
                  'dump_modify snap sort id format line "%d' + " %.17g" * 6 + '"']
    lines += final_state_lines(scene, "line ")
    n = scene.n_steps
    thermo_every = max(1, n // 10)
    lines += ["thermo_style custom step atoms v_ke", f"thermo {thermo_every}", "thermo_modify lost error norm no",
              f"run {n}", f'print "{MARKER} steps ${{st}}"']
    return "\n".join(lines) + "\n"
