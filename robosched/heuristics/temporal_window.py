"""The list core's scale settings: which STN core, and the window of most urgent ready tasks.

Why a window: at 10,000 tasks nearly every task is ready at once (waits are sparse), so a
table over every (ready task, robot) pair is millions of rows per step and ten thousand
steps. A rule only ever takes one of its most urgent tasks (EDF the earliest deadline, a
Giffler-Thompson rule the earliest start), so the table keeps the ``width`` ready tasks
that rank first by the rule's task-level key (:data:`Urgency`) and costs
``O(width x robots)`` plus the STN's propagation per step. When no pair of the window can be
appended, the core tries the full table before it gives up, so the window never makes a run
fail that the full table could continue.

Defaults (measured, see docs/studies/temporal-sparse-core.md): ``core="auto"`` takes the
sparse core at every size (:data:`SPARSE_FROM` is 0: it was the faster one on every
ScheduleNet size, xl and xxl, since an append touches a few events where the dense core
updates a matrix); the dense core stays for ``core="dense"`` and for the learned rollout,
which reads the distance matrix. The window applies above :data:`WINDOW_FROM` tasks,
:data:`WINDOW` tasks wide: at 1,000 x 50 EDF's schedules with it equalled those of the full
table, narrower windows gave longer ones, wider ones were only slower.
At and below :data:`WINDOW_FROM` tasks (every ScheduleNet size, xl and xxl) the table holds
every ready task, and the dense and sparse cores give identical schedules.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: tasks from which ``core="auto"`` picks the sparse STN (0: at every size, see the module docstring)
SPARSE_FROM = 0
#: tasks above which ``window="auto"`` restricts the candidate table (xxl's 500 keep every ready task)
WINDOW_FROM = 500
#: ready tasks in the window (``window="auto"`` above :data:`WINDOW_FROM` tasks)
WINDOW = 64

CORES = ("auto", "dense", "sparse")


@dataclass(frozen=True, slots=True)
class Ready:
    """The ready tasks (indices into ``problem.task_ids``) with the STN's task-level times:
    earliest start and finish (before any robot or proximity delay), latest finish, shortest
    duration; and the earliest time any robot is free."""

    task: np.ndarray
    start: np.ndarray
    finish: np.ndarray
    deadline: np.ndarray
    min_duration: np.ndarray
    robot_free: float


Urgency = Callable[[Ready], list[np.ndarray]]
"""A rule's task-level ranking, keys most significant first (smallest first, ties by task order)."""


def earliest_start(ready: Ready) -> list[np.ndarray]:
    """The default :data:`Urgency`: the tasks that can start first, then the earliest deadline."""
    return [np.maximum(ready.start, ready.robot_free), ready.deadline]


def pick_core(n_tasks: int, core: str) -> str:
    """``"dense"`` or ``"sparse"`` for ``core`` (one of :data:`CORES`) on ``n_tasks`` tasks."""
    if core not in CORES:
        raise ValueError(f"unknown STN core {core!r} (one of {', '.join(CORES)})")
    if core != "auto":
        return core
    return "sparse" if n_tasks >= SPARSE_FROM else "dense"


def pick_window(n_tasks: int, window: int | str | None) -> int | None:
    """The window width for ``window`` (``"auto"``, ``None``: every ready task, or a width >= 1)."""
    if window == "auto":
        return WINDOW if n_tasks > WINDOW_FROM else None
    if window is None:
        return None
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        raise ValueError(f"window must be 'auto', None or an integer >= 1, got {window!r}")
    return window


def most_urgent(keys: list[np.ndarray], width: int) -> np.ndarray:
    """Positions of the ``width`` rows that rank first by ``keys`` (lexicographic, smallest
    first, ties by position), ascending. ``O(rows)`` per key by partitioning, not a sort:
    the window is picked every step."""
    n = len(keys[0]) if keys else 0
    if n <= width:
        return np.arange(n)
    pos = np.arange(n)
    need = width
    chosen: list[np.ndarray] = []
    for key in keys:
        vals = np.asarray(key)[pos]
        kth = np.partition(vals, need - 1)[need - 1]
        below = vals < kth
        chosen.append(pos[below])
        need -= int(below.sum())
        pos = pos[vals == kth]
        if len(pos) <= need:
            break
    chosen.append(pos[:need])
    return np.sort(np.concatenate(chosen))


__all__ = [
    "CORES", "SPARSE_FROM", "WINDOW", "WINDOW_FROM", "Ready", "Urgency", "earliest_start", "most_urgent",
    "pick_core", "pick_window",
]
