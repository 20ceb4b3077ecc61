"""Arrays in, arrays out: set up a system, step it in compiled chunks, record samples.

:class:`System` is everything a run needs, as plain arrays and scalars.  Optional physics are ``None`` (see
:mod:`reference_engine.forces`), so a frictionless system holds no tangential history at all, an elastic one
no damping table, a system without gravity no gravity vector.  :func:`simulate` hands the compiled step the
named structures of :mod:`reference_engine.state` built from it, and stops a diverging run with
:class:`BlowUp`.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .checkpoint import Checkpointing, CheckpointMismatch, RunState, mismatch, system_fingerprint
from .forces import (all_plane_forces, count_contacts, listed_constants, listed_normal_stiffness, max_overlap_ratio,
                     pair_forces, plane_constants)
from .integrate import finish_step, finish_step_threaded, run_steps, run_steps_threaded, transfer_history
from .neighbours import build_pairs, slab_order, split_small_large, wrap_positions
from .progress import Progress, wants_bar
from .state import Bodies, Box, Law, Pairs, Planes, contact_flags

log = logging.getLogger(__name__)

__all__ = ["System", "make_system", "simulate", "kinetic_energy", "BlowUp", "LeftDomain", "kernels_cached",
           "COMPILE_SECONDS", "DEADLINE_EVERY", "Checkpointing", "CheckpointMismatch", "RunState"]

# measured cold compile of one effect combination's step kernel on the 2-core development machine
COMPILE_SECONDS = 30

#: most steps between two looks at a run's ``deadline``, whatever its sampling (the blow-up check's
#: ``check_every`` = 500 chunks usually come first).  One more chunk boundary per DEADLINE_EVERY steps costs
#: one kernel dispatch: 2·10⁶ steps of a 2-grain scene with ``check_every=0`` ran at 635–910 ns/step without
#: a deadline and 647–991 ns/step with one (3 runs each, 2026-12-25 on the shared 2-core machine: no difference
#: above its noise); 1 000 steps of the 5 000-grain benchmark bed take about 1 s at 6.5e6 particle-steps/s
DEADLINE_EVERY = 1000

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
    radius_arm: bool            # contact-point velocity with the full radii (LAMMPS), else r − δ/2
    twist: bool                 # YADE's twist of the incremental spring about the normal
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


def sphere_masses(radii: np.ndarray, densities: np.ndarray) -> np.ndarray:
    """m = (4/3) π r³ ρ of each sphere (float64 in, float64 out).

    r³ comes from the C library's ``pow``, one radius at a time, not from NumPy's power loop: NumPy picks
    that loop by the CPU (its AVX-512 one differs from libm by an ulp for about 5 % of radii), and one ulp
    in a mass is enough for a chaotic run of 10⁵ steps — a bed's settle — to end as another bed on another
    machine.  libm's r³ is also what NumPy's loop gives on CPUs without AVX-512 (the exactly rounded cube
    is not: glibc's ``pow`` misses it for ≈ 0.1 % of radii)."""
    cubes = np.array([math.pow(r, 3.0) for r in radii.tolist()], np.float64)
    return 4.0 / 3.0 * np.pi * cubes * densities


def make_system(positions, radii, velocities, angular_velocities, role, material, densities, e_star, g_star,
                alpha, mu, *, gravity=None, ct_ratio=None, lower=(0, 0, 0), upper=(1, 1, 1),
                periodic=(False, False, False), plane_point=None, plane_normal=None, plane_material=None,
                clamp=True, spring_total=False, cap_total=False, radius_arm=False, twist=False, dt=1e-5, skin=None,
                rotation=None, dtype=np.float64) -> System:
    """Build a :class:`System`; ``alpha``/``gravity``/``ct_ratio``/planes may be None to elide those terms.

    ``mu`` all zero (no friction) drops the tangential spring and its history; rotation is then off too
    unless ``rotation=True`` (e.g. spinning grains must keep spinning).  ``radius_arm``: contact-point
    velocities with the full radii (LAMMPS) instead of r − δ/2; ``twist``: YADE's turn of the incremental
    spring about the normal (see :class:`reference_engine.state.Law`).
    """
    dtype = np.dtype(dtype)
    # fresh writable copies throughout: Numba's types include the arrays' flags (read-only scene arrays would
    # give another signature, so a kernel cached by ``reference_engine.warmup`` would not be found)
    radii = np.array(radii, dtype)
    role = np.array(role, np.int64)
    material = np.array(material, np.int64)
    mass = sphere_masses(radii.astype(np.float64), np.asarray(densities, float)[material]).astype(dtype)
    inertia = (0.4 * mass.astype(np.float64) * np.square(radii.astype(np.float64))).astype(dtype)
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
        gravity=None if gravity is None else np.array(gravity, dtype),
        e_star=np.array(e_star, dtype), g_star=np.array(g_star, dtype),
        alpha=None if alpha is None else np.array(alpha, dtype), mu=np.array(mu, dtype),
        ct_ratio=None if ct_ratio is None else dtype.type(ct_ratio),
        lengths=lengths.astype(dtype), lower=lower.astype(dtype), periodic=np.array(periodic, np.bool_),
        plane_point=np.array(plane_point if has_planes else np.zeros((0, 3)), dtype).reshape(-1, 3),
        plane_normal=np.array(plane_normal, dtype).reshape(-1, 3) if has_planes else None,
        plane_mat=np.array(plane_material if has_planes else np.zeros(0), np.int64),
        clamp=bool(clamp), spring_total=bool(spring_total), cap_total=bool(cap_total),
        radius_arm=bool(radius_arm), twist=bool(twist), dt=float(dt),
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


class BlowUp(RuntimeError):
    """The run diverged: a non-finite state, kinetic energy far above what the scene can supply, or an overlap
    beyond a fraction of the smaller radius.  ``step`` is the step at which the check saw it."""

    def __init__(self, step: int, time: float, reason: str):
        self.step, self.time, self.reason = step, time, reason
        super().__init__(self.describe())

    def describe(self) -> str:
        return f"reference engine blew up at step {self.step} (t = {self.time:.6g} s): {self.reason}"


class LeftDomain(BlowUp):
    """Not a divergence: free grains left the domain through an open (non-periodic, plane-less) face, and
    the kinetic energy above the blow-up limit is what their fall beyond the domain supplied (see
    :func:`left_domain_reason`).  ``faces`` maps a face name (``z_min``, ``x_max``, …) to the number of free
    grains whose centres lie beyond it."""

    def __init__(self, step: int, time: float, reason: str, faces: dict[str, int]):
        self.faces = dict(faces)
        super().__init__(step, time, reason)

    def describe(self) -> str:
        return f"reference engine stopped at step {self.step} (t = {self.time:.6g} s): {self.reason}"


@dataclass
class Recorder:
    bodies: tuple[int, ...]
    body_states: bool
    record_ke: bool
    record_coordination: bool
    rows: list = field(default_factory=list)

    @property
    def needs_contacts(self) -> bool:
        """Whether a sample reads contact counts (coordination, or a tracked body's contacts)."""
        return self.record_coordination or bool(self.bodies)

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


def _law(system: System) -> Law:
    t = system.dtype.type
    return Law(None if system.ct_ratio is None else t(system.ct_ratio), system.clamp, system.spring_total,
               system.cap_total, system.radius_arm, system.twist, t(system.dt))


def _bodies(system: System, force, torque, contacts) -> Bodies:
    return Bodies(system.pos, system.vel, system.omega, system.radius, system.mass_eff, system.inv_mass,
                  system.inv_inertia, system.role, force, torque, contacts, system.gravity)


def _pairs(system: System, pair_i, pair_j, history, n_threads: int, built_at) -> Pairs:
    """The Pairs structure of a freshly built list: ordered into per-thread slab blocks, constants computed."""
    if n_threads > 1:
        order, blocks = slab_order(system.pos, pair_i, pair_j, n_threads)
        pair_i, pair_j = pair_i[order], pair_j[order]
        if history is not None:
            history = history[order]
    else:
        blocks = np.array([0, len(pair_i), len(pair_i)], np.int64)
    return _listed_pairs(system, pair_i, pair_j, history, blocks, built_at)


def _listed_pairs(system: System, pair_i, pair_j, history, blocks, built_at) -> Pairs:
    """The Pairs structure of a list already in its slab order (fresh, or restored from a checkpoint)."""
    pair_i = pair_i.astype(np.int32)
    pair_j = pair_j.astype(np.int32)
    kn, kt, cn, mu, material, alpha = listed_constants(pair_i, pair_j, system.radius, system.mass_eff, system.mat,
                                                       system.e_star, system.g_star, system.alpha, system.mu)
    return Pairs(pair_i, pair_j, kn, kt, cn, mu, material, alpha, history, contact_flags(history), blocks, built_at,
                 system.dtype.type(system.skin))


def _planes(system: System, history) -> Planes | None:
    if system.plane_normal is None:
        return None
    kn, kt, cn, mu = plane_constants(system.radius, system.mass_eff, system.mat, system.plane_mat, system.e_star,
                                     system.g_star, system.alpha, system.mu)
    return Planes(system.plane_point, system.plane_normal, kn, kt, cn, mu, history)


def kernel_arguments(system: System, pair_i, pair_j, threads: int = 1):
    """(bodies, pairs, planes, law, box) for a run of ``system`` with the pair list (pair_i, pair_j): fresh
    accumulators, zero tangential history, the list ordered into ``threads`` slab blocks."""
    n, dtype = len(system.radius), system.dtype
    force = np.zeros((n, 3), dtype)
    torque = np.zeros((n, 3), dtype) if system.omega is not None else None
    contacts = np.zeros(n, np.int64)
    history = np.zeros((len(pair_i), 3), dtype) if system.friction else None
    n_planes = 0 if system.plane_normal is None else len(system.plane_normal)
    plane_history = np.zeros((n * n_planes, 3), dtype) if (system.friction and n_planes) else None
    return (_bodies(system, force, torque, contacts), _pairs(system, pair_i, pair_j, history, threads, system.pos.copy()),
            _planes(system, plane_history), _law(system), Box(system.lengths, system.periodic))


def kernel_signature(system: System, threads: int = 1) -> tuple:
    """The Numba argument types of ``system``'s step kernel (what its compiled specialisation is keyed by)."""
    from numba import typeof

    empty = np.zeros(0, np.int64)
    return tuple(typeof(a) for a in (1, *kernel_arguments(system, empty, empty, threads)))


def kernels_cached(bodies: Bodies, pairs: Pairs, planes, law: Law, box: Box, threaded: bool = False) -> bool:
    """True when the step kernel for this effect combination is compiled in this process or in Numba's
    on-disk cache (so the run starts at once); False on a cold cache, when the first call compiles.

    Looks the signature up in the cache's index (Numba's ``IndexDataCacheFile``) without loading the code."""
    from numba import typeof

    kernel = run_steps_threaded if threaded else run_steps
    sig = tuple(typeof(a) for a in (1, bodies, pairs, planes, law, box))       # = kernel_signature
    if sig in kernel.overloads:
        return True
    try:
        cache = kernel._cache
        key = cache._index_key(sig, kernel.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:       # another Numba's cache layout: say nothing rather than guess
        return True


def energy_scale(system: System, bodies: Bodies, pairs: Pairs, box: Box) -> float:
    """An upper bound on the kinetic energy the scene can reach [J], for the blow-up check: the initial
    kinetic and elastic (2/5 K_n δ^{5/2}, Eq. 1 integrated) energy, the potential energy of falling
    the whole domain height, and free grains thrown at twice the fastest kinematic surface's speed."""
    e = kinetic_energy(system)
    free = system.free_index
    m_free = float(np.sum(system.mass[free].astype(np.float64)))
    pos = system.pos.astype(np.float64)
    i, j = pairs.i, pairs.j
    if len(i):
        d = pos[j] - pos[i]
        per = np.asarray(system.periodic)
        lengths = system.lengths.astype(np.float64)
        d[:, per] -= lengths[per] * np.round(d[:, per] / lengths[per])
        delta = np.maximum(system.radius[i] + system.radius[j] - np.linalg.norm(d, axis=1), 0.0)
        e += float(np.sum(0.4 * listed_normal_stiffness(pairs, system.radius) * delta ** 2.5))
    if system.gravity is not None:
        g = system.gravity.astype(np.float64)
        gn = float(np.linalg.norm(g))
        if gn > 0:
            along = pos @ (g / gn)
            height = float(np.ptp(along)) + abs(float(system.lengths.astype(np.float64) @ (g / gn)))
            e += m_free * gn * height
    kinematic = system.role == KINEMATIC
    if kinematic.any():
        speed = np.linalg.norm(system.vel[kinematic].astype(np.float64), axis=1)
        if system.omega is not None:        # a spinning kinematic body moves its surface at |ω| r
            speed += np.linalg.norm(system.omega[kinematic].astype(np.float64), axis=1) * system.radius[kinematic]
        v = float(np.max(speed))
        e += 0.5 * m_free * (2.0 * v) ** 2
    return e


def prefer_openmp(threads: int = 2) -> None:
    """Ask Numba for its OpenMP threading layer ahead of TBB when the machine has ``threads`` idle cores,
    unless the user chose a layer or an order (``NUMBA_THREADING_LAYER[_PRIORITY]``) or the thread pool
    already runs (the layer is fixed at launch).

    Why (``benchmarks/profile_threads.py`` on the idle 2-core machine, 2026-12-15 11:06–11:12): a step has two
    parallel regions of one block per thread; entering one cost 2–4 µs under OpenMP against 7–64 µs under
    TBB, and TBB's work stealing let the calling thread run both slab blocks itself whenever the worker was
    not awake yet, so the 2-thread whole step reached a parallel efficiency of 0.42 (5.7k grains) and 0.69
    (52k) under TBB against 0.88 and 0.96 under OpenMP.  OpenMP hands each thread its block, so where another
    process keeps a core busy it waits for a descheduled worker: the 5.7k bed on 2 threads beside one busy
    process ran at 3.1e6 particle-steps/s under OpenMP with libgomp's default spinning, 5.6e6 with
    ``GOMP_SPINCOUNT=10000`` and 7.4e6 under TBB (quiet: 1.37e7 / 1.39e7 / 1.15e7; 2026-12-15 11:20).  Hence:
    TBB first when other processes leave fewer than ``threads`` cores idle (:func:`idle_cores`), and OpenMP with a
    short spin (``GOMP_SPINCOUNT`` 10000 unless ``OMP_WAIT_POLICY`` or ``GOMP_SPINCOUNT`` is set) otherwise.
    The layer does not change which thread sums which pairs, nor so any result.  GNU OpenMP is not fork-safe:
    a process forked after its parent ran a threaded step cannot start threads of its own (Numba stops it
    with a message); dragbench's sweep workers run one thread each, and ``NUMBA_THREADING_LAYER=tbb`` lifts
    this for any other use."""
    import os

    import numba
    from numba.np.ufunc import parallel

    chosen = os.environ.get("NUMBA_THREADING_LAYER", "default") != "default" or \
        "NUMBA_THREADING_LAYER_PRIORITY" in os.environ
    if chosen or parallel._is_initialized or numba.config.THREADING_LAYER != "default":
        return
    if idle_cores() < threads - 0.5:         # a quiet machine reads ≈ 0.03 busy cores of noise
        numba.config.THREADING_LAYER_PRIORITY = ["tbb", "omp", "workqueue"]
        return
    if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
        os.environ["GOMP_SPINCOUNT"] = "10000"      # read by libgomp when Numba loads it, i.e. after this
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]


def busy_cpu_seconds() -> float:
    """CPU-busy seconds of the whole machine since boot (user + nice + system + irq + softirq + steal, from
    /proc/stat; OSError where it cannot be read)."""
    import os

    with open("/proc/stat") as fh:
        user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in fh.readline().split()[1:9])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def idle_cores(interval: float = 0.1) -> float:
    """Cores this process may use minus those other processes kept busy over the next ``interval`` seconds
    (/proc/stat's busy time less this process's own CPU time; inf where /proc/stat is unreadable)."""
    import os
    import time

    try:
        cores = len(os.sched_getaffinity(0))
        b0, own0, t0 = busy_cpu_seconds(), time.process_time(), time.perf_counter()
        time.sleep(interval)
        foreign = (busy_cpu_seconds() - b0 - (time.process_time() - own0)) / (time.perf_counter() - t0)
        return cores - max(0.0, foreign)
    except (AttributeError, OSError, ValueError):
        return math.inf


