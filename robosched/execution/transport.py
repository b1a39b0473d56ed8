"""The transport kind in execution: a plan's operations and moves as activities, the realised
cell, and re-planning from an executed state.

Why a module of its own: a transport plan is not one row per task but operations on
machines and moves by robots, and the cell's rules (set-up, blocking, buffers, zones,
move conflicts, empty travel) become precedences between them. Dispatching a plan keeps
every order it fixed (each machine's operations, each robot's moves, each buffer slot's
stays, each zone's moves) and starts everything as early as those orders and the
realised durations allow; so an executed schedule of a valid plan passes the validator
against the realised cell (tested), whatever the noise.

Activities (ids ``J1/op0`` for operation 0 of job J1, ``J1/mv0`` for the job's first move in
time order; the noise draws one factor per operation: processing times vary, robot
travel does not):

* a job's items in plan order: a move after the previous item ends; an operation after
  the move that brought the job plus the machine's set-up, or right after the job's
  previous operation on the same machine (without robots: after the previous operation
  plus the next machine's set-up);
* each machine's operations in plan order (another stay: after the set-up); with
  blocking a new stay arrives only once the previous job was picked up (``after_start``
  on that pick-up), and a stay without robots begins once the previous job left;
* each robot's moves in plan order, with the empty drive (and the one-gripper swap gap)
  between them; the first one after the drive from the robot's start station;
* each buffer slot's stays in plan order (the slots as the plan's stays fill them);
* each zone's moves, and each move-conflict pair, in plan order;
* breakdowns: an operation never works in a down window (one caught by a breakdown
  restarts after the repair, with its set-up; the executed row is the completed run);
* robot failures: a failing robot finishes the move in hand (the problem module's rule)
  and starts nothing more, so what it was to carry waits (blocked) without a re-plan.

Re-planning (:func:`replan`) builds the *known* cell at the disruption: processing done as
it ran, running as planned (at least until just after now), the rest as planned; robots
failed so far; breakdowns begun so far. The executed prefix (done and running items) is
resumed by the dispatcher's core (:meth:`~robosched.heuristics.transport_dispatch.Dispatcher.resume`),
and the rest is planned by a rule (``fifo``, ``priority``), the DQN (``dqn``), the hop
policy (``hopnet``: greedy, :data:`REPLAN_SAMPLES` seeded samples and the greedy rollout
without buffers, the best kept), CP-SAT
with the prefix fixed (``cpsat``: hinted with the best resumed rule; ``dqn+cpsat`` and
``hopnet+cpsat``: hinted with the resumed policy), or the MILP with the prefix fixed (``milp``, HiGHS: started from
the best buffer-free resumed rule; it has no buffer visits, so a prefix with one keeps
the best resumed rule).
"""

from __future__ import annotations

import time
from dataclasses import replace
from itertools import pairwise
from typing import Any

from robosched.analysis.transport import handover_gap
from robosched.errors import InputError
from robosched.execution.disturbances import MachineDown, RobotDown, realised
from robosched.execution.simulator import Activity, Execution
from robosched.problems import Move, OperationRun, Schedule, TransportProblem
from robosched.problems.transport import Breakdown, Job, Operation, RobotFailure

Row = OperationRun | Move
# CP-SAT's own work around its time limit (loading, presolve, extraction), measured on the
# IFAC cell: kept out of the limit so that a re-plan ends within its budget
CPSAT_OVERHEAD_S = 0.05
REPLAN_METHODS = ("fifo", "priority", "dqn", "hopnet", "cpsat", "dqn+cpsat", "hopnet+cpsat", "milp")
# the hop policy's sampled rollouts after its greedy one when re-planning (seeded, so a
# re-plan is reproducible; four of the IFAC cell's ~8 ms rollouts fit 100 ms on a busy core)
REPLAN_SAMPLES = 3


def op_id(job: str, k: int) -> str:
    return f"{job}/op{k}"


def task_ids(problem: TransportProblem) -> list[str]:
    """One id per operation: what duration noise draws a factor for."""
    return [op_id(j.id, k) for j in problem.jobs for k in range(len(j.operations))]


