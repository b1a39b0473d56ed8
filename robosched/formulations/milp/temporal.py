"""MILP (Pyomo) model of the temporal kind, solved by HiGHS through highspy by default.

Why this shape: an assignment binary ``x[t, r]`` per eligible robot, continuous start/end
``s[t]``/``e[t]``, one ordering binary ``y[t, u]`` (1: t before u) per pair of tasks that
may clash (they share an eligible robot, or the proximity rule applies) and whose order is
not already forced by the STN, and a continuous "same robot" indicator ``z[t, u]``
(>= x[t, r] + x[u, r] - 1) so each pair needs two big-M rows instead of two per robot.
Big-Ms are per pair from the STN windows inside a tight horizon (a valid warm start's
makespan when given). Redundant rows (total work <= |robots| Cmax, per-robot load, per-
clique work, STN windows) tighten the LP bound. A robot failing at ``T`` bounds the end
of each task it does: ``e[t] <= T + (lf[t] - T)(1 - x[t, r])``, with ``x[t, r]`` fixed to 0
where even the earliest start cannot end by ``T``, and its load is at most ``T``.

Components: ``x``, ``s``, ``e``, ``y`` (``m.Y_PAIRS``), ``z`` (``m.Z_PAIRS``), ``Cmax``,
``makespan_obj``. Custom formulation example (robot "2" may not do task "7", minimise
makespan plus total finish time)::

    import pyomo.environ as pyo
    from robosched.formulations.milp.temporal import build, solve_model

    m = build(problem)
    m.x["7", "2"].fix(0)
    m.makespan_obj.deactivate()
    m.custom = pyo.Objective(expr=10 * m.Cmax + sum(m.e[t] for t in m.TASKS))
    result = solve_model(m, problem, time_limit=10)

Solvers: ``solver="highs"`` (default; Pyomo's appsi HiGHS interface: MIP start, best
bound, highspy callbacks for the anytime trace) or any Pyomo ``SolverFactory`` name
(``"cbc"``, ``"gurobi"``, ...) where installed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyomo.environ as pyo

from robosched.analysis.temporal import (
    heuristic_horizon,
    presolve_infeasible,
    proximity_cliques,
    remaining,
    safe_horizon,
    with_setup_time,
)
from robosched.errors import InputError
from robosched.formulations.deadline import BuildTimeout, Deadline, deadline_of, timeout_result
from robosched.formulations.milp.common import (
    check_highs_options,
    maximizing,
    model_fingerprint,
    quiet_rule_errors,
    solve_pyomo,
    ticking,
)
from robosched.problems.schedule import Assignment, Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, Status, TracePoint
from robosched.stn import STNTimeoutError, TemporalSTN
from robosched.threads import resolve_threads

METHOD = "milp"
#: the options of :func:`solve` that are not HiGHS's
OWN_OPTIONS = ("solver", "horizon")


@dataclass(frozen=True)
class _Windows:
    """Each task's window ``[es, lf]`` within the horizon, and which task pairs the STN
    orders: ``forced[i, j]`` when task ``i`` always finishes before task ``j`` starts."""

    es: dict[str, int]
    lf: dict[str, int]
    forced: np.ndarray


def _windows(
    problem: TemporalProblem, horizon: int, deadline: Deadline | None = None
) -> tuple[TemporalSTN, _Windows]:
    """The problem's STN (min durations) and each task's window with the horizon added
    (``finish - origin <= horizon`` for every task).

    Why not adding those edges one by one: each is an ``O(n^2)`` pass over the all-pairs
    matrix (15 s at 1000 tasks). They all leave the origin, so a shortest path uses at
    most one of them and the new distances are ``min(D, D[:, o] + row)`` with ``row =
    min(D[o, :], horizon + min_u D[finish_u, :])``; only the blocks the model reads are
    computed. Where some task cannot finish by the horizon (its edge would close a
    negative cycle, so it is left out), every window is the horizon itself."""
    try:
        stn = TemporalSTN.from_problem(problem, deadline=None if deadline is None else deadline.at)
    except STNTimeoutError:
        assert deadline is not None
        deadline.stage = "computing the STN's windows"
        raise BuildTimeout(0, deadline.total, deadline.stage) from None
    ids = list(problem.task_ids)
    n = len(ids)
    if not stn.is_consistent():
        return stn, _Windows({t: 0 for t in ids}, {t: horizon for t in ids}, np.zeros((n, n), dtype=bool))
    d = stn.distances
    st = np.array([stn.index[f"{t}:start"] for t in ids], dtype=np.int64)
    fin = np.array([stn.index[f"{t}:finish"] for t in ids], dtype=np.int64)
    fits = d[fin, 0] + horizon >= 0  # the task can finish by the horizon: its edge is consistent
    row = np.minimum(d[0, :], horizon + d[fin[fits], :].min(axis=0)) if fits.any() else d[0, :]
    # forced[i, j]: f_i - s_j <= 0, i.e. the distance from s_j to f_i is at most 0
    forced = (np.minimum(d[np.ix_(st, fin)], d[st, 0][:, None] + row[fin][None, :]) <= 0).T
    if not fits.all():  # no schedule within the horizon
        return stn, _Windows({t: 0 for t in ids}, {t: horizon for t in ids}, forced)
    es = {t: math.ceil(float(0.0 - d[st[k], 0]) - 1e-9) for k, t in enumerate(ids)}
    lf = {t: math.floor(float(row[fin[k]]) + 1e-9) for k, t in enumerate(ids)}
    return stn, _Windows(es, lf, forced)


@dataclass
class _Build:
    """What the constraint families share while building (the model is ``m``): the
    horizon, the STN with each task's window, the eligible (task, robot) durations and
    the pairs that need ordering binaries."""

    problem: TemporalProblem
    m: pyo.ConcreteModel
    h: int
    stn: TemporalSTN
    es: dict[str, int]
    lf: dict[str, int]
    tasks: list[str]
    dur: dict[tuple[str, str], int]
    y_pairs: list[tuple[str, str]]
    z_pairs: list[tuple[str, str]]
    z_rows: list[tuple[str, str, str]]
    deadline: Deadline


@dataclass(frozen=True)
class _Pairs:
    """The ordered pairs of the model, as index arrays into the task list: ``y`` those that
    may clash and whose order the STN or their windows do not force, ``z`` those among
    them that clash only on a shared robot; ``eligible`` the task x robot matrix."""

    y: tuple[np.ndarray, np.ndarray]
    z: tuple[np.ndarray, np.ndarray]
    eligible: np.ndarray

    def z_row_count(self) -> int:
        """How many "same robot" rows the ``z`` pairs need (one per shared robot)."""
        i, j = self.z
        step = 1 << 16  # blocks: the boolean rows of 65536 pairs x robots at a time
        return sum(
            int((self.eligible[i[lo : lo + step]] & self.eligible[j[lo : lo + step]]).sum())
            for lo in range(0, len(i), step)
        )


def _pairs(problem: TemporalProblem, w: _Windows) -> _Pairs:
    """The pairs that may clash and whose order the STN or their windows do not force
    (``y``), and among them those that clash only on a shared robot (``z``), in the order
    of the task list (row by row); all pairs at once, as boolean matrices (pair by pair
    in Python it took 7 s at 1000 tasks)."""
    ids = list(problem.task_ids)
    pos = {t: k for k, t in enumerate(ids)}
    robots = {r: k for k, r in enumerate(problem.robots)}
    eligible = np.zeros((len(ids), len(robots)), dtype=bool)
    for t in problem.tasks:
        eligible[pos[t.id], [robots[r] for r in t.durations]] = True
    common = (eligible.astype(np.int32) @ eligible.T.astype(np.int32)) > 0
    prox = np.zeros((len(ids), len(ids)), dtype=bool)
    for a, c in problem.conflicting_pairs():
        prox[pos[a], pos[c]] = prox[pos[c], pos[a]] = True
    es = np.array([w.es[t] for t in ids], dtype=np.float64)
    lf = np.array([w.lf[t] for t in ids], dtype=np.float64)
    apart = (lf[:, None] <= es[None, :]) | (lf[None, :] <= es[:, None])  # windows cannot overlap
    y = np.triu((common | prox) & ~w.forced & ~w.forced.T & ~apart, k=1)
    z = y & common & ~prox
    return _Pairs(np.nonzero(y), np.nonzero(z), eligible)


#: a lower bound on the seconds one Pyomo row costs to build and hand to HiGHS (measured
#: 60-300 us a row on two shared cores at 100 tasks x 10 robots; a floor, so a build is
#: never skipped on a faster machine where it would have fitted)
ROW_COST_S = 20e-6


def _rows_estimate(problem: TemporalProblem, pairs: _Pairs) -> int:
    """The model's rows: two ordering rows per ``y`` pair, a "same robot" row per shared
    robot of each ``z`` pair, and about five per task (assignment, duration, makespan,
    windows)."""
    return 2 * len(pairs.y[0]) + pairs.z_row_count() + 5 * len(problem.tasks)


def _check_fits(problem: TemporalProblem, pairs: _Pairs, deadline: Deadline) -> None:
    """Give up before building rows that cannot be built and handed to HiGHS in the time left."""
    if not deadline.active:
        return
    rows = _rows_estimate(problem, pairs)
    need, left = rows * ROW_COST_S, deadline.left()
    if need > left:
        deadline.give_up(
            f"time limit reached before building the model: its {rows} rows take at least {need:.1f} s to build "
            f"and hand to HiGHS ({ROW_COST_S * 1e6:g} us a row), more than the {max(left, 0.0):.1f} s left"
        )


def _z_rows(problem: TemporalProblem, pairs: _Pairs, ids: list[str]) -> list[tuple[str, str, str]]:
    """(a, b, robot) for each ``z`` pair and each robot both can use, in robot order."""
    robots = list(problem.robots)
    return [
        (ids[i], ids[j], robots[k])
        for i, j in zip(pairs.z[0].tolist(), pairs.z[1].tolist())
        for k in np.flatnonzero(pairs.eligible[i] & pairs.eligible[j]).tolist()
    ]


def _variables(b: _Build) -> None:
    """The index sets, assignment binaries ``x``, start/end ``s``/``e`` within their
    windows, ordering binaries ``y``, same-robot indicators ``z`` and ``Cmax``."""
    problem, m, es, lf = b.problem, b.m, b.es, b.lf
    m.horizon = b.h
    m.TASKS = pyo.Set(initialize=b.tasks, ordered=True)
    m.ROBOTS = pyo.Set(initialize=list(problem.robots), ordered=True)
    m.ELIGIBLE = pyo.Set(dimen=2, initialize=list(b.dur), ordered=True)
    m.Y_PAIRS = pyo.Set(dimen=2, initialize=b.y_pairs, ordered=True)
    m.Z_PAIRS = pyo.Set(dimen=2, initialize=b.z_pairs, ordered=True)
    m.x = pyo.Var(m.ELIGIBLE, within=pyo.Binary)
    m.s = pyo.Var(m.TASKS, bounds=lambda _, t: (es[t], max(es[t], lf[t] - problem.task(t).min_duration)))
    m.e = pyo.Var(m.TASKS, bounds=lambda _, t: (es[t] + problem.task(t).min_duration, max(lf[t], es[t])))
    m.y = pyo.Var(m.Y_PAIRS, within=pyo.Binary)
    m.z = pyo.Var(m.Z_PAIRS, bounds=(0, 1))
    m.Cmax = pyo.Var(bounds=(0, b.h))


def _assignment(b: _Build) -> None:
    """One robot per task, and the task's duration is that robot's."""
    problem, m = b.problem, b.m
    m.assign = pyo.Constraint(m.TASKS, rule=lambda m, t: sum(m.x[t, r] for r in problem.task(t).durations) == 1)
    m.duration = pyo.Constraint(
        m.TASKS, rule=lambda m, t: m.e[t] == m.s[t] + sum(d * m.x[t, r] for r, d in problem.task(t).durations.items())
    )


def _time_windows(b: _Build) -> None:
    """A task ends by its deadline and starts at or after its release."""
    problem, m = b.problem, b.m
    m.deadline = pyo.Constraint(
        m.TASKS, rule=lambda m, t: m.e[t] <= problem.task(t).deadline if problem.task(t).deadline is not None else pyo.Constraint.Skip
    )
    m.release = pyo.Constraint(
        m.TASKS, rule=lambda m, t: m.s[t] >= problem.task(t).release if problem.task(t).release else pyo.Constraint.Skip
    )


def _waits(b: _Build) -> None:
    """A wait: the second task starts at least ``wait`` after the first ends."""
    problem, m = b.problem, b.m
    m.WAITS = pyo.RangeSet(0, len(problem.waits) - 1) if problem.waits else pyo.Set(initialize=[])
    m.wait = pyo.Constraint(
        m.WAITS, rule=lambda m, k: m.s[problem.waits[k].second] >= m.e[problem.waits[k].first] + problem.waits[k].wait
    )


def _stn_edges(b: _Build) -> None:
    """Each STN edge ``target - source <= bound`` on the tasks' start/end (the origin is 0)."""
    problem, m = b.problem, b.m

    def ev(task: str | None, point: str) -> Any:
        if task is None:
            return 0
        return m.s[task] if point == "start" else m.e[task]

    m.EDGES = pyo.RangeSet(0, len(problem.stn_edges) - 1) if problem.stn_edges else pyo.Set(initialize=[])

    def edge_rule(m: pyo.ConcreteModel, k: int) -> Any:
        e = problem.stn_edges[k]
        lhs = ev(e.target.task, e.target.point) - ev(e.source.task, e.source.point)
        if isinstance(lhs, int):
            return pyo.Constraint.Feasible if lhs <= e.bound else pyo.Constraint.Infeasible
        return lhs <= e.bound

    m.stn_edge = pyo.Constraint(m.EDGES, rule=edge_rule)


