"""A lower bound on a coalition instance's optimum at fleet scale, all teams implicit.

The exact models' bounds need every minimal team as a variable, which fleets of 100-200
robots with teams of 3-4 cannot list (one task may have hundreds of thousands). This
bound never lists a team: per task it needs only, for each team size s, the least excess
payload e_t(s) of any covering team of exactly s robots, which a subset-sum dynamic
programme over the robots gives (:func:`team_table`). From that table:

* ``resource_cost``: the sum over tasks of min_s e_t(s). Without failures this is the
  optimum itself (the cheapest teams, one task after another, is a schedule).
* makespan, the largest of (all integral, since durations and releases are):

  - ``critical_path``: the longest chain of releases, precedence and durations;
  - ``workload``: every task occupies at least its least team size s_t robots for its
    duration; the robots' capacity up to M, sum_r min(M, fail_r), must hold that work;
  - ``release_workload`` / ``tail_workload``: the same for the tasks that cannot start
    before a time rho (their earliest start) in [rho, M], and for those whose chain of
    successors lasts at least q, in [0, M - q].

* ``weighted`` (makespan + w resource_cost): the workload LP, in HiGHS, choosing a
  fraction of each team size per task (identical tasks aggregated) to trade excess
  payload against work, with M at least the makespan bound and the capacity lines of
  the workload parts; at least makespan bound + w * resource-cost bound, and rounded up to
  the objective's lattice (:func:`robosched.analysis.coalition.objective_scale`).

A robot failing at f cannot take part in a task whose earliest finish is after f, so
each task's table is built over the robots that last until then (a relaxation when a
task has none: then over all robots). Cost: one dynamic programme per (needed
capabilities, set of lasting robots), over (team size, capabilities covered, payload
reached) as Python big-integer bitsets, O(robots x max_team_size x 2^|capabilities|)
shifts of about max_team_size x 20 bits at the presets; a payload sum too wide for
bitsets (:data:`MAX_PAYLOAD_BITS`) falls back to a payload-only team size with e = 0.
"""

from __future__ import annotations

import math
import time
from bisect import bisect_left
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from robosched.analysis.coalition import earliest_starts, failure_times, objective_scale
from robosched.problems.coalition import CoalitionProblem, CoalitionRobot
from robosched.problems.common import topological_order

#: The widest payload sum (bits) the subset-sum tables handle; wider falls back.
MAX_PAYLOAD_BITS = 1 << 16
#: Capabilities one task may need before its table drops them (2^k states per size).
MAX_CAP_BITS = 8
#: Thresholds (earliest starts, tails) the release/tail workload parts and the LP try.
MAX_THRESHOLDS = 40
LP_SAFETY = 1e-6  # relative slack taken off the LP's optimum (HiGHS's tolerances are 1e-7)


@dataclass(frozen=True)
class CoalitionBound:
    """``value``: a valid lower bound on the optimum of the problem's own objective;
    ``parts``: the pieces it was built from (see the module docstring)."""

    value: float
    parts: dict[str, float] = field(default_factory=dict)


def objective_lower_bound(problem: CoalitionProblem, *, time_limit: float = 10.0) -> CoalitionBound:
    """A lower bound on the optimal value of ``problem``'s objective, never listing a team.

    Parameters
    ----------
    problem : a coalition instance (any size, any objective, failures allowed).
    time_limit : seconds for the whole bound; the LP (weighted objective only) gets what
        the tables left, and is skipped when none is left (the bound stays valid, weaker).

    Returns
    -------
    CoalitionBound : ``value`` for the objective, ``parts`` by name (module docstring).
    """
    clock = time.perf_counter()
    est = earliest_starts(problem)
    table = team_table(problem, est)
    parts: dict[str, float] = {}
    rc = float(sum(min(row) for row in table.values()))
    parts["resource_cost"] = rc
    makespan_parts, lines = makespan_bounds(problem, est, table)
    parts |= makespan_parts
    ms = max(makespan_parts.values())
    parts["makespan"] = ms
    scale = objective_scale(problem)
    if problem.objective == "makespan":
        value = ms
    elif problem.objective == "resource_cost":
        value = rc
    else:
        w = scale.rc / scale.divisor
        value = ms + w * rc
        left = time_limit - (time.perf_counter() - clock)
        if w > 0 and left > 0.05:
            lp = workload_lp(problem, table, lines, ms, w, time_limit=left)
            if lp is not None:
                parts["lp"] = lp
                value = max(value, lp)
        value = math.ceil(value * scale.divisor - 1e-9) / scale.divisor  # objectives lie on this lattice
    parts["seconds"] = time.perf_counter() - clock
    return CoalitionBound(float(value), parts)