def rows_of(schedule: Schedule) -> dict[str, Row]:
    """A schedule's operations and moves by id (a job's moves numbered in time order)."""
    rows: dict[str, Row] = {op_id(o.job, o.operation): o for o in schedule.operations}
    per_job: dict[str, list[Move]] = {}
    for m in schedule.moves:
        per_job.setdefault(m.job, []).append(m)
    for job, moves in per_job.items():
        for i, m in enumerate(sorted(moves, key=lambda m: (m.start, m.end))):
            rows[f"{job}/mv{i}"] = m
    return rows


def plan_rows(problem: TransportProblem, schedule: Schedule) -> dict[str, Row]:
    rows = rows_of(schedule)
    missing = [t for t in task_ids(problem) if t not in rows]
    if missing:
        raise InputError("result", f"the plan has no row for operation {missing[0]!r}: simulate a complete schedule")
    return rows


def makespan_rows(problem: TransportProblem, rows: dict[str, Row]) -> dict[str, Row]:
    """The rows that the delay watch compares (the operations)."""
    return {k: r for k, r in rows.items() if isinstance(r, OperationRun)}


def _duration(problem: TransportProblem, rid: str, row: Row, factors: dict[str, float]) -> int:
    if isinstance(row, OperationRun):
        return realised(problem.job(row.job).operations[row.operation].processing, factors.get(rid, 1.0))
    return row.end - row.start


def activities(
    problem: TransportProblem, rows: dict[str, Row], factors: dict[str, float],
    fixed: dict[str, tuple[int, int]] | None = None, downs: tuple[MachineDown, ...] = (),
) -> tuple[list[Activity], dict[str, list[str]]]:
    """The rows as activities and each machine's and robot's queue in plan order (see the
    module docstring). ``fixed``: items already running or done; ``downs``: breakdowns."""
    fixed = fixed or {}
    setup = {s.id: s.setup for s in problem.stations}
    kind = {s.id: s.kind for s in problem.stations}
    windows: dict[str, tuple[tuple[int, int], ...]] = {}
    for b in downs:
        windows[b.machine] = (*windows.get(b.machine, ()), (b.time, b.time + b.repair))
    for b in problem.breakdowns:
        windows[b.machine] = (*windows.get(b.machine, ()), (b.start, b.end))
    acts: dict[str, Activity] = {}
    for rid, row in rows.items():
        res = (row.machine,) if isinstance(row, OperationRun) else (row.robot,)
        a = Activity(rid, res, _duration(problem, rid, row, factors), fixed=fixed.get(rid),
                     interruptible=isinstance(row, OperationRun))
        if isinstance(row, OperationRun) and row.machine in windows:
            a.windows, a.lead = windows[row.machine], setup[row.machine]
        acts[rid] = a
    # what has run first (at its executed times), then the plan: a plan row's time may lie before
    # an executed one's (the plan was made before the delays), never its turn
    order = sorted(rows, key=lambda k: (k not in fixed, rows[k].start, rows[k].end,
                                        0 if isinstance(rows[k], OperationRun) else 1, k))
    queues: dict[str, list[str]] = {}
    for rid in order:
        queues.setdefault(acts[rid].robots[0], []).append(rid)
    by_job: dict[str, list[str]] = {}
    for rid in order:
        by_job.setdefault(rows[rid].job, []).append(rid)
    prev_in_job: dict[str, str] = {}
    for items in by_job.values():
        for prev, cur in pairwise(items):
            prev_in_job[cur] = prev
            p, c = rows[prev], rows[cur]
            if isinstance(c, Move):
                acts[cur].after.append((prev, 0))
            elif isinstance(p, Move):
                acts[cur].after.append((prev, setup[c.machine]))
            else:
                same_stay = problem.has_transport and p.machine == c.machine
                acts[cur].after.append((prev, 0 if same_stay else setup[c.machine]))
        first = rows[items[0]]
        if isinstance(first, OperationRun):
            acts[items[0]].release = setup[first.machine]
    _machines(problem, rows, acts, queues, prev_in_job, by_job, setup)
    if problem.has_transport:
        _robots(problem, rows, acts, queues)
        _buffers(problem, rows, acts, kind, by_job, set(fixed))
        _zones_and_conflicts(problem, rows, acts, order)
    return list(acts.values()), queues


