"""Write a Scene as a LIGGGHTS 3.8.0 input script (``in.dragbench``) and data file (``particles.data``).

Layout of the run:
- one atom type per (material, how LIGGGHTS holds the particle) actually present, plus one type per plane
  material that no particle carries; per-type youngsModulus/poissonsRatio and per-type-pair
  coefficientRestitution/coefficientFriction (``fix property/global``);
- free grains: ``fix nve/sphere`` and ``fix gravity`` (only they feel gravity); frozen grains: ONE
  ``fix freeze`` (so their contacts use m* = m_grain); kinematic bodies (and frozen bodies whose force is
  recorded, since fix freeze zeroes forces before output): ``fix move linear`` at their velocity with
  density × 1e12 (so m* = m_grain to 1e-12); pairs of non-free bodies are excluded from the neighbour list
  (fixed–fixed overlaps exert no force, as in the reference engine);
- axis-aligned planes: ``fix wall/gran ... primitive type T xplane|yplane|zplane`` (R* = r, m* = m_grain);
- output every ``sample_every`` steps with ``fix print`` (15 significant digits): one global file (kinetic
  energy, coordination) and one file per recorded body (force = fx[ID] − m g for a free body, contact count
  from ``compute contact/atom`` plus the planes it touches, unwrapped position, velocity, ω);
- snapshots (``recording.snapshot_interval``): ``dump custom`` of id, unwrapped position and velocity, sorted
  by id, 17 significant digits;
- a divergence guard: the run stops with an error once the kinetic energy passes the divergence limit
  (see :func:`_guard_lines`);
- after ``run n_steps`` the script prints the completion marker ``DRAGBENCH_DONE steps <n>``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from adapters.errors import SceneNotSupported
from adapters.scene import Role, Scene

from . import mapping

__all__ = ["INPUT_NAME", "DATA_NAME", "GLOBAL_OUTPUT", "SNAPSHOT_OUTPUT", "FINAL_OUTPUT", "FINAL_COLUMNS", "final_state_lines", "MARKER", "snapshot_every", "Plan", "make_plan", "data_file_text",
           "input_script", "body_output_name", "global_columns", "body_file_columns"]

INPUT_NAME = "in.dragbench"
DATA_NAME = "particles.data"
GLOBAL_OUTPUT = "dragbench_global.txt"
SNAPSHOT_OUTPUT = "dragbench_snapshots.dump"
FINAL_OUTPUT = "dragbench_final.dump"
#: the final state every engine returns (Result.snapshots final_positions/velocities/angular_velocities)
FINAL_COLUMNS = ["id", "xu", "yu", "zu", "vx", "vy", "vz", "omegax", "omegay", "omegaz"]
MARKER = "DRAGBENCH_DONE"
GUARD = "dragbench_guard"           #: the divergence guard's variable and fix
GUARD_OUTPUT = "dragbench_guard.txt"
GUARD_ERROR = "Sqrt of negative value in variable formula"   #: LIGGGHTS' error when the guard trips
MAX_MOVE_GROUPS = 20          # LIGGGHTS allows 32 groups in all
_AXES = "xyz"


def _g(x: float) -> str:
    """A float written so LIGGGHTS reads back the same double."""
    return repr(float(x))


def snapshot_every(scene: Scene) -> int:
    """Steps between snapshots (0: none), rounded as the reference engine rounds it."""
    interval = scene.recording.snapshot_interval
    return int(round(interval / scene.dt)) if interval else 0


def final_state_lines(scene: Scene, format_keyword: str = "") -> list[str]:
    """A ``dump custom`` every n_steps (so at step 0 and at the last step) of id, unwrapped position, velocity
    and ω, sorted by id with 17 significant digits: the final state the reference engine and YADE return.
    ``format_keyword`` is ``"line "`` for LAMMPS, whose dump_modify format takes a keyword."""
    return [f"dump final all custom {scene.n_steps} {FINAL_OUTPUT} " + " ".join(FINAL_COLUMNS),
            f'dump_modify final sort id format {format_keyword}"%d' + " %.17g" * (len(FINAL_COLUMNS) - 1) + '"']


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


@dataclass
class Plan:
    """Everything the two files need, derived once from the scene."""
    atom_type: np.ndarray                       #: (N,) LIGGGHTS type (1-based) of each particle
    holding: np.ndarray                         #: (N,) 'free' | 'frozen' | 'moved'
    type_material: list[int]                    #: material index of each type (index 0 = type 1)
    type_holding: list[str]                     #: 'free' | 'frozen' | 'moved' | 'plane' per type
    plane_type: list[int]                       #: LIGGGHTS type of each plane's material
    restitution: np.ndarray                     #: (T, T) coefficientRestitution e_L
    friction: np.ndarray                        #: (T, T) coefficientFriction μ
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
    t = len(keys)
    e_l = np.ones((t, t))
    mu = np.zeros((t, t))
    for a in range(t):
        for b in range(t):
            ma, mb = mats[keys[a][0]], mats[keys[b][0]]
            e_pair = mapping.pair_restitution(ma, mb)
            if "free" in (keys[a][1], keys[b][1]):
                e_l[a, b] = mapping.liggghts_restitution(e_pair, scene.contact_model.damping_end)
            else:  # two non-free bodies never interact (excluded, walls act on free grains only)
                e_l[a, b] = 1.0
            mu[a, b] = mapping.pair_friction(ma, mb)
    groups: dict[tuple[float, float, float], list[int]] = {}
    for i in np.flatnonzero(holding == "moved"):
        v = tuple(float(x) for x in p.velocities[i]) if p.role[i] == Role.KINEMATIC else (0.0, 0.0, 0.0)
        groups.setdefault(v, []).append(int(i))
    if len(groups) > MAX_MOVE_GROUPS:
        raise SceneNotSupported(f"kinematic velocities: {len(groups)} distinct vectors, LIGGGHTS input allows "
                                f"at most {MAX_MOVE_GROUPS} (one fix move group each)")
    notes = []
    if np.any(holding == "moved"):
        notes.append(f"kinematic bodies (and recorded frozen bodies) moved by fix move linear with density x "
                     f"{mapping.HEAVY_DENSITY_FACTOR:g}, so m* = m_grain to 1e-12 in their contacts")
    recorded_frozen = [b for b in scene.recording.bodies if p.role[b] == Role.FROZEN]
    if recorded_frozen:
        notes.append(f"recorded frozen bodies {recorded_frozen} held by fix move linear 0 0 0 (not fix freeze, "
                     "which zeroes forces before output)")
    return Plan(atom_type=atom_type, holding=holding, type_material=[k[0] for k in keys],
                type_holding=[k[1] for k in keys], plane_type=plane_type, restitution=e_l, friction=mu,
                move_groups=sorted(groups.items(), key=lambda kv: min(kv[1])), processors=processors, notes=notes)


# ----------------------------------------------------------------------------------------- data file
def data_file_text(scene: Scene, plan: Plan) -> str:
    """read_data file: Atoms ``id type diameter density x y z ix iy iz`` and Velocities ``id vx vy vz wx wy wz``.

    Periodic coordinates are wrapped into the box with image flags so that the unwrapped position is the
    scene's; frozen bodies get zero velocity; moved bodies get density × HEAVY_DENSITY_FACTOR.
    """
    p = scene.particles
    lo, hi = np.asarray(scene.domain.lower), np.asarray(scene.domain.upper)
    length = hi - lo
    lines = [f"dragbench scene {scene.name} {scene.content_hash[:16]}", "",
             f"{p.count} atoms", f"{plan.ntypes} atom types", ""]
    for a in range(3):
        lines.append(f"{_g(lo[a])} {_g(hi[a])} {_AXES[a]}lo {_AXES[a]}hi")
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
            rho *= mapping.HEAVY_DENSITY_FACTOR
        lines.append(f"{i + 1} {plan.atom_type[i]} {_g(2.0 * p.radii[i])} {_g(rho)} "
                     f"{_g(x[0])} {_g(x[1])} {_g(x[2])} {image[0]} {image[1]} {image[2]}")
    lines += ["", "Velocities", ""]
    for i in range(p.count):
        if p.role[i] == Role.FROZEN:
            v = w = (0.0, 0.0, 0.0)
        else:
            v, w = p.velocities[i], p.angular_velocities[i]
        lines.append(f"{i + 1} {_g(v[0])} {_g(v[1])} {_g(v[2])} {_g(w[0])} {_g(w[1])} {_g(w[2])}")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------- script
def _skin(scene: Scene) -> float:
    """Neighbour skin: half the smallest radius (rebuilds are checked every step, delay 0)."""
    return 0.5 * float(np.min(scene.particles.radii))


def _types_of(plan: Plan, holding: str) -> list[int]:
    return [k + 1 for k, h in enumerate(plan.type_holding) if h == holding]


def _matrix(values: np.ndarray) -> str:
    return " ".join(_g(x) for x in values.ravel())


def _plane_lines(scene: Scene, plan: Plan, model: str) -> list[str]:
    out = []
    for k, plane in enumerate(scene.planes):
        axis = mapping.plane_axis(plane.normal)
        out.append(f"fix wall{k} free wall/gran {model} primitive type {plan.plane_type[k]} "
                   f"{_AXES[axis]}plane {_g(plane.point[axis])} {_model_settings(scene)}")
    return out


def _model_settings(scene: Scene) -> str:
    return " ".join(f"{k} {v}" for k, v in mapping.model_settings(scene).items())


def _plane_contact_expr(scene: Scene, atom: str | None) -> str:
    """Number of planes touched: Σ_k (|q − q_k| < r) per plane, for one atom ID or per atom."""
    terms = []
    for plane in scene.planes:
        axis = mapping.plane_axis(plane.normal)
        q = f"{_AXES[axis]}[{atom}]" if atom else _AXES[axis]
        r = f"c_rad[{atom}]" if atom else "c_rad"
        terms.append(f"(abs({q}-({_g(plane.point[axis])}))<{r})")
    return "+".join(terms)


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
    p = scene.particles
    lines = [f"# dragbench -> LIGGGHTS 3.8.0: scene {scene.name!r}, hash {scene.content_hash}",
             "units si", "atom_style granular", "atom_modify map array",
             "boundary " + " ".join("p" if per else "m" for per in scene.domain.periodic),
             "newton off", "communicate single vel yes"]
    if plan.processors:
        lines.append("processors " + " ".join(str(n) for n in plan.processors))
    lines += mapping.particle_flags(scene)
    lines.append(f"read_data {DATA_NAME}")
    non_free = [t for t in range(1, plan.ntypes + 1) if plan.type_holding[t - 1] in ("frozen", "moved")]
    excl = " ".join(f"exclude type {a} {b}" for i, a in enumerate(non_free) for b in non_free[i:])
    lines += [f"neighbor {_g(_skin(scene))} bin", f"neigh_modify delay 0 every 1 check yes {excl}".rstrip()]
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
    lines += [f"pair_style gran {model} {_model_settings(scene)}", "pair_coeff * *",
              f"timestep {_g(scene.dt)}"]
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
        lines += _plane_lines(scene, plan, model)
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
        planes = _plane_contact_expr(scene, str(a)) if is_free else ""  # walls act on free grains only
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
                  'dump_modify snap sort id format "%d' + " %.17g" * 6 + '"']
    lines += final_state_lines(scene)
    n = scene.n_steps
    thermo_every = max(1, n // 10)
    lines += _guard_lines(scene)
    lines += ["thermo_style custom step atoms v_ke", f"thermo {thermo_every}", "thermo_modify lost error norm no",
              f"run {n}", f'print "{MARKER} steps ${{st}}"']
    return "\n".join(lines) + "\n"