def _makespan(b: _Build) -> None:
    """``Cmax`` is at least every task's end."""
    b.m.makespan = pyo.Constraint(b.m.TASKS, rule=lambda m, t: m.Cmax >= m.e[t])


def _ordering(b: _Build) -> None:
    """Two tasks that may clash are ordered (big-M per pair from their windows): always
    under proximity, only on the same robot otherwise (``z`` >= x[a, r] + x[b, r] - 1)."""
    m, es, lf = b.m, b.es, b.lf

    def big_m(a: str, b: str) -> int:
        """A valid M for "b starts after a ends": e_a - s_b never exceeds lf[a] - es[b]."""
        return max(0, lf[a] - es[b])

    def same_robot(m: pyo.ConcreteModel, a: str, b: str) -> Any:
        return 0 if (a, b) not in m.Z_PAIRS else 1 - m.z[a, b]

    dl = b.deadline
    m.before = pyo.Constraint(
        m.Y_PAIRS,
        rule=ticking(dl, lambda m, a, b: m.s[b] >= m.e[a] - big_m(a, b) * (1 - m.y[a, b] + same_robot(m, a, b))),
    )
    m.after = pyo.Constraint(
        m.Y_PAIRS,
        rule=ticking(dl, lambda m, a, b: m.s[a] >= m.e[b] - big_m(b, a) * (m.y[a, b] + same_robot(m, a, b))),
    )
    m.Z_ROWS = pyo.Set(dimen=3, initialize=b.z_rows)
    m.same = pyo.Constraint(m.Z_ROWS, rule=ticking(dl, lambda m, a, b, r: m.z[a, b] >= m.x[a, r] + m.x[b, r] - 1))