def _machines(
    problem: TransportProblem, rows: dict[str, Row], acts: dict[str, Activity], queues: dict[str, list[str]],
    prev_in_job: dict[str, str], by_job: dict[str, list[str]], setup: dict[str, int],
) -> None:
    """Each machine's operations in plan order: set-up between stays; blocking stays in turn."""
    nxt = {prev: cur for cur, prev in prev_in_job.items()}
    for m in problem.machines:
        ops = queues.get(m.id, [])
        for x, y in pairwise(ops):
            same_stay = prev_in_job.get(y) == x and problem.has_transport
            if not problem.blocking:
                acts[y].after.append((x, 0 if same_stay else setup[m.id]))
                continue
            if same_stay:
                continue
            leave = nxt.get(x)  # the job's next item after x: its pick-up (robots) or next operation
            if problem.has_transport:
                arrive = prev_in_job.get(y)  # the move that brings y's job here
                if arrive is None or not isinstance(rows[arrive], Move):
                    acts[y].after.append((x, setup[m.id]))
                    continue
                if leave is not None and isinstance(rows[leave], Move):
                    acts[arrive].end_after.append((leave, 0, "start"))
                else:
                    acts[arrive].end_after.append((x, 0, "end"))
            else:
                if leave is not None:
                    lr = rows[leave]
                    assert isinstance(lr, OperationRun)
                    acts[y].after_start.append((leave, setup[m.id] - setup[lr.machine]))
                acts[y].after.append((x, setup[m.id]))


def _robots(problem: TransportProblem, rows: dict[str, Row], acts: dict[str, Activity],
            queues: dict[str, list[str]]) -> None:
    """Each robot's moves in plan order, the empty drive (and the swap gap) in between."""
    for r in problem.robots:
        moves = queues.get(r.id, [])
        if not moves:
            continue
        first = rows[moves[0]]
        assert isinstance(first, Move)
        acts[moves[0]].release = problem.empty_time(r.start, first.origin)
        for x, y in pairwise(moves):
            a, b = rows[x], rows[y]
            assert isinstance(a, Move) and isinstance(b, Move)
            acts[y].after.append((x, handover_gap(problem, a.destination, b.origin, a.job == b.job)))


def _buffers(problem: TransportProblem, rows: dict[str, Row], acts: dict[str, Activity], kind: dict[str, str],
             by_job: dict[str, list[str]], fixed: set[str]) -> None:
    """Buffer stays (a move in, the job's next move out) in slots as the plan fills them."""
    stays: dict[str, list[tuple[str, str | None]]] = {}
    for items in by_job.values():
        moves = [i for i in items if isinstance(rows[i], Move)]
        for x, y in zip(moves, [*moves[1:], None], strict=False):
            mv = rows[x]
            assert isinstance(mv, Move)
            if kind.get(mv.destination) == "buffer":
                stays.setdefault(mv.destination, []).append((x, y))
    for buffer, items in stays.items():
        capacity = problem.station(buffer).capacity or len(items)
        slots: list[tuple[int, str | None]] = []  # (free from, the stay's move out)
        for into, out in sorted(items, key=lambda s: (s[0] not in fixed, rows[s[0]].end)):
            arrive = rows[into].end
            k = next((i for i, (free, _) in enumerate(slots) if free <= arrive), None)
            if k is None and len(slots) < capacity:
                slots.append((0, None))
                k = len(slots) - 1
            elif k is None:  # (executed and planned times mixed after a re-plan) the slot freed first
                k = min(range(len(slots)), key=lambda i: slots[i][0])
            prev_out = slots[k][1]
            if prev_out is not None:
                acts[into].end_after.append((prev_out, 0, "start"))
            slots[k] = (rows[out].start if out is not None else 10**12, out)


def _zones_and_conflicts(problem: TransportProblem, rows: dict[str, Row], acts: dict[str, Activity],
                         order: list[str]) -> None:
    """A zone's moves, and the moves of a conflict pair, one after another in plan order."""
    moves = [k for k in order if isinstance(rows[k], Move)]
    for z in problem.zones:
        inside = [k for k in moves if rows[k].origin in z.stations or rows[k].destination in z.stations]  # type: ignore[union-attr]
        for x, y in pairwise(inside):
            acts[y].after.append((x, 0))
    for c in problem.move_conflicts:
        pats = {tuple(c.first), tuple(c.second)}
        hit = [k for k in moves if (rows[k].origin, rows[k].destination) in pats]  # type: ignore[union-attr]
        for i, x in enumerate(hit):
            for y in hit[i + 1:]:
                mx, my = rows[x], rows[y]
                assert isinstance(mx, Move) and isinstance(my, Move)
                pair = {(mx.origin, mx.destination), (my.origin, my.destination)}
                if mx.robot != my.robot and (pair == pats or len(pats) == 1):
                    acts[y].after.append((x, 0))


