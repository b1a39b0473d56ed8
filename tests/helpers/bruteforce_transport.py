"""Exact optimum of a tiny transport instance by enumeration, independent of robosched's models.

Scope (where this enumeration is exact): at most one robot, no buffers, every operation
with exactly one eligible machine and consecutive operations of a job on different
machines (so every job's route is fixed), no zones or move conflicts (they only restrict
*different* robots). Without robots it is a classic job shop.

Semantics (robosched/problems/transport.py and its validator): operation ``(j, k)`` runs
``processing`` on its machine and starts at least ``setup`` after the job arrives there.
With a robot, job ``j`` is carried start -> machine(op 0) -> ... -> machine(op n-1)
(-> end when ``return_to_end``); a move lasts at least the quickest route from ``a`` to ``b``
over ``loaded``, is picked up only after the operation it leaves has ended, and the robot
drives empty by the quickest route over ``empty`` from ``x`` to ``a`` from its last drop-off (or its start station) to the next pick-up, one move at a time. Machines
hold one job: non-blocking, busy ``[start - setup, end)``; blocking, from the job's
arrival to its pick-up (its last operation's end when nothing picks it up). A robot
cannot drop a job at a full blocking machine and pick another up there at the same
instant (it has one gripper). Makespan: the latest operation end or move drop-off.

Why enumeration is exact: a schedule orders the robot's moves (by start) and each
machine's stays. Fixing those orders makes every constraint a difference constraint; the
least solution (longest paths from time 0, Bellman-Ford) is feasible whenever any schedule
with those orders is, and minimises every event time at once. Enumerating every
interleaving of the jobs' move chains and every order of each machine's operations
therefore finds the optimum.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

from robosched.problems.schedule import Move, OperationRun, Schedule
from robosched.problems.transport import TransportProblem
from tests.helpers.bruteforce_temporal import least_solution

Edge = tuple[int, int, int]


@dataclass
class BruteResult:
    makespan: int | None
    schedule: Schedule | None
    candidates: int


def in_scope(problem: TransportProblem) -> bool:
    if len(problem.robots) > 1 or (problem.buffers and problem.robots):
        return False
    for job in problem.jobs:
        if any(len(op.machines) != 1 for op in job.operations):
            return False
        if problem.robots and any(a.machines == b.machines for a, b in itertools.pairwise(job.operations)):
            return False
    return True


def quickest(matrix: tuple[tuple[int, ...], ...]) -> list[list[int]]:
    """The quickest route between every two stations (Floyd-Warshall): a robot may drive
    through other stations, written here again so the oracle does not read the models' own."""
    n = len(matrix)
    d = [list(row) for row in matrix]
    for k in range(n):
        for i in range(n):
            for j in range(n):
                d[i][j] = min(d[i][j], d[i][k] + d[k][j])
    return d


def _interleavings(chains: list[list[int]]) -> list[list[int]]:
    """Every merge of the chains that keeps each chain's order."""
    out: list[list[int]] = []

    def rec(pos: list[int], acc: list[int]) -> None:
        if len(acc) == sum(map(len, chains)):
            out.append(list(acc))
            return
        for c, chain in enumerate(chains):
            if pos[c] < len(chain):
                acc.append(chain[pos[c]])
                pos[c] += 1
                rec(pos, acc)
                pos[c] -= 1
                acc.pop()

    rec([0] * len(chains), [])
    return out


