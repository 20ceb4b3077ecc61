"""Coordination in shells around the intruder and in the bulk, on a packing whose contacts are counted by hand."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from adapters.scene import Role
from validation.drag.coordination import contact_counts, coordination_profile, run_coordination

R, r, GAP = 0.1, 0.01, 0.0199            # touching grains sit 0.0199 m apart (< 2r): an overlap of 0.1 mm
LOWER, UPPER, PERIODIC = (0.0, 0.0, 0.0), (1.0, 1.0, 2.0), (True, True, False)
SURFACE = 0.8


def packing():
    """(positions, radii, role, intruder), each grain's contacts written beside it."""
    x0 = 0.5 + R + r - 0.0001
    grains = [
        (x0, 0.5, 0.5),                       # A: intruder + B = 2, s = r − 0.1 mm: shell 1
        (x0 + GAP, 0.5, 0.5),                 # B: A + C = 2, shell 2
        (x0 + 2 * GAP, 0.5, 0.5),             # C: B = 1, shell 3
        (0.1, 0.1, 0.2), (0.1 + GAP, 0.1, 0.2), (0.1 + GAP / 2, 0.1 + 0.0172, 0.2),   # triangle: 2 each, bulk
        (0.3, 0.3, 0.2),                      # lone: 0, a rattler
        (0.001, 0.7, 0.2), (0.9821, 0.7, 0.2),   # a pair across the periodic x boundary: 1 each, rattlers
        (0.3, 0.6, SURFACE - 0.01),           # a star 1 cm below the surface (within 2d): centre 3,
        (0.3 + GAP, 0.6, SURFACE - 0.01), (0.3 - GAP, 0.6, SURFACE - 0.01), (0.3, 0.6 + GAP, SURFACE - 0.01),
    ]                                         # ... arms 1 each: not bulk
    pos = np.array([*grains, (0.5, 0.5, 0.5)])
    radii = np.array([r] * len(grains) + [R])
    role = np.array([Role.FREE] * len(grains) + [Role.KINEMATIC])
    return pos, radii, role, len(grains)


def test_contacts_counted_by_hand_including_across_the_periodic_boundary():
    pos, radii, _, _ = packing()
    counts = contact_counts(pos, radii, LOWER, UPPER, PERIODIC)
    assert counts.tolist() == [2, 2, 1, 2, 2, 2, 0, 1, 1, 3, 1, 1, 1, 1]
    # without the periodic x axis the boundary pair does not touch
    assert contact_counts(pos, radii, LOWER, UPPER, (False, True, False))[7:9].tolist() == [0, 0]
    with pytest.raises(ValueError, match=r"positions \(3, 3\) and radii \(2,\)"):
        contact_counts(pos[:3], radii[:2], LOWER, UPPER, PERIODIC)


def slow_contact_counts(positions, radii, lower, upper, periodic):
    """Every pair by two loops, the minimum image by trying each shift −L, 0, +L along the periodic axes."""
    p, r = np.asarray(positions, float), np.asarray(radii, float)
    length = np.asarray(upper, float) - np.asarray(lower, float)
    shifts = [np.array((a, b, c)) * length for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)
              if all(k == 0 or periodic[i] for i, k in enumerate((a, b, c)))]
    counts = np.zeros(len(p), dtype=int)
    for i in range(len(p)):
        for j in range(i + 1, len(p)):
            if min(np.linalg.norm(p[j] - p[i] + s) for s in shifts) < r[i] + r[j]:
                counts[i] += 1
                counts[j] += 1
    return counts


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_contact_counts_agree_with_a_slow_pair_loop_on_a_random_polydisperse_packing(seed):
    """300 grains of radii 0.9–1.1 cm crowded into a 0.12 × 0.12 × 0.3 m box (periodic in x, y): many
    contacts, some across each periodic face, none by construction."""
    rng = np.random.default_rng(seed)
    lower, upper = (0.0, 0.0, 0.0), (0.12, 0.12, 0.3)
    pos = rng.uniform(lower, upper, size=(300, 3))
    pos[:, 2] += 5.0                            # far from the origin: a non-periodic axis is not wrapped
    radii = 0.01 * rng.uniform(0.9, 1.1, 300)
    fast = contact_counts(pos, radii, lower, (0.12, 0.12, 5.3), (True, True, False))
    slow = slow_contact_counts(pos, radii, lower, (0.12, 0.12, 5.3), (True, True, False))
    assert fast.tolist() == slow.tolist() and fast.sum() > 450
    across = slow_contact_counts(pos, radii, lower, (0.12, 0.12, 5.3), (False, False, False))
    assert slow.sum() > across.sum()           # the periodic images add contacts the box alone lacks


