"""The proximity rule's distances in arrays, and the pairs of points within its threshold.

Why here, in the problem layer: the rule is part of the instance's definition, and the
validator, the list schedulers, the local search and the exact models all need the same
answer to "are these two locations too close?", to the last floating-point operation (a
pair at exactly the threshold must be judged alike everywhere). :func:`pair_distances`
does the operations of :meth:`Proximity.distance <robosched.problems.temporal.Proximity.distance>`
coordinate by coordinate in order.

Why grid buckets: all pairs at once is ``n^2`` memory (three 800 MB arrays at 10,000
tasks). Two points within the threshold differ by at most the threshold in every
coordinate (under all three metrics), so with cells of that side they lie in the same or
adjacent cells; only those pairs are measured. The result is the same set as the all-pairs
comparison, in the same order (by first index, then second).
"""

from __future__ import annotations

import itertools

import numpy as np

#: cells wider than the threshold by this factor, so a coordinate gap at the threshold
#: never spans two cells through the rounding of ``x / side``
_SLACK = 1.0 + 1e-9
#: cell codes beyond this lose integers in float64; such inputs are compared all pairs
_EXACT = 2.0**52


def pair_distances(metric: str, xy: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """The ``metric`` distance of each pair ``(xy[i], xy[j])``, with the float operations of
    a coordinate-by-coordinate loop (summed left to right), so that a pair at exactly the
    threshold is judged as a scalar computation would judge it."""
    diffs = [np.abs(xy[i, k] - xy[j, k]) for k in range(xy.shape[1])]
    if not diffs:
        return np.zeros(len(i))
    if metric == "chebyshev":
        return np.maximum.reduce(diffs)
    if metric == "manhattan":
        total = diffs[0]
        for d in diffs[1:]:
            total = total + d
        return total
    total = diffs[0] * diffs[0]
    for d in diffs[1:]:
        total = total + d * d
    return np.sqrt(total)


def near_pairs(xy: np.ndarray, metric: str, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """Every ``(i, j)``, ``i < j``, with ``pair_distances(metric, xy, i, j) <= threshold``,
    sorted by ``i`` then ``j`` (the order of ``np.nonzero`` on the all-pairs matrix's upper
    triangle); measured only between the same and adjacent grid cells of side ``threshold``.

    Parameters
    ----------
    xy : (n, k) array of point coordinates
    metric : ``"manhattan"``, ``"euclidean"`` or ``"chebyshev"``
    threshold : the largest distance that counts as near

    Returns
    -------
    (i, j) : two int64 arrays of equal length
    """
    xy = np.asarray(xy, dtype=np.float64)
    if len(xy) < 2 or threshold < 0 or np.isnan(threshold):
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    xy = xy.reshape(len(xy), -1) + 0.0  # -0.0 becomes 0.0
    n, k = xy.shape
    if threshold > 0 and np.isfinite(threshold):
        cells, offsets = np.floor(xy / (threshold * _SLACK)), _half_offsets(k)
    elif threshold == 0:  # only equal points are near
        cells, offsets = xy, [(0,) * k]
    else:  # an infinite threshold: every pair
        cells, offsets = np.zeros((n, k)), [(0,) * k]
    if k == 0 or k > 3 or float(np.prod(np.ptp(cells, axis=0) + 3)) > _EXACT:
        cells, offsets = np.zeros((n, 1)), [(0,)]  # one cell (all pairs): cell codes would not be exact
    i, j = _candidates(cells, offsets)
    near = pair_distances(metric, xy, i, j) <= threshold
    i, j = i[near], j[near]
    order = np.lexsort((j, i))
    return i[order], j[order]


def _half_offsets(k: int) -> list[tuple[int, ...]]:
    """The zero offset and one of each pair ``o, -o`` of neighbouring-cell offsets."""
    return [o for o in itertools.product((-1, 0, 1), repeat=k) if o >= (0,) * k]


def _candidates(cells: np.ndarray, offsets: list[tuple[int, ...]]) -> tuple[np.ndarray, np.ndarray]:
    """The pairs ``(min, max)`` of points in the same cell, or in cells ``c`` and
    ``c + o`` for an offset ``o``; each unordered pair once."""
    uniq, inv = np.unique(cells, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    members = np.argsort(inv, kind="stable")
    size = np.bincount(inv, minlength=len(uniq))
    first = np.cumsum(size) - size
    lo = uniq.min(axis=0) - 1
    span = uniq.max(axis=0) - lo + 2
    stride = np.cumprod(np.concatenate(([1.0], span[:-1])))
    code = (uniq - lo) @ stride  # one exact integer per cell (see near_pairs's guard)
    by_code = np.argsort(code)
    sorted_code = code[by_code]
    out_i, out_j = [], []
    for o in offsets:
        if any(o):
            want = code + np.asarray(o, dtype=float) @ stride
            at = np.minimum(np.searchsorted(sorted_code, want), len(code) - 1)
            a = np.flatnonzero(sorted_code[at] == want)
            b = by_code[at[a]]
        else:
            a = b = np.arange(len(uniq))
        i, j = _cross(members, first, size, a, b)
        if not any(o):
            keep = i < j
            i, j = i[keep], j[keep]
        out_i.append(np.minimum(i, j))
        out_j.append(np.maximum(i, j))
    return np.concatenate(out_i), np.concatenate(out_j)


def _cross(
    members: np.ndarray, first: np.ndarray, size: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Every (point of cell ``a[p]``, point of cell ``b[p]``) for each ``p``."""
    sa, sb = size[a], size[b]
    count = sa * sb
    total = int(count.sum())
    if total == 0:
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    pair = np.repeat(np.arange(len(a)), count)
    local = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
    width = sb[pair]
    i = members[first[a][pair] + local // width]
    j = members[first[b][pair] + local % width]
    return i.astype(np.int64), j.astype(np.int64)


__all__ = ["near_pairs", "pair_distances"]
