"""adapters.scene.near_pairs, the overlap search behind the Scene's initial-overlap check, the initial elastic
energy and the exported contact counts: exactly the overlapping pairs (checked against every pair, periodic
axes and large bodies included), found without listing every grain's neighbourhood at an intruder's size."""
from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from adapters.scene import Domain, near_pairs


def brute_force(positions, radii, domain):
    """Every pair i < j with δ = r_i + r_j − |x_j − x_i| > 0, minimum image on periodic axes."""
    lengths = np.asarray(domain.upper) - np.asarray(domain.lower)
    out = []
    for i in range(len(radii)):
        for j in range(i + 1, len(radii)):
            d = positions[j] - positions[i]
            for a in range(3):
                if domain.periodic[a]:
                    d[a] -= lengths[a] * np.round(d[a] / lengths[a])
            dist = float(np.linalg.norm(d))
            if dist < radii[i] + radii[j]:
                out.append((i, j, dist))
    return out


@pytest.mark.parametrize("periodic", [(False, False, False), (True, True, False), (True, True, True)])
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n", [60, 300])                   # every pair, and the k-d tree (ALL_PAIRS_MAX = 256)
def test_near_pairs_are_exactly_the_overlapping_pairs(periodic, seed, n):
    rng = np.random.default_rng(seed)
    domain = Domain((0, 0, 0), (0.4, 0.3, 0.35), periodic)
    positions = rng.uniform(0, 1, (n, 3)) * np.array([0.4, 0.3, 0.35])
    radii = rng.uniform(0.008, 0.012, n) * (300 / n) ** (1 / 3)     # about as many contacts per body
    radii[:3] = [0.05, 0.06, 0.045]              # large bodies (intruders), among them overlapping each other
    positions[1] = positions[0] + [0.08, 0.0, 0.0]
    positions[2] = positions[0] + [0.0, 0.0, 0.39 if periodic[2] else 0.05]     # across the periodic z boundary
    positions %= np.array([0.4, 0.3, 0.35])
    i, j, dist = near_pairs(positions, radii, domain)
    expected = brute_force(positions, radii, domain)
    assert list(zip(i.tolist(), j.tolist())) == [(a, b) for a, b, _ in expected]
    np.testing.assert_allclose(dist, [d for _, _, d in expected], rtol=1e-12)
    assert any(a < 3 and b < 3 for a, b, _ in expected)      # a large–large pair is among them, once


def test_near_pairs_near_an_intruder_do_not_list_every_neighbourhood_at_its_size():
    """A lattice of 4 000 grains (r = 25 mm, not touching) and a 4.4× intruder: the old search radius of twice
    the largest radius listed ~130 candidate pairs per grain (≈ 10 kB of arrays per grain, 0.6 GB at the
    paper's 50 000 grains); the pairs that can touch need a few hundred bytes per grain."""
    r, spacing = 0.025, 0.0505
    g = (np.arange(20) + 0.5) * spacing
    positions = np.stack(np.meshgrid(g, g, g[:10], indexing="ij"), -1).reshape(-1, 3)
    centre = np.array([10 * spacing, 10 * spacing, 5 * spacing])
    keep = np.linalg.norm(positions - centre, axis=1) > 0.11 + r - 0.006     # some grains touch the intruder
    positions = np.vstack([positions[keep], centre])
    radii = np.concatenate([np.full(int(keep.sum()), r), [0.11]])
    domain = Domain((0, 0, 0), (20 * spacing, 20 * spacing, 10 * spacing + 0.5), (True, True, False))
    tracemalloc.start()
    try:
        i, j, _ = near_pairs(positions, radii, domain)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak / len(radii) < 2000, f"{peak / len(radii):.0f} bytes per particle"
    assert len(i) > 0 and np.all(j == len(radii) - 1)          # only the intruder's contacts overlap