def _work(b: _Build) -> None:
    """Redundant: the total work fits in |robots| makespans and a robot's load in one;
    valid for every schedule, they lift the LP bound."""
    problem, m, dur = b.problem, b.m, b.dur
    n_r = len(problem.robots)
    m.work = pyo.Constraint(expr=sum(d * m.x[t, r] for (t, r), d in dur.items()) <= n_r * m.Cmax)

    def load_rule(m: pyo.ConcreteModel, r: str) -> Any:
        mine = [(t, d) for (t, rr), d in dur.items() if rr == r]
        if not mine:
            return pyo.Constraint.Skip
        return sum(d * m.x[t, r] for t, d in mine) <= m.Cmax

    m.robot_load = pyo.Constraint(m.ROBOTS, rule=load_rule)


def _failures(b: _Build) -> None:
    """A failing robot's tasks end by its failure time T (big-M from the task's window),
    and its load is at most T."""
    problem, m, es, lf, dur = b.problem, b.m, b.es, b.lf, b.dur
    fail = {r: problem.failure_time(r) for r in problem.robots}
    m.FAILING = pyo.Set(dimen=2, initialize=[(t, r) for (t, r) in dur if fail[r] is not None], ordered=True)

    def failure_rule(m: pyo.ConcreteModel, t: str, r: str) -> Any:
        T = fail[r]
        if es[t] + dur[t, r] > T:  # not even its earliest start ends in time (a row, not a fix:
            return m.x[t, r] == 0  # a MIP start's set_value must not move a fixed variable)
        if lf[t] <= T:  # the window already ends in time
            return pyo.Constraint.Skip
        return m.e[t] <= T + (lf[t] - T) * (1 - m.x[t, r])

    m.failure = pyo.Constraint(m.FAILING, rule=failure_rule)

    def failure_load_rule(m: pyo.ConcreteModel, r: str) -> Any:
        mine = [(t, d) for (t, rr), d in dur.items() if rr == r]
        if fail[r] is None or len(mine) < 2:
            return pyo.Constraint.Skip
        return sum(d * m.x[t, r] for t, d in mine) <= fail[r]

    m.failure_load = pyo.Constraint(m.ROBOTS, rule=failure_load_rule)


