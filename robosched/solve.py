"""The one entry point: ``solve(problem, method, ...) -> Result``.

Methods live in their own modules and are looked up here by (kind, name), imported only
when used (so ``robosched validate`` never pays for torch). ``solve`` runs the method,
then *always* passes its result through :func:`robosched.contract.enforce`: the schedule
is checked by the kind's independent validator, the objective by the validator's
recomputation, ``optimal`` against the bound, the bound against the objective. A method
registered later gets the same checks without doing anything.

Threads: ``threads=None`` becomes :func:`robosched.threads.default_threads` here, for
every method, so each backend runs with an explicit thread count.
"""

from __future__ import annotations

import importlib
import inspect
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from robosched.errors import InputError, closest
from robosched.problems import Problem, Schedule
from robosched.problems.common import check_time_limit, check_time_options
from robosched.result import Result

# (kind, method) -> "module:function". Each function has the signature
#   fn(problem, *, time_limit: float, warm_start: Schedule | None, seed: int,
#      threads: int | None, log: bool, **options) -> Result
METHODS: dict[tuple[str, str], str] = {
    ("temporal", "cpsat"): "robosched.formulations.cpsat.temporal:solve",
    ("temporal", "milp"): "robosched.seeded:temporal_milp",
    ("temporal", "edf"): "robosched.heuristics.edf:solve",
    ("temporal", "tercio"): "robosched.heuristics.tercio:solve",
    ("temporal", "priority"): "robosched.heuristics.temporal_priority:solve",
    ("temporal", "gnn"): "robosched.learning.temporal.policy:solve",
    ("temporal", "gnn+cpsat"): "robosched.learning.temporal.pipelines.cpsat:solve",
    ("temporal", "gnn+milp"): "robosched.learning.temporal.pipelines.milp:solve",
    ("temporal", "gnn+ls"): "robosched.learning.temporal.pipelines.ls:solve",
    ("coalition", "cpsat"): "robosched.formulations.cpsat.coalition:solve",
    ("coalition", "milp"): "robosched.formulations.milp.coalition:solve",
    ("coalition", "rand"): "robosched.heuristics.rand:solve",
    ("coalition", "grp"): "robosched.heuristics.grp:solve",
    ("coalition", "priority"): "robosched.heuristics.coalition_priority:solve",
    ("coalition", "dbgm"): "robosched.learning.coalition.policy:solve",
    ("coalition", "dbgm+cpsat"): "robosched.learning.coalition.pipelines:solve",
    ("transport", "cpsat"): "robosched.formulations.cpsat.transport:solve",
    ("transport", "milp"): "robosched.formulations.milp.transport:solve",
    ("transport", "fifo"): "robosched.heuristics.fifo:solve",
    ("transport", "priority"): "robosched.heuristics.transport_priority:solve",
    ("transport", "dqn"): "robosched.learning.transport.policy:solve",
    ("transport", "dqn+cpsat"): "robosched.learning.transport.pipelines:solve",
}


def methods_for(kind: str) -> list[str]:
    """Names of the methods registered for ``kind``, in registration order."""
    return [m for (k, m) in METHODS if k == kind]


def resolve(kind: str, method: str) -> Callable[..., Result]:
    target = METHODS.get((kind, method))
    if target is None:
        raise InputError(
            "method", f"unknown method {method!r} for kind {kind!r} (one of {', '.join(methods_for(kind))})"
        )
    module_name, func_name = target.split(":")
    return getattr(importlib.import_module(module_name), func_name)


_COMMON = {"problem", "time_limit", "warm_start", "seed", "threads", "log"}


def check_options(fn: Callable[..., Result], method: str, options: dict[str, Any]) -> None:
    """Refuse option names a method does not take (a method with ``**options`` passes
    them on, e.g. to CP-SAT's parameters, and checks them there)."""
    params = inspect.signature(fn).parameters
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return
    unknown = sorted(set(options) - set(params))
    if unknown:
        accepted = sorted(set(params) - _COMMON)
        raise InputError(
            "option",
            f"method {method!r} has no option {', '.join(unknown)} (its options: {', '.join(accepted) or 'none'}"
            f"{closest(unknown[0], accepted)})",
        )


def checked(problem: Problem, result: Result) -> Result:
    """``result`` under the enforced contract (see :mod:`robosched.contract`)."""
    from robosched.contract import enforce

    return enforce(problem, result)


def solve(
    problem: Problem,
    method: str = "cpsat",
    time_limit: float = 10.0,
    warm_start: Schedule | None = None,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    **options: Any,
) -> Result:
    """Solve ``problem`` with ``method``; the result obeys :mod:`robosched.contract`.

    Why one entry point: every method, exact or heuristic, returns the same checked
    :class:`~robosched.result.Result`, so methods compare like for like.

    Parameters
    ----------
    problem
        A temporal, coalition or transport instance (e.g. from
        :func:`robosched.io.load_problem`).
    method
        A method registered for ``problem.kind`` (:func:`methods_for` lists them).
    time_limit
        Wall-clock seconds for the whole call, model building included.
    warm_start
        A schedule of ``problem`` to start from, where the method uses one.
    seed
        The solver's random seed.
    threads
        Solver workers; ``None``: :func:`robosched.threads.default_threads`.
    log
        Print the solver's log.
    **options
        The method's declared options (``robosched methods KIND`` lists them).

    Returns
    -------
    Result
        Status, objective, bound, schedule, trace and metrics; any schedule has passed
        :func:`robosched.validate.validate`.

    Raises
    ------
    robosched.errors.InputError
        An unknown method, an undeclared or out-of-range option, a bad setting, or a
        warm start that is not a schedule of ``problem``.
    """
    from robosched.threads import resolve_threads

    time_limit = check_time_limit(time_limit, "time_limit")
    threads = resolve_threads(threads)
    fn = resolve(problem.kind, method)
    check_options(fn, method, options)
    if warm_start is not None:
        from robosched.identity import check_warm_start

        check_warm_start(problem, warm_start)  # unknown ids or another kind's schedule: refused, not ignored
    check_time_options(options)  # -O horizon=... is a time: the instance's magnitude limits hold
    t0 = time.perf_counter()
    if problem.kind == "transport":  # a proof shared by every transport method
        from robosched.analysis.transport import failure_infeasibility

        proof = failure_infeasibility(problem)  # type: ignore[arg-type]
        if proof is not None:
            from robosched.result import Status

            return checked(problem, Result(method=method, status=Status.INFEASIBLE, kind=problem.kind,
                                           instance=problem.name, runtime_s=time.perf_counter() - t0,
                                           solver_status="presolve", message=proof))
    result = fn(problem, time_limit=time_limit, warm_start=warm_start, seed=seed, threads=threads, log=log, **options)
    runtime = result.runtime_s or (time.perf_counter() - t0)
    result = replace(
        result, kind=problem.kind, instance=result.instance or problem.name, method=method, runtime_s=runtime
    )
    return checked(problem, result)
