"""Critical-path local search that shortens a complete temporal schedule.

Why: a constructive policy (the GNN's rollout, a dispatch rule) commits to each decision
once. Its losses are spread over many decisions, so a search over whole schedules repairs
them cheaply, and most of the GNN's loss against CP-SAT lies on the critical path (see
docs/studies/temporal-local-search.md).

**The representation.** A schedule is a task order (a topological order of the waits) and a
robot for every task. It is decoded into earliest times, in that order:

* a task starts no earlier than its release, the finish of its robot's previous task, each
  wait-predecessor's finish plus the wait, and the finish of every task earlier in the
  order that the proximity rule forbids it to overlap;
* a task that ends after its deadline (or after its robot fails) adds the overrun to the
  decoding's lateness. Earliest times cannot do better with this order and these robots,
  so a feasible schedule is a decoding with lateness 0.

Every feasible schedule is one such decoding or worse: sort it by start time, and the
decoding of that order starts every task no later. So the search starts from the given
schedule's decoding, which is never longer than the schedule itself.

Why the decoder is fast:

* Proximity by location: tasks at the same location share every proximity conflict. The
  decoder keeps the latest finish per location, so a task checks the few locations near
  it, not every earlier task. A 100-task decoding is a plain loop of a few hundred steps.
* A move changes the order from one position on; the decoder resumes there from a saved
  state (every :data:`SNAPSHOT_EVERY` positions).
* A candidate is dropped as soon as its key (lateness, makespan, sum of finishes) can no
  longer beat the current one: all three only grow along the order.

**The moves** act on the critical chain, since no other change can shorten the makespan.
The chain runs back from the last task through what bound each start.

* A task on the chain goes to another robot that can do it.
* A task bound by a robot or proximity predecessor is moved ahead of that predecessor in
  the order, or the predecessor is moved behind it. These are the swaps of the classic job
  shop neighbourhoods (N1), generalised to the proximity rule. The same again one link
  further back on the chain.

A move is taken when it improves (lateness, then makespan, then the sum of finishes; the
last breaks plateaus). The lateness leads, so the same moves also repair a start that
misses deadlines (:func:`repair`). When none does, a random perturbation of a few moves restarts the search from
the best schedule. The search stops at the time limit or after ``patience`` perturbations
in a row that did not improve the best.

A robot failure is one more deadline, on every task that robot runs: it must end by the
failure time. General STN edges are outside this decoder: :func:`supported` says so, and
the caller keeps its schedule. Every schedule that leaves the search has passed the
independent validator.
"""

from __future__ import annotations

import heapq
import random
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from robosched.problems import Assignment, Schedule, TemporalProblem
from robosched.problems.proximity import near_pairs, pair_distances
from robosched.validate import validate

#: perturbation rounds in a row without a better best before the search stops
DEFAULT_PATIENCE = 100
#: moves per perturbation
PERTURB_MOVES = 3
#: draws of a perturbation that keeps every deadline, before the search gives up on it
PERTURB_TRIES = 20

_RELEASE, _ROBOT, _PROXIMITY, _WAIT = 0, 1, 2, 3  # what bound a start
_MOVE_ROBOT, _MOVE_AHEAD, _MOVE_BEHIND = 0, 1, 2


@dataclass(slots=True)
class CompiledProblem:
    """The instance as index arrays, for a decoder that runs thousands of times."""

    ids: list[str]
    robots: list[str]
    durations: list[list[int | None]]  # [task][robot], None: the robot cannot do it
    capable: list[list[int]]
    release: list[int]
    deadline: list[float]
    robot_end: list[float]  # a robot's failure time (inf: it never fails): its tasks end by then
    preds: list[list[tuple[int, int]]]  # (predecessor, wait)
    succs: list[list[int]]
    cell: list[int]  # the task's location index, -1 if none
    near: list[list[int]]  # location index -> the location indices it conflicts with (itself included)


