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
  - ``payload_workload``: the same in payload: a task's team carries at least its payload
    plus its least excess for its duration, against sum_r payload_r min(M, fail_r);
  - windows (``release_``, ``tail_``, ``window_`` prefixes): the tasks that cannot start
    before rho (their earliest start) and whose successors last at least q run inside
    [rho, M - q], so each capacity there holds their work;
  - ``lp`` (also for ``weighted``): the workload LP below, for the objective.

* ``weighted`` (makespan + w resource_cost), and ``makespan`` through ``lp``: the workload
  LP, in HiGHS, choosing a fraction of each team size per task (identical tasks one
  group) to trade excess payload against work, under the count and payload capacities of
  the windows that bound the makespan most, with M at least the makespan bound; at least
  makespan bound + w * resource-cost bound, and rounded up to the objective's lattice
  (:func:`robosched.analysis.coalition.objective_scale`).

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
    need = demand(problem, est, table)
    makespan_parts, windows = makespan_bounds(need)
    parts |= makespan_parts
    ms = max(makespan_parts.values())
    parts["makespan"] = ms
    scale = objective_scale(problem)
    if problem.objective == "resource_cost":
        value = rc
    else:
        w = scale.rc / scale.divisor  # 0 for makespan
        value = ms + w * rc
        left = time_limit - (time.perf_counter() - clock)
        if left > 0.05:
            lp = workload_lp(problem, table, need, windows, ms, w, time_limit=left)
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
@dataclass(frozen=True)
class Demand:
    """What the tasks ask of the fleet, for the workload parts and the LP: per task its
    earliest start, its tail, and per resource (robot count, payload) its least demand
    (duration x least team size; duration x (payload + least excess)); per robot its
    failure time (``inf``: never) and per resource its weight (1; its payload)."""

    dur: np.ndarray
    est: np.ndarray
    tail: np.ndarray
    need: dict[str, np.ndarray]
    fail: np.ndarray
    weight: dict[str, np.ndarray]


def demand(problem: CoalitionProblem, est: dict[str, int], table: dict[str, list[float]]) -> Demand:
    """The :class:`Demand` of ``problem`` (tasks and robots in the problem's order)."""
    tail = tails(problem)
    ids = [t.id for t in problem.tasks]
    dur = np.array([t.duration for t in problem.tasks], dtype=float)
    least = np.array([next(s for s, e in enumerate(table[i], 1) if e < math.inf) for i in ids], dtype=float)
    excess = np.array([min(table[i]) for i in ids], dtype=float)
    payload = np.array([t.payload for t in problem.tasks], dtype=float)
    fail = failure_times(problem)
    return Demand(
        dur=dur,
        est=np.array([est[i] for i in ids], dtype=float),
        tail=np.array([tail[i] for i in ids], dtype=float),
        need={"count": dur * least, "payload": dur * (payload + excess)},
        fail=np.array([fail.get(r.id, math.inf) for r in problem.robots], dtype=float),
        weight={"count": np.ones(len(problem.robots)), "payload": np.array([float(r.payload) for r in problem.robots])},
    )


def _capacity(fail: np.ndarray, weight: np.ndarray, start: float, end: float) -> float:
    """Weighted robot-time in [start, end]: sum_r weight_r max(0, min(end, fail_r) - start)."""
    if end <= start:
        return 0.0
    return float((weight * np.clip(np.minimum(fail, end) - start, 0, None)).sum())


def _least_end(fail: np.ndarray, weight: np.ndarray, start: float, work: float) -> float:
    """The least integer M >= start with capacity in [start, M] >= work (closed form without
    failures, else a binary search: capacity grows with M); ``inf`` if it never fits."""
    if work <= 0:
        return start
    finite = np.isfinite(fail)
    if not finite.any():
        total = float(weight.sum())
        return start + math.ceil(work / total - 1e-9) if total > 0 else math.inf
    if float(weight[~finite].sum()) <= 0 and _capacity(fail, weight, start, float(fail[finite].max())) < work:
        return math.inf  # the robots that carry weight all fail before the work fits
    lo, hi = start, start + 1
    while _capacity(fail, weight, start, hi) < work:
        lo, hi = hi, start + 2 * (hi - start)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if _capacity(fail, weight, start, mid) >= work else (mid, hi)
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


def _thresholds(values: np.ndarray) -> list[float]:
    """At most :data:`MAX_THRESHOLDS` distinct values, spread by quantile (the least first)."""
    distinct = np.unique(values)
    if len(distinct) <= MAX_THRESHOLDS:
        return [float(v) for v in distinct]
    picks = np.linspace(0, len(distinct) - 1, MAX_THRESHOLDS).round().astype(int)
    return sorted({float(distinct[i]) for i in picks})


