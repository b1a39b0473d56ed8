"""The one entry point: ``solve(problem, method, ...) -> Result``.

Methods live in their own modules, each registered by one
:class:`~robosched.methods.registry.MethodSpec` (kind, name, declared options) and
imported only when used (so ``robosched validate`` never pays for torch). ``solve`` runs the method,
then *always* passes its result through :func:`robosched.contract.enforce`: the schedule
is checked by the kind's independent validator, the objective by the validator's
recomputation, ``optimal`` against the bound, the bound against the objective. A method
registered later gets the same checks without doing anything.

Threads: ``threads=None`` becomes :func:`robosched.threads.default_threads` here, for
every method, so each backend runs with an explicit thread count.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

from robosched.kinds import kind_of
from robosched.methods.options import check
from robosched.methods.registry import MethodSpec, SolveSettings, Targets, methods_for, spec
from robosched.problems import Problem, Schedule
from robosched.problems.common import check_time_options
from robosched.result import Result

#: (kind, method) -> "module:function", a live view of :mod:`robosched.methods.registry`
#: (each method answers :class:`~robosched.methods.registry.Method`)
METHODS: Mapping[tuple[str, str], str] = Targets()


def resolve(kind: str, method: str) -> Callable[..., Result]:
    """The function of ``method`` for ``kind`` (its module imported now)."""
    return spec(kind, method).load()


def check_options(method: MethodSpec, options: dict[str, Any]) -> None:
    """Refuse options ``method`` does not declare (undeclared names go to its backend's
    checker where it passes them on, e.g. CP-SAT's parameters), or a declared one's bad
    value, in one line naming the closest name or the option."""
    check(method, options)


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
    settings = SolveSettings.checked(time_limit, warm_start, seed, threads, log)
    method_spec = spec(problem.kind, method)
    fn = method_spec.load()
    check_options(method_spec, options)
    if warm_start is not None:
        from robosched.identity import check_warm_start

        check_warm_start(problem, warm_start)  # unknown ids or another kind's schedule: refused, not ignored
    check_time_options(options)  # -O horizon=... is a time: the instance's magnitude limits hold
    # the method's clock is the settings' (started before the method module's import: torch or
    # numba take seconds in a fresh process, and the limit covers the whole call)
    t0 = settings.started
    kind = kind_of(problem)
    if kind.presolve is not None:  # a proof shared by every method of the kind
        proof = kind.load("presolve")(problem)
        if proof is not None:
            from robosched.result import Status

            return checked(problem, Result(method=method, status=Status.INFEASIBLE, kind=problem.kind,
                                           instance=problem.name, runtime_s=time.perf_counter() - t0,
                                           solver_status="presolve", message=proof))
    # the kind's presolve is on the same clock, so the limit covers the whole call as documented
    result = fn(problem, settings, **options)
    runtime = result.runtime_s or (time.perf_counter() - t0)
    result = replace(
        result, kind=problem.kind, instance=result.instance or problem.name, method=method, runtime_s=runtime
    )
    return checked(problem, result)


__all__ = ["METHODS", "check_options", "checked", "methods_for", "resolve", "solve"]
