"""The CP-SAT sub-model of one neighbourhood: its tasks free, every other task fixed.

Why a sub-model: the full coalition model needs one literal per (task, minimal team),
tens of thousands per task at 100 robots with teams of 4, so it is never built. Here a
free task chooses among its current team and the cheapest teams offered among the
robots with room in its span (:mod:`.teams`), and moves within a window around its
current time. The tasks outside are constants:

* on a robot a free task may use, each fixed task whose interval meets the free tasks'
  window is a fixed interval in that robot's ``NoOverlap``; a fixed task that takes no
  time is an instant no busy free task may straddle (one literal per pair: ``NoOverlap``
  lets a zero-length interval sit inside another);
* precedence with a fixed task is a bound on the free task's start (fixed predecessor)
  or end (fixed successor); a failing member bounds the end;
* the makespan is at least the last end of the fixed tasks.

The objective is the instance's own, as integers (``ms * makespan + rc * excess``, see
:func:`robosched.analysis.coalition.objective_scale`), weighted above the sum of the
free ends, which breaks ties towards earlier ends (room a later neighbourhood needs).
The incumbent is a complete hint, and a solution of the sub-model, so CP-SAT starts
from it and never returns worse.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from ortools.sat.python import cp_model

from robosched.formulations.cpsat.coalition_lns.neighbourhoods import Neighbourhood
from robosched.formulations.cpsat.coalition_lns.teams import SUB_TEAMS, Offers, Team
from robosched.formulations.cpsat.coalition_lns.view import Incumbent

#: how far (in longest task durations, at least 1) a free task may move beyond its current interval
REACH = 3


@dataclass
class SubSolution:
    """CP-SAT's answer for the free tasks: teams and starts, whether it was proved best."""

    status: str
    optimal: bool = False
    teams: dict[str, Team] = field(default_factory=dict)
    starts: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    teams_offered: int = 0


@dataclass
class _Free:
    """One free task's window (earliest start, latest end) and its team choices."""

    id: str
    lo: int
    hi: int
    teams: tuple[Team, ...]


def _windows(inc: Incumbent, free: frozenset[str], cap: int) -> dict[str, tuple[int, int]]:
    """(earliest start, latest end) per free task: release, fixed neighbours by precedence,
    :data:`REACH` around its current interval, and ``cap`` as the latest end."""
    index = inc.index
    reach = REACH * max(1, index.longest)
    out = {}
    for t in free:
        lo = max([index.release[t], inc.starts[t] - reach] + [inc.end(p) for p in index.preds[t] if p not in free])
        hi = min([cap, inc.end(t) + reach] + [inc.starts[s] for s in index.succs[t] if s not in free])
        out[t] = (lo, hi)
    return out


def _free_tasks(inc: Incumbent, nb: Neighbourhood, offers: Offers, k: int) -> tuple[list[_Free], int]:
    """The free tasks with their windows and team choices, and the cap on their ends."""
    index = inc.index
    free = nb.tasks
    cap = inc.makespan + (sum(index.dur[t] for t in free) if index.scale.rc else 0)
    windows = _windows(inc, free, cap)
    lo = min(w[0] for w in windows.values())
    hi = max(w[1] for w in windows.values())
    shortest = min(index.dur[t] for t in free)
    pool = set(inc.roomy(lo, hi, free, max(1, shortest))) | set(nb.pool or ()) | {
        r for t in free for r in inc.teams[t]}
    out = []
    for t in sorted(free, key=lambda x: (inc.starts[x], x)):
        first_end = windows[t][0] + index.dur[t]
        teams = offers.choices(t, inc.teams[t], lambda r, e=first_end: r in pool and index.lasts(r, e), k)
        out.append(_Free(t, windows[t][0], windows[t][1], teams))
    return out, cap


