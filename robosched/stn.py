"""The simple temporal network (STN) of a temporal problem, as an all-pairs distance matrix.

Why: heuristics, learned policies and the exact models all need to ask "how early can this
task start?" and "is this partial schedule still consistent?" quickly and the same way.
The STN answers both. Its events are the time ``origin`` (time 0) and each task's
``T:start`` and ``T:finish``. An edge ``u -> v`` with weight ``w`` encodes
``X_v - X_u <= w``; the network is consistent iff the distance graph has no negative cycle,
and then ``D[u, v]`` (shortest path) is the tightest implied bound on ``X_v - X_u``:

* earliest time of ``e`` = ``-D[e, origin]``, latest time = ``D[origin, e]``;
* adding ``X_v - X_u <= b`` keeps consistency iff ``D[v, u] + b >= 0``, and the new matrix
  is ``min(D, D[:, u] + b + D[v, :])`` (an O(n^2) numpy update, :meth:`add_constraint`).

Edges built by :meth:`TemporalSTN.from_problem`:

* duration: ``f - s == d`` when the task is assigned to a robot with duration ``d``, else
  ``min_r d_r <= f - s <= max_r d_r`` over its eligible robots;
* wait ``Wait(first, second, w)``: ``s_second - f_first >= w``;
* release ``r``: ``s >= r``; deadline ``d``: ``f <= d``; every start ``s >= 0``;
* the problem's general STN edges, verbatim.

Robots' one-task-at-a-time and proximity are *not* STN constraints (they are disjunctions);
callers add the ordering they choose with :meth:`add_precedence`.

Example::

    stn = TemporalSTN.from_problem(problem)
    if not stn.is_consistent():
        print(stn.negative_cycle())        # e.g. ['wait 3->5 >= 4', 'deadline of 5 <= 12', ...]
    stn.earliest("3:start"), stn.latest("3:finish")
    ok = stn.add_precedence("3", "5")      # 5 starts after 3 finishes; False if impossible
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from robosched.errors import InputError
from robosched.problems.temporal import ORIGIN, Event, TemporalProblem

if TYPE_CHECKING:
    from scipy.sparse import csr_matrix

INF = np.inf
EventLike = str | Event


class InconsistentSTNError(ValueError):
    """Asked for times of an STN that has no solution (see :meth:`TemporalSTN.negative_cycle`)."""


class STNTimeoutError(TimeoutError):
    """The all-pairs computation passed the caller's deadline (nothing is known yet)."""


#: matrix entries computed between two deadline checks (Dijkstra runs of ``DIJKSTRA_WORK // n`` sources)
DIJKSTRA_WORK = 1 << 20


@dataclass(frozen=True, slots=True)
class Edge:
    """``X_target - X_source <= weight``, with the human-readable constraint it came from."""

    source: int
    target: int
    weight: float
    label: str


def _event_name(e: EventLike) -> str:
    return str(e)


class EventNetwork:
    """The events of an STN by name and index, and its consistency flag: what the dense
    :class:`TemporalSTN` and the sparse :class:`robosched.stn_sparse.SparseSTN` share."""

    events: list[str]
    index: dict[str, int]
    _consistent: bool | None

    def _set_events(self, events: Iterable[str]) -> None:
        self.events = list(events)
        if not self.events or self.events[0] != ORIGIN:
            raise ValueError("the first event must be 'origin'")
        self.index = {e: i for i, e in enumerate(self.events)}
        if len(self.index) != len(self.events):
            raise ValueError("duplicate event names")

    def _i(self, event: EventLike) -> int:
        name = _event_name(event)
        try:
            return self.index[name]
        except KeyError:
            raise InputError("event", f"unknown event {name!r} (expected 'origin', 'T:start' or 'T:finish')") from None

    def is_consistent(self) -> bool:
        """True iff some assignment of times satisfies every edge."""
        return bool(self._consistent)


