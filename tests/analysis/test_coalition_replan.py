"""A re-plan the DBGM rollout could not finish in its time is completed, not dropped.

The event core hands back the rows a timed-out pass started (``partial``); failure
adaptation keeps them and the greedy list scheduler places the rest after them. Both
must give schedules the validator accepts; none of this needs the network.
"""

from __future__ import annotations

from robosched.adapt import split, with_failure
from robosched.analysis.coalition import greedy
from robosched.generators import generate
from robosched.heuristics.coalition_list import Option, run
from robosched.learning.coalition.adapt import _complete
from robosched.problems.coalition import RobotFailure
from robosched.problems.schedule import Assignment, Schedule
from robosched.solve import solve
from robosched.validate import validate


def test_a_timed_out_pass_hands_back_the_rows_it_started() -> None:
    p = generate("coalition", "6r-18t", 1, seed=5)[0]
    picks = []

    def policy(opts: list[Option]) -> Option:
        if len(picks) == 5:
            raise TimeoutError
        picks.append(min(opts, key=lambda o: (o.excess, o.task)))
        return picks[-1]

    out = run(p, policy)
    assert out.timed_out and out.schedule is None and out.partial is not None
    assert [a.task for a in out.partial.assignments] == [o.task for o in picks]
    started = {a.task for a in out.partial.assignments}
    assert all(a in started for a, b in p.precedence if b in started)  # precedence-closed


def test_completion_after_the_rollout_rows_is_valid() -> None:
    checked = 0
    for p in [*generate("coalition", "failure", 2, seed=1), *generate("coalition", "6r-18t", 2, seed=1)]:
        plan = solve(p, "grp").schedule
        at = max(1, max(a.end for a in plan.assignments) // 3)
        for robot in [r.id for r in p.robots]:  # the first robot whose failure leaves a re-plan
            failure = RobotFailure(robot, at)
            new = with_failure(p, failure)
            frozen, _, replanned = split(p, plan, failure)
            got = greedy(new, fixed=frozen, release=at)
            if got is not None and replanned:
                break
        else:
            continue
        checked += 1
        teams, starts = got
        dur = {t.id: t.duration for t in new.tasks}
        # the first few re-planned tasks by start stand for what the rollout placed
        first = sorted(replanned, key=lambda t: (starts[t], t))[:3]
        placed = {t for t in first if all(a not in replanned or a in first for a, b in new.precedence if b == t)}
        rows = [Assignment(t, teams[t], starts[t], starts[t] + dur[t]) for t in sorted(placed)]
        done, message = _complete(new, frozen, rows, at, len(replanned))
        assert done is not None and f"placed {len(placed)} of {len(replanned)}" in message
        kept = [Assignment(t, r, s, s + dur[t]) for t, (r, s) in frozen.items()]
        schedule = Schedule(tuple(sorted(kept + done, key=lambda a: (a.start, a.task))))
        assert {a.task for a in schedule.assignments} == {t.id for t in new.tasks}
        assert not validate(new, schedule)
    assert checked >= 2
