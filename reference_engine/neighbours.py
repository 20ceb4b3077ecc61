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
    if periodic:
        return c % n_cells
    return c if 0 <= c < n_cells else -1


@nb.njit(cache=True, error_model="numpy")
def _axis_cells(n_cells, periodic):
    """Distinct neighbour offsets along one axis (avoids double counting when a periodic axis has < 3 cells)."""
    if n_cells >= 3 or not periodic:
        return np.array([-1, 0, 1])
    if n_cells == 2:
        return np.array([0, 1])
    return np.array([0])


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
    ox = _axis_cells(ncell[0], periodic[0])
    oy = _axis_cells(ncell[1], periodic[1])
    oz = _axis_cells(ncell[2], periodic[2])

    capacity = 16 * n + 64
    pi = np.empty(capacity, np.int64)
    pj = np.empty(capacity, np.int64)
    count = 0
    for m in range(members.shape[0]):
        i = members[m]
        xi, yi, zi, ri, mi = mpos[m, 0], mpos[m, 1], mpos[m, 2], mrad[m], mmov[m]
        for dx in ox:
            cx = _shift_cell(cidx[i, 0], dx, ncell[0], periodic[0])
            if cx < 0:
                continue
            for dy in oy:
                cy = _shift_cell(cidx[i, 1], dy, ncell[1], periodic[1])
                if cy < 0:
                    continue
                for dz in oz:
                    cz = _shift_cell(cidx[i, 2], dz, ncell[2], periodic[2])
                    if cz < 0:
                        continue
                    c = (cx * ncell[1] + cy) * ncell[2] + cz
                    for q in range(start[c], start[c + 1]):
                        j = members[q]
                        if j <= i or not (mi or mmov[q]):
                            continue
                        ddx = nearest_image(mpos[q, 0] - xi, lengths[0], half[0], periodic[0])
                        ddy = nearest_image(mpos[q, 1] - yi, lengths[1], half[1], periodic[1])
                        ddz = nearest_image(mpos[q, 2] - zi, lengths[2], half[2], periodic[2])
                        cut = ri + mrad[q] + skin
                        if ddx * ddx + ddy * ddy + ddz * ddz < cut * cut:
                            if count == capacity:
                                capacity *= 2
                                pi = _grow(pi, capacity)
                                pj = _grow(pj, capacity)
                            pi[count] = i
                            pj[count] = j
                            count += 1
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
    keys = pi[:count] * n + pj[:count]
    order = np.argsort(keys)
    return pi[:count][order].copy(), pj[:count][order].copy()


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
