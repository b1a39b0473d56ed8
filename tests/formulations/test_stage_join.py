"""How one CP-SAT stage joins the stages before it (temporal LNS rounds, transport LNS
stages): the better schedule wins, the bound only rises, optimal only at the bound, and a
stage that found nothing never turns a result without a schedule into a feasible one."""

from __future__ import annotations

from robosched.formulations.cpsat.stage_join import join_stage
from robosched.problems.schedule import Schedule
from robosched.result import Result, Status, TracePoint

SCHEDULE = Schedule()


def _result(status: Status, objective: float | None, bound: float | None, message: str = "", at: float = 0.0) -> Result:
    return Result("cpsat", status, objective=objective, bound=bound, message=message,
                  schedule=SCHEDULE if objective is not None else None,
                  trace=(TracePoint(at, objective, bound, "solution"),))


def test_a_better_stage_wins_and_its_trace_moves_to_the_first_stages_clock() -> None:
    first = _result(Status.FEASIBLE, 100, 80, at=1.0)
    joined = join_stage(first, _result(Status.FEASIBLE, 95, 70, at=0.5), offset=10.0)
    assert (joined.status, joined.objective, joined.bound) == (Status.FEASIBLE, 95, 80)
    assert [p.time for p in joined.trace] == [1.0, 10.5]


def test_a_stage_that_proves_the_kept_schedule_makes_it_optimal_with_its_message() -> None:
    first = _result(Status.FEASIBLE, 100, 80, message="time limit")
    joined = join_stage(first, _result(Status.OPTIMAL, 100, 100, message="optimal"), offset=1.0)
    assert (joined.status, joined.objective, joined.bound, joined.message) == (Status.OPTIMAL, 100, 100, "optimal")


def test_stages_without_a_schedule_stay_without_one() -> None:
    nothing = _result(Status.UNKNOWN, None, 50)
    joined = join_stage(join_stage(None, nothing, 0.0), _result(Status.UNKNOWN, None, 60), offset=2.0)
    assert joined.status is Status.UNKNOWN and joined.schedule is None and joined.bound == 60
