"""CP-SAT model of the temporal kind (per-robot durations, waits, deadlines, STN, proximity).

Why this shape: a master interval per task plus one optional fixed-size interval per
eligible robot (exactly one present) lets CP-SAT reason on robots with ``NoOverlap`` and
on proximity with ``NoOverlap`` over cliques of the conflict graph, while waits, releases,
deadlines and general STN edges are plain linear constraints on the master start/end.
A robot failing at ``T`` bounds the end of every task on it: ``start + d <= T`` enforced
on the task's presence literal for that robot (fixed to 0 where even the earliest start
cannot end by ``T``), and the robot's load is at most ``T``.
Redundant constraints (a cumulative of capacity |robots|, per-robot load, per-clique
work, STN-derived windows) give the strong lower bounds that prove optimality quickly.

Custom formulations: :func:`build` returns every variable, so a user can add constraints
or change the objective before solving, e.g. "robot 2 may not do task 7 before time 10"
and "minimise makespan plus total finish time"::

    from ortools.sat.python import cp_model
    from robosched.formulations.cpsat.temporal import build, solve_model

    m = build(problem)
    m.model.add(m.start["7"] >= 10).only_enforce_if(m.presence["7", "2"])
    m.model.minimize(10 * m.makespan + sum(m.end.values()))
    result = solve_model(m, time_limit=10, threads=2)
    # a Result of the model that was solved: objective and bound are the custom objective's,
    # and result.metrics["objective_source"] == "custom"
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

from ortools.sat.python import cp_model

from robosched import errors
from robosched.analysis.temporal import (
    heuristic_horizon,
    presolve_infeasible,
    proximity_cliques,
    remaining,
    safe_horizon,
    temporal_bounds,
    with_setup_time,
)
from robosched.errors import InputError
from robosched.formulations.cpsat.run import (
    CpOutcome,
    is_maximization,
    model_fingerprint,
    objective_changed,
    objective_fingerprint,
    objective_on_solution,
    run,
)
from robosched.problems.schedule import Assignment, Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, Status
from robosched.threads import resolve_threads

METHOD = "cpsat"
#: a model changed after build() that CP-SAT proves infeasible within the internal
#: horizon is solved again with the horizon this many times larger, at most
#: HORIZON_GROWTHS times (see :func:`solve_model`)
HORIZON_GROWTH = 8
HORIZON_GROWTHS = 3
#: never beyond this (README "Supported magnitudes": CP-SAT's int64 sums stay exact)
MAX_GROWN_HORIZON = 2**40


@dataclass(frozen=True)
class HorizonRow:
    """Where the horizon enters one task's part of the model: the upper bounds of its
    start and end and its row ``end <= min(horizon, cap)`` (``cap``: its deadline or STN
    latest finish, ``None`` when it has neither)."""

    start: cp_model.IntVar
    end: cp_model.IntVar
    row: cp_model.Constraint
    earliest_start: int
    earliest_end: int
    min_duration: int
    cap: int | None

    def bounds(self, horizon: int) -> tuple[int, int, int]:
        """(start's upper bound, end's upper bound, the row's right-hand side) for ``horizon``."""
        hi_e = horizon if self.cap is None else min(horizon, self.cap)
        return max(self.earliest_start, hi_e - self.min_duration), max(self.earliest_end, hi_e), hi_e


def _raise_top(values: Any, old: int, new: int) -> None:
    """Raise the last value of a CP-SAT domain from ``old`` to ``new`` (a domain whose top
    the user moved is left as they set it)."""
    current = list(values)
    if current and current[-1] == old and new > old:
        values.clear()  # OR-Tools' repeated fields take no item assignment
        values.extend([*current[:-1], new])


@dataclass
class TemporalCpModel:
    """A built CP-SAT model and all its variables, keyed by task id / (task id, robot id)."""

    problem: TemporalProblem
    model: cp_model.CpModel
    horizon: int
    start: dict[str, cp_model.IntVar]
    end: dict[str, cp_model.IntVar]
    duration: dict[str, cp_model.IntVar]
    interval: dict[str, cp_model.IntervalVar]
    presence: dict[tuple[str, str], cp_model.IntVar]
    robot_interval: dict[tuple[str, str], cp_model.IntervalVar]
    makespan: cp_model.IntVar
    proximity_cliques: list[tuple[str, ...]] = field(default_factory=list)
    makespan_lb: int = 0
    # (a, b, robot or None for proximity) -> "a ends before b starts"; only for pairs with
    # a possibly zero-length task (NoOverlap handles all others)
    order: dict[tuple[str, str, str | None], cp_model.IntVar] = field(default_factory=dict)
    # the objective build() set, to tell a user's replaced objective (see solve_model)
    objective_fingerprint: str = ""
    # build()'s whole model (run.model_fingerprint), to tell a model the user changed
    baseline: str = ""
    # whether build() was given the horizon (then solve_model never grows it)
    horizon_given: bool = False
    horizon_rows: list[HorizonRow] = field(default_factory=list)

    def changed(self) -> bool:
        """Whether the model has variables, rows or domains build() did not make."""
        return bool(self.baseline) and model_fingerprint(self.model) != self.baseline

    def keep_as_built(self) -> None:
        """Count the model as it is now as build()'s (for rows robosched itself adds)."""
        self.baseline = model_fingerprint(self.model)

    def grow_horizon(self, horizon: int) -> None:
        """Raise the horizon in place to ``horizon``: every bound and row it set, and the
        makespan's domain; the user's own rows and variables are kept as they are."""
        old = self.horizon
        if horizon <= old:
            return
        for r in self.horizon_rows:
            (s_old, e_old, h_old), (s_new, e_new, h_new) = r.bounds(old), r.bounds(horizon)
            _raise_top(r.start.proto.domain, s_old, s_new)
            _raise_top(r.end.proto.domain, e_old, e_new)
            _raise_top(r.row.proto.linear.domain, h_old, h_new)
        _raise_top(self.makespan.proto.domain, max(old, 0), horizon)
        self.horizon = horizon

    def hint(self, schedule: Schedule) -> int:
        """Replace the hints with ``schedule`` (every variable hinted); returns tasks hinted.

        Tasks missing from ``schedule`` (or on a robot that cannot do them) stay unhinted,
        so the hint is then partial and CP-SAT completes it.
        """
        self.model.clear_hints()
        rows = schedule.by_task()
        hinted = 0
        ends = []
        for t in self.problem.tasks:
            a = rows.get(t.id)
            if a is None or len(a.robots) != 1 or a.robots[0] not in t.durations:
                continue
            r = a.robots[0]
            self.model.add_hint(self.start[t.id], a.start)
            self.model.add_hint(self.end[t.id], a.start + t.durations[r])
            self.model.add_hint(self.duration[t.id], t.durations[r])
            for rr in t.durations:
                self.model.add_hint(self.presence[t.id, rr], rr == r)
            ends.append(a.start + t.durations[r])
            hinted += 1
        if hinted == len(self.problem.tasks):
            self.model.add_hint(self.makespan, max(ends))
            for (a, b, _), lit in self.order.items():
                ra, rb = rows[a], rows[b]
                end_a = ra.start + self.problem.task(a).durations[ra.robots[0]]
                self.model.add_hint(lit, end_a <= rb.start)
        return hinted

    def schedule(self, solver: cp_model.CpSolver) -> Schedule:
        """The solver's current solution as a :class:`Schedule`."""
        rows = []
        for t in self.problem.tasks:
            robot = next(r for r in t.durations if solver.boolean_value(self.presence[t.id, r]))
            rows.append(Assignment(t.id, (robot,), solver.value(self.start[t.id]), solver.value(self.end[t.id])))
        return Schedule(tuple(rows), metadata={"method": METHOD})


def build(problem: TemporalProblem, horizon: int | None = None) -> TemporalCpModel:
    """Build the CP-SAT model; ``horizon`` caps every time (default: a provably safe one).

    With a ``horizon`` smaller than :func:`safe_horizon`, "infeasible" only means "no
    schedule within that horizon".
    """
    if not isinstance(problem, TemporalProblem):
        raise InputError("problem", f"expected a temporal problem, got {getattr(problem, 'kind', type(problem).__name__)}")
    h = safe_horizon(problem) if horizon is None else int(horizon)
    if h < 0:
        raise InputError("horizon", f"must be >= 0, got {h}")
    bounds = temporal_bounds(problem)
    m = cp_model.CpModel()
    m.name = problem.name
    start, end, dur, itv = {}, {}, {}, {}
    rows: list[HorizonRow] = []
    presence: dict[tuple[str, str], cp_model.IntVar] = {}
    ritv: dict[tuple[str, str], cp_model.IntervalVar] = {}
    for t in problem.tasks:
        lo_s = max(t.release or 0, bounds.earliest_start[t.id] if bounds else 0)
        caps = [c for c in (t.deadline, bounds.latest_finish[t.id] if bounds else None) if c is not None]
        cap = min(caps) if caps else None
        hi_e = h if cap is None else min(h, cap)
        lo_e = lo_s + t.min_duration
        # an empty window (lo_e > hi_e) keeps non-empty domains; "end <= hi_e" makes it infeasible
        start[t.id] = m.new_int_var(lo_s, max(lo_s, hi_e - t.min_duration), f"start[{t.id}]")
        end[t.id] = m.new_int_var(lo_e, max(lo_e, hi_e), f"end[{t.id}]")
        values = sorted(set(t.durations.values()))
        dur[t.id] = m.new_int_var_from_domain(cp_model.Domain.from_values(values), f"dur[{t.id}]")
        rows.append(HorizonRow(start[t.id], end[t.id], m.add(end[t.id] <= hi_e), lo_s, lo_e, t.min_duration, cap))
        itv[t.id] = m.new_interval_var(start[t.id], dur[t.id], end[t.id], f"itv[{t.id}]")
        lits = []
        for r, d in t.durations.items():
            p = m.new_bool_var(f"x[{t.id},{r}]")
            presence[t.id, r] = p
            ritv[t.id, r] = m.new_optional_fixed_size_interval_var(start[t.id], d, p, f"itv[{t.id},{r}]")
            m.add(dur[t.id] == d).only_enforce_if(p)
            fail = problem.failure_time(r)
            if fail is not None:
                if lo_s + d > fail:  # cannot end before r stops even at its earliest start
                    m.add(p == 0)
                else:
                    m.add(start[t.id] + d <= fail).only_enforce_if(p)
            lits.append(p)
        m.add_exactly_one(lits)
        if len(values) == 1:
            m.add(dur[t.id] == values[0])
    for r in problem.robots:
        mine = [ritv[t.id, r] for t in problem.tasks if r in t.durations]
        if len(mine) > 1:
            m.add_no_overlap(mine)
    cliques = proximity_cliques(problem)
    for c in cliques:
        m.add_no_overlap([itv[t] for t in c])
    # NoOverlap lets a zero-length interval sit inside another; robosched's semantics
    # (half-open [start, end) clash if start_a < end_b and start_b < end_a) do not, so
    # pairs with a possibly zero-length task get an explicit ordering literal.
    order: dict[tuple[str, str, str | None], cp_model.IntVar] = {}
    zero = {t.id for t in problem.tasks if t.min_duration == 0}
    if zero:
        prox = {frozenset(p) for p in problem.conflicting_pairs()}
        ids = list(problem.task_ids)
        for i, a in enumerate(ids):
            for b in ids[i + 1 :]:
                if a not in zero and b not in zero:
                    continue
                keys: list[tuple[str | None, list[Any]]] = []
                if frozenset((a, b)) in prox:
                    keys.append((None, []))
                else:
                    common = [r for r in problem.robots if r in problem.task(a).durations and r in problem.task(b).durations]
                    keys += [(r, [presence[a, r], presence[b, r]]) for r in common]
                for r, cond in keys:
                    lit = m.new_bool_var(f"before[{a},{b},{r}]")
                    order[a, b, r] = lit
                    m.add(end[a] <= start[b]).only_enforce_if([lit, *cond])
                    m.add(end[b] <= start[a]).only_enforce_if([~lit, *cond])
    for w in problem.waits:
        m.add(start[w.second] >= end[w.first] + w.wait)

    def ev(task: str | None, point: str) -> Any:
        if task is None:
            return 0
        return start[task] if point == "start" else end[task]

    for e in problem.stn_edges:
        if e.source.task is None and e.target.task is None:
            if e.bound < 0:  # "0 - 0 <= negative": no schedule at all
                m.add_bool_or([])
            continue
        m.add(ev(e.target.task, e.target.point) - ev(e.source.task, e.source.point) <= e.bound)
    lb = bounds.makespan_lb if bounds else 0
    makespan = m.new_int_var(min(lb, h), max(h, 0), "makespan")
    m.add_max_equality(makespan, list(end.values()))
    # Redundant constraints: they only cut off non-solutions but tighten the bound fast.
    n_r = len(problem.robots)
    if len(problem.tasks) > 1:
        m.add_cumulative(list(itv.values()), [1] * len(itv), n_r)
    m.add(sum(dur.values()) <= n_r * makespan)
    for r in problem.robots:
        load = [t.durations[r] * presence[t.id, r] for t in problem.tasks if r in t.durations]
        if len(load) > 1:
            m.add(sum(load) <= makespan)
        fail = problem.failure_time(r)
        if fail is not None and len(load) > 1:
            m.add(sum(load) <= fail)  # everything r does ends by its failure, one task at a time
    for c in cliques:
        m.add(sum(dur[t] for t in c) <= makespan)
    m.minimize(makespan)
    built = TemporalCpModel(
        problem, m, h, start, end, dur, itv, presence, ritv, makespan, cliques, lb, order, objective_fingerprint(m),
        horizon_given=horizon is not None, horizon_rows=rows,
    )
    built.keep_as_built()
    return built


def solve_model(
    built: TemporalCpModel,
    *,
    time_limit: float = 10.0,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    log_callback: Any = None,
    warm_start: Schedule | None = None,
    **options: Any,
) -> Result:
    """Solve a (possibly user-modified) built model through the shared CP-SAT run layer.

    Objective and bound are the *model's*: the makespan, unless the user replaced the
    objective, in which case ``metrics["objective_source"]`` is ``"custom"`` and
    ``metrics["custom_objective_on_schedule"]`` re-evaluates that objective on the
    returned values. ``infeasible`` is claimed only for the model build() made with a
    horizon of at least :func:`safe_horizon` (the proof then holds for the instance).
    For a model the user changed (rows, variables or domains), that horizon
    is safe for the instance only, not for the additions: a proof of infeasibility
    within it makes the horizon grow (:data:`HORIZON_GROWTH`) and CP-SAT run again in
    the time left, and where none is found the result is ``unknown`` with the reason.
    ``warm_start`` hints a model that has no hint yet (``metrics["warm_start"]`` says
    whether CP-SAT took it); if CP-SAT finds nothing and it is valid, it is returned
    with ``source="warm_start"``.
    """
    from robosched.contract import enforce
    from robosched.problems.common import check_time_limit

    time_limit = check_time_limit(time_limit, "time_limit")
    if warm_start is not None:
        from robosched.identity import check_warm_start

        check_warm_start(built.problem, warm_start)
        if not (built.model.proto.has_solution_hint() and len(built.model.proto.solution_hint.vars)):
            built.hint(warm_start)
    t0 = time.perf_counter()
    changed = built.changed()

    def solve_once(limit: float) -> CpOutcome:
        return run(
            built.model, time_limit=limit, seed=seed, threads=threads, log=log, log_callback=log_callback,
            options=options, source=METHOD,
        )

    out = solve_once(time_limit)
    grown = ""
    if out.status is Status.INFEASIBLE and changed and not built.horizon_given:
        out, grown = _grow_until_feasible(built, out, solve_once, time_limit, t0)
    problem = built.problem
    custom = objective_changed(built.model, built.objective_fingerprint)
    schedule = built.schedule(out.solver) if out.has_solution else None
    status, message, bound = out.status, out.message, out.bound
    objective = out.objective
    source = "solver"
    metrics: dict[str, Any] = out.stats()
    if custom:
        metrics["objective_source"] = "custom"
        if is_maximization(built.model):
            metrics["objective_sense"] = "maximize"
        if out.has_solution:
            metrics["custom_objective_on_schedule"] = objective_on_solution(built.model, out.solver)
    if status is Status.INFEASIBLE:
        if changed:
            # "nothing ends by the horizon" proves every schedule's makespan exceeds it
            status, bound = Status.UNKNOWN, (None if custom else float(built.horizon + 1))
            which = "given" if built.horizon_given else "internal"
            message = (
                f"infeasible within the {which} horizon {built.horizon}: the model has rows, variables or "
                "domains that build() did not make, and a horizon is provably safe for the instance alone, "
                "so this is no proof; pass a larger horizon=... to build()"
            )
        elif built.horizon < safe_horizon(problem):
            status, bound = Status.UNKNOWN, (None if custom else float(built.horizon + 1))
            message = (
                f"no schedule within the given horizon {built.horizon}; the instance may still be feasible "
                f"(a provably safe horizon is {safe_horizon(problem)})"
            )
        else:
            message = (
                "CP-SAT proved that no schedule satisfies all constraints (robot capacity, proximity and robot "
                "failures included)"
            )
    if schedule is None and warm_start is not None and status is Status.UNKNOWN and not custom:
        from robosched.validate import validate

        if not validate(problem, warm_start):
            schedule = warm_start
            objective = float(max(a.end for a in warm_start.assignments))
            status = Status.FEASIBLE
            source = "warm_start"
            message = f"{message}; returning the warm start (CP-SAT found no schedule in time)"
    if out.hint:
        metrics["warm_start"] = out.hint
    if grown:
        metrics["horizon"] = built.horizon
        message = "; ".join(x for x in (message, grown) if x)
    if out.interrupted:
        message = "; ".join(x for x in (message, "interrupted") if x and "interrupted" not in message)
    result = Result(
        method=METHOD,
        status=status,
        kind="temporal",
        instance=problem.name,
        objective=objective,
        bound=bound,
        runtime_s=time.perf_counter() - t0 if grown else out.runtime_s,
        schedule=schedule,
        solver_status=out.solver_status,
        message=message,
        trace=out.trace,
        metrics=metrics,
        source=source,
    )
    return enforce(problem, result)


def _grow_until_feasible(
    built: TemporalCpModel, out: CpOutcome, solve_once: Any, time_limit: float, t0: float
) -> tuple[CpOutcome, str]:
    """Solve a changed model again with a larger horizon while CP-SAT proves it infeasible
    and time is left; the last outcome and a note on the horizon it grew to ("" if none)."""
    first = built.horizon
    for _ in range(HORIZON_GROWTHS):
        left = time_limit - (time.perf_counter() - t0)
        grown = min(built.horizon * HORIZON_GROWTH, MAX_GROWN_HORIZON)
        if left < 0.05 or out.status is not Status.INFEASIBLE or grown <= built.horizon:
            break
        built.grow_horizon(grown)
        out = solve_once(left)
    if built.horizon == first:
        return out, ""
    return out, f"the internal horizon grew from {first} to {built.horizon} for the rows build() did not make"


def solve(
    problem: TemporalProblem,
    *,
    time_limit: float = 10.0,
    warm_start: Schedule | None = None,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    horizon: int | None = None,
    log_callback: Any = None,
    explain: bool = True,
    **solver_options: Any,
) -> Result:
    """Minimise the makespan with CP-SAT; ``solver_options`` are CP-SAT parameters.

    A cheap check first: an inconsistent STN (a deadline below a chain's earliest finish,
    a negative cycle) gives ``infeasible`` with the reason, without searching. When the
    search proves infeasibility instead (robots, proximity) and ``explain`` is on, the
    message names a small set of deadlines that cannot all be met (:func:`deadline_core`).
    """
    t0 = time.perf_counter()
    presolved = presolve_infeasible(problem, METHOD, t0)
    if presolved is not None:
        return presolved
    if horizon is None and warm_start is not None:
        horizon = heuristic_horizon(problem, warm_start)
    share = errors.share(solver_options.pop("lns_share", LNS_SHARE), "lns_share", zero_ok=True)
    probing_off = probing_costs_more(problem, time_limit) and "cp_model_probing_level" not in solver_options
    if probing_off:
        solver_options["cp_model_probing_level"] = 0
    built = build(problem, horizon)
    if warm_start is not None:
        built.hint(warm_start)
    t_solver = time.perf_counter()
    staged = warm_start is None and first_then_lns(problem, threads, solver_options, time_limit)
    interleaved = solver_options.get("interleave_search") is True
    # LNS alone first, unless the caller picked the subsolvers or more than one worker runs
    lns_alone = share > 0 and resolve_threads(threads) == 1 and not {"subsolvers", "ignore_subsolvers"} & set(solver_options)
    first_options: dict[str, Any] = {"stop_after_first_solution": True} if staged else {}
    lns_s = 0.0
    if lns_alone and interleaved and warm_start is not None and _complete_schedule(problem, warm_start):
        # LNS needs a schedule to start from: a partial or invalid warm start leaves it out
        lns_s = share * remaining(time_limit, t0)
        first_options = lns_alone_options()
    result = solve_model(
        built,
        time_limit=lns_s or remaining(time_limit, t0),
        seed=seed,
        threads=threads,
        log=log,
        log_callback=log_callback,
        warm_start=warm_start,
        **solver_options,
        **first_options,
    )
    if staged or interleaved:
        rest = {k: v for k, v in solver_options.items() if k != "interleave_search"}
        lns_left = share * remaining(time_limit, t0) if lns_alone and staged else 0.0
        done = "first solution" if staged else "LNS alone" if lns_s > 0 else "interleaved"
        result = _lns_rounds(
            built, result, t_solver, time_limit, t0, seed, threads, log, log_callback, rest, done, lns_left,
        )
    else:
        result = replace(result, metrics={**dict(result.metrics), "cpsat_search": "tree"})
    if probing_off:
        result = replace(result, metrics={**dict(result.metrics), "cp_model_probing_level": 0})
    if result.status is not Status.INFEASIBLE and result.bound is not None and built.makespan_lb > result.bound:
        # a stop before presolve ends can leave CP-SAT's bound at 0; the model's own is valid
        result = replace(result, bound=float(built.makespan_lb))
    if result.status is Status.INFEASIBLE and horizon is None and explain:
        core = deadline_core(problem, time_limit=min(3.0, remaining(time_limit, t0)))
        if core:
            listed = ", ".join(f"{t} <= {problem.task(t).deadline}" for t in core)
            result = replace(
                result,
                message=f"{result.message}; already these deadlines cannot all be met together: {listed}",
            )
    return with_setup_time(result, t0, t_solver)


#: from this many tasks, on one worker, CP-SAT's interleaved search (LNS) follows a
#: complete schedule: its own first one (:func:`first_then_lns`) or a learned warm start
#: (``gnn+cpsat``); see :func:`lns_pays`
LNS_FROM_TASKS = 150
#: from this many tasks CP-SAT's probing is off (``cp_model_probing_level=0``) unless the
#: caller sets it; see :func:`probing_costs_more`. The staged search's threshold: probing
#: was measured from 200 tasks and at 100, not in between
NO_PROBING_FROM_TASKS = LNS_FROM_TASKS
#: with a time limit of at most this many seconds (a re-planning budget) probing is off
#: at every size; see :func:`probing_costs_more`
NO_PROBING_UP_TO_LIMIT_S = 1.0


def probing_costs_more(problem: TemporalProblem, time_limit: float = 60.0) -> bool:
    """Whether CP-SAT should skip probing on ``problem`` with ``time_limit``: from
    :data:`NO_PROBING_FROM_TASKS` tasks, and with a limit of at most
    :data:`NO_PROBING_UP_TO_LIMIT_S` seconds at any size.

    Why: CP-SAT probes every Boolean of the model twice, in presolve and again when its
    search starts, and on this model that costs far more wall time than its deterministic
    clock says (500 tasks, 10 robots: 2.4 s + 1.9 s in presolve and 2.3 s at the search's
    start, for 0.02 deterministic seconds each), so its time limit does not cut it short.
    It learns a few hundred binary clauses. Without it that instance's first schedule
    comes at 1.5 s instead of 7.6 s, with the same makespan. Measured over 60 s on one
    thread, 10 instances each of 200 and 500 tasks with 10 and 20 robots
    (``benchmarks/temporal_cpsat_ab.py``): the primal integral 0.16-0.40x (medians per
    preset), the first schedule 4-7x sooner, 30 proofs against 26 (500 x 20: 4 of 10
    against 1), finals better on 10 instances of 40 and worse on 4. On ScheduleNet's
    sizes (up to 100 tasks) probing costs 0.1-0.3 s and some proofs need it (large-r2: 29
    s against 4 s without it on one instance, the reverse on another), so it stays on
    there for longer solves. Under a
    re-planning budget it does not: with 0.2 s on 100 tasks and 10 robots CP-SAT with
    probing found no schedule on any of 7 feasible instances, and 6 without it; on
    medium-r10 at 0.2 s, 7 of 8 proven against 1; at 1 s on 100 tasks the primal integral
    0.30-0.40x (``benchmarks/temporal_cpsat_ab.py --limit``)."""
    return len(problem.tasks) >= NO_PROBING_FROM_TASKS or time_limit <= NO_PROBING_UP_TO_LIMIT_S


#: at most this many interleaved rounds per solve (see :func:`_lns_rounds`)
MAX_LNS_ROUNDS = 4
#: the shortest limit the two stages are used with (measured at 60 s, not below)
LNS_MIN_LIMIT_S = 10.0
#: option ``lns_share``: the part of the interleaved stage's time (one worker) in which
#: CP-SAT runs its LNS neighbourhoods alone, before its tree searches join them (0: never).
#: Why: with one worker the interleaved search gives each full-problem subsolver (a tree
#: search, with or without the LP) its own slice of deterministic time, and on the
#: temporal model a slice of ``no_lp`` took 16 s of wall time for 0.9 s of deterministic
#: time (200 tasks, 10 robots, from a hint at 89): every LNS neighbourhood ran once in
#: 22 s. Alone, the neighbourhoods reach the optimum 86 in 8 s. The tree searches are
#: still needed for proofs, hence a share, not all of the time (benchmarks/README.md).
LNS_SHARE = 0.5
#: CP-SAT's full-problem subsolvers: what ``ignore_subsolvers`` leaves out while LNS runs
#: alone (names CP-SAT does not run on one worker are ignored by it)
FULL_SUBSOLVERS = (
    "default_lp", "fixed", "max_lp", "no_lp", "pseudo_costs", "quick_restart", "quick_restart_no_lp",
    "reduced_costs", "core", "lb_tree_search", "probing", "probing_max_lp", "probing_no_lp",
    "objective_lb_search", "objective_lb_search_no_lp", "objective_lb_search_max_lp", "objective_shaving",
    "objective_shaving_no_lp", "objective_shaving_max_lp", "less_encoding", "max_hs",
)


def lns_alone_options() -> dict[str, Any]:
    """CP-SAT options that leave only the LNS neighbourhoods (and the first-solution
    heuristics) to run: every full-problem subsolver ignored."""
    return {"ignore_subsolvers": list(FULL_SUBSOLVERS)}


def _complete_schedule(problem: TemporalProblem, schedule: Schedule) -> bool:
    """Whether ``schedule`` passes the validator (every task placed, every constraint met)."""
    from robosched.validate import validate

    return not validate(problem, schedule)


def lns_pays(problem: TemporalProblem, threads: int | None) -> bool:
    """Whether CP-SAT's interleaved search should improve a complete schedule of
    ``problem`` rather than one tree search: from :data:`LNS_FROM_TASKS` tasks, on one
    worker (where it was measured; more workers run CP-SAT's own portfolio, LNS
    included). On ScheduleNet's sizes the tree search was better, both after a GNN hint
    (10 s) and cold (100 tasks, 10 s): benchmarks/README.md."""
    return len(problem.tasks) >= LNS_FROM_TASKS and resolve_threads(threads) == 1


def first_then_lns(
    problem: TemporalProblem, threads: int | None, options: dict[str, Any], time_limit: float = 60.0
) -> bool:
    """Whether a cold solve runs in two stages: CP-SAT's tree search to its first schedule,
    then ``interleave_search`` (its LNS neighbourhoods and tree search in turn) hinted
    with it, for the rest of the limit.

    Why: on one worker CP-SAT's only search is a tree search, which improves a large
    schedule a unit at a time; LNS needs a schedule to start from, and interleaving from
    the start delays the first one (200 tasks: 7-25 s instead of 2-13 s). Measured on 200
    tasks, 1 thread, 60 s: 9 of 10 optima proven on 10 robots against 1 with the tree
    search, and all 6 on 120 and 150 tasks against 1 (benchmarks/README.md). Only where
    it was measured: from :data:`LNS_FROM_TASKS` tasks (on 100 tasks at 10 s the tree
    search alone was better), on one worker (more workers run CP-SAT's own
    portfolio, LNS included), with a limit of :data:`LNS_MIN_LIMIT_S` or more (a
    re-planning budget of a fraction of a second is better spent in one search), and
    never when the caller set the search themselves."""
    chosen = {"interleave_search", "stop_after_first_solution", "num_workers", "num_search_workers"}
    return lns_pays(problem, threads) and time_limit >= LNS_MIN_LIMIT_S and not chosen & set(options)


def _lns_rounds(
    built: TemporalCpModel, result: Result, t_solver: float, time_limit: float, t0: float, seed: int,
    threads: int | None, log: bool, log_callback: Any, options: dict[str, Any], done: str,
    lns_alone_s: float = 0.0,
) -> Result:
    """Run CP-SAT's interleaved search from ``result``'s schedule for the time left: after
    the first stage of :func:`first_then_lns` (``done="first solution"``), or again after an
    interleaved solve that stopped early (``done``: ``"interleaved"``, or ``"LNS alone"``
    when that solve ran the neighbourhoods alone). Each round hints ``built`` with the incumbent and caps the
    makespan at it; the result joins the rounds (trace on one clock, the best schedule,
    the highest bound; ``optimal`` only at the bound).

    Why rounds: with one worker, CP-SAT's interleaved search ends before its time limit
    without a proof (200 tasks, 60 s: after 46-54 s), which would leave a sixth of the
    caller's time unused.

    ``lns_alone_s`` > 0: the first round runs only the LNS neighbourhoods
    (:data:`LNS_SHARE`), for that many seconds. ``metrics.cpsat_search`` lists the stages
    that ran, ``done`` first ("tree" when the first solution's search was all)."""
    staged = done == "first solution"
    stages = [done]
    rounds = 0
    while rounds < MAX_LNS_ROUNDS + (lns_alone_s > 0):
        left = remaining(time_limit, t0)
        if result.schedule is None or result.status is not Status.FEASIBLE or left < (0.5 if staged else 1.0):
            break
        built.hint(result.schedule)
        built.model.add(built.makespan <= round(result.objective))  # type: ignore[arg-type]
        built.keep_as_built()  # robosched's own cap, not a user's row
        t_round = time.perf_counter()
        alone = rounds == 0 and lns_alone_s > 0
        extra = lns_alone_options() if alone else {}
        second = solve_model(
            built, time_limit=min(left, lns_alone_s) if alone else left, seed=seed, threads=threads, log=log,
            log_callback=log_callback, warm_start=result.schedule, **{**options, "interleave_search": True, **extra},
        )
        rounds += 1
        if stages[-1] != (kind := "LNS alone" if alone else "interleaved"):
            stages.append(kind)
        offset = t_round - t_solver
        trace = (*result.trace, *(replace(p, time=p.time + offset) for p in second.trace))
        bounds = [b for b in (result.bound, second.bound) if b is not None]
        better = second.schedule is not None and second.objective is not None and second.objective < result.objective
        chosen = second if better else result
        bound = max(bounds) if bounds else None
        status = chosen.status
        if bound is not None and chosen.objective is not None and bound >= chosen.objective - 1e-9:
            status = Status.OPTIMAL
        if status is Status.OPTIMAL and chosen is result:
            chosen = replace(result, message=second.message)
        result = replace(
            chosen, status=status, bound=bound, trace=trace, runtime_s=time.perf_counter() - t_solver,
            metrics={**dict(result.metrics), **dict(second.metrics)},
        )
    search = "tree" if stages == ["first solution"] else ", then ".join(stages)
    metrics = {**dict(result.metrics), "cpsat_search": search, "lns_rounds": rounds}
    return replace(result, metrics=metrics)


def deadline_core(problem: TemporalProblem, time_limit: float = 3.0) -> list[str] | None:
    """A small set of tasks whose deadlines alone make ``problem`` infeasible, or ``None``.

    Why: when robots or proximity (not the STN) make an instance infeasible, the question
    a user asks is "which deadlines must I relax?". Deadlines become assumption literals
    of a CP-SAT model built without them; the solver's sufficient assumptions are then
    shrunk by deletion while the time budget lasts (so the set is small, not always
    minimum). ``None`` if the instance is infeasible even without deadlines, or if
    nothing was proved in time.
    """
    deadlined = [t.id for t in problem.tasks if t.deadline is not None]
    if not deadlined:
        return None
    t0 = time.perf_counter()
    relaxed = TemporalProblem(
        problem.robots,
        tuple(replace(t, deadline=None) for t in problem.tasks),
        problem.waits,
        problem.stn_edges,
        problem.proximity,
        problem.name,
        problem.failures,
    )

    def infeasible_with(subset: list[str]) -> list[str] | None:
        """The sufficient subset of ``subset`` if infeasible, [] if feasible, None if unknown."""
        built = build(relaxed)
        lits = {}
        for t in subset:
            lit = built.model.new_bool_var(f"deadline[{t}]")
            built.model.add(built.end[t] <= problem.task(t).deadline).only_enforce_if(lit)  # type: ignore[operator]
            lits[t] = lit
        built.model.clear_objective()
        built.model.add_assumptions(list(lits.values()))
        solver = cp_model.CpSolver()
        solver.parameters.catch_sigint_signal = False  # robosched handles Ctrl-C (see cpsat/run.py)
        solver.parameters.num_workers = 1
        solver.parameters.max_time_in_seconds = max(0.05, time_limit - (time.perf_counter() - t0))
        code = solver.solve(built.model)
        if code == cp_model.INFEASIBLE:
            index = {lit.index: t for t, lit in lits.items()}
            # empty: infeasible even without these deadlines, so they explain nothing
            return [index[i] for i in solver.sufficient_assumptions_for_infeasibility() if i in index] or None
        return [] if code in (cp_model.FEASIBLE, cp_model.OPTIMAL) else None

    core = infeasible_with(deadlined)
    if not core:
        return None
    for t in list(core):  # deletion: drop every deadline the rest still cannot meet without
        if time.perf_counter() - t0 > time_limit or len(core) == 1:
            break
        rest = [x for x in core if x != t]
        smaller = infeasible_with(rest)
        if smaller:  # still infeasible without t's deadline: t is not needed
            core = [x for x in rest if x in smaller] or rest
    return core


__all__ = ["TemporalCpModel", "build", "deadline_core", "solve", "solve_model"]
