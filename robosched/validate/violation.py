"""A violated constraint, with the ids involved, as validators report it."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

#: how many candidate pairs :func:`overlapping_index_pairs` builds at once: bounds its
#: memory (a few arrays of this many int64) when nearly everything overlaps
PAIR_BLOCK = 1 << 20


@dataclass(frozen=True, slots=True)
class Violation:
    constraint: str  # e.g. "deadline", "robot_overlap", "wait"
    ids: tuple[str, ...]
    message: str

    def __str__(self) -> str:
        return f"[{self.constraint}] {self.message}"


def overlaps(a_start: int, a_end: int, b_start: int, b_end: int) -> bool:
    """Whether two half-open intervals [start, end) share time (touching is fine)."""
    return a_start < b_end and b_start < a_end


def overlapping_pairs(items: list[tuple[int, int, str]]) -> Iterator[tuple[str, str]]:
    """Ids of every two (start, end, id) intervals that share time, earlier start first.

    Sorts ``items`` by start, so each interval is compared only with those starting
    before it ends: one robot's timeline has few overlaps, and this stays near-linear.
    """
    items.sort()
    for i in range(len(items)):
        for j in range(i + 1, len(items)):
            if items[j][0] >= items[i][1]:
                break
            if overlaps(items[i][0], items[i][1], items[j][0], items[j][1]):
                yield items[i][2], items[j][2]


def _times(values: Sequence[int]) -> np.ndarray:
    """``values`` as an int64 array, or as Python ints (object dtype) where one exceeds int64:
    a result file may hold any integer, and the checks must still be exact."""
    try:
        return np.asarray(values, dtype=np.int64)
    except OverflowError:
        return np.asarray(list(values), dtype=object)


def overlapping_index_pairs(starts: Sequence[int], ends: Sequence[int]) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Every ``(i, j)``, ``i < j``, whose half-open intervals ``[starts[i], ends[i])`` and
    ``[starts[j], ends[j])`` share time (:func:`overlaps`), as blocks of two index arrays.

    Why a sweep: comparing every pair is quadratic (4 s per check at 1000 tasks in Python).
    Sorted by start, an interval can only overlap those that start at or after it and before
    its end, so the candidates are found by binary search and checked in arrays:
    O(n log n + candidates), the candidates being (nearly) the overlapping pairs themselves.
    Blocks hold at most about :data:`PAIR_BLOCK` candidates; pairs come in no set order."""
    n = len(starts)
    if n < 2:
        return
    s, e = _times(starts), _times(ends)
    order = np.argsort(s, kind="stable")
    sorted_starts = s[order]
    # sorted position k may meet positions k+1 .. stop[k]-1: those starting before its end
    stop = np.searchsorted(sorted_starts, e[order], side="left").astype(np.int64)
    counts = np.maximum(stop - np.arange(1, n + 1), 0)
    cum = np.cumsum(counts)
    k = 0
    while k < n:  # positions k .. last-1 hold at most PAIR_BLOCK candidates (or one position)
        done = int(cum[k - 1]) if k else 0
        last = max(k + 1, int(np.searchsorted(cum, done + PAIR_BLOCK, side="right")))
        yield _block_pairs(order, s, e, counts[k:last], k)
        k = last


def _block_pairs(
    order: np.ndarray, s: np.ndarray, e: np.ndarray, counts: np.ndarray, first_pos: int
) -> tuple[np.ndarray, np.ndarray]:
    """The overlapping pairs among the candidates of sorted positions ``first_pos`` on."""
    total = int(counts.sum())
    if total == 0:
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    pos = np.repeat(np.arange(first_pos, first_pos + len(counts)), counts)
    step = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    a, b = order[pos], order[pos + 1 + step]
    keep = (s[a] < e[b]) & (s[b] < e[a])  # overlaps(), also for zero-length or reversed intervals
    a, b = a[keep], b[keep]
    return np.minimum(a, b), np.maximum(a, b)


def sorted_pairs(blocks: Iterator[tuple[np.ndarray, np.ndarray]]) -> list[tuple[int, int]]:
    """The pairs of ``blocks`` in the order of a double loop ``for i: for j > i``, so that
    violations come out as a pair-by-pair check lists them."""
    parts = list(blocks)
    if not parts:
        return []
    i = np.concatenate([p[0] for p in parts])
    j = np.concatenate([p[1] for p in parts])
    order = np.lexsort((j, i))
    return list(zip(i[order].tolist(), j[order].tolist(), strict=True))
