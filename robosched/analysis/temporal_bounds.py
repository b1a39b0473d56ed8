"""A makespan lower bound for temporal instances of any size, without the full model.

Why: at warehouse scale (1,000-10,000 tasks) the exact model needs most of a minute to
give a bound, and the STN behind :func:`robosched.analysis.temporal.temporal_bounds` is
dense (O(n^2) memory). Each part here is a relaxation that drops most constraints, so
each is a valid lower bound on the optimal makespan, and so is their maximum. Makespans
are integers, so each part is rounded up.

- ``workload_lp``: the assignment LP (each task split over the robots able to do it, each
  robot's load <= C; minimise C), by column generation with HiGHS. Any load price
  ``lam`` on the robots (``lam >= 0``, summing to 1) gives the Lagrangian bound
  ``sum_t min_r lam_r d_tr``, valid by weak duality whatever the LP's state, so the part
  is the best such bound seen when the LP is optimal or the time is up. With the uniform
  price it is the mean shortest work per robot. Releases, waits, proximity and robot
  failures are dropped.
- ``wait_chains``: the longest chain of waits (shortest durations, waits, releases):
  every task finishes no earlier than its chain allows. Robots, proximity and STN
  edges are dropped.
- ``proximity_cliques``: tasks pairwise within the proximity threshold run one at a time,
  so such a clique ends no earlier than its earliest release plus its shortest durations.
  Tasks at one location always form a clique (distance 0); cliques of locations are grown
  greedily over each location's nearest neighbours within the threshold (a KD-tree in the
  problem's metric), and every pair of a clique is checked with the problem's own
  :meth:`~robosched.problems.temporal.Proximity.distance` before it is claimed.

Deadlines do not raise a makespan lower bound (they only cut schedules off), so none
is derived from them.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import csc_array
from scipy.spatial import cKDTree

from robosched.analysis.temporal import _chains
from robosched.problems.temporal import TemporalProblem

NEAREST = 32  # neighbours of a location searched when growing its clique
NEW_COLUMNS = 4  # columns added per task with a negative reduced cost, per round
EPS = 1e-6  # below this a float is taken as the integer under it (rounding up stays valid)
_P = {"manhattan": 1, "euclidean": 2, "chebyshev": np.inf}


@dataclass(frozen=True)
class TemporalBound:
    """A valid lower bound on the optimal makespan (``value``) and the parts it is the maximum of."""

    value: float
    parts: dict[str, float] = field(default_factory=dict)


def makespan_lower_bound(problem: TemporalProblem, *, time_limit: float = 10.0) -> TemporalBound:
    """The best of the module's cheap lower bounds on ``problem``'s optimal makespan.

    Parameters
    ----------
    problem : TemporalProblem
        Any temporal instance (the bound holds whether or not it is feasible: if it is
        not, there is no makespan to bound).
    time_limit : float
        Seconds for the assignment LP (the other parts take a fraction of a second at
        10,000 tasks); past it the LP's best Lagrangian bound so far is used.

    Returns
    -------
    TemporalBound
        ``value``: the maximum of ``parts`` ("workload_lp", "wait_chains",
        "proximity_cliques"), each an integer-valued float.
    """
    t0 = time.perf_counter()
    durations = duration_matrix(problem)
    parts = {
        "wait_chains": float(chain_bound(problem)),
        "proximity_cliques": float(clique_bound(problem, durations.min(axis=1))),
    }
    parts["workload_lp"] = float(workload_lp_bound(durations, deadline=t0 + time_limit))
    return TemporalBound(value=max(parts.values()), parts=parts)


def duration_matrix(problem: TemporalProblem) -> np.ndarray:
    """Durations by (task, robot) in the problem's order; ``inf`` where the robot cannot do the task."""
    col = {r: j for j, r in enumerate(problem.robots)}
    out = np.full((len(problem.tasks), len(problem.robots)), np.inf)
    for i, t in enumerate(problem.tasks):
        cols = [col[r] for r in t.durations]
        out[i, cols] = list(t.durations.values())
    return out


def ceil_int(value: float) -> int:
    """``value`` rounded up to an integer, forgiving float noise just above one."""
    return math.ceil(value - EPS)


def chain_bound(problem: TemporalProblem) -> int:
    """The latest earliest finish through chains of waits and releases."""
    _order, finish, _via = _chains(problem)
    return max(finish.values())


def lagrangian_bound(durations: np.ndarray, lam: np.ndarray) -> float:
    """``sum_t min_r lam_r d_tr`` for a load price ``lam`` (normalised to sum 1): a lower
    bound on the assignment LP, hence on the makespan."""
    lam = np.maximum(lam, 0.0)
    lam = lam / lam.sum() if lam.sum() > 0 else np.full(len(lam), 1.0 / len(lam))
    return float(priced(durations, lam).min(axis=1).sum())


