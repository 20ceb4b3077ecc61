"""Verlet pair lists built with cell lists (periodic or open axes), plus the rebuild criterion.

A pair (i, j), i < j, is listed when |x_j − x_i| < r_i + r_j + skin (minimum image on periodic axes).  The
list stays valid until some particle has moved more than skin/2 since it was built.

Cells are sized for the "small" grains only; the few large bodies (an intruder several grain diameters
wide) are paired with every particle directly, so one big body does not blow up every cell.
Pairs between two non-free bodies (frozen or kinematic) are left out: they cannot change the dynamics.
"""
from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["build_pairs", "slab_order", "needs_rebuild", "nearest_image", "wrap_positions",
           "split_small_large"]


def split_small_large(radii: np.ndarray) -> np.ndarray:
    """Boolean mask of large bodies: radius above 2.5× the median (e.g. the intruder)."""
    return radii > 2.5 * np.median(radii)


@nb.njit(cache=True, error_model="numpy")
def nearest_image(d, length, half_length, periodic):
    """Nearest periodic image of a separation already within (−1.5 L, 1.5 L) (positions wrapped at rebuild)."""
    if periodic:
        if d > half_length:
            d -= length
        elif d < -half_length:
            d += length
    return d


@nb.njit(cache=True, error_model="numpy")
def wrap_positions(pos, lower, lengths, periodic, images):
    """Move every centre into [lower, lower + L) on the periodic axes (done at each list rebuild).

    ``images`` (N, 3) int counts the box lengths removed, so pos + images·L is the unwrapped position.
    """
    for a in range(3):
        if not periodic[a]:
            continue
        for i in range(pos.shape[0]):
            x = pos[i, a] - lower[a]
            if x < 0.0 or x >= lengths[a]:
                shift = np.floor(x / lengths[a])
                pos[i, a] = lower[a] + x - lengths[a] * shift
                images[i, a] += int(shift)


@nb.njit(cache=True, error_model="numpy")
def _shift_cell(c, offset, n_cells, periodic):
    """Index of the neighbour cell ``offset`` away along one axis; −1 past an open boundary."""
    c += offset
    # |offset| ≤ 1, so one wrap at most: a compare, not an integer division (``%``), which costs tens of
    # cycles and ran 27 times per body
    if c < 0:
        return c + n_cells if periodic else -1
    if c >= n_cells:
        return c - n_cells if periodic else -1
    return c


@nb.njit(cache=True, error_model="numpy")
def _axis_offsets(n_cells, periodic):
    """(first, last) neighbour offset along one axis, distinct cells only (a periodic axis with < 3 cells
    would otherwise meet a cell twice).  Scalars, not an array to loop over: looping over an array inside
    the cell loops cost an atomic reference-count update per loop entered, a third of the search's time."""
    if n_cells >= 3 or not periodic:
        return -1, 1
    if n_cells == 2:
        return 0, 1
    return 0, 0


@nb.njit(cache=True, error_model="numpy", inline="always")
def _within(pos, radius, i, j, lengths, half, periodic, skin):
    """|x_j − x_i| < r_i + r_j + skin for centres already wrapped into the box (one image shift at most)."""
    d2 = 0.0
    for a in range(3):
        d = nearest_image(pos[j, a] - pos[i, a], lengths[a], half[a], periodic[a])
        d2 += d * d
    cut = radius[i] + radius[j] + skin
    return d2 < cut * cut


