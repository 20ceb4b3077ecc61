"""Cell-list pair search against scipy.spatial.cKDTree (an independent implementation)."""
import numpy as np
from hypothesis import given, settings, strategies as st
from scipy.spatial import cKDTree

from reference_engine.neighbours import build_pairs, split_small_large


def kdtree_pairs(pos, radius, movable, lengths, lower, periodic, skin):
    """Pairs with |d| < r_i + r_j + skin via cKDTree: periodic axes as a torus, open axes padded."""
    x = pos - lower
    box = np.empty(3)
    for a in range(3):
        if periodic[a]:
            x[:, a] = np.mod(x[:, a], lengths[a])
            x[:, a][x[:, a] >= lengths[a]] = 0.0
            box[a] = lengths[a]
        else:
            x[:, a] -= x[:, a].min()
            box[a] = 3.0 * (x[:, a].max() + 1.0)          # far larger than the spread: no wrap-around
    tree = cKDTree(x, boxsize=box)
    cand = tree.query_pairs(2 * radius.max() + skin, output_type="ndarray")
    if len(cand) == 0:
        return set()
    i, j = cand.min(axis=1), cand.max(axis=1)
    d = x[j] - x[i]
    for a in range(3):
        if periodic[a]:
            d[:, a] -= box[a] * np.round(d[:, a] / box[a])
    keep = (np.einsum("ij,ij->i", d, d) < (radius[i] + radius[j] + skin) ** 2) & (movable[i] | movable[j])
    return set(zip(i[keep].tolist(), j[keep].tolist()))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 300),
       periodic=st.tuples(st.booleans(), st.booleans(), st.booleans()),
       spread=st.floats(1.0, 3.0), skin_frac=st.floats(0.0, 0.5), big=st.booleans())
def test_cell_lists_equal_kdtree(seed, n, periodic, spread, skin_frac, big):
    rng = np.random.default_rng(seed)
    lengths = np.array([0.4, 0.3, 0.5]) * spread
    lower = np.array([-0.1, 0.2, 0.0])
    pos = lower + rng.uniform(0, 1, (n, 3)) * lengths
    radius = rng.uniform(0.01, 0.03, n)                  # polydisperse 1:3
    if big:
        radius[0] = 0.06                                  # one large body (the intruder path)
    movable = rng.uniform(size=n) < 0.8
    periodic_arr = np.array(periodic)
    skin = skin_frac * 0.02
    pi, pj = build_pairs(pos, radius, movable, split_small_large(radius), lengths, lower, periodic_arr, skin)
    got = set(zip(pi.tolist(), pj.tolist()))
    assert len(got) == len(pi)                            # no duplicates
    assert np.all(np.diff(pi * n + pj) > 0)               # sorted by key
    assert got == kdtree_pairs(pos, radius, movable, lengths, lower, periodic_arr, skin)
