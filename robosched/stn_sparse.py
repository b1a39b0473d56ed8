"""A sparse simple temporal network: earliest and latest times kept by incremental propagation.

Why: :class:`robosched.stn.TemporalSTN` keeps the all-pairs distance matrix, ``O(n^2)``
memory and ``O(n^2)`` work per added edge (800 MB and seconds per schedule at 10,000
tasks). A list scheduler only asks for each event's earliest and latest time and whether a
batch of new edges keeps the network consistent. Those two labels per event can be kept
exactly over the sparse edge lists (each robot's sequence, the waits, the deadlines), and an
added edge changes only the labels downstream of it: ``O(affected edges)`` per commit.

The events, edges and their meaning are those of :class:`~robosched.stn.TemporalSTN` (the
same :func:`~robosched.stn.problem_network`): an edge ``u -> v`` of weight ``w`` says
``X_v - X_u <= w``;

* earliest time ``est[e]`` = minus the shortest path from ``e`` to ``origin`` (the longest
  chain of lower bounds): an edge ``u -> v`` gives ``est[u] >= est[v] - w``;
* latest time ``lst[e]`` = the shortest path from ``origin`` to ``e``: ``lst[v] <= lst[u] + w``.

**Exact consistency.** The network before an addition is consistent, so any negative cycle
an added edge ``u -> v`` makes runs through it: ``u -> v ~> u``. Raising ``est[u]`` to
``est[v] - w`` and propagating raises ``est[v]`` again exactly when such a cycle exists
(every raise is carried by a real path), or raises ``est[origin]`` above 0 (a cycle through
the origin). Either stops the propagation; the batch is then rolled back from its undo log
(all or nothing), and :meth:`SparseSTN.refusal` names the constraints on a cycle. This needs
every event to have a path to ``origin`` (a finite earliest time), which
:func:`~robosched.stn.problem_network` gives every start (its release, or 0); the
constructor refuses a network without one. Latest times follow only after a batch is
accepted: a consistent network's propagation always ends.

The problem's own network is checked once by Bellman-Ford rounds in numpy (no ``n^2``
structure), which also yield the initial labels; a cycle in the predecessor graph proves
inconsistency (:meth:`SparseSTN.negative_cycle` names it).

Memory is ``O(n + edges)``: two labels per event (a list for the propagation loop, a numpy
array for vectorised reads) and two adjacency lists of ``(other event, weight, edge id)``.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from robosched.problems.temporal import Event, TemporalProblem
from robosched.stn import Edge, EventNetwork, InconsistentSTNError, STNTimeoutError, problem_network

INF = math.inf
EventLike = str | Event
Constraint = tuple[EventLike, EventLike, float]

#: Bellman-Ford rounds between two checks of the predecessor graph for a cycle
CYCLE_CHECK_EVERY = 16


class SparseSTN(EventNetwork):
    """Earliest and latest times of an STN over adjacency lists (see the module docstring).

    Build with :meth:`from_problem` (or the constructor with explicit events and edges);
    add edges with :meth:`add_constraints` (all or nothing), :meth:`add_constraint` or
    :meth:`add_precedence`; read :meth:`earliest`, :meth:`latest` or their array forms
    :meth:`earliest_of` and :meth:`latest_of`.
    """

    def __init__(self, events: Iterable[str], edges: Iterable[Edge] = (), deadline: float | None = None) -> None:
        self._set_events(events)
        n = len(self.events)
        self._src: list[int] = []
        self._dst: list[int] = []
        self._w: list[float] = []
        self._labels: list[str | None] = []
        self._into: list[list[tuple[int, float, int]]] = [[] for _ in range(n)]
        self._out: list[list[tuple[int, float, int]]] = [[] for _ in range(n)]
        for e in edges:
            self._push(e.source, e.target, float(e.weight), e.label)
        self._cycle: list[int] | None = None  # edge ids of a negative cycle of the initial network
        self._refused: list[tuple[int, int, float, str | None]] = []
        self._initial(deadline)

    @classmethod
    def from_problem(
        cls, problem: TemporalProblem, assignment: Mapping[str, str] | None = None, deadline: float | None = None
    ) -> SparseSTN:
        """The STN of ``problem`` (the same network as :meth:`TemporalSTN.from_problem
        <robosched.stn.TemporalSTN.from_problem>`); ``deadline`` (a :func:`time.perf_counter`
        value): raise :class:`~robosched.stn.STNTimeoutError` once it has passed during the
        initial propagation."""
        events, edges = problem_network(problem, assignment)
        return cls(events, edges, deadline)

    def copy(self) -> SparseSTN:
        """An independent copy (labels and adjacency copied, nothing recomputed)."""
        new = object.__new__(SparseSTN)
        new.events, new.index = self.events, self.index  # never changed after construction
        new._src, new._dst, new._w, new._labels = list(self._src), list(self._dst), list(self._w), list(self._labels)
        new._into = [list(a) for a in self._into]
        new._out = [list(a) for a in self._out]
        new._cycle = None if self._cycle is None else list(self._cycle)
        new._refused = list(self._refused)
        new._consistent = self._consistent
        new._est, new._lst = list(self._est), list(self._lst)
        new._est_arr, new._lst_arr = self._est_arr.copy(), self._lst_arr.copy()
        return new

    # ------------------------------------------------------------------ the initial network
    def _initial(self, deadline: float | None) -> None:
        """Labels of the network as given, by Bellman-Ford rounds; inconsistent if a
        negative cycle shows up in the earliest-time rounds."""
        n = len(self.events)
        src = np.array(self._src, dtype=np.int64)
        dst = np.array(self._dst, dtype=np.int64)
        w = np.array(self._w, dtype=float)
        start = np.full(n, INF)
        start[0] = 0.0
        # earliest times: shortest paths *to* origin, i.e. from origin over reversed edges
        to_origin, cycle = _relax(dst, src, w, start, deadline)
        self._consistent = cycle is None
        if cycle is not None:
            self._cycle = cycle
            self._est, self._lst = [], []
            self._est_arr = self._lst_arr = np.empty(0)
            return
        if np.isinf(to_origin).any():
            bad = self.events[int(np.flatnonzero(np.isinf(to_origin))[0])]
            raise ValueError(f"event {bad!r} has no path to 'origin' (no lower bound), so cycles through it go unseen")
        latest, _ = _relax(src, dst, w, start, deadline)
        self._est_arr = 0.0 - to_origin
        self._lst_arr = latest
        self._est = self._est_arr.tolist()
        self._lst = self._lst_arr.tolist()

    def negative_cycle(self) -> list[str] | None:
        """The constraints on one negative cycle of the network as built (``None`` if it is
        consistent), in the order the cycle runs, as :meth:`TemporalSTN.negative_cycle
        <robosched.stn.TemporalSTN.negative_cycle>` names them."""
        return None if self._cycle is None else self._names(self._cycle)

    def _names(self, edge_ids: Sequence[int]) -> list[str]:
        out: list[str] = []
        for k in edge_ids:
            label = self._label(k)
            if label not in out:
                out.append(label)
        return out

    def _label(self, k: int) -> str:
        label = self._labels[k]
        if label is None:
            label = f"added {self.events[self._dst[k]]} - {self.events[self._src[k]]} <= {self._w[k]}"
        return label

    # ------------------------------------------------------------------ queries
    def _require(self) -> None:
        if not self._consistent:
            raise InconsistentSTNError("the STN is inconsistent: " + "; ".join(self.negative_cycle() or []))

    @property
    def edge_count(self) -> int:
        """Edges held (the problem's plus every accepted addition)."""
        return len(self._src)

    def earliest(self, event: EventLike) -> float:
        """Earliest time of ``event`` in any solution."""
        self._require()
        return float(self._est[self._i(event)])

    def latest(self, event: EventLike) -> float:
        """Latest time of ``event`` in any solution (``inf`` if unbounded)."""
        self._require()
        return float(self._lst[self._i(event)])

    def earliest_of(self, events: np.ndarray) -> np.ndarray:
        """Earliest times of the events at indices ``events`` (a copy)."""
        self._require()
        return self._est_arr[events]

    def latest_of(self, events: np.ndarray) -> np.ndarray:
        """Latest times of the events at indices ``events`` (a copy; ``inf``: unbounded)."""
        self._require()
        return self._lst_arr[events]

    def earliest_times(self) -> dict[str, float]:
        """Earliest time of every event (a consistent, minimal schedule of the STN)."""
        self._require()
        return dict(zip(self.events, map(float, self._est), strict=True))

    def latest_times(self) -> dict[str, float]:
        self._require()
        return dict(zip(self.events, map(float, self._lst), strict=True))

    # ------------------------------------------------------------------ updates
    def _push(self, u: int, v: int, w: float, label: str | None) -> int:
        k = len(self._src)
        self._src.append(u)
        self._dst.append(v)
        self._w.append(w)
        self._labels.append(label)
        self._into[v].append((u, w, k))
        self._out[u].append((v, w, k))
        return k

    def _pop(self, k: int) -> None:
        """Remove edge ``k``, the last one pushed (rollback)."""
        u, v = self._src.pop(), self._dst.pop()
        self._w.pop()
        self._labels.pop()
        assert self._into[v][-1][2] == k and self._out[u][-1][2] == k
        self._into[v].pop()
        self._out[u].pop()

    def add_constraints(
        self, constraints: Iterable[Constraint], labels: Sequence[str | None] | None = None
    ) -> bool:
        """Add several ``(u, v, bound)`` (``X_v - X_u <= bound``) at once; all or nothing
        (False: network unchanged, and :meth:`refusal` explains why). ``labels``, one per
        constraint, name them in explanations (default ``added v - u <= bound``)."""
        self._require()
        batch = [(self._i(u), self._i(v), float(b)) for u, v, b in constraints]
        names = list(labels) if labels is not None else [None] * len(batch)
        log: list[tuple[int, float]] = []
        pushed: list[int] = []
        for (u, v, b), label in zip(batch, names, strict=True):
            k = self._push(u, v, b, label)
            pushed.append(k)
            if not self._raise(k, log):
                self._refused = [(u2, v2, b2, n2) for (u2, v2, b2), n2 in zip(batch, names, strict=True)]
                for x, old in reversed(log):
                    self._est[x] = old
                for k2 in reversed(pushed):
                    self._pop(k2)
                return False
        changed = sorted({x for x, _ in log})
        if changed:
            self._est_arr[changed] = [self._est[x] for x in changed]
        lowered = self._lower(pushed)
        if lowered:
            self._lst_arr[lowered] = [self._lst[x] for x in lowered]
        return True

    def _raise(self, k: int, log: list[tuple[int, float]]) -> bool:
        """Propagate edge ``k``'s lower bound on its source's earliest time; False (labels
        changed, see ``log``) when it comes back to raise the edge's own target, or the
        origin: a negative cycle through edge ``k``."""
        est, into = self._est, self._into
        u, v = self._src[k], self._dst[k]
        c = est[v] - self._w[k]
        if not c > est[u]:
            return True
        if u == v or u == 0:
            return False
        log.append((u, est[u]))
        est[u] = c
        queue = deque((u,))
        queued = {u}
        while queue:
            x = queue.popleft()
            queued.discard(x)
            ex = est[x]
            for y, wy, _ in into[x]:
                c = ex - wy
                if c > est[y]:
                    if y == v or y == 0:
                        return False
                    log.append((y, est[y]))
                    est[y] = c
                    if y not in queued:
                        queued.add(y)
                        queue.append(y)
        return True

    def _lower(self, pushed: Sequence[int]) -> list[int]:
        """Propagate the new edges' upper bounds on latest times (the network is consistent,
        so this ends); the events whose latest time dropped."""
        lst, out = self._lst, self._out
        changed: set[int] = set()
        queue: deque[int] = deque()
        queued: set[int] = set()
        # the new edges first, then every edge out of an event whose latest time dropped
        arcs: Iterable[tuple[int, float, int]] = ((self._dst[k], lst[self._src[k]] + self._w[k], k) for k in pushed)
        while True:
            for y, c, _ in arcs:
                if c < lst[y]:
                    lst[y] = c
                    changed.add(y)
                    if y not in queued:
                        queued.add(y)
                        queue.append(y)
            if not queue:
                return sorted(changed)
            x = queue.popleft()
            queued.discard(x)
            lx = lst[x]
            arcs = ((y, lx + wy, k) for y, wy, k in out[x])

    def add_constraint(self, u: EventLike, v: EventLike, bound: float, label: str | None = None) -> bool:
        """Add ``X_v - X_u <= bound``; False (network unchanged) if it makes a negative cycle."""
        return self.add_constraints([(u, v, bound)], [label])

    def add_precedence(self, first: str, second: str, gap: float = 0) -> bool:
        """Task ``second`` starts at least ``gap`` after task ``first`` finishes."""
        return self.add_constraint(f"{second}:start", f"{first}:finish", -gap, f"order {first}->{second} (+{gap})")

    def fix_duration(self, task: str, duration: float) -> bool:
        """Set ``finish - start == duration`` (e.g. once the task's robot is chosen)."""
        return self.add_constraints(
            [(f"{task}:start", f"{task}:finish", duration), (f"{task}:finish", f"{task}:start", -duration)]
        )

    def refusal(self) -> list[str]:
        """The constraints on a negative cycle that the last refused batch would close
        (empty if none was refused). Computed on demand, since a list scheduler refuses many
        pairs and asks why only when it is stuck: Bellman-Ford rounds over every edge plus the
        batch, started from the earliest times (a solution of the network without it)."""
        if not self._refused:
            return []
        self._require()
        src = np.array(self._src + [u for u, _, _, _ in self._refused], dtype=np.int64)
        dst = np.array(self._dst + [v for _, v, _, _ in self._refused], dtype=np.int64)
        w = np.array(self._w + [b for _, _, b, _ in self._refused], dtype=float)
        _, cycle = _relax(src, dst, w, np.array(self._est, dtype=float), None)
        if cycle is None:  # pragma: no cover - the refusal was exact
            return []
        base = len(self._src)
        names = [self._label(k) if k < base else self._refused_label(k - base) for k in reversed(cycle)]
        return list(dict.fromkeys(names))

    def _refused_label(self, j: int) -> str:
        u, v, b, label = self._refused[j]
        return label if label is not None else f"added {self.events[v]} - {self.events[u]} <= {b}"


def _relax(
    tail: np.ndarray, head: np.ndarray, w: np.ndarray, labels: np.ndarray, deadline: float | None
) -> tuple[np.ndarray, list[int] | None]:
    """Shortest-path labels ``d[head] <= d[tail] + w`` from ``labels`` by Bellman-Ford
    rounds (each one numpy pass over the edges), until nothing changes: (labels, None); or
    (labels so far, the edge ids of a negative cycle, walked head to tail) once the
    predecessor graph has a cycle, which only a negative cycle makes. Checked every
    :data:`CYCLE_CHECK_EVERY` rounds, and every round from round ``n`` on."""
    n = len(labels)
    d = labels.astype(float, copy=True)
    pred = np.full(n, -1, dtype=np.int64)
    # past n rounds labels only keep dropping around a negative cycle, and they cannot drop
    # far while the predecessor graph stays acyclic (each label is at least its tree path's),
    # so a cycle shows up; the cap only guards against an endless loop
    for done in range(1, 4 * n + 16):
        if deadline is not None and done % 8 == 0 and time.perf_counter() >= deadline:
            raise STNTimeoutError("the time limit passed while propagating the STN's times")
        cand = d[tail] + w
        better = np.flatnonzero(cand < d[head])
        if not len(better):
            return d, None
        new = d.copy()
        np.minimum.at(new, head[better], cand[better])
        hit = better[cand[better] == new[head[better]]]
        pred[head[hit]] = hit
        d = new
        if done % CYCLE_CHECK_EVERY == 0 or done >= n:
            cycle = _pred_cycle(pred, tail)
            if cycle is not None:
                return d, cycle
    raise AssertionError("Bellman-Ford kept improving without a predecessor cycle")  # pragma: no cover


def _pred_cycle(pred: np.ndarray, tail: np.ndarray) -> list[int] | None:
    """The edge ids of a cycle in the predecessor graph (node -> the tail of the edge that
    set its label), found by pointer doubling; None if every walk ends at an unset node."""
    n = len(pred)
    nxt = np.append(np.where(pred >= 0, tail[np.maximum(pred, 0)], n), n)
    for _ in range(max(1, int(n).bit_length()) + 1):
        nxt = nxt[nxt]
    stuck = np.flatnonzero(nxt[:n] != n)
    if not len(stuck):
        return None
    y = int(nxt[int(stuck[0])])  # 2^K >= n steps on: on the cycle
    cycle: list[int] = []
    x = y
    while True:
        k = int(pred[x])
        cycle.append(k)
        x = int(tail[k])
        if x == y:
            return cycle


__all__ = ["SparseSTN"]