def _clique_work(b: _Build) -> None:
    """Redundant: the work of a proximity clique (one task at a time) fits between its
    earliest start and the makespan."""
    problem, m, es = b.problem, b.m, b.es
    cliques = [c for c in proximity_cliques(problem) if len(c) > 1]
    m.CLIQUES = pyo.RangeSet(0, len(cliques) - 1) if cliques else pyo.Set(initialize=[])
    m.clique_work = pyo.Constraint(
        m.CLIQUES,
        rule=lambda m, k: sum(d * m.x[t, r] for t in cliques[k] for r, d in problem.task(t).durations.items())
        <= m.Cmax - min(es[t] for t in cliques[k]),
    )


def _chain(b: _Build) -> None:
    """Redundant: ``Cmax`` is at least the latest earliest finish the STN implies."""
    problem, es = b.problem, b.es
    b.m.chain = pyo.Constraint(expr=b.m.Cmax >= max((es[t] + problem.task(t).min_duration for t in b.tasks), default=0))


#: (name, function) of every constraint family, in the order :func:`build` adds them (as
#: PyJobShop's ortools Constraints): later families use the components of earlier ones
FAMILIES: tuple[tuple[str, Callable[[_Build], None]], ...] = (
    ("variables", _variables),
    ("assignment", _assignment),
    ("time_windows", _time_windows),
    ("waits", _waits),
    ("stn_edges", _stn_edges),
    ("makespan", _makespan),
    ("ordering", _ordering),
    ("work", _work),
    ("failures", _failures),
    ("clique_work", _clique_work),
    ("chain", _chain),
)


