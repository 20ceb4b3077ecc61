"""The LAMMPS-style input recipe shared by the LIGGGHTS and LAMMPS adapters: ``particles.data`` and the parts
of ``in.dragbench`` that both engines read the same way.

Layout of a run (each adapter's ``inputs`` adds its contact law: LIGGGHTS' ``fix property/global`` tables and
``pair_style gran``, LAMMPS' ``pair_style granular`` with one ``pair_coeff`` per type pair):
- ``read_data`` of the exact particles: Atoms ``id type diameter density x y z ix iy iz`` and Velocities
  ``id vx vy vz wx wy wz`` (:func:`data_file_text`), so both engines start from the scene's state;
- one atom type per (material, how the particle is held) actually present, plus one type per plane material
  that no particle carries (:func:`layout`);
- free grains: ``fix nve/sphere`` and ``fix gravity`` (only they feel gravity); frozen grains: ONE ``fix
  freeze`` (so their contacts use m* = m_grain); kinematic bodies (and frozen bodies whose force is recorded,
  since fix freeze zeroes forces before output): ``fix move linear`` at their velocity with density × 1e12 (so
  m* = m_grain to 1e-12); pairs of non-free bodies excluded from the neighbour list (fixed–fixed overlaps
  exert no force, as in the reference engine) (:func:`preamble_lines`, :func:`holding_lines`);
- every ``sample_every`` steps ``fix print`` (15 significant digits) writes one global file (kinetic energy,
  coordination) and one file per recorded body (force = fx[ID] − m g for a free body, contact count from
  ``compute contact/atom`` plus the planes it touches, unwrapped position, velocity, ω)
  (:func:`measurement_lines`);
- snapshots (``recording.snapshot_interval``): ``dump custom`` of id, unwrapped position and velocity, sorted
  by id, 17 significant digits; the final state: the same with ω at the last step (:func:`dump_lines`);
- thermo rows (step, atoms, kinetic energy) every :func:`adapters.progress.progress_every` steps — what a
  running engine's progress is read from; after ``run n_steps`` the completion marker ``DRAGBENCH_DONE
  steps <n>``; ``thermo_modify lost error`` turns a lost atom into an ERROR (:func:`run_lines`).

The engines' syntax differs in three places, passed explicitly: the atom style and ghost-velocity command
(:func:`preamble_lines`), and ``dump_modify ... format``, which takes the keyword ``line`` in LAMMPS only
(:func:`dump_lines`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from adapters.progress import progress_every
from adapters.errors import SceneNotSupported
from adapters.scene import Role, Scene

from .mapping import AXES, HEAVY_DENSITY_FACTOR, plane_axis

__all__ = ["INPUT_NAME", "DATA_NAME", "GLOBAL_OUTPUT", "SNAPSHOT_OUTPUT", "SNAPSHOT_COLUMNS", "FINAL_OUTPUT",
           "FINAL_COLUMNS", "MARKER", "MAX_MOVE_GROUPS", "fmt", "snapshot_every", "body_output_name",
           "global_columns", "body_file_columns", "output_names", "Layout", "layout", "data_file_text",
           "types_of", "plane_contact_expr", "data_title", "preamble_lines", "holding_lines", "measurement_lines",
           "dump_lines", "run_lines"]

INPUT_NAME = "in.dragbench"
DATA_NAME = "particles.data"
GLOBAL_OUTPUT = "dragbench_global.txt"
SNAPSHOT_OUTPUT = "dragbench_snapshots.dump"
SNAPSHOT_COLUMNS = ["id", "xu", "yu", "zu", "vx", "vy", "vz"]
FINAL_OUTPUT = "dragbench_final.dump"
#: the final state every engine returns (Result.snapshots final_positions/velocities/angular_velocities)
FINAL_COLUMNS = ["id", "xu", "yu", "zu", "vx", "vy", "vz", "omegax", "omegay", "omegaz"]
MARKER = "DRAGBENCH_DONE"
MAX_MOVE_GROUPS = 20          # LAMMPS and LIGGGHTS allow 32 groups in all


def fmt(x: float) -> str:
    """A float written so LAMMPS / LIGGGHTS read back the same double."""
    return repr(float(x))


# ----------------------------------------------------------------------------------------- outputs
def snapshot_every(scene: Scene) -> int:
    """Steps between snapshots (0: none), rounded as the reference engine rounds it."""
    interval = scene.recording.snapshot_interval
    return int(round(interval / scene.dt)) if interval else 0


def body_output_name(body: int) -> str:
    return f"dragbench_body_{body}.txt"


def global_columns(scene: Scene) -> list[str]:
    cols = ["step"]
    if scene.recording.kinetic_energy:
        cols.append("kinetic_energy")
    if scene.recording.coordination:
        cols.append("coordination")
    return cols


def body_file_columns(scene: Scene, body: int) -> list[str]:
    cols = ["step", f"fx_{body}", f"fy_{body}", f"fz_{body}", f"contacts_{body}"]
    if scene.recording.body_states:
        cols += [f"{q}_{body}" for q in ("x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz")]
    return cols


def output_names(scene: Scene) -> list[str]:
    """The files a run writes besides its log (removed before a run, so a previous run's are never read)."""
    return [GLOBAL_OUTPUT, SNAPSHOT_OUTPUT, FINAL_OUTPUT] + [body_output_name(b) for b in scene.recording.bodies]


# ----------------------------------------------------------------------------------------- atom types
@dataclass(kw_only=True)
class Layout:
    """The atom types and holding groups of a run, derived once from the scene (each adapter's ``Plan``
    adds its contact-law coefficients per type pair)."""
    atom_type: np.ndarray                       #: (N,) atom type (1-based) of each particle
    holding: np.ndarray                         #: (N,) 'free' | 'frozen' | 'moved'
    type_material: list[int]                    #: material index of each type (index 0 = type 1)
    type_holding: list[str]                     #: 'free' | 'frozen' | 'moved' | 'plane' per type
    plane_type: list[int]                       #: atom type of each plane's material
    move_groups: list[tuple[tuple[float, float, float], list[int]]] = field(default_factory=list)
    processors: tuple[int, int, int] | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def ntypes(self) -> int:
        return len(self.type_material)

    def fields(self) -> dict:
        """The layout's fields, to build an adapter's Plan from: ``Plan(**layout.fields(), ...)``."""
        return {name: getattr(self, name) for name in Layout.__dataclass_fields__}


def layout(scene: Scene, holding: np.ndarray, processors: tuple[int, int, int] | None, label: str) -> Layout:
    """Atom types in order of first appearance of (material, holding), then plane-only materials; one
    ``fix move`` group per distinct kinematic velocity (SceneNotSupported beyond MAX_MOVE_GROUPS, naming
    the engine ``label``)."""
    p = scene.particles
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
    groups: dict[tuple[float, float, float], list[int]] = {}
    for i in np.flatnonzero(holding == "moved"):
        v = tuple(float(x) for x in p.velocities[i]) if p.role[i] == Role.KINEMATIC else (0.0, 0.0, 0.0)
        groups.setdefault(v, []).append(int(i))
    if len(groups) > MAX_MOVE_GROUPS:
        raise SceneNotSupported(f"kinematic velocities: {len(groups)} distinct vectors, the {label} input allows "
                                f"at most {MAX_MOVE_GROUPS} (one fix move group each)")
    notes = []
    if np.any(holding == "moved"):
        notes.append(f"kinematic bodies (and recorded frozen bodies) moved by fix move linear with density x "
                     f"{HEAVY_DENSITY_FACTOR:g}, so m* = m_grain to 1e-12 in their contacts")
    recorded_frozen = [b for b in scene.recording.bodies if p.role[b] == Role.FROZEN]
    if recorded_frozen:
        notes.append(f"recorded frozen bodies {recorded_frozen} held by fix move linear 0 0 0 (not fix freeze, "
                     "which zeroes forces before output)")
    return Layout(atom_type=atom_type, holding=holding, type_material=[k[0] for k in keys],
                  type_holding=[k[1] for k in keys], plane_type=plane_type,
                  move_groups=sorted(groups.items(), key=lambda kv: min(kv[1])), processors=processors, notes=notes)


def types_of(plan: Layout, holding: str) -> list[int]:
    """The atom types (1-based) held as ``holding``."""
    return [k + 1 for k, h in enumerate(plan.type_holding) if h == holding]


# ----------------------------------------------------------------------------------------- data file
def data_title(scene: Scene) -> str:
    """The data file's title line: the constant ``dragbench <scene content hash>`` (74 characters).

    LAMMPS and LIGGGHTS read the first line of a data file as a free-text title, but LIGGGHTS keeps only
    256 bytes of it and a newline in it starts the header, where a line such as ``0.03 0 0 xy xz yz`` makes the
    box triclinic (LAMMPS documentation, ``read_data``: "The first line is a title"; LIGGGHTS-PUBLIC
    src/read_data.cpp reads it with a 256-byte ``fgets``).  So no name reaches it, only hex digits."""
    return f"dragbench {scene.content_hash}"


def data_file_text(scene: Scene, plan: Layout) -> str:
    """read_data file: Atoms ``id type diameter density x y z ix iy iz`` and Velocities ``id vx vy vz wx wy wz``.

    Periodic coordinates are wrapped into the box with image flags so that the unwrapped position is the
    scene's; frozen bodies get zero velocity; moved bodies get density × HEAVY_DENSITY_FACTOR.
    """
    p = scene.particles
    lo, hi = np.asarray(scene.domain.lower), np.asarray(scene.domain.upper)
    length = hi - lo
    lines = [data_title(scene), "",
             f"{p.count} atoms", f"{plan.ntypes} atom types", ""]
    for a in range(3):
        lines.append(f"{fmt(lo[a])} {fmt(hi[a])} {AXES[a]}lo {AXES[a]}hi")
    lines += ["", "Atoms", ""]
    for i in range(p.count):
        x = p.positions[i].copy()
        image = [0, 0, 0]
        for a in range(3):
            if scene.domain.periodic[a]:
                k = math.floor((x[a] - lo[a]) / length[a])
                x[a] -= k * length[a]
                if x[a] >= hi[a]:          # rounding at the upper face
                    x[a] -= length[a]
                    k += 1
                image[a] = int(k)
        rho = scene.materials[int(p.material[i])].density
        if plan.holding[i] == "moved":
            rho *= HEAVY_DENSITY_FACTOR
        lines.append(f"{i + 1} {plan.atom_type[i]} {fmt(2.0 * p.radii[i])} {fmt(rho)} "
                     f"{fmt(x[0])} {fmt(x[1])} {fmt(x[2])} {image[0]} {image[1]} {image[2]}")
    lines += ["", "Velocities", ""]
    for i in range(p.count):
        if p.role[i] == Role.FROZEN:
            v = w = (0.0, 0.0, 0.0)
        else:
            v, w = p.velocities[i], p.angular_velocities[i]
        lines.append(f"{i + 1} {fmt(v[0])} {fmt(v[1])} {fmt(v[2])} {fmt(w[0])} {fmt(w[1])} {fmt(w[2])}")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------- script
def _skin(scene: Scene) -> float:
    """Neighbour skin: half the smallest radius (rebuilds are checked every step, delay 0)."""
    return 0.5 * float(np.min(scene.particles.radii))


def plane_contact_expr(scene: Scene, atom: str | None, label: str) -> str:
    """Number of planes touched: Σ_k (|q − q_k| < r) per plane, for one atom ID or per atom."""
    terms = []
    for plane in scene.planes:
        axis = plane_axis(plane.normal, label)
        q = f"{AXES[axis]}[{atom}]" if atom else AXES[axis]
        r = f"c_rad[{atom}]" if atom else "c_rad"
        terms.append(f"(abs({q}-({fmt(plane.point[axis])}))<{r})")
    return "+".join(terms)


def preamble_lines(scene: Scene, plan: Layout, comment: str, atom_style: str, comm: str,
                   before_read: list[str] = ()) -> list[str]:
    """Units, atom style, boundary, processor grid, ``read_data`` and the neighbour list (non-free type pairs
    excluded).  ``atom_style`` is ``granular`` (LIGGGHTS) or ``sphere`` (LAMMPS); ``comm`` the command that
    sends ghost velocities (``communicate single vel yes`` / ``comm_modify vel yes``); ``before_read`` the
    engine's global settings that must precede ``read_data``."""
    lines = [f"# dragbench -> {comment}: scene {scene.content_hash}",
             "units si", f"atom_style {atom_style}", "atom_modify map array",
             "boundary " + " ".join("p" if per else "m" for per in scene.domain.periodic), "newton off", comm]
    if plan.processors:
        lines.append("processors " + " ".join(str(n) for n in plan.processors))
    lines += list(before_read)
    lines.append(f"read_data {DATA_NAME}")
    non_free = [t for t in range(1, plan.ntypes + 1) if plan.type_holding[t - 1] in ("frozen", "moved")]
    excl = " ".join(f"exclude type {a} {b}" for i, a in enumerate(non_free) for b in non_free[i:])
    return lines + [f"neighbor {fmt(_skin(scene))} bin", f"neigh_modify delay 0 every 1 check yes {excl}".rstrip()]


def _gravity_on(scene: Scene, plan: Layout) -> bool:
    return bool(types_of(plan, "free")) and float(np.linalg.norm(scene.gravity)) > 0


def holding_lines(scene: Scene, plan: Layout, walls: list[str]) -> list[str]:
    """The timestep, groups free / frozen (``fix freeze``) / mv<k> (``fix move linear``), and for the free
    grains ``fix nve/sphere``, ``fix gravity`` and the engine's wall fixes ``walls``."""
    lines = [f"timestep {fmt(scene.dt)}"]
    free_t, frozen_t = types_of(plan, "free"), types_of(plan, "frozen")
    if free_t:
        lines.append("group free type " + " ".join(map(str, free_t)))
    if frozen_t:
        lines += ["group frozen type " + " ".join(map(str, frozen_t)), "fix frz frozen freeze"]
    for k, (v, ids) in enumerate(plan.move_groups):
        lines += [f"group mv{k} id " + " ".join(str(i + 1) for i in ids),
                  f"fix mv{k} mv{k} move linear {fmt(v[0])} {fmt(v[1])} {fmt(v[2])}"]
    if free_t:
        lines.append("fix integr free nve/sphere")
        if _gravity_on(scene, plan):
            g = np.asarray(scene.gravity)
            gmag = float(np.linalg.norm(g))
            lines.append(f"fix grav free gravity {fmt(gmag)} vector {fmt(g[0] / gmag)} {fmt(g[1] / gmag)} "
                         f"{fmt(g[2] / gmag)}")
        lines += walls
    return lines


def measurement_lines(scene: Scene, plan: Layout, label: str) -> list[str]:
    """Computes and ``fix print`` tables: the global file and one file per recorded body (see the module
    docstring); a free body's force excludes its weight, and only free grains touch planes."""
    has_free = bool(types_of(plan, "free"))
    lines = ["compute nc all contact/atom", "compute rad all property/atom radius",
             "compute pu all property/atom xu yu zu", "compute om all property/atom omegax omegay omegaz",
             "variable st equal step"]
    if has_free:
        lines += ["compute ket free ke", "compute ker free erotate/sphere", "variable ke equal c_ket+c_ker",
                  "compute ncs free reduce sum c_nc"]
        if scene.planes:
            lines += [f"variable pcn atom {plane_contact_expr(scene, None, label)}",
                      "compute pcs free reduce sum v_pcn", "variable coord equal (c_ncs+c_pcs)/count(free)"]
        else:
            lines.append("variable coord equal c_ncs/count(free)")
    else:
        lines += ["variable ke equal 0.0", "variable coord equal 0.0"]
    every = scene.sample_every
    gcols = global_columns(scene)
    gvals = {"step": "${st}", "kinetic_energy": "${ke}", "coordination": "${coord}"}
    lines.append(f'fix outg all print {every} "{" ".join(gvals[c] for c in gcols)}" file {GLOBAL_OUTPUT} '
                 f'screen no title "{" ".join(gcols)}"')
    g = np.asarray(scene.gravity)
    gravity_on = _gravity_on(scene, plan)
    for b in scene.recording.bodies:
        a = b + 1
        is_free = plan.holding[b] == "free"
        grav = [f"-mass[{a}]*({fmt(g[k])})" if (is_free and gravity_on and g[k] != 0) else "" for k in range(3)]
        lines += [f"variable fx{b} equal fx[{a}]{grav[0]}", f"variable fy{b} equal fy[{a}]{grav[1]}",
                  f"variable fz{b} equal fz[{a}]{grav[2]}"]
        planes = plane_contact_expr(scene, str(a), label) if is_free else ""   # walls act on free grains only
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
    return lines


def dump_lines(scene: Scene, format_keyword: str) -> list[str]:
    """Snapshots every snapshot_every steps (id, unwrapped position, velocity) and the final state (the same
    and ω, every n_steps: so at step 0 and the last step), sorted by id with 17 significant digits: the
    final state the reference engine and YADE return.  ``format_keyword`` is ``"line "`` for LAMMPS, whose
    ``dump_modify format`` takes a keyword, ``""`` for LIGGGHTS."""
    lines = []
    snap = snapshot_every(scene)
    if snap:
        lines += [f"dump snap all custom {snap} {SNAPSHOT_OUTPUT} " + " ".join(SNAPSHOT_COLUMNS),
                  f'dump_modify snap sort id format {format_keyword}"%d' + " %.17g" * 6 + '"']
    return lines + [f"dump final all custom {scene.n_steps} {FINAL_OUTPUT} " + " ".join(FINAL_COLUMNS),
                    f'dump_modify final sort id format {format_keyword}"%d'
                    + " %.17g" * (len(FINAL_COLUMNS) - 1) + '"']


def run_lines(scene: Scene) -> list[str]:
    """Thermo output (step, atoms, KE: the rows :func:`adapters.lammps_family.parse.latest_step` reads for a
    running engine's progress) every :func:`adapters.progress.progress_every` steps, lost atoms an ERROR, ``run
    n_steps``, then the completion marker."""
    n = scene.n_steps
    return ["thermo_style custom step atoms v_ke", f"thermo {progress_every(n)}", "thermo_modify lost error norm no flush yes",
            f"run {n}", f'print "{MARKER} steps ${{st}}"']
