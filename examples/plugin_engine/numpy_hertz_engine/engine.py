"""``NumpyHertzEngine``: the numpy-hertz engine behind dragbench's ``Engine`` interface.

A third-party engine as dragbench sees it: registered through the ``dragbench.engines`` entry point
(this package's pyproject.toml), run in-process, and honest about what it cannot realize — refused in
:meth:`NumpyHertzEngine.check` before anything runs, so a check it cannot realize comes out "not
realizable", never failed:

- friction (and with it tangential damping and spin changes): this engine has no tangential force —
  :class:`~adapters.errors.SceneNotSupported`;
- the ``clamped`` damping end rule in a damped scene: its damping always ends with the overlap (``free``)
  — :class:`~adapters.errors.UnrealizableOption`, or with ``closest=True`` the free rule, recorded as a
  deviation;
- more than :attr:`NumpyHertzEngine.MAX_PARTICLES` particles: it tries every pair at every step —
  SceneNotSupported.

It also states its conventions (:attr:`NumpyHertzEngine.conventions`, an
:class:`adapters.base.EngineConventions`): no tangential spring family and no Coulomb cap, so dragbench's
frictional checks list it not realizable without running it, and no default is assumed for it.

Everything else a frictionless scene holds it realizes: Hertz normal force with Tsuji damping
(:mod:`numpy_hertz_engine.physics`), gravity, planes, periodic axes (minimum image), frozen and
kinematic bodies, and spins (constant: no contact exerts a torque).
"""
from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from adapters.base import Engine, EngineConventions, EngineInfo
from adapters.errors import EngineDiverged, EngineTimeout, SceneNotSupported
from adapters.policy import OptionCapability, resolve
from adapters.result import Result, body_columns
from adapters.scene import Effect, Role, Scene

from . import physics

__all__ = ["NumpyHertzEngine"]

#: steps between two looks at the clock (timeout) and at the state (non-finite values)
CHECK_EVERY = 256


@dataclasses.dataclass
class _System:
    """The arrays one run integrates, built from a Scene by :func:`_system`."""
    pos: np.ndarray            #: (N, 3) unwrapped centres [m]
    vel: np.ndarray            #: (N, 3) [m/s]
    omega: np.ndarray          #: (N, 3) [rad/s], constant
    radii: np.ndarray
    mass: np.ndarray           #: (N,) [kg]
    inertia: np.ndarray        #: (N,) 2/5 m r² [kg m²]
    free: np.ndarray           #: indices of the free bodies
    kinematic: np.ndarray      #: indices of the kinematic bodies
    pair_i: np.ndarray         #: candidate pairs (i < j, at least one free)
    pair_j: np.ndarray
    pair_k: np.ndarray         #: K = (4/3) E* √R* per pair
    pair_c: np.ndarray         #: C = α √(m* K) per pair
    planes: list               #: (point, normal, K per free body, C per free body)
    gravity: np.ndarray
    lengths: np.ndarray
    periodic: np.ndarray

    def forces(self) -> tuple[np.ndarray, np.ndarray]:
        """(contact force on each body (N, 3), contacts per body (N,)) at the current state."""
        n = len(self.radii)
        force = np.zeros((n, 3))
        contacts = np.zeros(n, np.int64)
        k, f = physics.sphere_contacts(self.pos, self.vel, self.radii, self.pair_i, self.pair_j, self.pair_k,
                                       self.pair_c, self.lengths, self.periodic)
        if len(k):
            i, j = self.pair_i[k], self.pair_j[k]
            for axis in range(3):
                force[:, axis] += np.bincount(i, f[:, axis], n) - np.bincount(j, f[:, axis], n)
            contacts += np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
        for point, normal, stiffness, damping in self.planes:
            k, f = physics.plane_contacts(self.pos, self.vel, self.radii, self.free, point, normal, stiffness, damping)
            np.add.at(force, self.free[k], f)
            np.add.at(contacts, self.free[k], 1)
        return force, contacts

    def kinetic_energy(self) -> float:
        """Translational + rotational kinetic energy of the free bodies [J]."""
        f = self.free
        return float(0.5 * np.sum(self.mass[f] * np.einsum("ij,ij->i", self.vel[f], self.vel[f]))
                     + 0.5 * np.sum(self.inertia[f] * np.einsum("ij,ij->i", self.omega[f], self.omega[f])))