def priced(durations: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """``lam_r d_tr``, ``inf`` where the robot cannot do the task (whatever its price)."""
    finite = np.isfinite(durations)
    return np.where(finite, np.where(finite, durations, 0.0) * lam[None, :], np.inf)


def workload_lp_bound(durations: np.ndarray, *, deadline: float) -> int:
    """The assignment LP's bound by column generation (see the module docstring), and at
    least the longest shortest duration (a task runs whole on one robot)."""
    n, m = durations.shape
    best = max(lagrangian_bound(durations, np.ones(m)), float(durations.min(axis=1).max()))
    upper = greedy_max_load(durations)  # an assignment: the LP is at most its largest load
    if ceil_int(best) >= upper:
        return ceil_int(best)  # rounded up, no LP can give more (the common case of symmetric robots)
    # start from each task's NEW_COLUMNS shortest robots, ties rotated by task so that the
    # first master spreads the load (the first k robots for every task would make it
    # lopsided and its prices useless); later rounds add the columns priced out
    k = min(NEW_COLUMNS, m)
    rotate = ((np.arange(m)[None, :] - np.arange(n)[:, None]) % m) / (2.0 * m)
    first = np.argpartition(durations + rotate, k - 1, axis=1)[:, :k]
    tasks, robots = np.repeat(np.arange(n), k), first.ravel()
    keep = np.isfinite(durations[tasks, robots])
    tasks, robots = tasks[keep], robots[keep]
    while time.perf_counter() < deadline:
        lam, u = _restricted_lp(durations, tasks, robots, n, m, deadline)
        if lam is None:
            break
        best = max(best, lagrangian_bound(durations, lam))
        if ceil_int(best) >= min(upper, ceil_int(float(u.sum()))):
            break  # the master's value bounds the full LP's from above: rounding up, nothing left to gain
        reduced = priced(durations, lam) - u[:, None]
        reduced[tasks, robots] = np.inf  # already in the master
        worst = np.argpartition(reduced, k - 1, axis=1)[:, :k]
        add_t = np.repeat(np.arange(n), k)
        add_r = worst.ravel()
        negative = reduced[add_t, add_r] < -1e-9
        if not negative.any():
            break  # the restricted LP is the full LP's optimum
        tasks = np.concatenate([tasks, add_t[negative]])
        robots = np.concatenate([robots, add_r[negative]])
    return ceil_int(best)


def greedy_max_load(durations: np.ndarray) -> float:
    """The largest robot load of a greedy assignment (longest tasks first), the better of
    two rules: the least loaded robot among those where the task is shortest, and the
    robot where it would end soonest. Any assignment's largest load bounds the LP above."""
    m = durations.shape[1]
    shortest = durations.min(axis=1)
    out = np.inf
    for on_shortest in (True, False):
        load = np.zeros(m)
        for t in np.argsort(-shortest, kind="stable").tolist():
            row = durations[t]
            end = np.where(row == shortest[t], load, np.inf) if on_shortest else load + row
            r = int(np.argmin(end))
            load[r] += row[r]
        out = min(out, float(load.max()))
    return out


def _restricted_lp(
    durations: np.ndarray, tasks: np.ndarray, robots: np.ndarray, n: int, m: int, deadline: float
) -> tuple[np.ndarray | None, np.ndarray]:
    """Solve the LP over the columns (tasks[i], robots[i]) and C (the last variable);
    return the robots' load prices and the tasks' duals (``None`` when HiGHS gives none)."""
    c = len(tasks)
    cols = np.arange(c)
    a_eq = csc_array((np.ones(c), (tasks, cols)), shape=(n, c + 1))
    a_ub = csc_array(
        (np.concatenate([durations[tasks, robots], -np.ones(m)]),
         (np.concatenate([robots, np.arange(m)]), np.concatenate([cols, np.full(m, c)]))),
        shape=(m, c + 1),
    )
    cost = np.zeros(c + 1)
    cost[c] = 1.0
    bounds = [(0, None)] * c + [(None, None)]
    left = max(0.1, deadline - time.perf_counter())
    res = linprog(cost, A_ub=a_ub, b_ub=np.zeros(m), A_eq=a_eq, b_eq=np.ones(n), bounds=bounds,
                  method="highs", options={"time_limit": left})
    if res.status != 0 or res.ineqlin is None:
        return None, np.zeros(n)
    return -np.asarray(res.ineqlin.marginals), np.asarray(res.eqlin.marginals)


def clique_bound(problem: TemporalProblem, shortest: np.ndarray) -> int:
    """The heaviest proximity clique found: earliest release plus shortest durations."""
    prox = problem.proximity
    located = [i for i, t in enumerate(problem.tasks) if t.location is not None]
    if prox is None or not located:
        return 0
    xy = np.array([problem.tasks[i].location for i in located], dtype=np.float64)
    places, where = np.unique(xy, axis=0, return_inverse=True)
    where = where.ravel()
    weight = np.bincount(where, weights=shortest[located], minlength=len(places))
    release = np.full(len(places), np.inf)
    np.minimum.at(release, where, [problem.tasks[i].release or 0 for i in located])
    near = _near_places(prox, places)
    best = float((weight + release).max())
    for a in np.argsort(-weight).tolist():
        clique = [a]
        for b in sorted(near[a], key=lambda b: -weight[b]):
            if all(b in near[c] for c in clique):
                clique.append(b)
        best = max(best, float(weight[clique].sum() + release[clique].min()))
    return ceil_int(best)


def _near_places(prox: object, places: np.ndarray) -> list[set[int]]:
    """Each place's other places within the threshold, among its NEAREST nearest, each
    pair checked with the problem's own distance (the KD-tree only proposes them)."""
    from robosched.problems.temporal import Proximity

    assert isinstance(prox, Proximity)
    near: list[set[int]] = [set() for _ in range(len(places))]
    if len(places) < 2:
        return near
    tree = cKDTree(places)
    radius = prox.threshold * (1 + 1e-9) + 1e-12  # the tree's float error may not hide a pair
    k = min(NEAREST + 1, len(places))
    _dist, idx = tree.query(places, k=k, p=_P[prox.metric], distance_upper_bound=radius)
    pts = [tuple(p) for p in places.tolist()]
    for a, row in enumerate(idx.tolist()):
        for b in row:
            if b < len(places) and b != a and b not in near[a] and prox.distance(pts[a], pts[b]) <= prox.threshold:
                near[a].add(b)
                near[b].add(a)
    return near


__all__ = [
    "TemporalBound",
    "chain_bound",
    "clique_bound",
    "duration_matrix",
    "lagrangian_bound",
    "makespan_lower_bound",
    "workload_lp_bound",
]
