"""Solving a built transport CP-SAT model: CP-SAT's parameters and the honest status.

Why apart from :mod:`.method`: the bounds (:mod:`.bounds`) solve models of their own
through :func:`solve_model`, and :mod:`.method` uses the bounds, so the model-level
solve sits below both.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from robosched.analysis.transport import restriction, trivial_lower_bound
from robosched.contract import CUSTOM, enforce
from robosched.docstrings import shared
from robosched.formulations.cpsat.run import is_maximization, model_run
from robosched.formulations.cpsat.run import run as run_cpsat
from robosched.formulations.cpsat.transport.solution import extract, objective_on_values
from robosched.formulations.cpsat.transport.variables import TransportCpModel
from robosched.problems.transport import TransportProblem
from robosched.result import Result, Status
from robosched.settings import SolveSettings


@shared(passthrough="CP-SAT parameters over :func:`default_parameters`", read="the hops and operations",
        source="CP-SAT's solution")
def solve_model(
    cm: TransportCpModel, settings: SolveSettings | None = None, *, lower_bound: int | None = None, **options: Any
) -> Result:
    """Solve a built (possibly user-modified) model; the status is honest about the bound.

    Runs through :func:`robosched.formulations.cpsat.run.run` (parameters, trace,
    status). ``lower_bound``: a
    makespan bound valid for the *instance* (e.g. from
    :func:`~robosched.formulations.cpsat.transport.bounds.relaxation_bound`); it is added to
    the model as a redundant constraint and is the reported bound where the model is a
    restriction (then a schedule that meets it is still proven optimal).

    A model whose objective was replaced after :func:`build` is reported as solved:
    objective and bound are that objective's, ``metrics["objective_source"] == "custom"``
    and ``metrics["custom_objective_on_schedule"]`` is it evaluated on the schedule.

    Parameters
    ----------
    cm
        The model from :func:`build`, possibly extended or hinted (:func:`add_hint`).
    {settings}
    lower_bound
        A makespan bound valid for the instance (see above).
    {run_options}

    {solved}
    """
    run_with, run_keywords = model_run(settings, options)
    p = cm.problem
    assert cm.makespan is not None
    custom = cm.objective_replaced()
    added = cm.changed()
    instance_lb = trivial_lower_bound(p)
    if lower_bound is not None:
        instance_lb = max(instance_lb, int(lower_bound))
        cm.model.add(cm.makespan >= instance_lb)  # valid for every schedule of the instance
    # (without a lower_bound, the trivial one is not added: see makespan; it still counts
    # below, where a schedule that meets it is proven optimal)
    out = run_cpsat(cm.model, **run_keywords, defaults=default_parameters(p, run_with.threads), options=options,
                    source="cpsat")
    restricted = restriction(p, cm.buffer_visits)
    status, bound, trace, notes = out.status, out.bound, out.trace, [out.message]
    schedule = extract(cm, out.solver) if out.has_solution else None
    metrics: dict[str, Any] = {}
    if out.hint:  # what CP-SAT did with the model's hint (the caller's add_hint)
        metrics["warm_start"] = out.hint
    if custom:
        metrics["objective_source"] = CUSTOM
        if is_maximization(cm.model):
            metrics["objective_sense"] = "maximize"
        if schedule is not None:
            metrics["custom_objective_on_schedule"] = objective_on_values(cm, out.solver)
        notes.append("objective replaced by the user: objective and bound are the model's")
    elif not restricted:  # the instance's bounds are valid for the model too
        if status is not Status.INFEASIBLE:
            bound = float(instance_lb) if bound is None else max(bound, float(instance_lb))
        if out.has_solution and out.objective is not None and out.objective <= bound and status is not Status.OPTIMAL:
            status, notes = Status.OPTIMAL, []  # the schedule meets a valid bound: a proof
    else:  # the model's own bound is not valid for the instance: the instance's is
        bound = float(instance_lb)
        trace = tuple(replace(t, bound=bound) for t in trace)
        if out.has_solution and out.objective is not None:
            status = Status.OPTIMAL if out.objective <= bound else Status.FEASIBLE
            notes = [] if status is Status.OPTIMAL else notes
            if status is Status.FEASIBLE:
                notes.append(f"{restricted}: its optimum is an upper bound only; bound from the robot-free relaxation")
    if status is Status.INFEASIBLE:
        if restricted:
            status = Status.UNKNOWN
            notes = [f"no schedule found in the restricted model ({restricted})"]
        elif added:
            status = Status.UNKNOWN
            notes = [
                f"infeasible within the internal horizon {cm.horizon}: the model has rows, variables or domains "
                "that build() did not make, and that horizon is provably safe for the instance alone, so this is "
                "no proof"
            ]
        else:
            notes = [_infeasibility_reason(p)]
    result = Result("cpsat", status, objective=out.objective, bound=bound, runtime_s=out.runtime_s,
                    schedule=schedule, solver_status=out.solver_status,
                    message="; ".join(x for x in notes if x), trace=trace, metrics=metrics)
    return enforce(p, result)


# Robot-free instances smaller than this are proven in milliseconds either way, and there
# dynamic precedences double CP-SAT's time (ft06, 36 operations: 16 -> 30 ms; la01, 50:
# 124 -> 170 ms); from 10 x 10 on they pay (see default_parameters).
DYNAMIC_PRECEDENCE_MIN_OPERATIONS = 100


def default_parameters(problem: TransportProblem, threads: int = 1) -> dict[str, Any]:
    """CP-SAT parameters the model sets before the caller's options (which override them),
    for a solve on ``threads`` workers.

    With robots: no LP relaxation in the search (``linearization_level=0``). The robots'
    circuits and the enforced travel precedences give an LP that is large and weak (its
    bound stays at the instance bound) and costs most of the search. Without it the search
    proves by exhaustion what the LP never bounds (see docs/studies/transport-exact.md).

    With robots and 2 workers: both run the full search (``num_full_subsolvers=2``, the
    ``fixed`` strategy left out: the model sets no search strategy), instead of CP-SAT's
    one full search beside one thread of interleaved LNS: it proves more and finds better
    schedules (see docs/studies/transport-exact.md). Other worker counts keep CP-SAT's
    own portfolio (not measured).

    Without blocking: dynamic precedences in the ``NoOverlap`` constraints of machines and
    robots (``use_dynamic_precedence_in_disjunctive``): CP-SAT then reasons on "A before
    B" literals it creates during search, which closes more classic job shops and helps
    hard Bilge-Ulusoy runs more often than it hurts (see docs/studies/transport-classic.md
    and docs/studies/transport-exact.md). Not on small robot-free instances
    (:data:`DYNAMIC_PRECEDENCE_MIN_OPERATIONS`), nor with blocking (not measured there).
    A classic job shop keeps its LP: there its bound is what proves optima."""
    params: dict[str, Any] = {}
    if problem.has_transport:
        params["linearization_level"] = 0
        if threads == 2:
            params.update(num_full_subsolvers=2, ignore_subsolvers=["fixed"])
    if problem.blocking:
        return params
    n_ops = sum(len(job.operations) for job in problem.jobs)
    if not problem.has_transport and n_ops < DYNAMIC_PRECEDENCE_MIN_OPERATIONS:
        return params
    return {**params, "use_dynamic_precedence_in_disjunctive": True}


def _infeasibility_reason(p: TransportProblem) -> str:
    if p.blocking:
        return "blocking deadlock: no order of jobs on the machines lets every job move on (proven by CP-SAT)"
    return "proven infeasible by CP-SAT"