@dataclass(slots=True)
class Decoded:
    """Earliest times of one (order, robots) candidate, and why each start is what it is."""

    late: int  # the sum of deadline overruns: 0 for a feasible schedule
    makespan: int
    total: int  # sum of finishes: the tie-break that lets the search cross plateaus
    start: list[int]
    finish: list[int]
    why: list[tuple[int, int]]  # (_RELEASE/_ROBOT/_PROXIMITY/_WAIT, the binding task or -1)
    # the decoder's state before every SNAPSHOT_EVERY-th position, so that a candidate that
    # shares a prefix with this one is decoded from there on only
    # (free, last, cell_finish, cell_task, late, makespan, total)
    snapshots: list[tuple[list[int], list[int], list[int], list[int], int, int, int]] = field(default_factory=list)

    @property
    def key(self) -> tuple[int, int, int]:
        """What the search minimises, in this order: lateness, makespan, sum of finishes."""
        return (self.late, self.makespan, self.total)


@dataclass(slots=True)
class SearchOutcome:
    """The best schedule found, its makespan, and the search's effort."""

    schedule: Schedule | None  # None: :func:`repair` found no schedule that meets every deadline
    makespan: int | None
    decodings: int
    improvements: int
    rounds: int
    seconds: float
    trace: list[tuple[float, int]] = field(default_factory=list)  # (seconds, makespan) at each better best
    from_scratch: bool = False  # :func:`repair`: no given schedule, so every trace point is new

    @property
    def found(self) -> list[tuple[float, int]]:
        """The trace without the given schedule's own point: the schedules the search found."""
        return self.trace if self.from_scratch else self.trace[1:]


def supported(problem: TemporalProblem) -> bool:
    """Whether the decoder covers every constraint of ``problem`` (no general STN edges)."""
    return not problem.stn_edges


def compile_problem(problem: TemporalProblem) -> CompiledProblem:
    """Index arrays of ``problem`` (which must be :func:`supported`)."""
    if not supported(problem):
        raise ValueError("the local search covers waits, releases, deadlines, proximity and failures only")
    ids = list(problem.task_ids)
    robots = list(problem.robots)
    index = {t: i for i, t in enumerate(ids)}
    r_index = {r: i for i, r in enumerate(robots)}
    durations: list[list[int | None]] = []
    capable: list[list[int]] = []
    for t in problem.tasks:
        row: list[int | None] = [None] * len(robots)
        for r, d in t.durations.items():
            row[r_index[r]] = int(d)
        durations.append(row)
        capable.append([k for k, d in enumerate(row) if d is not None])
    preds: list[list[tuple[int, int]]] = [[] for _ in ids]
    succs: list[list[int]] = [[] for _ in ids]
    for w in problem.waits:
        a, b = index[w.first], index[w.second]
        preds[b].append((a, int(w.wait)))
        succs[a].append(b)
    cells: dict[tuple[float, ...], int] = {}
    cell = [-1] * len(ids)
    if problem.proximity is not None:
        for i, t in enumerate(problem.tasks):
            if t.location is not None:
                cell[i] = cells.setdefault(tuple(t.location), len(cells))
    near = _near_cells(problem, list(cells))
    return CompiledProblem(
        ids=ids, robots=robots, durations=durations, capable=capable,
        release=[int(t.release or 0) for t in problem.tasks],
        deadline=[float("inf") if t.deadline is None else float(t.deadline) for t in problem.tasks],
        robot_end=[float("inf") if problem.failure_time(r) is None else float(problem.failure_time(r)) for r in robots],  # type: ignore[arg-type]
        preds=preds, succs=succs, cell=cell, near=near,
    )


def _near_cells(problem: TemporalProblem, points: list[tuple[float, ...]]) -> list[list[int]]:
    """Per cell, the cells within the proximity threshold (itself included), ascending: the
    pairs of :func:`~robosched.problems.proximity.near_pairs` (grid buckets, the same float
    operations as ``Proximity.distance``), so memory and time grow with the near pairs, not
    with all pairs of cells (pair by pair in Python it took 2 s at 1000 tasks, before the
    search's deadline was ever checked)."""
    prox = problem.proximity
    if prox is None or not points:
        return [[] for _ in points]
    xy = np.array(points, dtype=np.float64)
    i, j = near_pairs(xy, prox.metric, prox.threshold)
    n = len(points)
    self_near = pair_distances(prox.metric, xy, np.arange(n), np.arange(n)) <= prox.threshold
    own = np.flatnonzero(self_near)
    # both directions and the point itself, sorted by (cell, near cell)
    a = np.concatenate((i, j, own))
    b = np.concatenate((j, i, own))
    order = np.lexsort((b, a))
    a, b = a[order], b[order]
    ends = np.searchsorted(a, np.arange(n + 1))
    flat = b.tolist()
    return [flat[ends[k]:ends[k + 1]] for k in range(n)]


