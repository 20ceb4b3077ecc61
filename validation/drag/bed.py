"""The settled granular bed: seeded non-overlapping insertion, settling under gravity, a content-hash cache.

The bed is prepared as the paper does: "a set of nonoverlapping particles" is created with the intruder
already in place (held still: KINEMATIC with zero velocity) and left "to settle around the intruder under
gravity" with the reference engine, until the kinetic energy per free grain falls below
``setup.ke_threshold · m̄ g r̄`` (checked every 0.01 s, never before half the free-fall time of the
insertion column) or ``setup.bed_settle_time`` has passed; a settle that reaches that cap above its threshold
goes on from its final state for up to :data:`SETTLE_EXTENSION` × the cap more, and a bed still above it
then is stored (its settle is not lost) but refused for drag runs (:class:`BedNotAtRest`, raised by
:func:`drag_scene`): a bed still moving compacts while its drag is measured.  Settling is an ordinary ``Engine.run`` with a
stop condition; the Result carries the final state, and ``continued_scene`` turns it into the settled
:class:`~adapters.scene.Scene` (positions, velocities and spins), saved with ``Scene.save``; every engine's
drag run starts from that same Scene.

Cache layout: ``<cache>/beds/<key>/scene/`` plus ``bed.json`` (surface height, intruder depth, settling
time, KE, ``settled_by``: the settling engine's identity, the scene's content hash, and the key and a
checksum: a damaged, edited or misplaced bed is detected, moved aside and settled again), written into a
temporary directory and moved into place with ``os.replace``, so a reader never sees half a bed.  ``key`` is
:func:`adapters.identity.cache_key` of the settling engine's identity (kernel sources included),
:meth:`DragSetup.bed_key` and :data:`BED_FORMAT`: a changed kernel settles a new bed.  A bed settled by an
older kernel can still be used as a named input (:func:`load_bed` on its directory); ``Bed.settled_by``
says which kernel made it, and :func:`bed_is_current` whether it is today's.

A long settle (≈ 25 min for ``paper`` on one core) survives a kill: :func:`prepare_bed` with ``checkpoints``
(the drag sweep passes ``OUT/checkpoints``) runs it with the reference engine's checkpoints in
``<checkpoints>/bed-<key>/`` (adapters/checkpoints.py) and resumes from the newest sound one, with the bits of
the uninterrupted settle; the checkpoint options are not part of the engine's identity, so neither the bed
nor its key depends on them.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from adapters.identity import EngineIdentity, cache_key, is_cache_key
from adapters.files import (DamagedArtefact, atomic_directory, atomic_write_json, exclusive_lock, owner_tag, quarantine,
                            read_sealed_json, remove_stale, seal)
from adapters.scene import Domain, Particles, Recording, Role, Scene, SceneError, as_name

from .presets import DragSetup, drag_restitution

log = logging.getLogger(__name__)

__all__ = ["Bed", "BED_FORMAT", "bed_cache_key", "base_lattice", "insert_grains", "loose_scene", "depth_tolerance",
           "misses_depth", "settled_packing", "target_grain_count",
           "settle", "settling_engine", "bed_checkpoint_dir", "prepare_bed", "load_bed", "drag_scene", "free_surface_height",
           "atomic_directory", "bed_is_current", "BedNotAtRest", "bed_at_rest", "require_at_rest",
           "SETTLE_EXTENSION", "grain_radii", "recorded_grain_radii"]

BED_FORMAT = 3              #: 3: a bed that misses its intended depth is settled again with a corrected count
LATTICE_GAP = 1.08          #: insertion lattice spacing as a multiple of the largest grain diameter
MAX_SETTLES = 3             #: settles per bed at most: the first, then corrections of the grain count
SETTLE_EXTENSION = 1.0      #: a settle above its KE threshold at its cap goes on for this × the cap more


@dataclass(frozen=True)
class Bed:
    """A settled bed: the Scene (intruder at rest) and what was measured while preparing it."""
    scene: Scene
    intruder: int            #: particle index of the intruder
    info: dict               #: surface_height, intruder_depth, settle_time, ke_per_grain, counts, wall_time, key

    @property
    def key(self) -> str:
        return self.info["key"]

    @property
    def settled_by(self) -> EngineIdentity | None:
        """The identity of the engine (kernel) that settled this bed; None for a bed of an older format."""
        ident = self.info.get("settled_by")
        return EngineIdentity.from_dict(ident) if ident else None


class _SettlingStop:
    """The settling stop condition: KE per free grain below ``threshold`` once ``t_min`` has passed.

    Called at every sample with the rows recorded so far; keeps the last KE per grain so the bed can report
    it.  The time passed is the number of rows × the sample time — the rows, not a count of its own calls,
    so a settle resumed from a checkpoint (whose rows come back with it) stops at the step the uninterrupted
    settle stops at.
    """

    def __init__(self, threshold: float, t_min: float, sample_time: float):
        self.threshold, self.t_min, self.sample_time = threshold, t_min, sample_time
        self.ke = math.inf

    def __call__(self, system, samples) -> str:
        from reference_engine.simulation import kinetic_energy

        self.ke = kinetic_energy(system) / max(len(system.free_index), 1)
        if len(samples) * self.sample_time >= self.t_min and self.ke < self.threshold:
            return f"KE per grain {self.ke:.3g} J < {self.threshold:.3g} J"
        return ""


def settling_engine(stop_if=None, checkpoint_dir: str | os.PathLike | None = None,
                    checkpoint_every: float | None = None):
    """The engine that settles beds: the reference engine (no progress bar), with ``stop_if``, keeping its
    checkpoints in ``checkpoint_dir`` every ``checkpoint_every`` wall seconds (None: none / the engine's
    default).  The checkpoint options are not part of the engine's identity, so they change neither the bed
    nor its key."""
    from adapters import get_engine

    options = {} if checkpoint_dir is None else {"checkpoint_dir": str(checkpoint_dir)}
    if checkpoint_every is not None:
        options["checkpoint_every"] = float(checkpoint_every)
    return get_engine("reference", progress=False, stop_if=stop_if or _SettlingStop(0.0, 0.0, 0.0), **options)


def bed_cache_key(setup: DragSetup) -> str:
    """:func:`cache_key` of the settling engine's identity, the bed-defining fields and the bed format."""
    return cache_key("bed", settling_engine().identity(), format=BED_FORMAT, setup=setup.bed_key())