def build(
    problem: TemporalProblem, horizon: int | None = None, *, deadline: Deadline | float | None = None
) -> pyo.ConcreteModel:
    """Build the Pyomo model (see the module docstring for its components): the
    constraint families of :data:`FAMILIES`, in that order, minimising ``Cmax``.

    Parameters
    ----------
    problem
        The temporal instance.
    horizon
        The big-M horizon; ``None``: :func:`safe_horizon`.
    deadline
        A ``time.perf_counter()`` time (or a
        :class:`~robosched.formulations.deadline.Deadline`) by which the build gives up
        with :class:`~robosched.formulations.deadline.BuildTimeout`: it is checked while
        the STN's windows are computed, between the families and every few rows inside
        the pairwise ones, and the build stops at once where its row count times
        :data:`ROW_COST_S` exceeds the time left (a method's time limit counts the
        build). ``None``: the build runs to the end.

    Returns
    -------
    pyomo.environ.ConcreteModel
        The model, for a user to extend before :func:`solve_model`.
    """
    if not isinstance(problem, TemporalProblem):
        raise InputError("problem", f"expected a temporal problem, got {getattr(problem, 'kind', type(problem).__name__)}")
    h = safe_horizon(problem) if horizon is None else int(horizon)
    if h < 0:
        raise InputError("horizon", f"must be >= 0, got {h}")
    dl = deadline_of(deadline)
    dl.total = len(FAMILIES)
    dl.check()
    stn, w = _windows(problem, h, dl)
    dl.check()
    dur = {(t.id, r): d for t in problem.tasks for r, d in t.durations.items()}
    pairs = _pairs(problem, w)
    _check_fits(problem, pairs, dl)
    ids = list(problem.task_ids)
    y_pairs = [(ids[i], ids[j]) for i, j in zip(pairs.y[0].tolist(), pairs.y[1].tolist())]
    z_pairs = [(ids[i], ids[j]) for i, j in zip(pairs.z[0].tolist(), pairs.z[1].tolist())]
    dl.check()
    m = pyo.ConcreteModel(name=problem.name)
    b = _Build(problem, m, h, stn, w.es, w.lf, ids, dur, y_pairs, z_pairs, _z_rows(problem, pairs, ids), dl)
    with quiet_rule_errors(dl):
        dl.run(FAMILIES, b)
    m.makespan_obj = pyo.Objective(expr=m.Cmax, sense=pyo.minimize)
    m.horizon_given = horizon is not None
    m.baseline = model_fingerprint(m)  # to tell a model the user changed (see solve_model)
    return m