# ---------------------------------------------------------------------- team table
def team_table(problem: CoalitionProblem, est: dict[str, int] | None = None) -> dict[str, list[float]]:
    """Per task, ``row[s - 1]``: the least excess payload of a covering team of exactly s
    robots (``inf`` when none), s = 1..max_team_size, over the robots that last until the
    task's earliest finish (module docstring). Tasks with one requirement share a row."""
    est = earliest_starts(problem) if est is None else est
    m = min(problem.max_team_size, len(problem.robots))
    fail = failure_times(problem)
    times = sorted(set(fail.values()))
    cap_bit = {c: 1 << i for i, c in enumerate(problem.capabilities)}
    tables: dict[tuple[int, int], tuple[list[CoalitionRobot], dict[tuple[int, int], int] | None]] = {}
    rows: dict[tuple[int, int, int], list[float]] = {}
    out: dict[str, list[float]] = {}
    for t in problem.tasks:
        need = sum(cap_bit[c] for c in t.capabilities)
        finish = est[t.id] + t.duration
        cut = bisect_left(times, finish)  # the robots that last: those failing at times[cut] or later, or never
        if (need, cut) not in tables:
            lasting = [r for r in problem.robots if fail.get(r.id, math.inf) >= finish]
            tables[(need, cut)] = (lasting, _subset_sums(lasting, need, cap_bit, m))
        lasting, reach = tables[(need, cut)]
        row_key = (need, cut, t.payload)
        if row_key not in rows:
            row = _row(reach, lasting, need, cap_bit, t.payload, m)
            if min(row) == math.inf:  # no team lasts (an infeasible instance): relax to every robot
                every = tables.setdefault((need, -1), (list(problem.robots), _subset_sums(problem.robots, need, cap_bit, m)))
                row = _row(every[1], every[0], need, cap_bit, t.payload, m)
            rows[row_key] = row
        out[t.id] = rows[row_key]
    return out


def _project(robot_caps: frozenset[str], need: int, cap_bit: dict[str, int]) -> int:
    """The robot's capabilities among those needed, as bits 0..k-1 of the needed ones."""
    bits = [b for b in sorted(cap_bit.values()) if need & b]
    if len(bits) > MAX_CAP_BITS:
        return 0
    own = sum(cap_bit[c] for c in robot_caps)
    return sum(1 << i for i, b in enumerate(bits) if own & b)


def _subset_sums(
    robots: Sequence[CoalitionRobot], need: int, cap_bit: dict[str, int], m: int
) -> dict[tuple[int, int], int] | None:
    """``reach[(s, mask)]``: a bitset of the payload sums of teams of exactly s robots
    whose needed capabilities are ``mask``; ``None`` when the sums are too wide."""
    width = sum(sorted((r.payload for r in robots), reverse=True)[:m])
    if width > MAX_PAYLOAD_BITS:
        return None
    reach: dict[tuple[int, int], int] = {(0, 0): 1}
    for r in robots:
        own = _project(r.capabilities, need, cap_bit)
        for s in range(m - 1, -1, -1):
            for (size, mask), bits in [kv for kv in reach.items() if kv[0][0] == s]:
                key = (size + 1, mask | own)
                reach[key] = reach.get(key, 0) | (bits << r.payload)
    return reach