def bed_is_current(bed: Bed) -> bool:
    """Whether ``bed`` was settled by today's settling engine (kernel sources and version)."""
    return bed.settled_by == settling_engine().identity()


def base_lattice(setup: DragSetup) -> np.ndarray:
    """(M, 3) centres of the frozen base: a square lattice of spacing 2r̄ at z = r̄ filling the periodic box."""
    s = 2.0 * setup.grain_radius
    nx, ny = int(round(setup.box_x / s)), int(round(setup.box_y / s))
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * s, (np.arange(ny) + 0.5) * s, indexing="ij")
    return np.column_stack([gx.ravel(), gy.ravel(), np.full(nx * ny, setup.grain_radius)])


def _fill_volume(setup: DragSetup, surface: float) -> float:
    """Volume the grains fill up to a free surface at height ``surface``: L_x L_y (surface − 2r̄) − (4/3)πR³."""
    v_bed = setup.box_x * setup.box_y * (surface - 2 * setup.grain_radius)
    return v_bed - 4.0 / 3.0 * math.pi * setup.intruder_radius ** 3


def _mean_grain_volume(setup: DragSetup) -> float:
    """(4/3)π r̄³ (1 + spread²): ⟨r³⟩/r̄³ to second order for radii uniform in r̄(1 ± spread)."""
    return 4.0 / 3.0 * math.pi * setup.grain_radius ** 3 * (1 + setup.radius_spread ** 2)