def executed_schedule(rows: dict[str, Row], run: Execution) -> Schedule:
    """Every finished item, at its executed times, with its (last) plan's machine or robot."""
    ops, moves = [], []
    for rid, row in rows.items():
        if rid not in run.end:
            continue
        s, e = run.start[rid], run.end[rid]
        if isinstance(row, OperationRun):
            ops.append(replace(row, start=s, end=e))
        else:
            moves.append(replace(row, start=s, end=e))
    return Schedule(operations=tuple(sorted(ops, key=lambda o: (o.start, o.job, o.operation))),
                    moves=tuple(sorted(moves, key=lambda m: (m.start, m.robot))))


def _with_processing(problem: TransportProblem, processing: dict[str, int]) -> TransportProblem:
    jobs = tuple(
        Job(j.id, tuple(Operation(op.machines, processing.get(op_id(j.id, k), op.processing))
                        for k, op in enumerate(j.operations)), j.start, j.end)
        for j in problem.jobs
    )
    return replace(problem, jobs=jobs)


def realised_problem(problem: TransportProblem, factors: dict[str, float], failures: tuple[RobotDown, ...] = (),
                     downs: tuple[MachineDown, ...] = ()) -> TransportProblem:
    """The cell as it happened: processing times times their factors, the failures and
    breakdowns added (the validator then checks an executed schedule against it)."""
    proc = {op_id(j.id, k): realised(op.processing, factors.get(op_id(j.id, k), 1.0))
            for j in problem.jobs for k, op in enumerate(j.operations)}
    out = _with_processing(problem, proc)
    return _with_disruptions(out, failures, downs)


def _with_disruptions(problem: TransportProblem, failures: tuple[RobotDown, ...],
                      downs: tuple[MachineDown, ...]) -> TransportProblem:
    known = {f.robot for f in problem.failures}
    fails = (*problem.failures, *(RobotFailure(f.robot, f.time) for f in failures if f.robot not in known))
    breaks = (*problem.breakdowns, *(Breakdown(b.machine, b.time, b.time + b.repair) for b in downs))
    return replace(problem, failures=fails, breakdowns=breaks)


# ---------------------------------------------------------------------------- re-planning
def replan(
    problem: TransportProblem, rows: dict[str, Row], run: Execution, t: int, method: str, budget: float,
    factors: dict[str, float], failed: dict[str, int], downs: tuple[MachineDown, ...], seed: int = 0,
) -> tuple[dict[str, Row] | None, str, Any]:
    """(new rows for what is not done or running, why not if None, the solver's result)
    for the executed state of ``run`` at ``t`` (see the module docstring)."""
    t0 = time.perf_counter()
    prefix: dict[str, Row] = {}
    processing: dict[str, int] = {}
    for rid in [*run.end, *run.running]:
        row = rows[rid]
        s = run.start[rid]
        if rid in run.end and run.end[rid] <= t:
            e = run.end[rid]
        elif isinstance(row, OperationRun):
            planned = problem.job(row.job).operations[row.operation].processing
            e = max(s + planned, t + 1)
        else:  # a move still running at t ends after it (one held at a full station: maybe much later)
            e = max(s + (row.end - row.start), t + 1)
        prefix[rid] = replace(row, start=s, end=e)
        if isinstance(row, OperationRun):
            processing[rid] = e - s
    known = _with_disruptions(
        _with_processing(problem, processing),
        tuple(RobotDown(r, ft) for r, ft in failed.items()),
        tuple(b for b in downs if b.time <= t),
    )
    ops = [r for r in prefix.values() if isinstance(r, OperationRun)]
    moves = [r for r in prefix.values() if isinstance(r, Move)]
    if len(ops) == sum(len(j.operations) for j in problem.jobs) and not _returns_left(known, moves):
        return {}, "", None
    from robosched.heuristics.transport_dispatch import StuckState

    try:
        schedule, why, res = _plan_rest(known, ops, moves, t, method, t0 + budget, seed)
    except StuckState as exc:
        return None, str(exc), None
    if schedule is None:
        return None, why, res
    # the rest, and any running move the resume had to redirect (a full station that only
    # the robot holding a job at its door could have cleared: the job goes to a buffer)
    new = {k: r for k, r in rows_of(schedule).items()
           if k not in prefix or (isinstance(r, Move) and r.destination != prefix[k].destination)}
    return new, "", res