def solve_neighbourhood(inc: Incumbent, nb: Neighbourhood, offers: Offers, time_limit: float, seed: int = 0,
                        k: int = SUB_TEAMS) -> SubSolution:
    """Re-optimise ``nb``'s tasks with the rest of ``inc`` fixed, for ``time_limit`` seconds."""
    t0 = time.perf_counter()
    index = inc.index
    free, _cap = _free_tasks(inc, nb, offers, k)
    m = cp_model.CpModel()
    start: dict[str, cp_model.IntVar] = {}
    end: dict[str, cp_model.IntVar] = {}
    lits: dict[str, list[cp_model.IntVar]] = {}
    per_robot: dict[str, list[tuple[cp_model.IntervalVar, cp_model.IntVar, str]]] = {}
    rc_terms: list[tuple[int, cp_model.IntVar]] = []
    for f in free:
        d = index.dur[f.id]
        s = m.new_int_var(f.lo, f.hi - d, f"s[{f.id}]")
        e = m.new_int_var(f.lo + d, f.hi, f"e[{f.id}]")
        m.add(e == s + d)
        start[f.id], end[f.id] = s, e
        of_robot: dict[str, list[cp_model.IntVar]] = {}
        lits[f.id] = []
        for i, team in enumerate(f.teams):
            lit = m.new_bool_var(f"team[{f.id},{i}]")
            lits[f.id].append(lit)
            for r in team:
                of_robot.setdefault(r, []).append(lit)
            excess = index.excess(f.id, team)
            if excess:
                rc_terms.append((excess, lit))
        m.add_exactly_one(lits[f.id])
        for r, rl in of_robot.items():
            busy = rl[0] if len(rl) == 1 else m.new_bool_var(f"busy[{f.id},{r}]")
            if len(rl) > 1:
                m.add(busy == sum(rl))
            per_robot.setdefault(r, []).append((m.new_optional_interval_var(s, d, e, busy, f"on[{f.id},{r}]"), busy,
                                                f.id))
            if r in index.fail:
                m.add(e <= index.fail[r]).only_enforce_if(busy)
    lo = min(f.lo for f in free)
    hi = max(f.hi for f in free)
    _fixed_on_robots(m, inc, nb.tasks, per_robot, start, end, lo, hi)
    for a, b in index.problem.precedence:
        if a in start and b in start:
            m.add(start[b] >= end[a])
    floor = max((inc.end(t) for t in inc.starts if t not in nb.tasks), default=0)
    cmax = m.new_int_var(floor, max(floor, hi), "cmax")
    m.add_max_equality(cmax, [*end.values(), m.new_constant(floor)])
    sc = index.scale
    main = sc.ms * cmax + sc.rc * cp_model.LinearExpr.weighted_sum([x for _, x in rc_terms], [c for c, _ in rc_terms])
    weight = sum(f.hi for f in free) + 1
    m.minimize(weight * main + sum(end.values()))
    _hint(m, inc, free, start, lits, cmax)
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = max(0.01, time_limit)
    solver.parameters.num_workers = 1
    solver.parameters.random_seed = seed % (2**31 - 1)
    status = solver.solve(m)
    out = SubSolution(solver.status_name(status), status == cp_model.OPTIMAL,
                      teams_offered=sum(len(f.teams) for f in free))
    if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        for f in free:
            chosen = [i for i, lit in enumerate(lits[f.id]) if solver.boolean_value(lit)]
            out.teams[f.id] = f.teams[chosen[0]]
            out.starts[f.id] = solver.value(start[f.id])
    out.seconds = time.perf_counter() - t0
    return out


def _fixed_on_robots(m: cp_model.CpModel, inc: Incumbent, free: frozenset[str],
                     per_robot: dict[str, list[tuple[cp_model.IntervalVar, cp_model.IntVar, str]]],
                     start: dict[str, cp_model.IntVar], end: dict[str, cp_model.IntVar], lo: int, hi: int) -> None:
    """Each robot's ``NoOverlap``: its free tasks' optional intervals and the fixed tasks
    meeting ``[lo, hi)``; a fixed instant is kept out of every busy free interval."""
    for r, optional in per_robot.items():
        fixed = [(s, e) for s, e, t in inc.near(r, lo, hi) if t not in free]
        ivs = [iv for iv, _, _ in optional]
        for s, e in fixed:
            if e > s:
                ivs.append(m.new_fixed_size_interval_var(s, e - s, f"fixed[{r},{s}]"))
                continue
            for _, busy, t in optional:  # an instant at s: the free task ends by s or starts at s or later
                before = m.new_bool_var(f"before[{t},{r},{s}]")
                m.add(end[t] <= s).only_enforce_if(before)
                m.add(start[t] >= s).only_enforce_if([before.Not(), busy])
        if len(ivs) > 1:
            m.add_no_overlap(ivs)


def _hint(m: cp_model.CpModel, inc: Incumbent, free: list[_Free], start: dict[str, cp_model.IntVar],
          lits: dict[str, list[cp_model.IntVar]], cmax: cp_model.IntVar) -> None:
    """The incumbent as a complete hint of the chosen literals and starts (team 0 is the current one)."""
    for f in free:
        m.add_hint(start[f.id], inc.starts[f.id])
        for i, lit in enumerate(lits[f.id]):
            m.add_hint(lit, int(i == 0))
    m.add_hint(cmax, inc.makespan)


__all__ = ["REACH", "SubSolution", "solve_neighbourhood"]