def solve_bruteforce(problem: TransportProblem) -> BruteResult:
    assert in_scope(problem), "outside the enumeration's scope"
    setup = {s.id: s.setup for s in problem.stations}
    pos = {s.id: i for i, s in enumerate(problem.stations)}
    loaded, empty = quickest(problem.loaded), quickest(problem.empty)
    jobs = problem.jobs
    nodes = 1
    S: dict[tuple[int, int], int] = {}
    E: dict[tuple[int, int], int] = {}
    for j, job in enumerate(jobs):
        for k in range(len(job.operations)):
            S[j, k], E[j, k] = nodes, nodes + 1
            nodes += 2
    machine_of = {(j, k): job.operations[k].machines[0] for j, job in enumerate(jobs) for k in range(len(job.operations))}

    fixed: list[Edge] = []
    for (j, k), s in S.items():
        p = jobs[j].operations[k].processing
        fixed += [(s, E[j, k], p), (E[j, k], s, -p)]

    # moves: (job, index, origin, destination); index k < n brings the job to op k
    moves: list[tuple[int, int, str, str]] = []
    P: list[int] = []
    D: list[int] = []
    if problem.robots:
        for j, job in enumerate(jobs):
            n = len(job.operations)
            stops = [job.start, *(machine_of[j, k] for k in range(n))]
            if problem.return_to_end:
                stops.append(job.end)
            for k in range(len(stops) - 1):
                moves.append((j, k, stops[k], stops[k + 1]))  # type: ignore[arg-type]
                P.append(nodes)
                D.append(nodes + 1)
                nodes += 2
        for i, (j, k, a, b) in enumerate(moves):
            fixed.append((P[i], D[i], loaded[pos[a]][pos[b]]))
            if k > 0:
                fixed.append((E[j, k - 1], P[i], 0))  # leave only after the operation
            if k < len(jobs[j].operations):
                fixed.append((D[i], S[j, k], setup[b]))  # set-up after arrival
    else:
        for j, job in enumerate(jobs):
            for k in range(len(job.operations)):
                m = machine_of[j, k]
                src = 0 if k == 0 else E[j, k - 1]
                fixed.append((src, S[j, k], setup[m]))  # blocking: the leave time is in the machine order
    move_index = {(j, k): i for i, (j, k, _, _) in enumerate(moves)}

    def arrive(j: int, k: int) -> tuple[int, int]:
        """(node, offset): the stay of (j, k) on its machine starts at x[node] + offset."""
        if problem.robots:
            return D[move_index[j, k]], 0
        return S[j, k], -setup[machine_of[j, k]]

    def leaves(j: int, k: int) -> list[tuple[int, int]]:
        """(node, offset) terms whose max is when (j, k)'s machine stay ends."""
        if not problem.blocking:
            return [(E[j, k], 0)]
        if problem.robots:
            nxt = move_index.get((j, k + 1))
            return [(E[j, k], 0)] if nxt is None else [(P[nxt], 0)]
        if k + 1 < len(jobs[j].operations):
            return [(E[j, k], 0), (S[j, k + 1], -setup[machine_of[j, k + 1]])]
        return [(E[j, k], 0)]

    def start_of_stay(j: int, k: int) -> tuple[int, int]:
        if problem.blocking:
            return arrive(j, k)
        return S[j, k], -setup[machine_of[j, k]]

    by_machine: dict[str, list[tuple[int, int]]] = {}
    for key, m in machine_of.items():
        by_machine.setdefault(m, []).append(key)
    machine_orders = list(itertools.product(*[list(itertools.permutations(v)) for v in by_machine.values()]))

    chains: list[list[int]] = [[] for _ in jobs]
    for i, (j, _, _, _) in enumerate(moves):
        chains[j].append(i)
    robot_orders = _interleavings(chains) if problem.robots else [[]]

    best: tuple[int, list[int], list[int]] | None = None
    count = 0
    for seq in robot_orders:
        robot_edges: list[Edge] = []
        if problem.robots:
            here = problem.robots[0].start
            prev = None
            ok = True
            for i in seq:
                j, k, a, b = moves[i]
                if prev is not None:
                    pj, _, _, pb = moves[prev]
                    if problem.blocking and pb == a and pj != j:
                        ok = False  # drop at a full blocking machine, then pick up there: a swap
                        break
                robot_edges.append((0 if prev is None else D[prev], P[i], empty[pos[here]][pos[a]]))
                here, prev = b, i
            if not ok:
                continue
        for orders in machine_orders:
            edges = fixed + robot_edges
            for order in orders:
                for (ja, ka), (jb, kb) in itertools.pairwise(order):
                    node_b, off_b = start_of_stay(jb, kb)
                    for node_a, off_a in leaves(ja, ka):
                        edges.append((node_a, node_b, off_a - off_b))
            count += 1
            x = least_solution(nodes, edges)
            if x is None:
                continue
            ms = max([x[e] for e in E.values()] + [x[d] for d in D])
            if best is None or ms < best[0]:
                best = (ms, x, seq)
    if best is None:
        return BruteResult(None, None, count)
    ms, x, seq = best
    ops = tuple(
        OperationRun(jobs[j].id, k, machine_of[j, k], x[S[j, k]], x[E[j, k]]) for (j, k) in sorted(S)
    )
    mv = tuple(
        Move(problem.robots[0].id, jobs[moves[i][0]].id, moves[i][2], moves[i][3], x[P[i]], x[D[i]]) for i in seq
    )
    return BruteResult(ms, Schedule(operations=ops, moves=mv), count)