def target_grain_count(setup: DragSetup) -> int:
    """N = φ (L_x L_y (H − 2r̄) − (4/3)πR³) / ((4/3)π r̄³ (1 + spread²)), φ = setup.packing_guess, H the
    intended surface height (above the frozen base's top at 2r̄)."""
    return int(round(setup.packing_guess * _fill_volume(setup, setup.bed_height) / _mean_grain_volume(setup)))


def depth_tolerance(setup: DragSetup) -> float:
    """How far a settled bed's intruder depth may lie from the intended one: one mean grain radius r̄ [m].

    The free surface is only defined to about that (:func:`free_surface_height` averages the top grain of
    each column, and those tops differ by a grain radius from column to column)."""
    return setup.grain_radius


def misses_depth(setup: DragSetup, intruder_depth: float) -> bool:
    """Whether a bed whose intruder lies ``intruder_depth`` below its surface misses the intended depth."""
    return abs(intruder_depth - setup.intruder_depth) > depth_tolerance(setup)


def settled_packing(setup: DragSetup, free_grains: int, surface: float) -> float:
    """The packing fraction a settle reached: φ = N ⟨v⟩ / (L_x L_y (s − 2r̄) − (4/3)πR³) for N free grains
    under a free surface at height s — the same volume model as :func:`target_grain_count`, so that
    N' = target_grain_count(φ) fills the bed to the intended height if the grains pack as densely again."""
    return free_grains * _mean_grain_volume(setup) / _fill_volume(setup, surface)


def intruder_position(setup: DragSetup) -> np.ndarray:
    """Intruder centre: a quarter of the way along x, centred in y, ``intruder_height`` above z = 0."""
    return np.array([0.25 * setup.box_x, 0.5 * setup.box_y, setup.intruder_height])