def _returns_left(problem: TransportProblem, moves: list[Move]) -> bool:
    if not (problem.has_transport and problem.return_to_end):
        return False
    delivered = {m.job for m in moves if m.destination == problem.job(m.job).end}
    return len(delivered) < len(problem.jobs)


def _plan_rest(problem: TransportProblem, ops: list[OperationRun], moves: list[Move], t: int, method: str,
               deadline: float, seed: int) -> tuple[Schedule | None, str, Any]:
    """The rest by ``method``, done by ``deadline`` (a ``perf_counter`` time) where CP-SAT
    runs: model building and the hint's rollout count against it."""
    from robosched.heuristics.fifo import first_in
    from robosched.heuristics.transport_dispatch import Dispatcher, StuckState
    from robosched.heuristics.transport_priority import RULES, default_scheme
    from robosched.validate import makespan

    scheme = default_scheme(problem)
    buffer_ids = {b.id for b in problem.buffers}
    # CP-SAT's model with buffer visits is ten times larger (IFAC cell: 15k constraints, 0.16 s
    # to build, against 1.6k and 16 ms), and the MILP has none: where the cell has buffers and
    # the prefix visits none, a buffer-free continuation is the exact models' start
    buffer_free = bool(buffer_ids) and not any({m.origin, m.destination} & buffer_ids for m in moves)

    def by_rule(rule: Any, buffers: bool = True) -> tuple[Schedule | None, str]:
        core = Dispatcher(problem, buffers=buffers)
        out = core.run(rule, scheme, state=core.resume(ops, moves, t))
        return out.schedule, out.message

    def buffer_free_rules(rules: tuple) -> list[Schedule]:
        """The rules' continuations in the cell without its buffers (none if that state is
        stuck: without buffers a held job cannot be set down)."""
        try:
            return [x for x, _ in (by_rule(r, False) for r in rules) if x is not None]
        except StuckState:
            return []

    def best(found: list[Schedule]) -> Schedule | None:
        return min(found, key=lambda x: makespan(problem, x)) if found else None

    if method in ("fifo", "priority"):
        sched, why = by_rule(first_in if method == "fifo" else RULES["mwkr"])
        return sched, why, None
    if method in ("dqn", "dqn+cpsat"):
        from robosched.learning.transport.network import load_model
        from robosched.learning.transport.policy import rollout

        net, _ = load_model(None)
        sched, _, why = rollout(net, problem, resume=(ops, moves, t))
        if method == "dqn" or sched is None:
            return sched, why, None
        hint = None
        if buffer_free:
            try:
                hint = rollout(net, problem, buffers=False, resume=(ops, moves, t))[0]
            except StuckState:
                hint = None
        return _fixed_prefix_cpsat(problem, ops, moves, t, hint or sched, deadline, seed, fallback=sched)
    if method in ("hopnet", "hopnet+cpsat"):
        from robosched.learning.transport.hop_policy import rollouts

        ep, _ = rollouts(problem, None, samples=REPLAN_SAMPLES, seed=seed, resume=(ops, moves, t), deadline=deadline)
        # and the greedy rollout of the cell without its buffers (where the prefix holds no
        # buffer visit): parking a job can cost more than it frees in a half-run plan (on
        # the IFAC cell with a breakdown, 2 of 30 re-plans end 2 lower this way); it is
        # also the hint CP-SAT's buffer-free model can hold
        plain = None
        if buffer_free:
            try:
                plain = rollouts(problem, None, buffers=False, resume=(ops, moves, t), deadline=deadline)[0]
            except StuckState:
                plain = None
        hint = plain.schedule if plain is not None else None
        if plain is not None and plain.makespan is not None and (ep.makespan is None or plain.makespan < ep.makespan):
            ep = plain
        if method == "hopnet" or ep.schedule is None:
            return ep.schedule, ep.message, None
        return _fixed_prefix_cpsat(problem, ops, moves, t, hint or ep.schedule, deadline, seed, fallback=ep.schedule)
    if method in ("cpsat", "milp"):
        rules = (first_in, *RULES.values())
        found = best([x for x, _ in (by_rule(r) for r in rules) if x is not None])
        if found is None:
            return None, "no rule could continue the executed state", None
        hint = best(buffer_free_rules(rules)) if buffer_free else None
        if method == "cpsat":
            return _fixed_prefix_cpsat(problem, ops, moves, t, hint or found, deadline, seed, fallback=found)
        if hint is None and buffer_ids:  # the MILP has no buffer visits
            return found, "", "the MILP cannot hold the executed prefix (a buffer visit): the best resumed rule stands"
        return _fixed_prefix_milp(problem, ops, moves, t, hint or found, deadline, found)
    raise InputError("--replan", f"unknown transport re-planning policy {method!r} (one of {', '.join(REPLAN_METHODS)})")