@nb.njit(cache=True, error_model="numpy")
def build_pairs(pos, radius, movable, large, lengths, lower, periodic, skin):
    """Return (pair_i, pair_j) sorted by key i·N + j for all listed pairs.

    pos (N,3), radius (N,), movable (N,) bool (free grain), large (N,) bool, lengths/lower (3,) box on the
    periodic axes (ignored on open axes), periodic (3,) bool, skin ≥ 0.
    """
    n = pos.shape[0]
    # a wrapped copy, so every separation needs at most one image shift
    pos = pos.copy()
    wrap_positions(pos, lower, lengths, periodic, np.zeros((n, 3), np.int64))
    half = 0.5 * lengths
    small_r = 0.0
    for i in range(n):
        if not large[i] and radius[i] > small_r:
            small_r = radius[i]
    cell = 2.0 * small_r + skin
    origin = np.empty(3)
    span = np.empty(3)
    ncell = np.empty(3, np.int64)
    for a in range(3):
        if periodic[a]:
            origin[a] = lower[a]
            span[a] = lengths[a]
        else:
            lo = np.inf
            hi = -np.inf
            for i in range(n):
                lo = min(lo, pos[i, a])
                hi = max(hi, pos[i, a])
            origin[a] = lo
            span[a] = hi - lo + 1e-12 * (1.0 + abs(hi))
        ncell[a] = max(1, int(span[a] / cell))
        if ncell[a] > 1024:
            ncell[a] = 1024
    total_cells = ncell[0] * ncell[1] * ncell[2]
    cidx = np.zeros((n, 3), np.int64)
    start = np.zeros(total_cells + 1, np.int64)
    cell_of = np.full(n, -1, np.int64)
    for i in range(n):
        if large[i]:
            continue
        for a in range(3):
            x = pos[i, a] - origin[a]
            if periodic[a]:
                x -= span[a] * np.floor(x / span[a])
            c = int(x / span[a] * ncell[a])
            cidx[i, a] = min(max(c, 0), ncell[a] - 1)
        cell_of[i] = (cidx[i, 0] * ncell[1] + cidx[i, 1]) * ncell[2] + cidx[i, 2]
        start[cell_of[i] + 1] += 1
    for c in range(total_cells):
        start[c + 1] += start[c]
    # counting sort: each cell's members (index, position, radius) lie contiguously, for cache-friendly scans
    fill = start[:-1].copy()
    members = np.empty(start[total_cells], np.int64)
    for i in range(n):
        if cell_of[i] >= 0:
            members[fill[cell_of[i]]] = i
            fill[cell_of[i]] += 1
    mpos = np.empty((members.shape[0], 3))
    mrad = np.empty(members.shape[0])
    mmov = np.empty(members.shape[0], np.bool_)
    for m in range(members.shape[0]):
        mpos[m, 0], mpos[m, 1], mpos[m, 2] = pos[members[m], 0], pos[members[m], 1], pos[members[m], 2]
        mrad[m] = radius[members[m]]
        mmov[m] = movable[members[m]]
    ox0, ox1 = _axis_offsets(ncell[0], periodic[0])
    oy0, oy1 = _axis_offsets(ncell[1], periodic[1])
    oz0, oz1 = _axis_offsets(ncell[2], periodic[2])

    # Half shell: a pair of cells is scanned from the lower-numbered one only, and a cell with itself over
    # q > m, so each candidate pair is tested once (the full 27-cell shell tests it from both ends).  The
    # offsets along an axis are distinct cells (``_axis_offsets``), so a neighbour cell is met once per cell.
    # The test d² < cut² is symmetric in (i, j) bit for bit (nearest_image(−d) = −nearest_image(d), and
    # r_i + r_j = r_j + r_i), so the list is the same whichever end finds the pair.  Appending is
    # branch-free (the slot is written, the count advances by the test), with room ensured per cell: whether
    # a candidate is listed is close to a coin toss, which a branch would mispredict.
    capacity = 16 * n + 64
    pi = np.empty(capacity, np.int64)
    pj = np.empty(capacity, np.int64)
    count = 0
    # cell by cell: a cell's neighbours are found once for all its members (per body, the cell arithmetic
    # cost more than the distance tests)
    near = np.empty(28, np.int64)
    lx, ly, lz, hx_, hy_, hz_ = lengths[0], lengths[1], lengths[2], half[0], half[1], half[2]
    px, py, pz = periodic[0], periodic[1], periodic[2]
    for home in range(total_cells):
        if start[home] == start[home + 1]:
            continue
        hx, hy, hz = home // (ncell[1] * ncell[2]), (home // ncell[2]) % ncell[1], home % ncell[2]
        n_near = 0
        others = 0
        for dx in range(ox0, ox1 + 1):
            cx = _shift_cell(hx, dx, ncell[0], periodic[0])
            for dy in range(oy0, oy1 + 1):
                cy = _shift_cell(hy, dy, ncell[1], periodic[1])
                for dz in range(oz0, oz1 + 1):
                    cz = _shift_cell(hz, dz, ncell[2], periodic[2])
                    c = (cx * ncell[1] + cy) * ncell[2] + cz
                    if cx >= 0 and cy >= 0 and cz >= 0 and c > home and start[c] < start[c + 1]:
                        near[n_near] = c
                        n_near += 1
                        others += start[c + 1] - start[c]
        # room for every candidate of this cell, made here and not in the loops below: an array rebound
        # inside them costs an atomic reference-count update per iteration
        k = start[home + 1] - start[home]
        need = k * others + k * (k - 1) // 2
        if count + need > capacity:
            capacity = 2 * capacity + need
            pi = _grow(pi, capacity)
            pj = _grow(pj, capacity)
        near[n_near] = home
        for m in range(start[home], start[home + 1]):
            a = members[m]
            xa, ya, za, ra, mova = mpos[m, 0], mpos[m, 1], mpos[m, 2], mrad[m], mmov[m]
            for t in range(n_near + 1):
                c = near[t]
                first = m + 1 if c == home else start[c]
                for q in range(first, start[c + 1]):
                    b = members[q]
                    ddx = nearest_image(mpos[q, 0] - xa, lx, hx_, px)
                    ddy = nearest_image(mpos[q, 1] - ya, ly, hy_, py)
                    ddz = nearest_image(mpos[q, 2] - za, lz, hz_, pz)
                    cut = ra + mrad[q] + skin
                    # & and |, not ``and``/``or``: those are branches
                    listed = (ddx * ddx + ddy * ddy + ddz * ddz < cut * cut) & (mova | mmov[q])
                    pi[count] = min(a, b)
                    pj[count] = max(a, b)
                    count += listed
    # large bodies against everything (both orders handled by keeping i < j)
    for b in range(n):
        if not large[b]:
            continue
        for k in range(n):
            if k == b or (large[k] and k < b):
                continue
            if not (movable[b] or movable[k]):
                continue
            if _within(pos, radius, b, k, lengths, half, periodic, skin):
                if count == capacity:
                    capacity *= 2
                    pi = _grow(pi, capacity)
                    pj = _grow(pj, capacity)
                pi[count] = min(b, k)
                pj[count] = max(b, k)
                count += 1
    return _key_sorted(pi[:count], pj[:count], n)