def simulate(system: System, n_steps: int, *, sample_every: int = 1, bodies=(), body_states=False,
             record_ke=True, record_coordination=True, snapshot_every: int = 0, progress: bool | None = None,
             stop_if=None, threads: int = 1, check_every: int = 500, energy_growth: float = 100.0,
             max_overlap: float = 0.5, checkpoint: Checkpointing | None = None, resume: RunState | None = None,
             deadline=None):
    """Run ``n_steps`` steps; return (rows, snapshots, stats).

    rows: one dict per sample after steps m, 2m, …; snapshots: {"times", "positions", "velocities"} when
    ``snapshot_every``; stats: wall time, rebuilds, steps done.  ``threads`` > 1 splits the bodies into that
    many slabs and the pair loop over that many Numba threads (``reference_engine.forces.pair_forces_threaded``).
    ``stop_if(system, samples)`` (called at every sample, with the rows recorded so far — the rows the run
    returns) returning a reason string ends the run early; the reason is reported in stats["stopped"].
    Blow-up check, every ``check_every`` steps and at the end: a non-finite position or velocity, a kinetic
    energy above ``energy_growth`` × :func:`energy_scale`, or an overlap above ``max_overlap`` × the smaller
    radius raises :class:`BlowUp` (``check_every`` 0 turns it off) — or :class:`LeftDomain` where the energy
    above the limit is that of free grains falling out through an open face (:func:`left_domain_reason`).

    ``deadline()`` (no arguments, returning a stop reason or '') is looked at after every chunk of steps and
    at least every :data:`DEADLINE_EVERY` steps whatever ``sample_every``, so a run sampled once in 10⁶ steps
    still stops within one such chunk of its wall-clock limit; a reason ends the run like ``stop_if``'s.
    Extra chunk boundaries do not change the result (the step kernel's state carries across calls).

    ``checkpoint`` (:class:`reference_engine.checkpoint.Checkpointing`) hands the run's whole state to its
    writer at its cadence; ``resume`` (a :class:`~reference_engine.checkpoint.RunState` of a run of the same
    system with the same options) continues that run instead of starting one: ``system``'s positions,
    velocities and spins are overwritten with the saved ones, and the result — rows, snapshots, final state —
    is the bits of the uninterrupted run (CheckpointMismatch, before anything runs, for a state of another
    run).  stats["wall_time"] then counts every attempt and stats["resumed_from"] is the state's step.
    """
    dtype = system.dtype
    n = len(system.radius)
    if threads > 1:
        import numba
        prefer_openmp(threads)
        threads = min(int(threads), numba.config.NUMBA_NUM_THREADS)
        numba.set_num_threads(threads)
    sample_every = max(1, int(sample_every))
    options = {"n_steps": int(n_steps), "sample_every": sample_every, "snapshot_every": int(snapshot_every),
               "check_every": int(check_every), "bodies": [int(b) for b in bodies], "body_states": bool(body_states),
               "record_ke": bool(record_ke), "record_coordination": bool(record_coordination),
               "energy_growth": float(energy_growth), "max_overlap": float(max_overlap), "threads": int(threads),
               "dtype": dtype.str, "dt": float(system.dt)}
    recorder = Recorder(tuple(bodies), body_states, record_ke, record_coordination)
    step, finish = (run_steps_threaded, finish_step_threaded) if threads > 1 else (run_steps, finish_step)
    if resume is None:
        wrap_positions(system.pos, system.lower, system.lengths, system.periodic, system.images)
        pair_i, pair_j = build_pairs(system.pos, system.radius, system.movable, system.large, system.lengths,
                                     system.lower, system.periodic, dtype.type(system.skin))
        state, pairs, planes, law, box = kernel_arguments(system, pair_i, pair_j, threads)
        if not kernels_cached(state, pairs, planes, law, box, threads > 1):
            log.warning("compiling reference-engine kernels (first run, ~%d s)…", COMPILE_SECONDS)
        # the forces of the initial state; like LAMMPS/LIGGGHTS set-up, this evaluation must not advance the
        # tangential springs (contacts present at t = 0 would otherwise carry an extra k_t v_t Δt), hence copies
        history, plane_history = pairs.history, None if planes is None else planes.history
        pair_forces(state, pairs._replace(history=None if history is None else history.copy(),
                                          in_contact=contact_flags(history)), law, box)
        if planes is not None:
            all_plane_forces(state, planes._replace(history=None if plane_history is None else plane_history.copy()),
                             law)
        limit_ke = energy_growth * energy_scale(system, state, pairs, box) if check_every else math.inf
        snapshots = {"times": [], "positions": [], "velocities": []}
        done = rebuilds = 0
        wall_before = sampling_before = 0.0
    else:
        why = mismatch(resume, system, options)
        if why:
            raise CheckpointMismatch(f"cannot resume this run from the saved state: {why}")
        state, pairs, planes, law, box = restored_arguments(system, resume)
        if not kernels_cached(state, pairs, planes, law, box, threads > 1):
            log.warning("compiling reference-engine kernels (first run, ~%d s)…", COMPILE_SECONDS)
        limit_ke = resume.limit_ke
        recorder.rows = [dict(r) for r in resume.rows]
        snapshots = {k: list(v) for k, v in resume.snapshots.items()}
        done, rebuilds = int(resume.step), int(resume.rebuilds)
        wall_before, sampling_before = float(resume.wall_time), float(resume.sampling_time)
    force, contacts, built_at = state.force, state.contacts, pairs.built_at
    resumed_from = done
    start = time.perf_counter()
    first_sample = None                 # wall clock at the end of this attempt's first chunk of steps
    stopped = ""
    bar = Progress("reference", n_steps, system.dt, bar=True, start_step=done) if wants_bar(progress, n, n_steps) \
        else None

    def next_multiple(every):
        return (done // every + 1) * every if every else n_steps

    def captured() -> RunState:
        count_contacts(state, pairs, planes, box)
        now = time.perf_counter()
        return RunState(
            pos=system.pos.copy(), vel=system.vel.copy(), omega=_copy(system.omega), images=system.images.copy(),
            force=force.copy(), torque=_copy(state.torque), contacts=contacts.copy(), pair_i=pairs.i.copy(),
            pair_j=pairs.j.copy(), blocks=pairs.blocks.copy(), history=_copy(pairs.history),
            built_at=built_at.copy(), plane_history=None if planes is None else _copy(planes.history),
            step=done, rebuilds=rebuilds, limit_ke=limit_ke, wall_time=wall_before + now - start,
            sampling_time=sampling_before + (now - first_sample if first_sample is not None else 0.0),
            rows=[dict(r) for r in recorder.rows], snapshots={k: list(v) for k, v in snapshots.items()},
            options=options, system=system_fingerprint(system))

    every_steps = checkpoint.every_steps if checkpoint is not None else 0
    deadline_every = DEADLINE_EVERY if deadline is not None else 0
    written_step, written_at = done, start
    try:
        while done < n_steps:
            target = min(n_steps, next_multiple(sample_every), next_multiple(snapshot_every),
                         next_multiple(check_every), next_multiple(every_steps), next_multiple(deadline_every))
            left = target - done
            while left:
                completed, stale = step(left, state, pairs, planes, law, box)
                left -= completed
                if stale:
                    wrap_positions(system.pos, system.lower, system.lengths, system.periodic, system.images)
                    new_i, new_j = build_pairs(system.pos, system.radius, system.movable, system.large,
                                               system.lengths, system.lower, system.periodic, pairs.skin)
                    new_history = None
                    if pairs.history is not None:
                        new_history = transfer_history(pairs.i, pairs.j, pairs.history, new_i, new_j, n)
                    built_at[:] = system.pos
                    pairs = _pairs(system, new_i, new_j, new_history, threads, built_at)
                    rebuilds += 1
                    finish(state, pairs, planes, law, box)
                    left -= 1
            if bar is not None:
                bar.update(target)
            done = target
            if first_sample is None:    # where a timeout's clock starts (adapters/reference.py _Deadline),
                first_sample = time.perf_counter()      # after any compilation, however coarse the sampling
            if check_every and (done % check_every == 0 or done == n_steps):
                reason = blow_up_reason(system, state, pairs, box, limit_ke, max_overlap)
                if reason:
                    fell, faces = left_domain_reason(system, limit_ke, energy_growth)
                    if fell and reason.startswith("kinetic energy"):
                        raise LeftDomain(done, done * system.dt, fell, faces)
                    raise BlowUp(done, done * system.dt, reason)
            if done % sample_every == 0:
                if recorder.needs_contacts:
                    count_contacts(state, pairs, planes, box)
                recorder.sample(done * system.dt, system, force, contacts)
                if stop_if is not None:
                    stopped = stop_if(system, recorder.rows) or ""
                    if stopped:
                        break
            if snapshot_every and done % snapshot_every == 0:
                snapshots["times"].append(done * system.dt)
                snapshots["positions"].append(system.unwrapped_positions())
                snapshots["velocities"].append(system.vel.copy())
            if checkpoint is not None and done < n_steps:
                now = time.perf_counter()
                if checkpoint.due(done - written_step, now - written_at):
                    checkpoint.write(captured())
                    written_step, written_at = done, time.perf_counter()
            if deadline is not None and done < n_steps:
                stopped = deadline() or ""
                if stopped:
                    break
    finally:
        if bar is not None:
            bar.close()
    wall = wall_before + time.perf_counter() - start
    log.debug("reference: %d steps, %d particles, %.3f s, %d rebuilds", done, n, wall, rebuilds)
    snaps = {k: np.asarray(v) for k, v in snapshots.items()} if snapshots["times"] else {}
    return recorder.rows, snaps, {"wall_time": wall, "rebuilds": rebuilds, "steps": done, "stopped": stopped,
                                  "pairs": int(len(pairs.i)), "threads": threads, "resumed_from": resumed_from}


def restored_arguments(system: System, saved: RunState):
    """(bodies, pairs, planes, law, box) continuing ``saved`` in ``system``: the system's positions,
    velocities, spins and image counters set to the saved ones (in place), the saved accumulators, and the
    saved pair list in its saved order and slab blocks (never rebuilt or reordered: another order sums the
    forces in another order) with its tangential history."""
    dtype = system.dtype

    def own(values, kind=None):          # fresh writable C arrays: the kernel's Numba types include the flags
        return None if values is None else np.array(values, kind or dtype, order="C")

    system.pos[...] = saved.pos
    system.vel[...] = saved.vel
    if system.omega is not None:
        system.omega[...] = saved.omega
    system.images[...] = saved.images
    force, torque = own(saved.force), own(saved.torque)
    bodies = _bodies(system, force, torque, own(saved.contacts, np.int64))
    pairs = _listed_pairs(system, own(saved.pair_i, np.int32), own(saved.pair_j, np.int32), own(saved.history),
                          own(saved.blocks, np.int64), own(saved.built_at))
    return bodies, pairs, _planes(system, own(saved.plane_history)), _law(system), Box(system.lengths, system.periodic)


def _copy(values):
    return None if values is None else values.copy()


def blow_up_reason(system: System, bodies: Bodies, pairs: Pairs, box: Box, limit_ke: float,
                   max_overlap: float) -> str:
    """Why the state has diverged ('' when it has not): the checks :func:`simulate` makes at its cadence."""
    for name, values in (("position", system.pos), ("velocity", system.vel), ("angular velocity", system.omega)):
        if values is not None and not np.all(np.isfinite(values)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(values), axis=1))[0])
            return f"non-finite {name} of body {bad}"
    ke = kinetic_energy(system)
    if ke > limit_ke:
        return f"kinetic energy {ke:.3g} J above {limit_ke:.3g} J (the scene can supply at most 1/100 of that)"
    worst = max_overlap_ratio(bodies, pairs, box)
    if worst > max_overlap:
        return f"overlap {worst:.3g} × the smaller radius (limit {max_overlap:g})"
    return ""