def test_shells_bulk_and_rattlers_by_hand():
    pos, radii, role, intruder = packing()
    z = coordination_profile(pos, radii, role, intruder, LOWER, UPPER, PERIODIC, surface=SURFACE)
    assert z["z_all"] == pytest.approx(19 / 13)
    assert (z["z_shell_1"], z["z_shell_2"], z["z_shell_3"]) == (2.0, 2.0, 1.0)
    assert (z["grains_shell_1"], z["grains_shell_2"], z["grains_shell_3"]) == (1, 1, 1)
    # bulk: the triangle (2, 2, 2); the lone grain and the boundary pair are rattlers, the star is surface
    assert z["z_bulk"] == 2.0 and z["grains_bulk"] == 3
    assert z["rattler_fraction"] == pytest.approx(3 / 6)
    # with the surface higher the star is bulk: its centre (3) joins, its arms are rattlers
    deeper = coordination_profile(pos, radii, role, intruder, LOWER, UPPER, PERIODIC, surface=SURFACE + 0.1)
    assert deeper["z_bulk"] == pytest.approx(9 / 4) and deeper["rattler_fraction"] == pytest.approx(6 / 10)


def test_run_fields_from_start_end_and_window_snapshots():
    pos, radii, role, intruder = packing()
    scene = SimpleNamespace(domain=SimpleNamespace(lower=LOWER, upper=UPPER, periodic=PERIODIC),
                            particles=SimpleNamespace(positions=pos, radii=radii, role=role))
    moved = pos.copy()
    moved[1] = (0.7, 0.3, 0.2)                # B leaves: A keeps only the intruder, C none
    early = pos.copy()
    early[0] = (0.1, 0.9, 0.2)                # a snapshot before the window, not averaged
    result = SimpleNamespace(snapshots={"final_positions": moved, "positions": np.array([early, moved]),
                                        "times": np.array([0.5, 1.5])})
    row = run_coordination(scene, intruder, result, t_start=1.0)
    assert row["z_shell_1_start"] == 2.0 and row["z_shell_1_end"] == 1.0 and row["z_shell_1_window"] == 1.0
    assert row["z_shell_3_end"] == 0.0 and math.isnan(row["z_shell_2_end"])      # B left its shell empty
    no_snaps = run_coordination(scene, intruder, SimpleNamespace(snapshots={}), t_start=1.0)
    assert math.isnan(no_snaps["z_bulk_end"]) and math.isnan(no_snaps["z_bulk_window"])
    assert no_snaps["z_bulk_start"] == 2.0


def test_a_sweep_row_carries_the_coordination_profile_and_the_mean_grain_weight(tiny_cache, tmp_path):
    from validation.drag.bed import grain_radii, load_bed
    from validation.drag.measure import grain_weight
    from validation.drag.presets import preset
    from validation.drag.report import coordination_lines, normalisation_lines, results_table
    from validation.drag.sweep import grid, run_sweep

    s = preset("ci-tiny")
    out = run_sweep(grid(s, [0.05], [0.5], [15.0]), ["reference"], tmp_path, workers=0, cache_dir=tiny_cache)
    (row,) = out.rows
    bed = load_bed(next(d for d in (tiny_cache / "beds").iterdir() if d.name == row["bed_key"]))
    radii = grain_radii(bed)
    assert row["weight_grains"] == len(radii) == bed.info["free_grains"]
    assert row["grain_weight"] == pytest.approx(grain_weight(radii, s.density, s.gravity))
    assert row["normalised_force"] == pytest.approx(row["mean_force"] / row["grain_weight"])
    p = bed.scene.particles
    start = coordination_profile(p.positions, p.radii, p.role, bed.intruder, bed.scene.domain.lower,
                                 bed.scene.domain.upper, bed.scene.domain.periodic)
    assert row["z_shell_1_start"] == pytest.approx(start["z_shell_1"]) and row["z_bulk_start"] == pytest.approx(start["z_bulk"])
    # the pair count here and the engine's own Z (contacts per free grain, its last settling sample) agree
    assert start["z_all"] == pytest.approx(bed.info["coordination"], rel=1e-9)
    assert 3.0 < row["z_bulk_start"] < 7.0 and 0.0 <= row["rattler_fraction_start"] < 0.5
    for k in (1, 2, 3):
        assert math.isfinite(row[f"z_shell_{k}_end"])
    # the bulk Z leaves out rattlers (< 2 contacts): above the all-grain mean the engine records
    assert row["z_bulk_start"] > row["z_all_start"]
    table = results_table(tmp_path)
    lines = normalisation_lines(table)
    assert f"({len(radii)})" in lines[-1] and "4πρ" in lines[0]
    z = coordination_lines(table)
    assert f"| {row['z_shell_1_start']:.3g} → {row['z_shell_1_end']:.3g} |" in z[-1]
    assert f"| {row['z_bulk_start']:.3g} → {row['z_bulk_end']:.3g} |" in z[-1]
    # a row stored before the profile was recorded shows a dash, not a number
    assert coordination_lines(table.drop(columns=[c for c in table if c.startswith("z_bulk")]))[-1].count("—") == 1