def _check_model_of(m: pyo.ConcreteModel, problem: TemporalProblem) -> None:
    """Refuse a model that :func:`build` made for another instance than ``problem``."""
    if not isinstance(problem, TemporalProblem):
        raise InputError("problem", f"expected a temporal problem, got {getattr(problem, 'kind', type(problem).__name__)}")
    eligible = {(t.id, r) for t in problem.tasks for r in t.durations}
    if set(m.TASKS) != set(problem.task_ids) or set(m.ELIGIBLE) != eligible:
        raise InputError(
            "problem",
            f"the model was built for another instance ({m.name!r}) than {problem.name!r}: its tasks or robots differ",
        )


def changed(m: pyo.ConcreteModel) -> bool:
    """Whether ``m`` has rows, variables or bounds that :func:`build` did not make."""
    baseline = getattr(m, "baseline", "")
    return bool(baseline) and model_fingerprint(m) != baseline


def first_of_pair(start: dict[str, float], end: dict[str, float], a: str, b: str) -> int:
    """The ordering binary ``y[a, b]`` of a schedule: 1 when ``a`` ends before ``b``
    starts, 0 when ``b`` ends before ``a`` starts; when they overlap (allowed on
    different robots without proximity), 1 when ``a`` starts no later."""
    if end[a] <= start[b]:
        return 1
    if end[b] <= start[a]:
        return 0
    return int(start[a] <= start[b])


def set_start(m: pyo.ConcreteModel, problem: TemporalProblem, schedule: Schedule) -> bool:
    """Set every variable from ``schedule`` (a complete MIP start); False if it is incomplete.

    Ordering binaries come from the schedule's order (y = 1 when a starts no later than b
    and ends before b starts, or when a ends first); "same robot" indicators from x.
    """
    rows = schedule.by_task()
    if any(t not in rows or len(rows[t].robots) != 1 or rows[t].robots[0] not in problem.task(t).durations for t in problem.task_ids):
        return False
    robot = {t: rows[t].robots[0] for t in problem.task_ids}
    start = {t: rows[t].start for t in problem.task_ids}
    end = {t: rows[t].start + problem.task(t).durations[robot[t]] for t in problem.task_ids}
    for t, r in m.ELIGIBLE:
        m.x[t, r].set_value(1 if robot[t] == r else 0)
    for t in m.TASKS:
        m.s[t].set_value(start[t])
        m.e[t].set_value(end[t])
    for a, b in m.Y_PAIRS:
        m.y[a, b].set_value(first_of_pair(start, end, a, b))
    for a, b in m.Z_PAIRS:
        m.z[a, b].set_value(1 if robot[a] == robot[b] else 0)
    m.Cmax.set_value(max(end.values()))
    return True


def extract(m: pyo.ConcreteModel, problem: TemporalProblem) -> Schedule:
    """The model's solution as a schedule; times re-derived by the STN if rounding is off.

    A MIP solution's continuous times are only feasible within tolerances; the robot
    choice and pair orders are exact, so the earliest-time schedule of that STN is a
    valid schedule no longer than the MIP's.
    """
    robot = {}
    for t in problem.task_ids:
        robot[t] = max(problem.task(t).durations, key=lambda r: pyo.value(m.x[t, r]))
    rows = [
        Assignment(t, (robot[t],), round(pyo.value(m.s[t])), round(pyo.value(m.s[t])) + problem.task(t).durations[robot[t]])
        for t in problem.task_ids
    ]
    sched = Schedule(tuple(rows), metadata={"method": METHOD})
    from robosched.validate import validate

    if not validate(problem, sched):
        return sched
    return repair_times(problem, robot, {t: pyo.value(m.s[t]) for t in problem.task_ids}) or sched


