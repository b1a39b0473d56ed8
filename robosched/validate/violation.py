"""A violated constraint, with the ids involved, as validators report it."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass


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
