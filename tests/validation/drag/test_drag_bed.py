"""Insertion, settling, the bed cache and atomic directories."""
import json

import numpy as np
import pytest
from scipy.spatial import cKDTree

from adapters import files
from adapters.scene import Role
from validation.drag import bed as bedmod
from validation.drag.bed import (atomic_directory, base_lattice, bed_cache_key, drag_scene, insert_grains,
                                 load_bed, loose_scene, prepare_bed, target_grain_count)
from validation.drag.presets import preset


def _min_gap(pos, radii, box):
    """Smallest surface gap between any two spheres, periodic in x and y."""
    p = pos.copy()
    p[:, 0] %= box[0]
    p[:, 1] %= box[1]
    tree = cKDTree(p, boxsize=[box[0], box[1], 1e6])
    pairs = tree.query_pairs(3 * radii.max(), output_type="ndarray")
    d = p[pairs[:, 1]] - p[pairs[:, 0]]
    for a in (0, 1):
        d[:, a] -= box[a] * np.round(d[:, a] / box[a])
    return float(np.min(np.linalg.norm(d, axis=1) - radii[pairs[:, 0]] - radii[pairs[:, 1]]))


@pytest.mark.parametrize("name", ["ci-tiny", "paper-mini"])
def test_insertion_is_seeded_non_overlapping_and_clear_of_the_intruder(name):
    s = preset(name)
    pos, radii = insert_grains(s, np.random.default_rng(s.seed))
    pos2, radii2 = insert_grains(s, np.random.default_rng(s.seed))
    np.testing.assert_array_equal(pos, pos2)
    assert abs(len(pos) - target_grain_count(s)) <= 3
    assert _min_gap(pos, radii, (s.box_x, s.box_y)) > 0
    assert np.all((radii >= 0.9 * s.grain_radius) & (radii <= 1.1 * s.grain_radius))
    centre = bedmod.intruder_position(s)
    assert np.all(np.linalg.norm(pos - centre, axis=1) > s.intruder_radius + radii)
    assert pos[:, 2].min() - radii.max() > 2 * s.grain_radius      # above the frozen base
    assert not np.array_equal(insert_grains(s, np.random.default_rng(s.seed + 1))[0], pos)


def test_base_is_a_touching_square_lattice_filling_the_period():
    s = preset("ci-tiny")
    base = base_lattice(s)
    assert len(base) == (s.box_x / 0.05) * (s.box_y / 0.05)
    assert np.all(base[:, 2] == s.grain_radius)


def test_loose_scene_roles_and_domain():
    s = preset("ci-tiny")
    scene, intruder = loose_scene(s)
    role = scene.particles.role
    assert role[intruder] == Role.KINEMATIC and np.all(scene.particles.velocities[intruder] == 0)
    assert np.sum(role == Role.FROZEN) == len(base_lattice(s))
    assert scene.domain.periodic == (True, True, False)
    assert scene.gravity == (0.0, 0.0, -9.8)


def test_bed_cache_key_depends_on_bed_fields_only():
    s = preset("ci-tiny")
    assert bed_cache_key(s) == bed_cache_key(s.with_(speed=3.0, total_time=1.0))
    assert bed_cache_key(s) != bed_cache_key(s.with_(seed=1))


def test_settled_bed_is_cached_and_loaded_identically(tiny_cache, monkeypatch):
    s = preset("ci-tiny")
    key = bed_cache_key(s)
    bed = load_bed(tiny_cache / "beds" / key)
    assert bed.info["steps"] > 0 and bed.info["free_grains"] > 300
    assert bed.info["surface_height"] > s.intruder_height + s.intruder_radius
    monkeypatch.setattr(bedmod, "settle", lambda *a, **k: pytest.fail("cached bed was settled again"))
    again = prepare_bed(s, tiny_cache)
    assert again.scene.content_hash == bed.scene.content_hash
    scene = drag_scene(again, s)
    assert tuple(scene.particles.velocities[again.intruder]) == (s.speed, 0.0, 0.0)
    assert scene.recording.bodies == (again.intruder,)
    assert scene.duration == pytest.approx(s.duration)
    assert not list((tiny_cache / "beds").glob(".*.tmp"))      # no temp directories left behind


