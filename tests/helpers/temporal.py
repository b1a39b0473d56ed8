"""A short way to write a hand-made temporal instance, so a test shows its tasks and
constraints rather than the constructor's boilerplate."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from robosched.problems.coalition import RobotFailure
from robosched.problems.temporal import Proximity, STNEdge, TemporalProblem, TemporalTask, Wait

ROBOTS = ("0", "1")


def task(
    task_id: str,
    duration: int | Mapping[str, int],
    robots: Iterable[str] = ROBOTS,
    **fields: object,
) -> TemporalTask:
    """A task taking ``duration`` on every robot in ``robots`` (or the given per-robot
    durations); ``fields`` are TemporalTask's (deadline, release, location)."""
    durations = dict(duration) if isinstance(duration, Mapping) else {r: duration for r in robots}
    return TemporalTask(task_id, durations, **fields)  # type: ignore[arg-type]


def temporal(
    tasks: Iterable[TemporalTask],
    robots: Iterable[str] = ROBOTS,
    *,
    waits: Iterable[Wait | tuple[str, str, int]] = (),
    edges: Iterable[STNEdge] = (),
    proximity: Proximity | None = None,
    name: str = "temporal",
    failures: Iterable[RobotFailure] = (),
) -> TemporalProblem:
    """A TemporalProblem on robots "0" and "1" unless told otherwise, with no proximity
    rule unless one is given (most hand-made instances test something else); a wait may
    be written ``(before, after, gap)``."""
    return TemporalProblem(
        tuple(robots),
        tuple(tasks),
        tuple(w if isinstance(w, Wait) else Wait(*w) for w in waits),
        tuple(edges),
        proximity,
        name,
        tuple(failures),
    )