class TemporalSTN(EventNetwork):
    """An STN over ``origin`` and the start/finish events of a problem's tasks.

    Build with :meth:`from_problem` (or the constructor with explicit events and edges).
    The all-pairs matrix is computed once; :meth:`add_constraint` updates it incrementally.
    """

    def __init__(self, events: Iterable[str], edges: Iterable[Edge] = (), deadline: float | None = None) -> None:
        self._set_events(events)
        self.edges: list[Edge] = list(edges)
        self._dist: np.ndarray | None = None
        self._consistent: bool | None = None
        self._recompute(deadline)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_problem(
        cls,
        problem: TemporalProblem,
        assignment: Mapping[str, str] | None = None,
        deadline: float | None = None,
    ) -> TemporalSTN:
        """The STN of ``problem``; tasks in ``assignment`` get their robot's exact duration.

        ``deadline`` (a :func:`time.perf_counter` value): raise :class:`STNTimeoutError`
        once it has passed during the all-pairs computation (23 s at 5000 tasks).

        Unassigned tasks get the ``[min, max]`` duration bounds over their eligible robots.
        Raises :class:`InputError` for an assignment naming an unknown task or a robot that
        cannot do the task.
        """
        events, edges = problem_network(problem, assignment)
        return cls(events, edges, deadline)

    def copy(self) -> TemporalSTN:
        """An independent copy (the matrix is copied, not recomputed)."""
        new = object.__new__(TemporalSTN)
        new.events = list(self.events)
        new.index = dict(self.index)
        new.edges = list(self.edges)
        new._dist = None if self._dist is None else self._dist.copy()
        new._consistent = self._consistent
        return new

    # ------------------------------------------------------------------ queries
    @property
    def distances(self) -> np.ndarray:
        """The all-pairs shortest-path matrix ``D`` (read-only view; ``inf`` = unbounded)."""
        d = self._require()
        view = d.view()
        view.flags.writeable = False
        return view

    def _require(self) -> np.ndarray:
        if not self._consistent or self._dist is None:
            cycle = self.negative_cycle() or []
            raise InconsistentSTNError("the STN is inconsistent: " + "; ".join(cycle))
        return self._dist

    def earliest(self, event: EventLike) -> float:
        """Earliest time of ``event`` in any solution (``-D[event, origin]``)."""
        return 0.0 - float(self._require()[self._i(event), 0])

    def latest(self, event: EventLike) -> float:
        """Latest time of ``event`` in any solution (``D[origin, event]``; ``inf`` if unbounded)."""
        return float(self._require()[0, self._i(event)])

    def distance(self, u: EventLike, v: EventLike) -> float:
        """Tightest implied bound on ``X_v - X_u``."""
        return float(self._require()[self._i(u), self._i(v)])

    def earliest_times(self) -> dict[str, float]:
        """Earliest time of every event (a consistent, minimal schedule of the STN)."""
        d = self._require()
        return {e: 0.0 - float(d[i, 0]) for i, e in enumerate(self.events)}

    def latest_times(self) -> dict[str, float]:
        d = self._require()
        return {e: float(d[0, i]) for i, e in enumerate(self.events)}

    def earliest_of(self, events: np.ndarray) -> np.ndarray:
        """Earliest times of the events at indices ``events`` (an array read, the same
        call as :meth:`robosched.stn_sparse.SparseSTN.earliest_of`)."""
        return 0.0 - self._require()[events, 0]

    def latest_of(self, events: np.ndarray) -> np.ndarray:
        """Latest times of the events at indices ``events`` (``inf``: unbounded)."""
        return self._require()[0, events]

    # ------------------------------------------------------------------ updates
    def can_add(self, u: EventLike, v: EventLike, bound: float) -> bool:
        """Whether ``X_v - X_u <= bound`` keeps the network consistent (no change made)."""
        d = self._require()
        return bool(d[self._i(v), self._i(u)] + bound >= 0)

    def add_constraint(
        self, u: EventLike, v: EventLike, bound: float, label: str | None = None,
        *, tighten: Callable[[np.ndarray, int, int, float], None] | None = None,
    ) -> bool:
        """Add ``X_v - X_u <= bound``; False (network unchanged) if it makes a negative cycle.

        ``tighten(D, u, v, bound)``, when given, does the in-place update
        ``D = min(D, D[:, u] + bound + D[v, :])`` instead of the array expression: the GNN
        rollout passes a compiled one (:func:`robosched.learning.temporal.kernels.tighten`) that
        needs no ``(n, n)`` temporary, since it adds thousands of edges per schedule."""
        d = self._require()
        iu, iv = self._i(u), self._i(v)
        if d[iv, iu] + bound < 0:
            return False
        if d[iu, iv] > bound:  # otherwise already implied: nothing changes
            if tighten is not None:
                tighten(d, iu, iv, float(bound))
            else:
                np.minimum(d, d[:, iu][:, None] + bound + d[iv, :][None, :], out=d)
        self.edges.append(Edge(iu, iv, bound, label or f"added {_event_name(v)} - {_event_name(u)} <= {bound}"))
        return True

    def add_constraints(self, constraints: Iterable[tuple[EventLike, EventLike, float]]) -> bool:
        """Add several ``(u, v, bound)`` at once; all or nothing (False: network unchanged).

        Why not one :meth:`add_constraint` after another on a copy: a list scheduler adds a
        batch per task, and each full update is an ``O(n^2)`` pass over the matrix (plus the
        copy). Here the batch is checked on the small matrix of its own events first (a
        Floyd-Warshall over ``k`` events, exact because ``D`` holds the old shortest paths
        between them), so a batch that is refused costs ``O(k^3)`` and touches nothing.
        An accepted batch changes only paths through its new edges, so through a small set
        of *pivot* events that touches every new edge; their rows and columns are computed
        exactly in ``O(n k)``, then one pass per pivot updates the rest. Pivots rigidly tied
        to an earlier one (e.g. a task's finish once its duration is fixed) need no pass of
        their own: every path through one has the same length through the other.
        """
        d = self._require()
        cons = [(self._i(u), self._i(v), float(b)) for u, v, b in constraints]
        nodes = sorted({x for u, v, _ in cons for x in (u, v)})
        if not nodes:
            return True
        pos = {x: i for i, x in enumerate(nodes)}
        m = d[np.ix_(nodes, nodes)]  # fancy indexing: a copy
        for u, v, b in cons:
            if b < m[pos[u], pos[v]]:
                m[pos[u], pos[v]] = b
        for p in range(len(nodes)):  # Floyd-Warshall on the batch's events
            np.minimum(m, m[:, p, None] + m[None, p, :], out=m)
        if (np.diag(m) < 0).any():
            return False
        for u, v, b in cons:
            self.edges.append(Edge(u, v, b, f"added {self.events[v]} - {self.events[u]} <= {b}"))
        fresh = [(u, v) for u, v, b in cons if d[u, v] > b]  # the others are already implied
        pivots = _pivots(fresh, m, pos)
        if not pivots:
            return True
        sub = d[:, nodes]
        cols = {p: (sub + m[:, pos[p]][None, :]).min(axis=1) for p in pivots}
        rows = {p: (m[pos[p], :][:, None] + d[nodes, :]).min(axis=0) for p in pivots}
        for p in pivots:  # the pivots' exact new distances, all read from the old matrix
            d[:, p] = cols[p]
            d[p, :] = rows[p]
        for p in pivots:
            _through(d, p)
        return True

    def add_precedence(self, first: str, second: str, gap: float = 0) -> bool:
        """Task ``second`` starts at least ``gap`` after task ``first`` finishes."""
        return self.add_constraint(f"{second}:start", f"{first}:finish", -gap, f"order {first}->{second} (+{gap})")

    def fix_duration(self, task: str, duration: float) -> bool:
        """Set ``finish - start == duration`` (e.g. once the task's robot is chosen)."""
        return self.add_constraints(
            [(f"{task}:start", f"{task}:finish", duration), (f"{task}:finish", f"{task}:start", -duration)]
        )

    # ------------------------------------------------------------------ full computation
    def _tightest(self) -> dict[tuple[int, int], Edge]:
        """The tightest edge per ordered pair (a dict, not a dense matrix: that was 800 MB
        at 5000 tasks); a negative self-loop is kept (a cycle on its own)."""
        best: dict[tuple[int, int], Edge] = {}
        for e in self.edges:
            key = (e.source, e.target)
            if e.source == e.target:
                if e.weight < 0:
                    best[key] = e
                continue
            old = best.get(key)
            if e.weight < (INF if old is None else old.weight):
                best[key] = e
        return best

    def _recompute(self, deadline: float | None = None) -> None:
        # scipy with the dense core's first distances, not with the module: the sparse core
        # (the scale path) shares this module's types and never needs it (0.2-0.3 s of a
        # fresh process's import)
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import NegativeCycleError, shortest_path

        best = self._tightest()
        if any(k[0] == k[1] for k in best):
            self._dist, self._consistent = None, False
            return
        n = len(self.events)
        rows = np.fromiter((k[0] for k in best), dtype=np.int64, count=len(best))
        cols = np.fromiter((k[1] for k in best), dtype=np.int64, count=len(best))
        weights = np.fromiter((e.weight for e in best.values()), dtype=float, count=len(best))
        # csr_matrix keeps explicit zero-weight edges (a dense input would drop them).
        graph = csr_matrix((weights, (rows, cols)), shape=(n, n))
        try:
            if n <= 400:
                dist = shortest_path(graph, method="FW", directed=True)
            else:
                dist = _johnson(graph, deadline)
        except NegativeCycleError:
            self._dist, self._consistent = None, False
            return
        np.fill_diagonal(dist, np.minimum(np.diag(dist), 0.0))
        self._dist, self._consistent = dist, True

    def negative_cycle(self) -> list[str] | None:
        """The constraints on one negative cycle (human readable), or ``None`` if consistent.

        Found by Bellman-Ford from a virtual source and a predecessor walk, so the cycle
        names the actual constraints (waits, deadlines, durations, ...) that conflict.
        """
        if self._consistent:
            return None
        best = self._tightest()
        for (a, b), e in best.items():
            if a == b:
                return [e.label]
        n = len(self.events)
        arcs = list(best.values())
        dist = np.zeros(n)
        pred: list[Edge | None] = [None] * n
        last = -1
        for _ in range(n + 1):
            last = -1
            for e in arcs:
                nd = dist[e.source] + e.weight
                if nd < dist[e.target]:
                    dist[e.target] = nd
                    pred[e.target] = e
                    last = e.target
            if last < 0:
                return None  # no negative cycle after all
        v = last
        for _ in range(n):  # walk back into the cycle
            v = pred[v].source  # type: ignore[union-attr]
        cycle: list[Edge] = []
        u = v
        while True:
            e = pred[u]
            assert e is not None
            cycle.append(e)
            u = e.source
            if u == v:
                break
        cycle.reverse()
        labels: list[str] = []
        for e in cycle:
            if e.label not in labels:
                labels.append(e.label)
        return labels