def repair_times(problem: TemporalProblem, robot: dict[str, str], start: dict[str, float]) -> Schedule | None:
    """Earliest-time schedule keeping ``robot`` and the order implied by ``start``."""
    stn = TemporalSTN.from_problem(problem, robot)
    if not stn.is_consistent():
        return None
    prox = {frozenset(p) for p in problem.conflicting_pairs()}
    ids = sorted(problem.task_ids, key=lambda t: (start[t], start[t] + problem.task(t).durations[robot[t]], t))
    for i, a in enumerate(ids):
        for b in ids[i + 1 :]:
            if (robot[a] == robot[b] or frozenset((a, b)) in prox) and not stn.add_precedence(a, b):
                return None
    times = stn.earliest_times()
    rows = [
        Assignment(t, (robot[t],), round(times[f"{t}:start"]), round(times[f"{t}:finish"]))
        for t in problem.task_ids
    ]
    return Schedule(tuple(rows), metadata={"method": METHOD, "repaired": True})


def solve_model(
    m: pyo.ConcreteModel,
    problem: TemporalProblem,
    *,
    time_limit: float = 10.0,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    solver: str = "highs",
    warm: bool = False,
    trace_bounds: bool = True,
    **options: Any,
) -> Result:
    """Solve a (possibly user-modified) model; objective and bound are the active objective's.

    ``trace_bounds`` records dual-bound improvements between solutions in the trace
    (through HiGHS's interrupt callback); ``options`` are HiGHS options (or the named
    solver's). The solve itself is :func:`robosched.formulations.milp.common.solve_pyomo`.

    ``infeasible`` is claimed only for the model :func:`build` made with a horizon of at
    least :func:`safe_horizon`: for a model the user changed (rows, variables, bounds or
    fixed values) that horizon is safe for the instance alone, so a proof
    within it gives ``unknown`` with the reason (pass a larger ``horizon`` to ``build``).

    Parameters
    ----------
    m
        The model from :func:`build`, possibly extended.
    problem
        The instance it was built for (to extract and check the schedule).
    time_limit
        Wall-clock seconds for the solver.
    seed
        The solver's random seed.
    threads
        Solver threads; ``None``: :func:`robosched.threads.default_threads`.
    log
        Print the solver's log.
    solver
        A Pyomo solver name; ``"highs"`` by default.
    warm
        Pass the variables' current values to the solver as a MIP start.
    trace_bounds
        Record dual-bound improvements in the trace.
    **options
        Solver options.

    Returns
    -------
    Result
        Status, objective and bound of the model as solved, the schedule extracted
        from the solution, trace and metrics.
    """
    from robosched.problems.common import check_time_limit

    time_limit = check_time_limit(time_limit, "time_limit")
    _check_model_of(m, problem)
    t0 = time.perf_counter()
    user_changed = changed(m)
    standard = m.makespan_obj.active
    # "optimal" must be a proof: no relative slack, and with the makespan objective an
    # absolute gap below 1 (makespans are integers), not HiGHS's default 0.01 %.
    out = solve_pyomo(
        m,
        solver=solver,
        time_limit=time_limit,
        threads=resolve_threads(threads),
        seed=seed,
        warm_start=warm,
        log=log,
        abs_gap=0.999 if standard else 1e-6,
        rel_gap=0.0,
        options=options,
        trace_bounds=trace_bounds,
        divisor=1,
        min_time=0.05,
    )
    runtime = time.perf_counter() - t0
    schedule = extract(m, problem) if out.has_solution else None
    obj, bound, status, message = out.objective, out.bound, out.status, out.message
    if standard and bound is not None:
        bound = float(math.ceil(bound - 1e-6))  # the makespan is an integer
    if standard and schedule is not None:
        obj = float(max(a.end for a in schedule.assignments))  # after an exact re-timing
    if status is Status.OPTIMAL and (obj is None or bound is None or abs(obj - bound) >= 1e-6):
        status = Status.FEASIBLE  # the re-timed objective and rounded bound must still meet
        message = "; ".join(x for x in (message, (
            f"not proved optimal: the objective of the re-timed schedule {obj:g} and the rounded bound {bound} "
            "differ" if obj is not None and bound is not None else "not proved optimal: no objective or no bound"
        )) if x)
    if status is Status.INFEASIBLE and user_changed:
        status, bound = Status.UNKNOWN, (float(m.horizon + 1) if standard else None)
        which = "given" if getattr(m, "horizon_given", True) else "internal"
        message = (
            f"infeasible within the {which} horizon {m.horizon}: the model has rows, variables or "
            "bounds that build() did not make, and a horizon is provably safe for the instance alone, "
            "so this is no proof; pass a larger horizon=... to build()"
        )
    elif status is Status.INFEASIBLE and m.horizon < safe_horizon(problem):
        # the proof holds within the given horizon only: every schedule ends after it
        status, bound = Status.UNKNOWN, (float(m.horizon + 1) if standard else None)
        message = (
            f"no schedule within the given horizon {m.horizon}; the instance may still be feasible "
            f"(a provably safe horizon is {safe_horizon(problem)})"
        )
    message = message or {
        Status.OPTIMAL: "",
        Status.FEASIBLE: "time limit reached before optimality was proved",
        Status.INFEASIBLE: "the MILP proved that no schedule satisfies all constraints",
        Status.UNKNOWN: "no schedule found and infeasibility not proved within the time limit",
    }[status]
    metrics: dict[str, Any] = {"binaries": len(m.x) + len(m.y), "ordering_pairs": len(m.y)}
    if not standard:
        metrics["objective_source"] = "custom"
        if maximizing(m):
            metrics["objective_sense"] = "maximize"
        if out.has_solution:
            active = next(m.component_data_objects(pyo.Objective, active=True))
            metrics["custom_objective_on_schedule"] = float(pyo.value(active))
    trace = list(out.points)
    if not trace or trace[-1].objective != obj or trace[-1].bound != bound:
        trace.append(TracePoint(runtime, obj, bound, "final"))
    from robosched.contract import enforce

    return enforce(problem, Result(
        method=METHOD,
        status=status,
        kind="temporal",
        instance=problem.name,
        objective=obj,
        bound=bound,
        runtime_s=runtime,
        schedule=schedule,
        solver_status=out.solver_status,
        message=message,
        trace=tuple(trace),
        metrics=metrics,
    ))


