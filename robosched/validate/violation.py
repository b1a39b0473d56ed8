"""A violated constraint, with the ids involved, as validators report it."""

from __future__ import annotations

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