#: slack on the energy account of grains that left the domain (:func:`left_domain_reason`): a free fall
#: conserves energy to rounding (velocity Verlet is exact under constant gravity), elastic contacts to O(dt²)
LEFT_DOMAIN_MARGIN = 1.5


def left_domain_reason(system: System, limit_ke: float, energy_growth: float) -> tuple[str, dict[str, int]]:
    """Why a kinetic energy above ``limit_ke`` is grains leaving the domain, not a blow-up ('' and {} when
    it is not): free grains lie with their centres beyond a non-periodic face of the box, and the kinetic
    energy is within LEFT_DOMAIN_MARGIN × the energy the scene can supply once the grains' fall beyond the
    box is counted,

        KE <= LEFT_DOMAIN_MARGIN × (E + Σ m_i |g| d_i),    E = limit_ke / energy_growth (:func:`energy_scale`),

    d_i being how far grain i's centre lies beyond the box along g (0 without gravity, and for a grain that
    left upwards or sideways).  :func:`energy_scale` lets a grain fall only the height of the box, so a grain
    falling out through an open floor passes ``limit_ke`` after a while of free fall, with its energy all
    accounted for; a diverging contact creates energy that no fall explains, and stays a blow-up."""
    free = system.free_index
    pos = system.pos[free].astype(np.float64)
    lower = system.lower.astype(np.float64)
    upper = lower + system.lengths.astype(np.float64)
    open_axes = ~np.asarray(system.periodic, bool)
    below = (pos < lower) & open_axes
    above = (pos > upper) & open_axes
    outside = below.any(axis=1) | above.any(axis=1)
    if not outside.any():
        return "", {}
    extra = 0.0
    if system.gravity is not None:
        g = system.gravity.astype(np.float64)
        gn = float(np.linalg.norm(g))
        if gn > 0:
            unit = g / gn
            # how far each grain lies beyond the box along g: past the box's farthest corner along g
            far = float(np.sum(np.where(unit > 0, upper, lower) * unit))
            depth = np.maximum(pos[outside] @ unit - far, 0.0)
            extra = gn * float(np.sum(system.mass[free][outside].astype(np.float64) * depth))
    ke = kinetic_energy(system)
    supplied = (limit_ke / energy_growth if energy_growth > 0 else 0.0) + extra
    if not ke <= LEFT_DOMAIN_MARGIN * supplied:
        return "", {}
    faces: dict[str, int] = {}
    for a in range(3):
        for side, mask in (("min", below[:, a]), ("max", above[:, a])):
            if mask.any():
                faces[f"{'xyz'[a]}_{side}"] = int(mask.sum())
    count = int(outside.sum())
    where = ", ".join(f"{n} through {face}" for face, n in faces.items())
    return (f"{count} of {len(free)} free grains left the domain through a non-periodic face ({where}); "
            f"their fall beyond it explains the kinetic energy {ke:.3g} J above the {limit_ke:.3g} J blow-up limit "
            "(not a blow-up): close that face with a plane or make the axis periodic"), faces