def solve(
    problem: TemporalProblem,
    *,
    time_limit: float = 10.0,
    warm_start: Schedule | None = None,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    solver: str = "highs",
    horizon: int | None = None,
    started: float | None = None,
    **solver_options: Any,
) -> Result:
    """Minimise the makespan with the MILP; ``solver_options`` go to the solver (HiGHS options).

    ``started``: the ``time.perf_counter()`` the time limit counts from, when a caller
    spent part of it already (the ``start_heuristic`` of :func:`robosched.seeded.temporal_milp`,
    the registered ``milp`` method, which seeds this model with another method's schedule).
    """
    t0 = time.perf_counter() if started is None else started
    check_highs_options(solver_options, OWN_OPTIONS, solver)  # before any work
    presolved = presolve_infeasible(problem, METHOD, t0)
    if presolved is not None:
        return presolved
    if horizon is None:
        horizon = heuristic_horizon(problem, warm_start)
    try:
        m = build(problem, horizon, deadline=t0 + time_limit)
    except BuildTimeout as exc:
        return timeout_result(METHOD, "temporal", problem.name, t0, exc)
    warm = warm_start is not None and set_start(m, problem, warm_start)
    t_solver = time.perf_counter()
    result = solve_model(
        m,
        problem,
        time_limit=remaining(time_limit, t0),
        seed=seed,
        threads=threads,
        log=log,
        solver=solver,
        warm=warm,
        **solver_options,
    )
    return with_setup_time(result, t0, t_solver)


__all__ = ["FAMILIES", "build", "extract", "first_of_pair", "repair_times", "set_start", "solve", "solve_model"]