def _fixed_prefix_milp(problem: TransportProblem, ops: list[OperationRun], moves: list[Move], t: int,
                       hint: Schedule, deadline: float, fallback: Schedule) -> tuple[Schedule | None, str, Any]:
    """The transport MILP (HiGHS) on the known cell with the executed prefix fixed and the
    rest from ``t`` on, started from ``hint`` (a buffer-free resumed schedule); the better of
    its schedule and ``fallback``, as for CP-SAT."""
    import pyomo.environ as pyo

    from robosched.formulations.milp import transport as mt
    from robosched.validate import makespan

    # every schedule worth taking ends by the start's makespan (later ones are discarded)
    m = mt.build(problem, horizon=max(int(makespan(problem, hint)), int(makespan(problem, fallback))))
    note = mt.set_start(m, hint)
    if note:
        return fallback, "", note
    jidx = {j.id: i for i, j in enumerate(problem.jobs)}
    ridx = {r.id: i for i, r in enumerate(problem.robots)}
    m.c_replan = pyo.ConstraintList()
    fixed_ops = {(jidx[o.job], o.operation): o for o in ops}
    for key in m.S:
        if key in fixed_ops:
            o = fixed_ops[key]
            m.S[key].fix(o.start)
            for mach in problem.jobs[key[0]].operations[key[1]].machines:
                m.x[key[0], key[1], mach].fix(int(mach == o.machine))
        else:
            m.c_replan.add(m.S[key] >= t)
    done: set[tuple[int, int]] = set()
    for j, specs in enumerate(m._meta["moves"]):
        mine = sorted((mv for mv in moves if jidx[mv.job] == j), key=lambda mv: (mv.start, mv.end))
        for spec, mv in zip(specs, mine, strict=False):
            m.P[spec.key].fix(mv.start)
            if mv.end <= t:
                m.Q[spec.key].fix(mv.end)
            else:  # running: as expected or, at a full station, later
                m.c_replan.add(m.Q[spec.key] >= mv.end)
            for r in range(len(problem.robots)):
                m.w[spec.key, r].fix(int(r == ridx[mv.robot]))
            done.add(spec.key)
    for key in m.P:
        if key not in done:
            m.c_replan.add(m.P[key] >= t)
    left = deadline - time.perf_counter() - CPSAT_OVERHEAD_S
    if left <= 0.005:
        return fallback, "", "no time left for the MILP after building it: the resumed schedule stands"
    res = mt.solve_model(m, time_limit=left, threads=1, warm_start=True)
    if res.schedule is not None and makespan(problem, res.schedule) <= makespan(problem, fallback):
        return res.schedule, "", res
    return fallback, "", res


def estimated_build_s(problem: TransportProblem, buffers: bool) -> float:
    """Seconds to build the transport CP-SAT model: its robot routes dominate, one arc per
    robot and pair of robot moves, and one order per robot and pair of direct moves
    (``_robot_pairs``); the cost per arc and per pair was measured on the IFAC cell (see
    docs/studies/execution-robustness.md)."""
    transitions = sum(len(j.operations) + (1 if problem.return_to_end else 0) for j in problem.jobs)
    slots = transitions * (1 + 2 * len(problem.buffers)) if buffers else transitions
    return 2e-5 * max(1, len(problem.robots)) * (slots * slots + transitions * transitions)


