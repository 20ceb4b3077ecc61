"""Cell-list Verlet pairs (build_pairs) against the O(N²) brute force; the rebuild criterion."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reference_engine.neighbours import build_pairs, needs_rebuild, split_small_large

from naive import brute_force_pairs


def random_cloud(seed, n, periodic, n_large, cells_per_axis, with_frozen):
    """Uniform random centres in a box sized to ``cells_per_axis`` cells; polydisperse radii plus large bodies."""
    rng = np.random.default_rng(seed)
    r0 = 1e-3
    radius = r0 * rng.uniform(0.5, 1.0, n)
    large = rng.choice(n, n_large, replace=False)
    radius[large] = r0 * rng.uniform(3.0, 6.0, n_large)
    skin = r0 * rng.uniform(0.0, 0.5)
    small_max = radius[~split_small_large(radius)].max()
    cell = 2 * small_max + skin
    lengths = cell * (np.asarray(cells_per_axis) + rng.uniform(0.0, 0.95, 3))
    lower = rng.uniform(-1, 1, 3) * 1e-2
    pos = lower + rng.uniform(0, 1, (n, 3)) * lengths
    role = np.zeros(n, np.int64)
    if with_frozen:
        role[rng.random(n) < 0.4] = rng.choice([1, 2])
    return dict(pos=pos, radius=radius, movable=role == 0, large=split_small_large(radius), lengths=lengths,
                lower=lower, periodic=np.asarray(periodic, np.bool_), skin=skin, rng=rng)


def as_set(pi, pj):
    return set(zip(pi.tolist(), pj.tolist()))


def check_against_brute_force(c, pos=None):
    pos = c["pos"] if pos is None else pos
    pi, pj = build_pairs(pos, c["radius"], c["movable"], c["large"], c["lengths"], c["lower"], c["periodic"],
                         c["skin"])
    bi, bj = brute_force_pairs(c["pos"], c["radius"], c["movable"], c["lengths"], c["periodic"], c["skin"])
    assert np.all(pi < pj)
    keys = pi * len(pos) + pj
    assert np.all(np.diff(keys) > 0), "pairs must be sorted by i·N + j and unique"
    assert as_set(pi, pj) == as_set(bi, bj)
    return pi, pj


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(2, 150),
       periodic=st.tuples(st.booleans(), st.booleans(), st.booleans()), n_large=st.integers(0, 2),
       cells=st.tuples(st.integers(1, 6), st.integers(1, 6), st.integers(1, 6)), with_frozen=st.booleans())
def test_cell_lists_equal_brute_force(seed, n, periodic, n_large, cells, with_frozen):
    c = random_cloud(seed, n, periodic, min(n_large, n - 1), cells, with_frozen)
    check_against_brute_force(c)


@pytest.mark.parametrize("cells", [(1, 1, 1), (2, 2, 2), (1, 2, 3), (2, 1, 7)])
def test_periodic_axes_with_one_or_two_cells(cells):
    """Few cells on a periodic axis must not count a pair twice nor miss the wrap-around neighbour."""
    found = 0
    for seed in range(5):
        c = random_cloud(seed, 80, (True, True, True), 1, cells, False)
        pi, _ = check_against_brute_force(c)
        found += len(pi)
    assert found > 0


def test_unwrapped_positions_give_the_same_pairs():
    """Centres displaced by whole box lengths on periodic axes (the integrator does not wrap every step)."""
    c = random_cloud(7, 120, (True, False, True), 1, (4, 3, 2), True)
    shift = c["rng"].integers(-3, 4, (120, 3)) * c["lengths"] * c["periodic"]
    check_against_brute_force(c, c["pos"] + shift)


def test_pairs_across_the_periodic_boundary_and_between_fixed_bodies():
    lengths = np.array([10e-3, 10e-3, 10e-3])
    pos = np.array([[0.2e-3, 5e-3, 5e-3], [9.9e-3, 5e-3, 5e-3], [5e-3, 5e-3, 5e-3], [5e-3, 5e-3, 6.5e-3]])
    radius = np.full(4, 0.8e-3)
    movable = np.array([True, True, False, False])
    pi, pj = build_pairs(pos, radius, movable, np.zeros(4, np.bool_), lengths, np.zeros(3),
                         np.array([True, False, False]), 0.1e-3)
    assert as_set(pi, pj) == {(0, 1)}                      # 2–3 overlap but are both fixed: not listed
    pi, _ = build_pairs(pos, radius, movable, np.zeros(4, np.bool_), lengths, np.zeros(3),
                        np.array([False, False, False]), 0.1e-3)
    assert len(pi) == 0                                    # open x: 0 and 1 are 9.7 mm apart


def test_large_body_is_paired_with_everything_in_reach():
    rng = np.random.default_rng(1)
    n = 60
    pos = rng.uniform(0, 20e-3, (n, 3))
    radius = np.full(n, 0.5e-3)
    pos[0] = 10e-3
    radius[0] = 6e-3
    large = split_small_large(radius)
    assert large[0] and large.sum() == 1
    pi, pj = build_pairs(pos, radius, np.ones(n, np.bool_), large, np.full(3, 20e-3), np.zeros(3),
                         np.zeros(3, np.bool_), 0.2e-3)
    partners = {j for i, j in zip(pi, pj) if i == 0}
    dist = np.linalg.norm(pos - pos[0], axis=1)
    assert partners == set(np.flatnonzero((dist < 6.7e-3) & (np.arange(n) > 0)).tolist())
    assert len(partners) > 3


def test_needs_rebuild_at_half_the_skin():
    skin = 0.2
    lengths = np.array([10.0, 10.0, 10.0])
    periodic = np.array([True, False, False])
    base = np.zeros((3, 3)) + 5.0
    moved = base.copy()
    moved[1, 1] += 0.0999
    assert not needs_rebuild(moved, base, lengths, periodic, skin)
    moved[1, 1] += 0.0002
    assert needs_rebuild(moved, base, lengths, periodic, skin)
    moved = base.copy()
    moved[2] += [0.06, 0.06, 0.06]            # |d| = 0.104 > 0.1
    assert needs_rebuild(moved, base, lengths, periodic, skin)
    moved = base.copy()
    # positions are wrapped only at a rebuild, so between rebuilds the displacement is the plain difference
    moved[0, 0] += 10.0 + 0.05                # travelled a box length on the periodic axis: a real move
    assert needs_rebuild(moved, base, lengths, periodic, skin)
    moved[0, 1] += 10.0                       # a box length on an open axis is a real move
    assert needs_rebuild(moved, base, lengths, periodic, skin)