def test_atomic_directory_leaves_nothing_when_filling_fails(tmp_path):
    final = tmp_path / "jobs" / "abc"

    def boom(tmp):
        (tmp / "half.txt").write_text("half")
        raise RuntimeError("killed")

    with pytest.raises(RuntimeError, match="killed"):
        atomic_directory(final, boom)
    assert not final.exists() and list((tmp_path / "jobs").iterdir()) == []
    atomic_directory(final, lambda tmp: (tmp / "ok.json").write_text(json.dumps(1)))
    assert (final / "ok.json").read_text() == "1"
    # a second writer that finds the directory finished keeps the first copy
    atomic_directory(final, lambda tmp: (tmp / "other.json").write_text("2"))
    assert (final / "ok.json").exists()


def _free_kinetic_energy_per_grain(scene, density):
    """(½ m v² + ½ (2/5 m r²) ω²) summed over the free grains, per free grain [J] (solid spheres)."""
    p = scene.particles
    free = p.role == Role.FREE
    r = p.radii[free]
    m = density * 4.0 / 3.0 * np.pi * r ** 3
    ke = 0.5 * m * np.sum(p.velocities[free] ** 2, axis=1) + 0.2 * m * r ** 2 * np.sum(
        p.angular_velocities[free] ** 2, axis=1)
    return float(ke.sum() / free.sum())


def test_settled_bed_is_at_rest_packed_and_at_the_intended_depth(tiny_cache):
    """A bed that stopped settling early (threshold too high: KE 400× too high, coordination 0.65, the
    intruder 0.34 m deep instead of 0.17 m) fails here; the threshold is recomputed from the set-up."""
    s = preset("ci-tiny")
    bed = load_bed(tiny_cache / "beds" / bed_cache_key(s))
    threshold = s.ke_threshold * s.density * 4.0 / 3.0 * np.pi * s.grain_radius ** 3 * s.gravity * s.grain_radius
    assert bed.info["stopped"].startswith("KE per grain")            # stopped by the KE test, not the clock
    assert bed.info["settle_time"] < s.bed_settle_time
    assert bed.info["ke_per_grain"] < threshold
    assert _free_kinetic_energy_per_grain(bed.scene, s.density) < threshold
    assert bed.info["coordination"] > 3.5                             # ≈ 4.3 settled; 0.65 when stopped early
    p = bed.scene.particles
    surface = bedmod.free_surface_height(p.positions, p.radii, p.role, s.box_x, s.box_y, 4 * s.grain_radius)
    assert surface == pytest.approx(bed.info["surface_height"])
    assert abs(surface - s.intruder_height - s.intruder_depth) < 2 * s.grain_radius    # 0.17 m vs 0.15 m
    assert np.all(p.velocities[p.role != Role.FREE] == 0)


def test_settled_packing_is_the_packing_that_the_grain_count_was_chosen_for():
    """A bed of target_grain_count(φ) grains filled exactly to the intended height packed to φ (rounding of
    the count aside), and a shallower surface means a denser packing."""
    for name in ("ci-tiny", "paper-mini", "paper"):
        s = preset(name)
        n = target_grain_count(s)
        assert bedmod.settled_packing(s, n, s.bed_height) == pytest.approx(s.packing_guess, rel=2 / n)
        assert bedmod.settled_packing(s, n, s.bed_height - 0.05) > s.packing_guess
        # the count for the packing reached fills the bed to the intended height again
        reached = bedmod.settled_packing(s, n, s.bed_height - 0.05)
        refill = target_grain_count(s.with_(packing_guess=reached))
        assert bedmod.settled_packing(s, refill, s.bed_height) == pytest.approx(reached, rel=2 / n)


def test_a_bed_that_misses_its_depth_is_settled_again_with_the_packing_it_reached(tmp_path):
    """A packing guess far too low (0.45 against the ≈ 0.59 that ci-tiny's grains reach) leaves the intruder
    ≈ 0.06 m too shallow; the second settle, with the count for the packing the first one reached, puts it
    within a grain radius of the intended depth."""
    s = preset("ci-tiny", packing_guess=0.45)
    bed = prepare_bed(s, tmp_path)
    first, last = bed.info["settles"][0], bed.info["settles"][-1]
    assert bedmod.misses_depth(s, first["intruder_depth"]) and first["intruder_depth"] < s.intruder_depth
    assert len(bed.info["settles"]) >= 2 and not bedmod.misses_depth(s, bed.info["intruder_depth"])
    assert last["intruder_depth"] == bed.info["intruder_depth"]
    assert last["free_grains"] == bed.info["free_grains"] > first["free_grains"]
    assert last["packing_guess"] == pytest.approx(
        bedmod.settled_packing(s.with_(packing_guess=first["packing_guess"]), first["free_grains"],
                               s.intruder_height + first["intruder_depth"]), rel=1e-12)
    assert bed.info["wall_time"] == pytest.approx(sum(p["wall_time"] for p in bed.info["settles"]))
    # the bed is cached under the set-up's key: loading it does not settle again
    assert load_bed(tmp_path / "beds" / bed_cache_key(s)).scene.content_hash == bed.scene.content_hash