def _fixed_prefix_cpsat(problem: TransportProblem, ops: list[OperationRun], moves: list[Move], t: int,
                        hint: Schedule, deadline: float, seed: int,
                        fallback: Schedule) -> tuple[Schedule | None, str, Any]:
    """CP-SAT on the known cell with the executed prefix fixed and everything else from
    ``t`` on, hinted with ``hint`` (a resumed schedule). The better of CP-SAT's schedule
    and ``fallback`` (a resumed schedule too) is returned, ``fallback`` should CP-SAT have
    no time or the model not hold the hint."""
    from robosched.formulations.cpsat import transport as cp
    from robosched.validate import makespan

    buffers = {b.id for b in problem.buffers}
    with_buffers = any(m.destination in buffers for m in hint.moves)
    if estimated_build_s(problem, with_buffers) > deadline - time.perf_counter():
        return fallback, "", "no time to build CP-SAT's model within the budget: the resumed schedule stands"
    cm = cp.build(problem, buffers=with_buffers)
    hint = hint if makespan(problem, hint) <= makespan(problem, fallback) or not cm.buffer_visits else fallback
    made: dict[Any, Move] = {}
    try:
        vals = cp.schedule_values(cm, hint, made_out=made)
    except (KeyError, ValueError) as exc:
        return fallback, "", f"kept the resumed schedule: the CP-SAT model cannot hold it ({exc})"
    m = cm.model
    jidx = {j.id: i for i, j in enumerate(problem.jobs)}
    ridx = {r.id: i for i, r in enumerate(problem.robots)}
    fixed_ops = {(jidx[o.job], o.operation): o for o in ops}
    for key, s in cm.start.items():
        if key in fixed_ops:
            o = fixed_ops[key]
            m.add(s == o.start)
            m.add(cm.assign[key][o.machine] == 1)
        else:
            m.add(s >= t)
    # a prefix move by what it is (its drop-off may have moved: a robot holding its job at a full station)
    prefix = {(mv.robot, mv.job, mv.origin, mv.destination, mv.start): mv for mv in moves}

    def in_prefix(mv: Move | None) -> Move | None:
        return None if mv is None else prefix.get((mv.robot, mv.job, mv.origin, mv.destination, mv.start))

    for key, hinted in made.items():
        mv = in_prefix(hinted)
        if mv is not None:
            m.add(cm.slot_pickup[key] == mv.start)
            if mv.end <= t:  # done
                m.add(cm.slot_dropoff[key] == mv.end)
            else:  # running: it ends as expected or, at a full station, later
                m.add(cm.slot_dropoff[key] >= mv.end)
            m.add(cm.carrier[key][ridx[mv.robot]] == 1)
            if key in cm.present:
                m.add(cm.present[key] == 1)
            sl = next(x for x in cm.slots if x.key == key)
            if sl.dest_op is not None and mv.destination in cm.assign[(sl.job, sl.dest_op)]:
                m.add(cm.assign[(sl.job, sl.dest_op)][mv.destination] == 1)
    for sl in cm.slots:
        if in_prefix(made.get(sl.key)) is not None:
            continue
        c = m.add(cm.slot_pickup[sl.key] >= t)
        if sl.key in cm.present:
            c.only_enforce_if(cm.present[sl.key])
    for index, v in sorted(vals.items()):
        m.add_hint(m.get_int_var_from_proto_index(index), v)
    left = deadline - time.perf_counter() - CPSAT_OVERHEAD_S
    if left <= 0.005:
        return fallback, "", "no time left for CP-SAT after building its model: the resumed schedule stands"
    res = cp.solve_model(cm, time_limit=left, seed=seed, threads=1)
    if res.schedule is not None and makespan(problem, res.schedule) <= makespan(problem, fallback):
        return res.schedule, "", res
    return fallback, "", res


__all__ = ["REPLAN_METHODS", "activities", "executed_schedule", "plan_rows", "realised_problem", "replan", "task_ids"]