def insert_grains(setup: DragSetup, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Seeded non-overlapping insertion: (positions (N,3), radii (N,)) above the base, clear of the intruder.

    Sites are a simple cubic lattice of spacing ≥ LATTICE_GAP · 2 r_max (a whole number of sites per
    periodic length), each jittered uniformly by ± (s_a − 2 r_max)/2 per axis, so no two grains can overlap;
    sites closer than R + r_max + 0.1 r̄ to the intruder centre are dropped.  Radii are uniform in
    r̄ (1 ± spread); the last layer is a random subset so exactly ``target_grain_count`` grains are placed.
    """
    r_max = setup.grain_radius * (1 + setup.radius_spread)
    s_min = LATTICE_GAP * 2 * r_max
    nx, ny = int(setup.box_x // s_min), int(setup.box_y // s_min)
    sx, sy, sz = setup.box_x / nx, setup.box_y / ny, s_min
    n_target = target_grain_count(setup)
    z0 = 2.0 * setup.grain_radius + r_max + 0.1 * setup.grain_radius
    centre = intruder_position(setup)
    clear = setup.intruder_radius + r_max + 0.1 * setup.grain_radius
    sites = []
    layer = 0
    while sum(len(s) for s in sites) < n_target:
        gx, gy = np.meshgrid((np.arange(nx) + 0.5) * sx, (np.arange(ny) + 0.5) * sy, indexing="ij")
        pts = np.column_stack([gx.ravel(), gy.ravel(), np.full(nx * ny, z0 + layer * sz)])
        pts = pts[np.linalg.norm(pts - centre, axis=1) >= clear]
        sites.append(pts)
        layer += 1
    sites = np.concatenate(sites)
    full, last = sites[: len(sites) - len(sites[sites[:, 2] == sites[-1, 2]])], sites[sites[:, 2] == sites[-1, 2]]
    need = n_target - len(full)
    last = last[np.sort(rng.choice(len(last), size=need, replace=False))]
    pos = np.concatenate([full, last])
    jitter = np.array([sx - 2 * r_max, sy - 2 * r_max, sz - 2 * r_max]) / 2.0
    pos = pos + rng.uniform(-1.0, 1.0, size=pos.shape) * jitter
    radii = setup.grain_radius * (1.0 + rng.uniform(-setup.radius_spread, setup.radius_spread, size=len(pos)))
    # keep jittered grains clear of the intruder and the base
    d = np.linalg.norm(pos - centre, axis=1)
    keep = d > setup.intruder_radius + radii
    return pos[keep], radii[keep]


def loose_scene(setup: DragSetup) -> tuple[Scene, int]:
    """The unsettled scene (grains at rest in the insertion lattice) and the intruder's index (the last)."""
    rng = np.random.default_rng(setup.seed)
    base = base_lattice(setup)
    pos, radii = insert_grains(setup, rng)
    positions = np.concatenate([base, pos, intruder_position(setup)[None, :]])
    all_radii = np.concatenate([np.full(len(base), setup.grain_radius), radii, [setup.intruder_radius]])
    role = np.concatenate([np.full(len(base), Role.FROZEN), np.full(len(pos), Role.FREE), [Role.KINEMATIC]])
    top = float(positions[:, 2].max() + 4 * setup.grain_radius)
    scene = Scene(
        materials=(setup.grain_material(),),
        particles=Particles(positions, all_radii, role=role),
        domain=Domain((0.0, 0.0, 0.0), (setup.box_x, setup.box_y, max(top, setup.bed_height * 1.5)),
                      (True, True, False)),
        dt=setup.dt, duration=setup.bed_settle_time, gravity=(0.0, 0.0, -setup.gravity),
        contact_model=setup.contact_model,
        recording=Recording(bodies=(len(positions) - 1,), kinetic_energy=True, coordination=True,
                            sample_interval=0.01),
        max_initial_overlap=0.05, name=as_name(setup.name, "-bed"),
    )
    return scene, len(positions) - 1


def free_surface_height(positions: np.ndarray, radii: np.ndarray, role: np.ndarray, box_x: float,
                        box_y: float, cell: float) -> float:
    """Mean over (cell × cell) columns of the highest free grain's top z + r (empty columns skipped) [m]."""
    free = role == Role.FREE
    p, r = positions[free], radii[free]
    ix = np.floor(np.mod(p[:, 0], box_x) / cell).astype(int)
    iy = np.floor(np.mod(p[:, 1], box_y) / cell).astype(int)
    nx, ny = int(math.ceil(box_x / cell)), int(math.ceil(box_y / cell))
    top = np.full(nx * ny, -np.inf)
    np.maximum.at(top, np.minimum(ix, nx - 1) * ny + np.minimum(iy, ny - 1), p[:, 2] + r)
    return float(np.mean(top[np.isfinite(top)]))


def _rested_particles(scene: Scene, result) -> Particles:
    """The final state of a settling ``result`` as Particles: positions wrapped into the periodic box,
    non-free bodies at rest, grains that left the box through its open top or bottom dropped (none expected)."""
    from adapters.reference import continued_scene

    moved = continued_scene(scene, result).particles
    p = scene.particles
    role = p.role
    vel = np.array(moved.velocities)
    omega = np.array(moved.angular_velocities)
    vel[role != Role.FREE] = 0.0
    omega[role != Role.FREE] = 0.0
    pos = np.array(moved.positions)
    lo, hi = np.asarray(scene.domain.lower), np.asarray(scene.domain.upper)
    for axis in (0, 1):
        pos[:, axis] = lo[axis] + np.mod(pos[:, axis] - lo[axis], hi[axis] - lo[axis])
    inside = (pos[:, 2] > lo[2]) & (pos[:, 2] < hi[2])
    if not np.all(inside):
        log.warning("bed: %d grains left the box while settling; dropped", int(np.sum(~inside)))
    return Particles(pos[inside], p.radii[inside], p.material[inside], role[inside], vel[inside], omega[inside])


def settle(scene: Scene, setup: DragSetup, workdir: str | os.PathLike | None = None, *,
           checkpoint_dir: str | os.PathLike | None = None, checkpoint_every: float | None = None):
    """Settle ``scene`` under gravity with the reference engine; return (settled Scene, info dict).

    Stops when KE per free grain < ke_threshold · m̄ g r̄, not before t_min = ½ √(2 z_top / g) with z_top the
    top of the insertion column, or at ``scene.duration`` (the first cap).  A settle that reaches that cap
    above its threshold is settled further: it goes on from its final state (positions, velocities, spins;
    tangential springs start afresh, as at insertion) under the same stop for up to
    :data:`SETTLE_EXTENSION` × ``scene.duration`` more (the second cap).  ``info["at_rest"]`` says whether
    the KE fell below its threshold; a bed that is not at rest is refused for drag runs
    (:func:`require_at_rest`).  Each run is ``settling_engine(stop).run`` in ``workdir`` (the extension in
    ``workdir/extension``; a temporary directory when None, removed afterwards); the settled particles are
    the last Result's final state (``continued_scene``), wrapped into the periodic box, with non-free bodies
    at rest.  With ``checkpoint_dir`` the runs write checkpoints there (the extension in
    ``checkpoint_dir/extension``) every ``checkpoint_every`` s and resume from the newest sound one they
    find (adapters/checkpoints.py), with the bits of the uninterrupted settle.
    """
    threshold = setup.ke_threshold * setup.grain_mass * setup.gravity * setup.grain_radius
    z = scene.particles.positions[:, 2]
    t_min = 0.5 * math.sqrt(2.0 * float(z.max()) / setup.gravity)
    sample_time = scene.sample_every * scene.dt
    stop = _SettlingStop(threshold, t_min, sample_time)
    engine = settling_engine(stop, checkpoint_dir, checkpoint_every)
    with tempfile.TemporaryDirectory(prefix="dragbench-settle-") as tmp:
        work = Path(workdir) if workdir is not None else Path(tmp)
        result = engine.run(scene, work)
        meta = result.metadata
        steps, wall, stopped, ke = int(meta["steps"]), float(meta["wall_time"]), meta["stopped"], stop.ke
        coordination = result.timeseries["coordination"].to_numpy()
        settled = scene.with_changes(particles=_rested_particles(scene, result))
        extension = 0.0
        if not stopped and SETTLE_EXTENSION > 0:
            log.info("bed %s: KE per grain %.3g J = %.3g × its threshold at the %.3g s cap; settling on for up "
                     "to %.3g s more", setup.name, ke, ke / threshold, scene.duration,
                     SETTLE_EXTENSION * scene.duration)
            more = settled.with_changes(duration=SETTLE_EXTENSION * scene.duration)
            stop = _SettlingStop(threshold, 0.0, sample_time)       # t_min has passed in the first run
            again = settling_engine(stop, None if checkpoint_dir is None else Path(checkpoint_dir) / "extension",
                                    checkpoint_every)
            result = again.run(more, work / "extension")
            meta = result.metadata
            extension = int(meta["steps"]) * scene.dt
            steps, wall, stopped, ke = steps + int(meta["steps"]), wall + float(meta["wall_time"]), meta["stopped"], stop.ke
            coordination = result.timeseries["coordination"].to_numpy()
            settled = more.with_changes(particles=_rested_particles(more, result), duration=scene.duration)
    new = settled.with_changes(name=as_name(setup.name, "-settled-bed"))
    pos, radii, role = new.particles.positions, new.particles.radii, new.particles.role
    surface = free_surface_height(pos, radii, role, setup.box_x, setup.box_y, 4 * setup.grain_radius)
    info = {
        "settle_time": steps * scene.dt, "stopped": stopped, "ke_per_grain": ke,
        "ke_threshold": threshold, "at_rest": bool(ke < threshold), "extension_time": extension,
        "settle_cap": scene.duration * (1.0 + SETTLE_EXTENSION), "wall_time": wall, "steps": steps,
        "surface_height": surface, "intruder_depth": surface - setup.intruder_height,
        "free_grains": int(np.sum(role == Role.FREE)), "frozen_grains": int(np.sum(role == Role.FROZEN)),
        "coordination": float(coordination[-1]) if len(coordination) else float("nan"),
        "settled_by": engine.identity().to_dict(),
    }
    if not info["at_rest"]:
        log.warning("bed %s: not at rest after %.3g s (the second cap): KE per grain %.3g J = %.3g × its "
                    "threshold; drag runs refuse it", setup.name, info["settle_time"], ke, ke / threshold)
    return new, info


def grain_radii(bed: Bed) -> np.ndarray:
    """The radii of the bed's free grains [m] (the frozen base and the intruder left out)."""
    p = bed.scene.particles
    return np.asarray(p.radii[p.role == Role.FREE], float)


def recorded_grain_radii(setup: DragSetup, info: dict) -> np.ndarray:
    """The free grains' radii of a bed recorded by ``info`` (its bed.json) for ``setup``, drawn again without
    its scene: insertion is seeded (``setup.seed``, :func:`insert_grains`) and the last settle's packing guess
    (``info["settles"][-1]``) fixes the count, and settling keeps every grain.  ValueError when the count
    drawn differs from the bed's ``free_grains``."""
    settles = info.get("settles") or [{}]
    guess = settles[-1].get("packing_guess", setup.packing_guess)
    scene, _ = loose_scene(setup.with_(packing_guess=guess))
    p = scene.particles
    radii = np.asarray(p.radii[p.role == Role.FREE], float)
    if len(radii) != info.get("free_grains"):
        raise ValueError(f"bed {info.get('key', '?')}: {len(radii)} grains drawn again for packing guess "
                         f"{guess:.6g}, the bed recorded {info.get('free_grains')}; allowed: a bed.json of this set-up")
    return radii


class BedNotAtRest(ValueError):
    """A bed whose settle ended at its cap with the kinetic energy per grain above its threshold."""


def bed_at_rest(bed: Bed) -> bool:
    """Whether the bed's settle ended with the kinetic energy per free grain below its threshold
    (``info["ke_per_grain"] < info["ke_threshold"]``, the stop rule of :func:`settle`); False when the bed
    did not record them."""
    ke, threshold = bed.info.get("ke_per_grain"), bed.info.get("ke_threshold")
    return ke is not None and threshold is not None and float(ke) < float(threshold)


def require_at_rest(bed: Bed) -> None:
    """BedNotAtRest, naming the bed, its KE per grain against the threshold and the settle's cap, unless
    :func:`bed_at_rest`.  A bed still moving compacts under the drag run (its Z rises while it is measured),
    so its drag is not the drag on a bed at rest."""
    if bed_at_rest(bed):
        return
    info = bed.info
    ke, threshold = info.get("ke_per_grain"), info.get("ke_threshold")
    if ke is None or threshold is None:
        raise BedNotAtRest(f"bed {info.get('key', '?')}: recorded no kinetic energy at the end of its settle, so "
                           f"it cannot be shown to be at rest; settle it again (dragbench with a fresh bed cache)")
    cap = info.get("settle_cap", info.get("setup", {}).get("bed_settle_time", float("nan")))
    raise BedNotAtRest(
        f"bed {info.get('key', '?')}: not at rest — KE per grain {float(ke):.3g} J = "
        f"{float(ke) / float(threshold):.3g} × its threshold {float(threshold):.3g} J after "
        f"{float(info.get('settle_time', float('nan'))):.3g} s, the settle's cap ({float(cap):.3g} s); "
        f"allowed: a bed below its threshold — raise bed_settle_time")


def load_bed(directory: Path, key: str | None = None) -> Bed:
    """The bed saved in ``directory``, checked: ``bed.json`` sealed for ``key`` (any key when None, e.g. a
    named bed) and the scene's stored content hash equal to the one the bed recorded.  DamagedArtefact
    (naming the file) otherwise."""
    directory = Path(directory)
    info = read_sealed_json(directory / "bed.json", key)
    if not is_cache_key(info.get("key")):      # a named bed's key becomes its jobs' bed_key, a directory name
        raise DamagedArtefact(directory / "bed.json", f"key {info.get('key')!r} is not a cache key (24 lowercase "
                              "hex digits)")
    try:
        scene = Scene.load(directory / "scene")
    except SceneError as exc:
        raise DamagedArtefact(directory / "scene", str(exc)) from None
    if info.get("scene_hash") != scene.content_hash:
        raise DamagedArtefact(directory / "scene", f"holds scene {scene.content_hash[:12]}..., the bed recorded "
                              f"{str(info.get('scene_hash'))[:12]}...")
    return Bed(scene, info["intruder"], info)


def _finished_bed(key: str):
    def complete(directory: Path) -> bool:
        try:
            load_bed(directory, key)
            return True
        except DamagedArtefact:
            return False
    return complete


def bed_checkpoint_dir(checkpoints: str | os.PathLike, key: str) -> Path:
    """Where the settle of bed ``key`` keeps its checkpoints: ``<checkpoints>/bed-<key>`` (beside the drag
    jobs' ``<checkpoints>/<job key>``, validation/drag/sweep.py)."""
    return Path(checkpoints) / f"bed-{key}"


def prepare_bed(setup: DragSetup, cache_dir: str | os.PathLike, checkpoints: str | os.PathLike | None = None,
                checkpoint_every: float | None = None) -> Bed:
    """The settled bed for ``setup`` from ``<cache_dir>/beds/<key>``, settling it first when absent.

    One process settles a given bed at a time (a lock per key; others wait and load it).  A damaged cached
    bed is reported, moved aside and settled again.  With ``checkpoints`` (a directory, e.g. a sweep's
    ``OUT/checkpoints``) the settle is checkpointed in :func:`bed_checkpoint_dir` every ``checkpoint_every``
    wall seconds (None: the reference engine's default), so a killed settle resumes there; the checkpoints
    are removed once the bed is stored and kept when settling fails.
    """
    key = bed_cache_key(setup)
    beds = Path(cache_dir) / "beds"
    final = beds / key
    saved = bed_checkpoint_dir(checkpoints, key) if checkpoints is not None else None
    with exclusive_lock(beds / ".locks" / f"{key}.lock"):
        remove_stale(beds, f".{key}.*")          # temporary and settling directories of killed attempts
        if final.exists():
            try:
                bed = load_bed(final, key)
                log.info("bed %s: cached", key)
                if saved is not None:
                    shutil.rmtree(saved, ignore_errors=True)     # a settle killed after storing its bed
                return bed
            except DamagedArtefact as exc:
                quarantine(final, exc.why)
        settled, intruder, info = _settle_to_depth(setup, key, beds, saved, checkpoint_every)
        info.update({"intruder": intruder, "setup": setup.bed_key(), "format": BED_FORMAT,
                     "particle_count": settled.particles.count, "scene_hash": settled.content_hash})

        def fill(tmp: Path):
            settled.save(tmp / "scene")
            atomic_write_json(tmp / "bed.json", seal(info, key))

        atomic_directory(final, fill, complete=_finished_bed(key))
        if saved is not None:
            shutil.rmtree(saved, ignore_errors=True)             # the bed is stored: not needed
        return load_bed(final, key)


def _settle_to_depth(setup: DragSetup, key: str, beds: Path, saved: Path | None, checkpoint_every):
    """Settle the bed of ``setup`` until its intruder lies within :func:`depth_tolerance` of the intended depth.

    The grain count comes from ``setup.packing_guess``; grains pack more densely without friction (≈ 0.63
    at θ = 0° against ≈ 0.59 at θ = 15° here), so one guess cannot fill every bed to the intended height
    (Table I: the intruder 0.7 m below the surface).  A settle that misses it gives the packing it reached
    (:func:`settled_packing`), and a bed of the count that packing needs is inserted and settled afresh — the
    paper's preparation, with a measured count — up to :data:`MAX_SETTLES` settles in all.  Returns (settled
    Scene, intruder index, info); ``info["settles"]`` lists each settle's packing, grains, depth and wall time.
    """
    attempt = setup
    passes = []
    for n in range(1, MAX_SETTLES + 1):
        scene, intruder = loose_scene(attempt)
        log.info("bed %s: settling %d particles for up to %.3g s (packing guess %.4f, settle %d)", key,
                 scene.particles.count, scene.duration, attempt.packing_guess, n)
        work = beds / f".{key}.{owner_tag()}.settle"
        checkpoints = None if saved is None else saved if n == 1 else saved / f"settle-{n}"
        settled, info = settle(scene, setup, work, checkpoint_dir=checkpoints, checkpoint_every=checkpoint_every)
        shutil.rmtree(work, ignore_errors=True)
        passes.append({"packing_guess": attempt.packing_guess, "free_grains": info["free_grains"],
                       "intruder_depth": info["intruder_depth"], "wall_time": info["wall_time"]})
        if not misses_depth(setup, info["intruder_depth"]) or n == MAX_SETTLES:
            break
        reached = settled_packing(attempt, info["free_grains"], info["surface_height"])
        guess = min(max(reached, 0.3), 0.7)
        log.info("bed %s: intruder %.3f m deep, intended %.3f ± %.3f m; the grains packed to %.4f, settling "
                 "again with that guess", key, info["intruder_depth"], setup.intruder_depth,
                 depth_tolerance(setup), reached)
        attempt = attempt.with_(packing_guess=guess)
    info["settles"] = passes
    info["wall_time"] = sum(p["wall_time"] for p in passes)
    if misses_depth(setup, info["intruder_depth"]):
        log.warning("bed %s: intruder depth %.3f m after %d settles, intended %.3f ± %.3f m", key,
                    info["intruder_depth"], len(passes), setup.intruder_depth, depth_tolerance(setup))
    return settled, intruder, info


def drag_scene(bed: Bed, setup: DragSetup) -> Scene:
    """The drag run: the settled bed with the intruder moving at ``setup.speed`` along +x; BedNotAtRest for
    a :class:`Bed` whose settle ended above its KE threshold (:func:`require_at_rest`).

    Duration = setup.duration (transient + averaging window); x-force, contacts and state of the intruder,
    KE and coordination sampled every ``setup.sample_interval``; every particle's position and velocity every
    ``setup.snapshot_interval`` when it is > 0 (the sweep exports them, :func:`validation.drag.sweep.
    export_particles`).
    """
    if isinstance(bed, Bed):           # a settled bed (not an unsettled preview, validation/drag/cluster.py)
        require_at_rest(bed)
    p = bed.scene.particles
    vel = np.array(p.velocities)
    vel[bed.intruder] = (setup.speed, 0.0, 0.0)
    particles = Particles(p.positions, p.radii, p.material, p.role, vel, p.angular_velocities)
    # the restitution map changes the drag run's grains only: the bed (settled with e) stays the same, so a
    # map's effect on drag is measured on one bed
    e = drag_restitution(setup.restitution, setup.restitution_map, bed.scene.contact_model.damping_end)
    materials = tuple(dataclasses.replace(m, restitution=e) for m in bed.scene.materials)
    return bed.scene.with_changes(
        particles=particles, duration=setup.duration, materials=materials,
        recording=Recording(bodies=(bed.intruder,), body_states=False, kinetic_energy=True, coordination=True,
                            sample_interval=setup.sample_interval, snapshot_interval=setup.snapshot_interval),
        name=as_name(setup.name, f"-R{setup.intruder_radius:g}-v{setup.speed:g}-th{setup.friction_angle:g}"))