def _system(scene: Scene) -> _System:
    """The arrays of ``scene``: masses, candidate pairs with their K and C, plane constants."""
    p = scene.particles
    mats = scene.materials
    density = np.array([m.density for m in mats])[p.material]
    mass = 4.0 / 3.0 * math.pi * p.radii ** 3 * density
    free = np.flatnonzero(p.role == Role.FREE)
    moving_mass = np.where(p.role == Role.FREE, mass, math.inf)       # fixed and kinematic bodies do not yield
    damped = Effect.NORMAL_DAMPING in scene.effects

    # (materials × materials) tables of E* and α, read per contact by material index
    e_star = np.array([[physics.effective_modulus(a.young, a.poisson, b.young, b.poisson) for b in mats] for a in mats])
    alpha = np.array([[physics.damping_alpha(physics.pair_restitution(a.restitution, b.restitution)) if damped else 0.0
                       for b in mats] for a in mats])

    def constants(mat_i, mat_j, r_star, m_star):
        stiffness = physics.hertz_stiffness(e_star[mat_i, mat_j], r_star)
        return stiffness, alpha[mat_i, mat_j] * np.sqrt(m_star * stiffness)

    i, j = np.triu_indices(p.count, 1)
    keep = (p.role[i] == Role.FREE) | (p.role[j] == Role.FREE)      # two fixed bodies exert nothing on each other
    i, j = i[keep].astype(np.int64), j[keep].astype(np.int64)
    pair_k, pair_c = constants(p.material[i], p.material[j], physics.effective_radius(p.radii[i], p.radii[j]),
                               physics.effective_mass(moving_mass[i], moving_mass[j]))
    planes = []
    for plane in scene.planes:
        k, c = constants(p.material[free], np.full(len(free), plane.material), p.radii[free], mass[free])
        planes.append((np.asarray(plane.point, float), np.asarray(plane.normal, float), k, c))
    gravity = np.asarray(scene.gravity, float) if Effect.GRAVITY in scene.effects else np.zeros(3)
    return _System(np.array(p.positions, float), np.array(p.velocities, float), np.array(p.angular_velocities, float),
                   np.asarray(p.radii, float), mass, 0.4 * mass * p.radii ** 2, free,
                   np.flatnonzero(p.role == Role.KINEMATIC), i, j, pair_k, pair_c, planes, gravity,
                   np.asarray(scene.domain.lengths, float), np.asarray(scene.domain.periodic, bool))


def _columns(scene: Scene) -> list[str]:
    """The Result columns ``scene.recording`` asks for, in order (an empty run still has them)."""
    rec = scene.recording
    cols = ["time"] + ["kinetic_energy"] * rec.kinetic_energy + ["coordination"] * rec.coordination
    for b in rec.bodies:
        cols += body_columns(b, rec.body_states)
    return cols


def _row(scene: Scene, system: _System, t: float, force: np.ndarray, contacts: np.ndarray) -> dict:
    """One sample: the columns of ``adapters.result.Result`` that ``scene.recording`` asks for."""
    rec = scene.recording
    row = {"time": t}
    if rec.kinetic_energy:
        row["kinetic_energy"] = system.kinetic_energy()
    if rec.coordination:
        row["coordination"] = float(np.mean(contacts[system.free])) if len(system.free) else 0.0
    for b in rec.bodies:
        row[f"fx_{b}"], row[f"fy_{b}"], row[f"fz_{b}"] = (float(x) for x in force[b])
        row[f"contacts_{b}"] = int(contacts[b])
        if rec.body_states:
            for name, values in (("", system.pos[b]), ("v", system.vel[b]), ("w", system.omega[b])):
                for axis, value in zip("xyz", values):
                    row[f"{name}{axis}_{b}"] = float(value)
    return row


