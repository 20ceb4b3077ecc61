"""Arrays in, arrays out: set up a system, step it in compiled chunks, record samples.

:class:`System` is everything the compiled step needs, as plain arrays and scalars.  Optional physics are
``None`` (see :mod:`reference_engine.forces`), so a frictionless system holds no tangential history at all,
an elastic one no damping table, a system without gravity no gravity vector.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from .integrate import finish_step, run_steps, transfer_history
from .neighbours import build_pairs, split_small_large, wrap_positions
from .forces import compute_forces, pair_constants, plane_constants

log = logging.getLogger(__name__)

__all__ = ["System", "make_system", "simulate", "kinetic_energy"]

FREE, FROZEN, KINEMATIC = 0, 1, 2


@dataclass
class System:
    """State and parameters of one reference-engine run (all SI)."""
    pos: np.ndarray
    vel: np.ndarray
    omega: np.ndarray | None
    radius: np.ndarray
    mass: np.ndarray            # true masses (for energy); see ``mass_eff`` for contacts
    mass_eff: np.ndarray        # +inf for frozen and kinematic bodies
    inv_mass: np.ndarray        # 0 for non-free bodies
    inv_inertia: np.ndarray
    inertia: np.ndarray
    mat: np.ndarray
    role: np.ndarray
    gravity: np.ndarray | None
    e_star: np.ndarray
    g_star: np.ndarray
    alpha: np.ndarray | None
    mu: np.ndarray
    ct_ratio: float | None
    lengths: np.ndarray
    lower: np.ndarray
    periodic: np.ndarray
    plane_point: np.ndarray
    plane_normal: np.ndarray | None
    plane_mat: np.ndarray
    clamp: bool
    spring_total: bool
    cap_total: bool
    dt: float
    skin: float
    friction: bool
    # derived
    free_index: np.ndarray = field(init=False)
    moving_index: np.ndarray = field(init=False)
    movable: np.ndarray = field(init=False)
    large: np.ndarray = field(init=False)
    images: np.ndarray = field(init=False)   # periodic images removed by wrapping (see ``unwrapped_positions``)

    def __post_init__(self):
        self.free_index = np.flatnonzero(self.role == FREE).astype(np.int64)
        self.moving_index = np.flatnonzero(self.role != FROZEN).astype(np.int64)
        self.movable = self.role == FREE
        self.large = split_small_large(self.radius)
        self.images = np.zeros((len(self.radius), 3), np.int64)

    def unwrapped_positions(self) -> np.ndarray:
        """Centres with periodic wrapping undone (continuous trajectories), float64."""
        return self.pos.astype(np.float64) + self.images * self.lengths.astype(np.float64)

    @property
    def dtype(self):
        return self.pos.dtype


def make_system(positions, radii, velocities, angular_velocities, role, material, densities, e_star, g_star,
                alpha, mu, *, gravity=None, ct_ratio=None, lower=(0, 0, 0), upper=(1, 1, 1),
                periodic=(False, False, False), plane_point=None, plane_normal=None, plane_material=None,
                clamp=True, spring_total=False, cap_total=False, dt=1e-5, skin=None, rotation=None,
                dtype=np.float64) -> System:
    """Build a :class:`System`; ``alpha``/``gravity``/``ct_ratio``/planes may be None to elide those terms.

    ``mu`` all zero (no friction) drops the tangential spring and its history; rotation is then off too
    unless ``rotation=True`` (e.g. spinning grains must keep spinning).
    """
    dtype = np.dtype(dtype)
    radii = np.asarray(radii, dtype)
    role = np.asarray(role, np.int64)
    material = np.asarray(material, np.int64)
    mass = (4.0 / 3.0 * np.pi * radii.astype(np.float64) ** 3 * np.asarray(densities, float)[material]).astype(dtype)
    inertia = (0.4 * mass.astype(np.float64) * radii.astype(np.float64) ** 2).astype(dtype)
    free = role == FREE
    mass_eff = np.where(free, mass, np.inf).astype(dtype)
    inv_mass = np.where(free, 1.0 / mass, 0.0).astype(dtype)
    inv_inertia = np.where(free, 1.0 / inertia, 0.0).astype(dtype)
    friction = bool(np.any(np.asarray(mu) > 0))
    if rotation is None:
        rotation = friction
    vel = np.array(velocities, dtype)
    vel[role == FROZEN] = 0.0
    omega = np.array(angular_velocities, dtype) if rotation else None
    if omega is not None:
        omega[role == FROZEN] = 0.0
    lower = np.asarray(lower, float)
    lengths = np.asarray(upper, float) - lower
    if skin is None:
        skin = 0.2 * float(np.median(radii))
    has_planes = plane_normal is not None and len(plane_normal) > 0
    return System(
        pos=np.array(positions, dtype), vel=vel, omega=omega, radius=radii, mass=mass, mass_eff=mass_eff,
        inv_mass=inv_mass, inv_inertia=inv_inertia, inertia=inertia, mat=material, role=role,
        gravity=None if gravity is None else np.asarray(gravity, dtype),
        e_star=np.asarray(e_star, dtype), g_star=np.asarray(g_star, dtype),
        alpha=None if alpha is None else np.asarray(alpha, dtype), mu=np.asarray(mu, dtype),
        ct_ratio=None if ct_ratio is None else dtype.type(ct_ratio),
        lengths=lengths.astype(dtype), lower=lower.astype(dtype), periodic=np.asarray(periodic, np.bool_),
        plane_point=np.asarray(plane_point if has_planes else np.zeros((0, 3)), dtype).reshape(-1, 3),
        plane_normal=np.asarray(plane_normal, dtype).reshape(-1, 3) if has_planes else None,
        plane_mat=np.asarray(plane_material if has_planes else np.zeros(0), np.int64),
        clamp=bool(clamp), spring_total=bool(spring_total), cap_total=bool(cap_total), dt=float(dt),
        skin=float(skin), friction=friction,
    )


def kinetic_energy(system: System) -> float:
    """Translational + rotational kinetic energy of the free grains [J]."""
    f = system.free_index
    v = system.vel[f].astype(np.float64)
    ke = 0.5 * float(np.sum(system.mass[f].astype(np.float64) * np.einsum("ij,ij->i", v, v)))
    if system.omega is not None:
        w = system.omega[f].astype(np.float64)
        ke += 0.5 * float(np.sum(system.inertia[f].astype(np.float64) * np.einsum("ij,ij->i", w, w)))
    return ke


@dataclass
class Recorder:
    bodies: tuple[int, ...]
    body_states: bool
    record_ke: bool
    record_coordination: bool
    rows: list = field(default_factory=list)

    def sample(self, t, system, force, contacts):
        row = {"time": t}
        if self.record_ke:
            row["kinetic_energy"] = kinetic_energy(system)
        if self.record_coordination:
            free = system.free_index
            row["coordination"] = float(np.mean(contacts[free])) if len(free) else 0.0
        for b in self.bodies:
            row[f"fx_{b}"], row[f"fy_{b}"], row[f"fz_{b}"] = (float(x) for x in force[b])
            row[f"contacts_{b}"] = int(contacts[b])
            if self.body_states:
                row[f"x_{b}"], row[f"y_{b}"], row[f"z_{b}"] = (
                    float(x) for x in system.pos[b] + system.images[b] * system.lengths)
                row[f"vx_{b}"], row[f"vy_{b}"], row[f"vz_{b}"] = (float(x) for x in system.vel[b])
                w = system.omega[b] if system.omega is not None else np.zeros(3)
                row[f"wx_{b}"], row[f"wy_{b}"], row[f"wz_{b}"] = (float(x) for x in w)
        self.rows.append(row)


def simulate(system: System, n_steps: int, sample_every: int = 1, bodies=(), body_states=False,
             record_ke=True, record_coordination=True, snapshot_every: int = 0, progress: bool | None = None,
             stop_if=None, threads: int = 1):
    """Run ``n_steps`` steps; return (rows, snapshots, stats).

    rows: one dict per sample after steps m, 2m, …; snapshots: {"times", "positions", "velocities"} when
    ``snapshot_every``; stats: wall time, rebuilds, steps done.  ``threads`` > 1 splits the pair loop over
    that many Numba threads (each with its own force buffers).  ``stop_if(system)`` (called at every sample)
    returning a reason string ends the run early; the reason is reported in stats["stopped"].
    """
    dtype = system.dtype
    n = len(system.radius)
    force = np.zeros((n, 3), dtype)
    torque = np.zeros((n, 3), dtype) if system.omega is not None else None
    contacts = np.zeros(n, np.int64)
    wrap_positions(system.pos, system.lower, system.lengths, system.periodic, system.images)
    pair_i, pair_j = build_pairs(system.pos, system.radius, system.movable, system.large, system.lengths,
                                 system.lower, system.periodic, dtype.type(system.skin))
    history = np.zeros((len(pair_i), 3), dtype) if system.friction else None
    n_planes = 0 if system.plane_normal is None else len(system.plane_normal)
    plane_history = np.zeros((n * n_planes, 3), dtype) if (system.friction and n_planes) else None
    pos_at_build = system.pos.copy()
    dt = dtype.type(system.dt)
    skin = dtype.type(system.skin)
    # the forces of the initial state; like LAMMPS/LIGGGHTS set-up, this evaluation must not advance the
    # tangential springs (contacts present at t = 0 would otherwise carry an extra k_t v_t Δt), hence copies
    compute_forces(system.pos, system.vel, system.omega, system.radius, system.mass_eff, system.mat, pair_i, pair_j,
                   None if history is None else history.copy(), system.e_star, system.g_star, system.alpha, system.mu,
                   system.ct_ratio, system.lengths, system.periodic, system.plane_point, system.plane_normal,
                   system.plane_mat, None if plane_history is None else plane_history.copy(),
                   system.clamp, system.spring_total, system.cap_total, dt, force, torque, contacts)
    recorder = Recorder(tuple(bodies), body_states, record_ke, record_coordination)
    snapshots = {"times": [], "positions": [], "velocities": []}
    chunk = max(1, int(sample_every))
    if snapshot_every:
        chunk = int(np.gcd(chunk, int(snapshot_every)))
    start = time.perf_counter()
    rebuilds = 0
    done = 0
    stopped = ""
    bar = None
    if progress is None:
        progress = n * n_steps > 5e7  # runs longer than a few seconds
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=n_steps, unit="step", desc="reference", leave=False)
    constants = pair_constants(pair_i, pair_j, system.radius, system.mass_eff, system.mat, system.e_star,
                               system.g_star, system.alpha, system.mu)
    common = (system.radius, system.mass_eff, system.inv_mass, system.inv_inertia)
    planes = (system.ct_ratio, system.plane_point, system.plane_normal,
              *plane_constants(system.radius, system.mass_eff, system.mat, system.plane_mat, system.e_star,
                               system.g_star, system.alpha, system.mu))
    buffers = None
    if threads > 1:
        import numba
        threads = min(threads, numba.config.NUMBA_NUM_THREADS)
        numba.set_num_threads(threads)
        buffers = (np.zeros((threads, n, 3), dtype), np.zeros((threads, n, 3), dtype) if torque is not None else None,
                   np.zeros((threads, n), np.int64))
    flags = (system.clamp, system.spring_total, system.cap_total)
    try:
        while done < n_steps:
            steps = min(chunk, n_steps - done)
            left = steps
            while left:
                completed, stale = run_steps(
                    left, dt, system.pos, system.vel, system.omega, force, torque, contacts, *common,
                    system.free_index, system.moving_index, system.gravity, pair_i, pair_j, *constants, history,
                    pos_at_build, skin, system.lengths, system.periodic, *planes, plane_history, *flags, buffers)
                left -= completed
                if stale:
                    wrap_positions(system.pos, system.lower, system.lengths, system.periodic, system.images)
                    new_i, new_j = build_pairs(system.pos, system.radius, system.movable, system.large,
                                               system.lengths, system.lower, system.periodic, skin)
                    if history is not None:
                        history = transfer_history(pair_i, pair_j, history, new_i, new_j, n)
                    pair_i, pair_j = new_i, new_j
                    constants = pair_constants(pair_i, pair_j, system.radius, system.mass_eff, system.mat,
                                               system.e_star, system.g_star, system.alpha, system.mu)
                    pos_at_build[:] = system.pos
                    rebuilds += 1
                    finish_step(dt, system.pos, system.vel, system.omega, force, torque, contacts, *common,
                                system.free_index, system.gravity, pair_i, pair_j, *constants, history,
                                system.lengths, system.periodic, *planes, plane_history, *flags, buffers)
                    left -= 1
            done += steps
            if bar is not None:
                bar.update(steps)
            if done % sample_every == 0:
                recorder.sample(done * system.dt, system, force, contacts)
                if stop_if is not None:
                    stopped = stop_if(system) or ""
                    if stopped:
                        break
            if snapshot_every and done % snapshot_every == 0:
                snapshots["times"].append(done * system.dt)
                snapshots["positions"].append(system.unwrapped_positions())
                snapshots["velocities"].append(system.vel.copy())
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    log.debug("reference: %d steps, %d particles, %.3f s, %d rebuilds", done, n, wall, rebuilds)
    snaps = {k: np.asarray(v) for k, v in snapshots.items()} if snapshots["times"] else {}
    return recorder.rows, snaps, {"wall_time": wall, "rebuilds": rebuilds, "steps": done, "stopped": stopped,
                                  "pairs": int(len(pair_i))}