def test_settling_stops_after_the_last_allowed_settle_and_says_the_depth_is_missed(tmp_path, monkeypatch, caplog):
    monkeypatch.setattr(bedmod, "depth_tolerance", lambda setup: 0.0)       # no bed is ever close enough
    with caplog.at_level("WARNING"):
        bed = prepare_bed(preset("ci-tiny"), tmp_path)
    assert len(bed.info["settles"]) == bedmod.MAX_SETTLES
    assert f"after {bedmod.MAX_SETTLES} settles" in caplog.text


def test_bed_records_the_kernel_that_settled_it(tiny_cache):
    bed = load_bed(tiny_cache / "beds" / bed_cache_key(preset("ci-tiny")))
    assert bed.settled_by == bedmod.settling_engine().identity()
    assert bed.settled_by.name == "reference" and bedmod.bed_is_current(bed)


def test_a_changed_kernel_gets_a_new_bed_key(tmp_path, monkeypatch):
    """The bed key carries the settling engine's source fingerprint (reference_engine/*.py included)."""
    import shutil

    import reference_engine
    from adapters.reference import ReferenceEngine

    s = preset("ci-tiny")
    copy = tmp_path / "reference_engine"
    shutil.copytree(reference_engine.__path__[0], copy, ignore=shutil.ignore_patterns("__pycache__"))
    own = ReferenceEngine().source_paths()[0]
    monkeypatch.setattr(ReferenceEngine, "source_paths", lambda self: (own, copy))
    before = bed_cache_key(s)
    assert bed_cache_key(s) == before
    with open(copy / "forces.py", "a") as fh:
        fh.write("\n# a kernel edit\n")
    assert bed_cache_key(s) != before


def test_a_bed_from_an_older_kernel_is_a_named_input_and_says_so(tiny_cache, tmp_path, caplog):
    """An old bed stays usable by naming its directory; the rows say which kernel settled it."""
    import shutil

    from validation.drag.sweep import plan, run_sweep

    s = preset("ci-tiny")
    old = tmp_path / "old-bed"
    shutil.copytree(tiny_cache / "beds" / bed_cache_key(s), old)
    info = json.loads((old / "bed.json").read_text())
    info["settled_by"]["source_fingerprint"] = "0123456789abcdef"      # as an older kernel wrote it
    (old / "bed.json").write_text(json.dumps(files.seal(info, info["key"])))
    bed = load_bed(old)
    assert not bedmod.bed_is_current(bed) and bed.settled_by.source_fingerprint == "0123456789abcdef"
    setups = [s.with_(speed=0.5)]
    with caplog.at_level("WARNING"):
        jobs = plan(setups, ["reference"], tmp_path / "out", tmp_path / "no-cache", bed=old)
    assert "not by today's kernel" in caplog.text and not (tmp_path / "no-cache").exists()
    assert jobs[0].bed_dir == str(old)
    out = run_sweep(setups, ["reference"], tmp_path / "out", workers=0, cache_dir=tmp_path / "no-cache", bed=old)
    assert not out.failed and "0123456789abcdef" in out.rows[0]["bed_settled_by"]
    with pytest.raises(ValueError, match=r"^bed = .*settled with friction_angle = 15.0, .* friction_angle = 25.0"):
        plan([s.with_(friction_angle=25.0)], ["reference"], tmp_path / "out", tmp_path / "no-cache", bed=old)


def test_drag_scene_gives_the_engines_the_mapped_restitution_on_the_same_bed(tiny_cache):
    from validation.drag.bed import drag_scene, prepare_bed

    s = preset("ci-tiny")
    bed = prepare_bed(s, tiny_cache)
    exact, old = drag_scene(bed, s), drag_scene(bed, s.with_(restitution_map="yade2013"))
    assert exact.materials[0].restitution == 0.5 and exact.content_hash == drag_scene(bed, s).content_hash
    assert old.materials[0].restitution == pytest.approx(0.5503, abs=2e-4)
    assert (old.particles.positions == exact.particles.positions).all() and old.content_hash != exact.content_hash