#: positions between two saved decoder states (see :attr:`Decoded.snapshots`)
SNAPSHOT_EVERY = 8


def decode(
    cp: CompiledProblem,
    order: list[int],
    robot: list[int],
    *,
    base: Decoded | None = None,
    same_until: int = 0,
    beat: tuple[int, int, int] | None = None,
) -> Decoded | None:
    """Earliest times of ``order`` on ``robot`` (see the module docstring), deadline
    overruns summed in :attr:`Decoded.late`; ``None`` when ``order`` puts a task before one
    of its wait-predecessors, or (with ``beat``) the key cannot come out below ``beat``.

    ``base``: a decoding whose order and robots equal these on the first ``same_until``
    positions; the decoder resumes from its last snapshot there. Why: a move changes the
    order from its first moved position on, and the prefix's times cannot change.
    """
    n = len(order)
    every = SNAPSHOT_EVERY
    if base is not None and same_until >= every:
        k0 = (same_until // every) * every
        free, last, cell_finish, cell_task, late, makespan, total = base.snapshots[k0 // every]
        free, last, cell_finish, cell_task = list(free), list(last), list(cell_finish), list(cell_task)
        finish, start, why = list(base.finish), list(base.start), list(base.why)
        for t in order[k0:]:
            finish[t] = -1
        snapshots = base.snapshots[: k0 // every]
    else:
        k0 = 0
        finish = [-1] * n
        start = [0] * n
        why = [(_RELEASE, -1)] * n
        free = [0] * len(cp.robots)
        last = [-1] * len(cp.robots)
        cell_finish = [0] * len(cp.near)
        cell_task = [-1] * len(cp.near)
        late = 0
        makespan = 0
        total = 0
        snapshots = []
    bound_late, bound_makespan, bound_total = beat if beat is not None else (n * 10**12, 0, 0)
    durations, release, deadline, preds, cell, near = cp.durations, cp.release, cp.deadline, cp.preds, cp.cell, cp.near
    robot_end = cp.robot_end
    for k in range(k0, n):
        if k % every == 0:
            snapshots.append((list(free), list(last), list(cell_finish), list(cell_task), late, makespan, total))
        t = order[k]
        r = robot[t]
        s = release[t]
        w: tuple[int, int] = (_RELEASE, -1)
        if free[r] > s:
            s = free[r]
            w = (_ROBOT, last[r])
        for p, gap in preds[t]:
            fp = finish[p]
            if fp < 0:
                return None  # the order breaks a wait precedence
            if fp + gap > s:
                s = fp + gap
                w = (_WAIT, p)
        c = cell[t]
        if c >= 0:
            for q in near[c]:
                if cell_finish[q] > s:
                    s = cell_finish[q]
                    w = (_PROXIMITY, cell_task[q])
        e = s + durations[t][r]  # type: ignore[operator]
        limit = deadline[t] if deadline[t] < robot_end[r] else robot_end[r]
        if e > limit:
            late += e - int(limit)
            if late > bound_late:
                return None
        start[t] = s
        finish[t] = e
        why[t] = w
        free[r] = e
        last[r] = t
        if c >= 0 and e >= cell_finish[c]:
            cell_finish[c] = e
            cell_task[c] = t
        if e > makespan:
            makespan = e
        total += e
        # lateness, makespan and the sum only grow along the order: once the key so far
        # is not below ``beat``, the final key will not be either
        if late == bound_late and (makespan > bound_makespan or (makespan == bound_makespan and total >= bound_total)):
            return None
    return Decoded(late, makespan, total, start, finish, why, snapshots)


def critical_chain(cp: CompiledProblem, robot: list[int], d: Decoded) -> list[int]:
    """The tasks from the makespan (or, while some deadline is missed, from the worst
    overrun) back through what bound each start, last task first."""
    if d.late > 0:
        t = max(
            range(len(d.finish)),
            key=lambda i: (d.finish[i] - min(cp.deadline[i], cp.robot_end[robot[i]]), d.finish[i]),
        )
    else:
        t = max(range(len(d.finish)), key=lambda i: (d.finish[i], -d.start[i]))
    chain = [t]
    seen = {t}
    while True:
        kind, p = d.why[t]
        if kind == _RELEASE or p < 0 or p in seen:
            return chain
        chain.append(p)
        seen.add(p)
        t = p


def _topological(cp: CompiledProblem, rank: list[tuple[float, float, int]]) -> Iterator[int]:
    """The tasks in a topological order of the waits, the lowest ``rank`` first among those
    ready (a task's successors become ready once the caller resumes after it)."""
    indegree = [len(p) for p in cp.preds]
    heap = [rank[i] for i in range(len(cp.ids)) if indegree[i] == 0]
    heapq.heapify(heap)
    while heap:
        _, _, i = heapq.heappop(heap)
        yield int(i)
        for j in cp.succs[i]:
            indegree[j] -= 1
            if indegree[j] == 0:
                heapq.heappush(heap, rank[j])


def initial_solution(cp: CompiledProblem, schedule: Schedule) -> tuple[list[int], list[int]]:
    """The (order, robots) of ``schedule``: tasks by start time, kept topological for the waits."""
    index = {t: i for i, t in enumerate(cp.ids)}
    r_index = {r: i for i, r in enumerate(cp.robots)}
    robot = [0] * len(cp.ids)
    rank: list[tuple[float, float, int]] = [(0, 0, i) for i in range(len(cp.ids))]
    for a in schedule.assignments:
        i = index[a.task]
        robot[i] = r_index[a.robots[0]]
        rank[i] = (a.start, a.end, i)
    return list(_topological(cp, rank)), robot


def to_schedule(cp: CompiledProblem, robot: list[int], d: Decoded, metadata: dict | None = None) -> Schedule:
    """The decoded times as a :class:`Schedule`."""
    return Schedule(
        assignments=tuple(
            Assignment(cp.ids[i], (cp.robots[robot[i]],), d.start[i], d.finish[i]) for i in range(len(cp.ids))
        ),
        metadata=dict(metadata or {}),
    )


def _moved(order: list[int], task: int, to: int) -> list[int]:
    """``order`` with ``task`` taken out and put at index ``to`` of the remaining list."""
    out = [t for t in order if t != task]
    out.insert(to, task)
    return out


def _neighbours(
    cp: CompiledProblem, order: list[int], robot: list[int], d: Decoded, rng: random.Random
) -> Iterator[tuple[list[int], list[int], int]]:
    """Candidate (order, robots, first changed position) triples around the critical chain,
    in random order."""
    pos = {t: k for k, t in enumerate(order)}
    moves: list[tuple[int, int, int]] = []
    for t in critical_chain(cp, robot, d):
        for r in cp.capable[t]:
            if r != robot[t]:
                moves.append((_MOVE_ROBOT, t, r))
        kind, p = d.why[t]
        if kind in (_ROBOT, _PROXIMITY) and p >= 0:
            moves.append((_MOVE_AHEAD, t, p))
            moves.append((_MOVE_BEHIND, p, t))
            kind2, p2 = d.why[p]  # and ahead of (behind) the one that bound p, too
            if kind2 in (_ROBOT, _PROXIMITY) and p2 >= 0:
                moves.append((_MOVE_AHEAD, t, p2))
                moves.append((_MOVE_BEHIND, p2, t))
        if d.late > 0:  # repairing: a task on the late chain may jump ahead of any earlier task
            lo = max((pos[q] + 1 for q, _ in cp.preds[t]), default=0)
            moves.extend((_MOVE_AHEAD, t, order[k]) for k in range(lo, pos[t]))
    rng.shuffle(moves)
    for move, a, b in moves:
        if move == _MOVE_ROBOT:
            new_robot = list(robot)
            new_robot[a] = b
            yield order, new_robot, pos[a]
        elif move == _MOVE_AHEAD:  # a before b: a's wait-predecessors must already come before b
            if all(pos[p] < pos[b] for p, _ in cp.preds[a]):
                yield _moved(order, a, pos[b]), robot, pos[b]
        elif all(pos[s] > pos[b] for s in cp.succs[a]):  # a behind b: a's wait-successors come after b
            yield _moved(order, a, pos[b]), robot, pos[a]  # b shifts left by one once a is out


def _perturbed(cp: CompiledProblem, order: list[int], robot: list[int], rng: random.Random) -> tuple[list[int], list[int]]:
    """A few random moves: a task to another robot, or to another place within its wait window."""
    order, robot = list(order), list(robot)
    for _ in range(PERTURB_MOVES):
        t = rng.randrange(len(order))
        if len(cp.capable[t]) > 1 and rng.random() < 0.5:
            robot[t] = rng.choice([r for r in cp.capable[t] if r != robot[t]])
            continue
        pos = {x: k for k, x in enumerate(order)}
        lo = max((pos[p] + 1 for p, _ in cp.preds[t]), default=0)
        hi = min((pos[s] for s in cp.succs[t]), default=len(order))
        rest = [x for x in order if x != t]  # lo <= pos[t] < hi: only hi shifts once t is out
        hi -= 1
        rest.insert(rng.randint(lo, max(lo, hi)), t)
        order = rest
    return order, robot


def improve(
    problem: TemporalProblem,
    schedule: Schedule,
    *,
    time_limit: float = 1.0,
    patience: int = DEFAULT_PATIENCE,
    seed: int = 0,
) -> SearchOutcome:
    """Shorten ``schedule`` (complete and valid for ``problem``, which must be
    :func:`supported`) by the critical-path local search, within ``time_limit`` seconds.
    The result is never longer than ``schedule``."""
    t0 = time.perf_counter()
    cp = compile_problem(problem)
    initial = max((a.end for a in schedule.assignments), default=0)
    order, robot = initial_solution(cp, schedule)
    start = decode(cp, order, robot)
    if start is None or start.late > 0 or start.makespan > initial:  # not for a valid schedule; keep it
        return SearchOutcome(schedule, initial, 1, 0, 0, time.perf_counter() - t0, [(0.0, initial)])
    out = _search(problem, cp, order, robot, start, t0, time_limit, patience, seed)
    if out.schedule is None:  # cannot be: the start itself meets every deadline
        return SearchOutcome(schedule, initial, out.decodings, 0, out.rounds, time.perf_counter() - t0, out.trace[:1])
    return out


def repair(
    problem: TemporalProblem, *, time_limit: float = 1.0, patience: int = DEFAULT_PATIENCE, seed: int = 0
) -> SearchOutcome:
    """A schedule for ``problem`` (which must be :func:`supported`) from scratch: a greedy
    list schedule (earliest deadline first, each task on the robot that finishes it first)
    whose deadline overruns the search then drives to zero, before it shortens the
    makespan. ``schedule`` is ``None`` when no overrun-free schedule was found in time.

    Why: a rollout that dead-ends leaves nothing to improve; the lateness in the search's
    key turns the same moves into a repair of a start that misses deadlines."""
    t0 = time.perf_counter()
    cp = compile_problem(problem)
    order, robot = greedy_start(cp)
    start = decode(cp, order, robot)
    assert start is not None  # a topological order decodes
    out = _search(problem, cp, order, robot, start, t0, time_limit, patience, seed)
    out.from_scratch = True
    return out


def search(
    problem: TemporalProblem, schedule: Schedule | None, *, time_limit: float = 1.0,
    patience: int = DEFAULT_PATIENCE, seed: int = 0,
) -> SearchOutcome:
    """:func:`improve` ``schedule``, or, without one, :func:`repair` from scratch."""
    if schedule is None:
        return repair(problem, time_limit=time_limit, patience=patience, seed=seed)
    return improve(problem, schedule, time_limit=time_limit, patience=patience, seed=seed)


def greedy_start(cp: CompiledProblem) -> tuple[list[int], list[int]]:
    """Tasks in earliest-deadline-first topological order (then release, then index), each
    on the robot that would finish it first after the tasks before it."""
    rank: list[tuple[float, float, int]] = [(cp.deadline[i], cp.release[i], i) for i in range(len(cp.ids))]
    order: list[int] = []
    robot = [0] * len(cp.ids)
    finish = [0] * len(cp.ids)
    free = [0] * len(cp.robots)
    cell_finish = [0] * len(cp.near)
    for t in _topological(cp, rank):
        ready = max([cp.release[t], *(finish[p] + w for p, w in cp.preds[t])])
        if cp.cell[t] >= 0:
            ready = max([ready, *(cell_finish[k] for k in cp.near[cp.cell[t]])])
        ends = {r: max(ready, free[r]) + cp.durations[t][r] for r in cp.capable[t]}  # type: ignore[operator]
        best = min(ends, key=lambda r: (ends[r] > cp.robot_end[r], ends[r], r))  # a robot that fails first: last
        robot[t] = best
        finish[t] = free[best] = ends[best]
        if cp.cell[t] >= 0:
            cell_finish[cp.cell[t]] = max(cell_finish[cp.cell[t]], finish[t])
        order.append(t)
    return order, robot


def _search(
    problem: TemporalProblem, cp: CompiledProblem, order: list[int], robot: list[int], current: Decoded,
    t0: float, time_limit: float, patience: int, seed: int,
) -> SearchOutcome:
    """The iterated local search from ``current`` (the decoding of ``order`` on
    ``robot``): first improvement around the critical chain, a perturbation of the best at
    each local optimum, until ``time_limit`` (from ``t0``) or ``patience`` perturbations in
    a row without a lower (lateness, makespan)."""
    rng = random.Random(seed)
    best, best_order, best_robot = current, order, robot
    decodings, improvements, rounds, stale = 1, 0, 0, 0
    trace = [(time.perf_counter() - t0, current.makespan)] if current.late == 0 else []
    deadline = t0 + max(0.0, float(time_limit))
    while time.perf_counter() < deadline and stale < patience:
        improved = False
        for cand_order, cand_robot, same_until in _neighbours(cp, order, robot, current, rng):
            cand = decode(cp, cand_order, cand_robot, base=current, same_until=same_until, beat=current.key)
            decodings += 1
            if cand is not None:
                order, robot, current, improved = cand_order, cand_robot, cand, True
                break
            # every decoding: at 2,000 tasks one takes milliseconds (tens on a loaded machine), so a
            # check every few dozen ended the search seconds past its limit
            if time.perf_counter() >= deadline:
                break
        if improved:
            if current.key < best.key:
                if current.key[:2] < best.key[:2]:
                    stale = 0
                    if current.late == 0:
                        improvements += 1
                        trace.append((time.perf_counter() - t0, current.makespan))
                best, best_order, best_robot = current, order, robot
            continue
        rounds += 1  # a local optimum: perturb the best and search again
        stale += 1
        for _ in range(PERTURB_TRIES):
            if time.perf_counter() >= deadline:
                break
            o, r = _perturbed(cp, best_order, best_robot, rng)
            cand = decode(cp, o, r)
            decodings += 1
            # once a schedule meets every deadline, a perturbation that misses one is drawn
            # again (the search would only spend its time repairing it); before, any is taken
            if cand is not None and (cand.late == 0 or best.late > 0):
                order, robot, current = o, r, cand
                break
    seconds = time.perf_counter() - t0
    if best.late > 0:
        return SearchOutcome(None, None, decodings, improvements, rounds, seconds, trace)
    result = to_schedule(cp, best_robot, best)
    # the decoder and the validator disagree: nothing found (validate() keeps the verdict, so
    # the contract's check of the same schedule object does not run the validator again)
    if validate(problem, result):
        return SearchOutcome(None, None, decodings, 0, rounds, seconds, trace[:1])
    return SearchOutcome(result, best.makespan, decodings, improvements, rounds, seconds, trace)