def problem_network(
    problem: TemporalProblem, assignment: Mapping[str, str] | None = None
) -> tuple[list[str], list[Edge]]:
    """The events and edges of ``problem``'s STN (see the module docstring), shared by the
    dense :class:`TemporalSTN` and :class:`robosched.stn_sparse.SparseSTN` so that both
    cores solve the same network. Raises :class:`InputError` for an assignment naming an
    unknown task or a robot that cannot do the task."""
    assignment = dict(assignment or {})
    events = [ORIGIN]
    for t in problem.tasks:
        events += [f"{t.id}:start", f"{t.id}:finish"]
    idx = {e: i for i, e in enumerate(events)}
    edges: list[Edge] = []

    def add(u: str, v: str, w: float, label: str) -> None:
        edges.append(Edge(idx[u], idx[v], w, label))

    ids = set(problem.task_ids)
    for task_id, robot in assignment.items():
        if task_id not in ids:
            raise InputError("assignment", f"unknown task id {task_id!r}")
        if robot not in problem.task(task_id).durations:
            raise InputError(f"assignment.{task_id}", f"robot {robot!r} cannot do task {task_id!r}")
    for t in problem.tasks:
        s, f = f"{t.id}:start", f"{t.id}:finish"
        if t.id in assignment:
            r = assignment[t.id]
            d = t.durations[r]
            add(s, f, d, f"duration of {t.id} on {r} = {d}")
            add(f, s, -d, f"duration of {t.id} on {r} = {d}")
        else:
            lo, hi = min(t.durations.values()), max(t.durations.values())
            add(s, f, hi, f"duration of {t.id} <= {hi}")
            add(f, s, -lo, f"duration of {t.id} >= {lo}")
        release_label = f"release of {t.id} >= {t.release}" if t.release else f"start of {t.id} >= 0"
        add(s, ORIGIN, -(t.release or 0), release_label)
        if t.deadline is not None:
            add(ORIGIN, f, t.deadline, f"deadline of {t.id} <= {t.deadline}")
    for w in problem.waits:
        # s_second - f_first >= w  <=>  f_first - s_second <= -w
        add(f"{w.second}:start", f"{w.first}:finish", -w.wait, f"wait {w.first}->{w.second} >= {w.wait}")
    for e in problem.stn_edges:
        add(str(e.source), str(e.target), e.bound, f"stn {e.target} - {e.source} <= {e.bound}")
    return events, edges