@nb.njit(cache=True, error_model="numpy")
def _key_sorted(pi, pj, n):
    """(pair_i, pair_j) in ascending key i·N + j (keys distinct): a counting sort by i, then each row's few j
    by insertion — O(N + P), where a sort of the keys is O(P log P)."""
    row = np.zeros(n + 1, np.int64)
    for k in range(pi.shape[0]):
        row[pi[k] + 1] += 1
    for i in range(n):
        row[i + 1] += row[i]
    fill = row[:-1].copy()
    out_i = np.empty(pi.shape[0], np.int64)
    out_j = np.empty(pi.shape[0], np.int64)
    for k in range(pi.shape[0]):
        p = fill[pi[k]]
        out_j[p] = pj[k]
        fill[pi[k]] += 1
    for i in range(n):
        for p in range(row[i], row[i + 1]):
            out_i[p] = i
            j = out_j[p]
            q = p
            while q > row[i] and out_j[q - 1] > j:
                out_j[q] = out_j[q - 1]
                q -= 1
            out_j[q] = j
    return out_i, out_j


@nb.njit(cache=True, error_model="numpy")
def _grow(arr, capacity):
    out = np.empty(capacity, arr.dtype)
    out[: arr.shape[0]] = arr
    return out


@nb.njit(cache=True, error_model="numpy")
def needs_rebuild(pos, pos_at_build, lengths, periodic, skin):
    """True once any particle has moved more than skin/2 since the list was built.

    Positions are wrapped only at a rebuild, so the displacement since then is a plain difference.
    (``lengths`` and ``periodic`` are kept in the signature for callers that wrap more often.)
    """
    limit = 0.25 * skin * skin
    for i in range(pos.shape[0]):
        dx = pos[i, 0] - pos_at_build[i, 0]
        dy = pos[i, 1] - pos_at_build[i, 1]
        dz = pos[i, 2] - pos_at_build[i, 2]
        if dx * dx + dy * dy + dz * dz > limit:
            return True
    return False


@nb.njit(cache=True, error_model="numpy")
def slab_order(pos, pair_i, pair_j, n_slabs):
    """Split the bodies into ``n_slabs`` slabs along the axis of largest extent and order the pairs by block.

    Block t < T holds the pairs with both bodies in slab t; block T the pairs across slabs.  Returns
    (order, blocks): the pair permutation (stable, so each block keeps the list's key order) and the T + 2
    block offsets.  Threads then take one slab block each without ever writing the same body.
    """
    n, p = pos.shape[0], pair_i.shape[0]
    axis, lo, extent = 0, 0.0, -1.0
    for a in range(3):
        a_lo, a_hi = np.inf, -np.inf
        for i in range(n):
            a_lo = min(a_lo, pos[i, a])
            a_hi = max(a_hi, pos[i, a])
        if a_hi - a_lo > extent:
            axis, lo, extent = a, a_lo, a_hi - a_lo
    slab = np.zeros(n, np.int64)
    if extent > 0.0:
        for i in range(n):
            slab[i] = min(n_slabs - 1, int((pos[i, axis] - lo) / extent * n_slabs))
    block = np.empty(p, np.int64)
    counts = np.zeros(n_slabs + 2, np.int64)
    for k in range(p):
        a, b = slab[pair_i[k]], slab[pair_j[k]]
        block[k] = a if a == b else n_slabs
        counts[block[k] + 1] += 1
    blocks = np.cumsum(counts)
    fill = blocks[:-1].copy()
    order = np.empty(p, np.int64)
    for k in range(p):
        order[fill[block[k]]] = k
        fill[block[k]] += 1
    return order, blocks