def _row(
    reach: dict[tuple[int, int], int] | None,
    robots: Sequence[CoalitionRobot],
    need: int,
    cap_bit: dict[str, int],
    payload: int,
    m: int,
) -> list[float]:
    """The least excess per exact team size (see :func:`team_table`) from the bitsets, or,
    without them, 0 from the payload-only least size on (capabilities dropped)."""
    k_bits = sum(1 for b in cap_bit.values() if need & b)
    if reach is None or k_bits > MAX_CAP_BITS:
        top = np.cumsum(sorted((r.payload for r in robots), reverse=True)[:m])
        least = int(np.searchsorted(top, payload)) + 1 if len(top) else m + 1
        return [0.0 if s >= least else math.inf for s in range(1, m + 1)]
    full = (1 << k_bits) - 1
    row = []
    for s in range(1, m + 1):
        bits = reach.get((s, full), 0) >> payload
        row.append(float((bits & -bits).bit_length() - 1) if bits else math.inf)
    return row


# ---------------------------------------------------------------------- makespan
def _capacity(fail_sorted: np.ndarray, n_robots: int, start: float, end: float) -> float:
    """Robot-time available in [start, end]: sum_r max(0, min(end, fail_r) - start)."""
    if end <= start:
        return 0.0
    alive_to = np.minimum(fail_sorted, end) - start
    return float(np.clip(alive_to, 0, None).sum()) + (n_robots - len(fail_sorted)) * (end - start)


def _least_end(fail_sorted: np.ndarray, n_robots: int, start: int, work: float) -> int:
    """The least integer M with capacity in [start, M] >= work (binary search; capacity
    grows with M). ``start`` when there is no work."""
    if work <= 0:
        return start
    lo, hi = start, start + 1
    while _capacity(fail_sorted, n_robots, start, hi) < work:
        if hi - start > 1 << 40:  # the robots all fail before the work fits: nothing larger helps
            return hi
        lo, hi = hi, start + 2 * (hi - start)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if _capacity(fail_sorted, n_robots, start, mid) >= work else (mid, hi)
    return hi


def tails(problem: CoalitionProblem) -> dict[str, int]:
    """The longest chain of successors' durations after each task ends (0 for a sink)."""
    succ: dict[str, list[str]] = defaultdict(list)
    for a, b in problem.precedence:
        succ[a].append(b)
    out: dict[str, int] = {}
    for tid in reversed(topological_order([t.id for t in problem.tasks], problem.precedence)):
        out[tid] = max((out[n] + problem.task(n).duration for n in succ[tid]), default=0)
    return out


def _thresholds(values: list[int]) -> list[int]:
    """At most :data:`MAX_THRESHOLDS` distinct values, spread by quantile (0 first)."""
    distinct = sorted(set(values))
    if len(distinct) <= MAX_THRESHOLDS:
        return distinct
    picks = np.linspace(0, len(distinct) - 1, MAX_THRESHOLDS).round().astype(int)
    return sorted({distinct[int(i)] for i in picks})


def makespan_bounds(
    problem: CoalitionProblem, est: dict[str, int], table: dict[str, list[float]]
) -> tuple[dict[str, float], list[tuple[int, int, int]]]:
    """The makespan parts (module docstring) and the thresholds the LP reuses:
    ``(rho, q, ...)`` pairs as ``(kind, threshold, 0)`` rows (kind 0: release, 1: tail)."""
    fail = np.array(sorted(failure_times(problem).values()), dtype=float)
    n = len(problem.robots)
    tail = tails(problem)
    least = {tid: next(s for s, e in enumerate(row, 1) if e < math.inf) for tid, row in table.items()}
    work = {t.id: t.duration * least[t.id] for t in problem.tasks}
    parts = {"critical_path": float(max(est[t.id] + t.duration + tail[t.id] for t in problem.tasks))}
    parts["workload"] = float(_least_end(fail, n, 0, sum(work.values())))
    best_release = 0
    for rho in _thresholds([est[t.id] for t in problem.tasks]):
        w = sum(v for tid, v in work.items() if est[tid] >= rho)
        best_release = max(best_release, _least_end(fail, n, rho, w))
    parts["release_workload"] = float(best_release)
    best_tail = 0
    for q in _thresholds(list(tail.values())):
        w = sum(v for tid, v in work.items() if tail[tid] >= q)
        best_tail = max(best_tail, _least_end(fail, n, 0, w) + q)
    parts["tail_workload"] = float(best_tail)
    lines = [(0, rho, 0) for rho in _thresholds([est[t.id] for t in problem.tasks])]
    lines += [(1, q, 0) for q in _thresholds(list(tail.values())) if q > 0]
    return parts, lines


