"""The transport dispatcher's state and candidate steps: plain records, apart from the
dispatcher's logic, so that its re-planning side and the learned policies share them
without importing the dispatcher.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from robosched.problems import Move, OperationRun, Schedule


@dataclass
class JobState:
    id: str
    index: int
    loc: str | None
    ready: int = 0  # when the job may leave ``loc``
    k: int = 0  # next operation
    holds: str | None = None  # machine id or buffer slot ("B1#0") held (blocking)
    done: bool = False
    waiting_since: int = 0  # when it joined its current queue (FIFO's arrival)


class StuckState(Exception):
    """An executed state from which no schedule can continue (:meth:`Dispatcher.resume`)."""


@dataclass(frozen=True, slots=True)
class Hop:
    """One candidate step: ``job`` goes to ``dest`` (by ``robot``) starting at ``start``."""

    job: str
    dest: str
    slot: str | None  # buffer slot id, or None
    robot: str | None
    start: int  # pick-up (robots) or arrival (no robots)
    arrival: int
    finish: int  # drop-off (robots) or end of the operation served (no robots)
    next_work: int  # processing time of the operation the hop serves (0 for end/buffer)
    remaining_work: int  # processing left for the job, this operation included
    waiting_since: int
    job_index: int
    ops_left: int = 0  # operations left for the job, the one served included
    done_work: int = 0  # processing the job has finished before this hop


Rule = Callable[[Hop], tuple]

# Which hops a rule chooses among at each step. "active": the Giffler-Thompson conflict set
# (every hop that could start before the earliest possible finish: active schedules, the
# optimum among them). "non-delay": only the hops that can start earliest (no resource
# idles while a hop could start on it), as job_shop_lib's dispatcher does by default.
SCHEMES = ("active", "non-delay")


@dataclass(frozen=True, slots=True)
class DispatchOutcome:
    schedule: Schedule | None
    message: str = ""


@dataclass
class _State:
    jobs: dict[str, JobState]
    machine_free: dict[str, int]
    machine_holder: dict[str, str | None]
    slot_free: dict[str, int]
    slot_holder: dict[str, str | None]
    robot_pos: dict[str, str]
    robot_free: dict[str, int]
    robot_job: dict[str, str] = field(default_factory=dict)  # the job each robot dropped last
    moves: list[Move] = field(default_factory=list)
    runs: list[OperationRun] = field(default_factory=list)
    floor: int = 0  # the clock after a wait: no hop starts before it (0 for the rules, which never wait)
    # the dispatcher's cache of the moves still in flight (see Dispatcher._live_moves)
    live_count: int = -1
    live_last: Move | None = None
    live_moves: list = field(default_factory=list)


__all__ = ["SCHEMES", "DispatchOutcome", "Hop", "JobState", "Rule", "StuckState", "_State"]
