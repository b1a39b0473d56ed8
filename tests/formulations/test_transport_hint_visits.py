"""CP-SAT's transport model with only the buffer visits of its hint holds that hint exactly."""

from __future__ import annotations

from robosched.formulations.cpsat.transport import build
from robosched.formulations.cpsat.transport.model import schedule_visits
from robosched.generators import generate
from robosched.heuristics.transport_dispatch import dispatch
from robosched.heuristics.transport_priority import RULES
from robosched.learning.transport.pipelines import uses_buffers
from robosched.solve import solve
from robosched.validate import makespan, validate


def buffered_case():
    for p in generate("transport", "ifac-random", 20, seed=2):
        for rule in RULES.values():
            s = dispatch(p, rule).schedule
            if s is not None and uses_buffers(p, s):
                return p, s
    raise AssertionError("no rule schedule parks a job")


def test_visits_are_the_schedules_parks_and_the_model_offers_only_those() -> None:
    p, s = buffered_case()
    visits = schedule_visits(p, s)
    parks = [m for m in s.moves if p.station(m.destination).kind == "buffer"]
    assert len(visits) == len(parks) > 0
    cm = build(p, buffers=True, visits=visits)
    assert set(cm.visit) == {(j, next(sp.index for sp in cm.moves[j] if sp.dest_op == k), b) for j, k, b in visits}
    assert len(build(p, buffers=True).visit) > len(cm.visit)


def test_hinted_with_its_visits_cpsat_returns_the_hint_or_better() -> None:
    p, s = buffered_case()
    r = solve(p, method="cpsat", time_limit=2, warm_start=s, buffers=True, hint_visits=True)
    assert r.status.has_schedule and not validate(p, r.schedule)
    assert r.objective <= makespan(p, s)
    assert r.metrics["hint_visits"] == len(schedule_visits(p, s))


def test_a_valid_warm_start_the_model_cannot_hold_is_never_lost() -> None:
    """Without buffer visits a buffered warm start is no hint, but CP-SAT never answers worse."""
    p, s = buffered_case()
    r = solve(p, method="cpsat", time_limit=1, warm_start=s)
    assert r.status.has_schedule and not validate(p, r.schedule)
    assert r.objective <= makespan(p, s)
    assert r.metrics["warm_start"] == "not used"
