"""The constraint families of the temporal MILP (:mod:`.temporal`), one function each, and
what they share while building: the STN's windows and the pairs that need ordering binaries.

Kept apart from :mod:`.temporal`'s build, solve and extraction so each family reads on
its own; :data:`FAMILIES` lists them in the order the build adds them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyomo.environ as pyo

from robosched.analysis.temporal import proximity_cliques
from robosched.formulations.deadline import BuildTimeout, Deadline
from robosched.formulations.milp.common import ticking
from robosched.problems.temporal import TemporalProblem
from robosched.stn import STNTimeoutError, TemporalSTN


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