class NumpyHertzEngine(Engine):
    """Frictionless Hertz spheres (optionally Tsuji-damped, free end rule) in plain NumPy, in-process.

    Options: ``closest`` (run the free end rule where a damped scene asks for ``clamped``, and record the
    deviation), ``timeout`` [s] per run; ``precision`` float64 only and ``threads`` 1 only (accepted so that
    dragbench's common options reach it).
    """

    name = "numpy-hertz"
    #: default timeout: 60 s plus the scene's particle-steps at 5e3 per second, 5x below the slowest measured
    #: (2.5e4 particle-steps/s for two grains, 9e4 for 384, on dragbench's 2-core test machine)
    TIMEOUT_FLOOR = 60.0
    MIN_SPEED = 5e3
    #: every pair is tried at every step: beyond this many bodies a run would take hours
    MAX_PARTICLES = 400
    PRECISIONS = ("float64",)
    #: what dragbench's checks read (adapters.base.EngineConventions): no tangential spring and so no Coulomb
    #: cap — every frictional check is not realizable without a run; the arm and twist are moot, stated so
    #: that no default is assumed
    conventions = EngineConventions(tangential_springs=(), coulomb_caps=(), twist=(False,), velocity_arm="deformed",
                                    precisions=PRECISIONS)
    #: the contact-model options it realizes (adapters.policy); the tangential ones are moot, friction is refused
    CAPABILITIES = {"damping_end": OptionCapability(("free",), Effect.NORMAL_DAMPING,
                                                    "its damping force acts until the overlap ends, attractive or not")}

    def __init__(self, closest: bool = False, timeout: float | None = None, precision: str = "float64",
                 threads: int = 1):
        if precision not in self.PRECISIONS:
            raise ValueError(f"precision = {precision!r}: allowed: {', '.join(self.PRECISIONS)}")
        if isinstance(threads, bool) or threads != 1:
            raise ValueError(f"threads = {threads!r}: the {self.name} engine runs one thread (allowed: 1)")
        if timeout is not None and not (isinstance(timeout, (int, float)) and math.isfinite(timeout) and timeout > 0):
            raise ValueError(f"timeout = {timeout!r}: must be a finite number of seconds > 0, or None")
        self.closest, self.timeout, self.precision, self.threads = bool(closest), timeout, precision, 1

    # ------------------------------------------------------------------------------------------- identity
    def info(self) -> EngineInfo:
        from . import __version__

        return EngineInfo(self.name, True, f"dragbench-example-engine {__version__} (numpy {np.__version__})",
                          precisions=self.PRECISIONS)

    def identity_options(self) -> dict:
        return {"precision": self.precision}

    def source_paths(self) -> tuple[Path, ...]:
        return (Path(__file__).parent,)          # the whole package: the contact law lives in physics.py

    # ------------------------------------------------------------------------------------------- what it runs
    def realized(self, scene: Scene):
        """(the ContactModel this engine runs ``scene`` with, its deviations from the scene's); raises
        SceneNotSupported or UnrealizableOption (see the module docstring) for what it cannot realize."""
        if Effect.FRICTION in scene.effects:
            used = sorted(set(scene.particles.material.tolist()) | {pl.material for pl in scene.planes})
            k = next(k for k in used if scene.materials[k].friction_angle > 0)
            raise SceneNotSupported(f"the {self.name} engine has no tangential force: materials[{k}].friction_angle "
                                    f"= {scene.materials[k].friction_angle:g} deg (frictionless scenes only, "
                                    "friction_angle = 0)")
        if scene.particles.count > self.MAX_PARTICLES:
            raise SceneNotSupported(f"scene {scene.name!r} has {scene.particles.count} particles; the {self.name} "
                                    f"engine tries every pair at every step and takes at most {self.MAX_PARTICLES}")
        # dragbench's one rule for contact-model options (adapters.policy.resolve): refused, or with closest
        # replaced and recorded; an option the scene does not exercise is kept as requested
        return resolve(scene, self.CAPABILITIES, engine=self.name, closest=self.closest, label=self.name)

    def check(self, scene: Scene) -> None:
        """Raise before anything runs if this engine cannot realize ``scene`` (:meth:`realized`)."""
        self.realized(scene)

    # ------------------------------------------------------------------------------------------- the run
    def write_input(self, scene: Scene, workdir: Path) -> list[Path]:
        # in-process: the input is the scene Engine.run saved in workdir/scene
        return [workdir / "scene" / "scene.json", workdir / "scene" / "particles.npz"]

    def execute(self, scene: Scene, workdir: Path) -> float:
        """Velocity Verlet over ``scene.n_steps`` steps (:mod:`numpy_hertz_engine.physics`); the samples are
        taken after steps m, 2m, … (m = ``scene.sample_every``) at t = step·Δt."""
        system = _system(scene)
        dt, n_steps, every = scene.dt, scene.n_steps, scene.sample_every
        rec = scene.recording
        snap_every = int(round(rec.snapshot_interval / dt)) if rec.snapshot_interval else 0
        limit = self.run_timeout(scene)
        free, kin = system.free, system.kinematic
        inv_mass = 1.0 / system.mass[free, None]
        rows, snaps = [], {"times": [], "positions": [], "velocities": []}
        start = time.perf_counter()
        force, contacts = system.forces()
        for step in range(1, n_steps + 1):
            system.vel[free] += 0.5 * dt * (force[free] * inv_mass + system.gravity)
            system.pos[free] += dt * system.vel[free]
            system.pos[kin] += dt * system.vel[kin]
            force, contacts = system.forces()
            system.vel[free] += 0.5 * dt * (force[free] * inv_mass + system.gravity)
            if step % every == 0:
                rows.append(_row(scene, system, step * dt, force, contacts))
            if snap_every and step % snap_every == 0:
                snaps["times"].append(step * dt)
                snaps["positions"].append(system.pos.copy())
                snaps["velocities"].append(system.vel.copy())
            if step % CHECK_EVERY == 0 or step == n_steps:
                if not (np.all(np.isfinite(system.pos)) and np.all(np.isfinite(system.vel))):
                    raise EngineDiverged(f"{scene.name}: a non-finite position or velocity at step {step}", workdir)
                if time.perf_counter() - start > limit:
                    raise EngineTimeout(f"{self.name} timed out after {limit:g} s at step {step} of {n_steps}",
                                        workdir, timeout=limit)
        wall = time.perf_counter() - start
        self._last = (rows, {k: np.asarray(v) for k, v in snaps.items()} if snaps["times"] else {}, n_steps)
        return wall

    def read_results(self, scene: Scene, workdir: Path, wall_time: float, input_files: list[Path]) -> Result:
        rows, snaps, steps = self._last
        del self._last
        model, deviations = self.realized(scene)
        metadata = self.run_metadata(scene, wall_time=wall_time, steps=steps, contact_model=model,
                                     deviations=deviations, input_files=input_files)
        return Result.from_rows(rows, _columns(scene), metadata, snaps)