# ---------------------------------------------------------------------- LP
def workload_lp(
    problem: CoalitionProblem,
    table: dict[str, list[float]],
    lines: list[tuple[int, int, int]],
    makespan_lb: float,
    weight: float,
    *,
    time_limit: float,
) -> float | None:
    """min M + weight * sum excess over fractional team sizes (module docstring), or
    ``None`` when HiGHS does not finish. Capacity with failures enters as its tangent
    lines (the capacity is concave in M), so every constraint is implied by any schedule."""
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix

    est = earliest_starts(problem)
    tail = tails(problem)
    groups: Counter[tuple[int, tuple[float, ...], tuple[bool, ...]]] = Counter()
    for t in problem.tasks:
        flags = tuple(est[t.id] >= th if kind == 0 else tail[t.id] >= th for kind, th, _ in lines)
        groups[(t.duration, tuple(table[t.id]), flags)] += 1
    cols: list[tuple[int, int, float, float]] = []  # (group, size, cost, work) per variable
    keys = list(groups)
    for g, (d, row, _flags) in enumerate(keys):
        cols += [(g, s, e, float(d * s)) for s, e in enumerate(row, 1) if e < math.inf]
    nv = len(cols) + 1  # the last variable is M
    c = np.array([weight * e for _, _, e, _ in cols] + [1.0])
    a_eq = coo_matrix(([1.0] * len(cols), ([g for g, *_ in cols], list(range(len(cols))))), shape=(len(keys), nv))
    b_eq = np.array([float(groups[k]) for k in keys])
    fail = sorted(failure_times(problem).values())
    taus = [-math.inf, *_thresholds([int(f) for f in fail])]  # tangent lines at a spread of failure times
    n = len(problem.robots)
    data, rows_i, cols_j, b_ub = [], [], [], []
    for li, (kind, th, _) in enumerate([(0, 0, 0), *lines]):
        inside = [j for j, col in enumerate(cols) if li == 0 or keys[col[0]][2][li - 1]]
        start, shift = (th, 0) if kind == 0 else (0, th)
        # capacity in [start, M - shift] <= sum_{f_r <= tau} max(0, f_r - start) + #{f_r > tau} (M - shift - start)
        for tau in taus:
            done = [f for f in fail if f <= tau]
            lasting = n - len(done)
            i = len(b_ub)
            data += [cols[j][3] for j in inside] + [-float(lasting)]
            rows_i += [i] * (len(inside) + 1)
            cols_j += [*inside, nv - 1]
            b_ub.append(sum(max(0.0, f - start) for f in done) - lasting * (shift + start))
    a_ub = coo_matrix((data, (rows_i, cols_j)), shape=(len(b_ub), nv)).tocsr()
    bounds = [(0, None)] * len(cols) + [(makespan_lb, None)]
    res = linprog(
        c, A_ub=a_ub, b_ub=np.array(b_ub), A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs",
        options={"time_limit": max(0.05, time_limit)},
    )
    if res.status != 0:
        return None
    return float(res.fun) - LP_SAFETY * max(1.0, abs(float(res.fun)))


__all__ = ["CoalitionBound", "makespan_bounds", "objective_lower_bound", "tails", "team_table", "workload_lp"]