def _johnson(graph: csr_matrix, deadline: float | None) -> np.ndarray:
    """All-pairs shortest paths by Johnson's method, with a deadline check between chunks
    of Dijkstra runs: Bellman-Ford potentials ``h`` from a virtual source make every
    weight ``w + h[u] - h[v]`` non-negative (exactly, the weights being integral; see
    :func:`_potentials`), then
    Dijkstra from a chunk of sources at a time (see :data:`DIJKSTRA_WORK`). Raises
    :class:`NegativeCycleError` for an inconsistent network."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    n = graph.shape[0]
    coo = graph.tocoo()
    h = _potentials(coo.row, coo.col, coo.data, n, deadline)
    reweighted = csr_matrix((coo.data + h[coo.row] - h[coo.col], (coo.row, coo.col)), shape=(n, n))
    dist = np.empty((n, n))
    chunk = max(16, DIJKSTRA_WORK // n)
    for k in range(0, n, chunk):
        if deadline is not None and time.perf_counter() >= deadline:
            raise STNTimeoutError("the time limit passed while computing the STN's distances")
        rows = np.arange(k, min(k + chunk, n))
        part = dijkstra(reweighted, directed=True, indices=rows)
        dist[rows] = part - h[rows, None] + h[None, :]
    return dist


def _potentials(src: np.ndarray, dst: np.ndarray, w: np.ndarray, n: int, deadline: float | None) -> np.ndarray:
    """Shortest distances from a virtual source joined to every event by a 0 edge
    (Johnson's potentials), by vectorised Bellman-Ford rounds that stop once nothing
    changes: as many rounds as the longest chain of improving edges, not ``n`` (scipy's
    took 2.6 s at 5000 tasks, before any deadline check). Raises
    :class:`NegativeCycleError` when round ``n`` still improves (a negative cycle)."""
    h = np.zeros(n)
    for done in range(n + 1):
        if deadline is not None and done % 64 == 63 and time.perf_counter() >= deadline:
            raise STNTimeoutError("the time limit passed while computing the STN's distances")
        new = h.copy()
        np.minimum.at(new, dst, h[src] + w)
        if np.array_equal(new, h):
            return h
        h = new
    from scipy.sparse.csgraph import NegativeCycleError

    raise NegativeCycleError("negative cycle")


def _pivots(fresh: list[tuple[int, int]], m: np.ndarray, pos: Mapping[int, int]) -> list[int]:
    """Events touching every edge in ``fresh`` (greedy cover), less those rigidly tied to
    an earlier pivot in the closed batch matrix ``m`` (``m[p, q] + m[q, p] == 0``)."""
    left = list(fresh)
    chosen: list[int] = []
    while left:
        count: dict[int, int] = {}
        for u, v in left:
            count[u] = count.get(u, 0) + 1
            count[v] = count.get(v, 0) + 1
        best = max(count, key=lambda x: (count[x], -x))
        chosen.append(best)
        left = [(u, v) for u, v in left if best not in (u, v)]
    pivots: list[int] = []
    for q in chosen:
        if not any(m[pos[p], pos[q]] + m[pos[q], pos[p]] == 0 for p in pivots):
            pivots.append(q)
    return pivots


def _through(d: np.ndarray, p: int, block: int = 512) -> None:
    """``D = min(D, D[:, p] + D[p, :])`` in place, in row blocks (no ``(n, n)`` temporary);
    rows that cannot reach ``p`` (``D[i, p] = inf``) are skipped."""
    col = d[:, p].copy()
    row = d[p, :].copy()
    live = np.flatnonzero(col < INF)
    if len(live) * 2 < len(col):
        for k in range(0, len(live), block):
            idx = live[k:k + block]
            d[idx] = np.minimum(d[idx], col[idx, None] + row[None, :])
        return
    for k in range(0, len(col), block):
        part = d[k:k + block]
        np.minimum(part, col[k:k + block, None] + row[None, :], out=part)


__all__ = ["Edge", "EventNetwork", "InconsistentSTNError", "STNTimeoutError", "TemporalSTN", "problem_network"]