def makespan_bounds(d: Demand) -> tuple[dict[str, float], list[tuple[float, float]]]:
    """The makespan parts (module docstring) and the windows the LP reuses.

    A window (rho, q): the tasks that cannot start before rho and whose successors last at
    least q run inside [rho, M - q], so each resource's capacity there holds their demand;
    (0, 0) is the plain workload. Returns the parts by name and the windows that bound the
    makespan most (at most :data:`MAX_THRESHOLDS`), for the LP's constraints."""
    parts = {"critical_path": float((d.est + d.dur + d.tail).max())}
    first = float(d.est.min())
    windows: list[tuple[float, float, float]] = []
    for rho in _thresholds(d.est):
        for q in _thresholds(d.tail):
            inside = (d.est >= rho) & (d.tail >= q)
            if not inside.any():
                continue
            name = ("workload", "tail_workload", "release_workload", "window_workload")[2 * (rho > first) + (q > 0)]
            for res in ("count", "payload"):
                value = q + _least_end(d.fail, d.weight[res], rho, float(d.need[res][inside].sum()))
                if value == math.inf:  # no capacity ever holds it (an infeasible instance): no part
                    continue
                windows.append((value, rho, q))
                key = name if res == "count" else f"payload_{name}"
                parts[key] = max(parts.get(key, 0.0), value)
    windows.sort(reverse=True)
    return parts, list(dict.fromkeys((rho, q) for _, rho, q in windows))[:MAX_THRESHOLDS]


# ---------------------------------------------------------------------- LP
def workload_lp(
    problem: CoalitionProblem,
    table: dict[str, list[float]],
    d: Demand,
    windows: list[tuple[float, float]],
    makespan_lb: float,
    weight: float,
    *,
    time_limit: float,
) -> float | None:
    """min M + weight * sum excess over fractional team sizes (module docstring), or
    ``None`` when HiGHS does not finish. Per window and resource, the capacity (concave in
    M) enters as tangent lines at a spread of failure times, so every constraint is implied
    by any schedule; identical tasks are one group (the LP is symmetric in them)."""
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix

    windows = list(dict.fromkeys([(float(d.est.min()), 0.0), *windows]))
    groups: Counter[tuple[float, float, tuple[float, ...], tuple[bool, ...]]] = Counter()
    for i, t in enumerate(problem.tasks):
        flags = tuple(bool(d.est[i] >= rho and d.tail[i] >= q) for rho, q in windows)
        groups[(float(t.duration), float(t.payload), tuple(table[t.id]), flags)] += 1
    keys = list(groups)
    # one variable per (group, team size): (group, cost, count demand, payload demand)
    cols = [(g, e, dur * s, dur * (pay + e)) for g, (dur, pay, row, _f) in enumerate(keys)
            for s, e in enumerate(row, 1) if e < math.inf]
    nv = len(cols) + 1  # the last variable is M
    a_eq = coo_matrix(([1.0] * len(cols), ([c[0] for c in cols], list(range(len(cols))))), shape=(len(keys), nv))
    taus = [-math.inf, *_thresholds(d.fail[np.isfinite(d.fail)])] if np.isfinite(d.fail).any() else [-math.inf]
    data: list[float] = []
    rows_i: list[int] = []
    cols_j: list[int] = []
    b_ub: list[float] = []
    for wi, (rho, q) in enumerate(windows):
        inside = [j for j, c in enumerate(cols) if keys[c[0]][3][wi]]
        for res, at in (("count", 2), ("payload", 3)):
            w = d.weight[res]
            for tau in taus:
                done = d.fail <= tau  # capacity <= sum_done w max(0, f - rho) + sum_rest w (M - q - rho)
                rest = float(w[~done].sum())
                data += [cols[j][at] for j in inside] + [-rest]
                rows_i += [len(b_ub)] * (len(inside) + 1)
                cols_j += [*inside, nv - 1]
                b_ub.append(float((w[done] * np.clip(d.fail[done] - rho, 0, None)).sum()) - rest * (q + rho))
    a_ub = coo_matrix((data, (rows_i, cols_j)), shape=(len(b_ub), nv)).tocsr()
    res = linprog(
        np.array([weight * c[1] for c in cols] + [1.0]), A_ub=a_ub, b_ub=np.array(b_ub), A_eq=a_eq,
        b_eq=np.array([float(groups[k]) for k in keys]), bounds=[(0, None)] * len(cols) + [(makespan_lb, None)],
        method="highs", options={"time_limit": max(0.05, time_limit)},
    )
    if res.status != 0:
        return None
    return float(res.fun) - LP_SAFETY * max(1.0, abs(float(res.fun)))


__all__ = ["CoalitionBound", "makespan_bounds", "objective_lower_bound", "tails", "team_table", "workload_lp"]
