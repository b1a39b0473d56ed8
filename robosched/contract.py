"""The result contract, enforced in one place for every method.

Why here and not per model: "optimal" and the bound are what an optimisation-first
toolkit sells, and a check that each model must remember is a check some model forgets
(the coalition CP-SAT model once called a gap-limited stop optimal). ``solve()`` passes
every result through :func:`enforce`, whatever method made it, registered today or later;
the exact models' ``solve_model`` (the custom-formulation path) call it too. It never
makes a result look better, only more honest:

1. A schedule the kind's independent validator rejects is never returned as feasible:
   the result becomes ``unknown`` with the violations.
2. The validator's metrics win over a method's own metrics of the same name.
3. The objective must equal the validator's recomputation of the schedule's objective
   (``unknown`` with both numbers otherwise: a bug). A model whose objective the user
   replaced says ``metrics["objective_source"] == "custom"``; it is then compared with
   ``metrics["custom_objective_on_schedule"]`` (the model's own objective evaluated on
   the returned values), where the model gives it.
4. A bound on the wrong side of the objective is a bug: ``unknown`` with both numbers,
   never a zero gap. The bound is below the objective of a minimisation, above that of a
   maximisation: a custom objective the user maximises says
   ``metrics["objective_sense"] == "maximize"`` (:data:`SENSE`).
5. ``optimal`` needs objective == bound (within the objective's lattice tolerance);
   otherwise it is demoted to ``feasible`` with a message.

Every result leaves stamped with ``instance_fingerprint``, the content of the instance it
was checked against (:mod:`robosched.identity`), so its file is never taken for another.
"""

from __future__ import annotations

import math
from dataclasses import replace

from robosched.problems import Problem
from robosched.result import Result, Status

CUSTOM = "custom"
#: the metrics key of a custom objective's sense, ``"maximize"`` when it is maximised
#: (absent, or ``"minimize"``: minimised, as every built-in objective is)
SENSE = "objective_sense"
MAXIMIZE = "maximize"


def maximizing(result: Result) -> bool:
    """Whether ``result``'s objective is maximised (a custom objective; see :data:`SENSE`)."""
    return result.metrics.get(SENSE) == MAXIMIZE


def tolerance(value: float) -> float:
    """How far two values of one objective may differ and still be equal: objectives are
    integral or on a fine lattice (coalition's weighted objective has a decimal weight),
    so only float noise is forgiven."""
    return 1e-6 * max(1.0, abs(value))


def enforce(problem: Problem, result: Result) -> Result:
    """``result``, checked and corrected per the module docstring."""
    from robosched.identity import fingerprint

    result = replace(result, instance_fingerprint=fingerprint(problem))  # which instance it was checked for
    result = _validated(problem, result)
    result = rounded(problem, result)
    result = _objective_agrees(problem, result)
    result = bound_below_objective(result)
    return _optimal_means_proved(result)


def lattice_step(problem: Problem, result: Result) -> int | None:
    """The objective is a multiple of ``1 / step`` (temporal and transport makespans: 1;
    coalition: its objective scale's divisor, e.g. 10 for ``resource_weight`` 0.1);
    ``None`` for a custom objective, whose lattice robosched does not know."""
    if result.metrics.get("objective_source") == CUSTOM:
        return None
    if problem.kind == "coalition":
        from robosched.analysis.coalition import objective_scale
        from robosched.errors import InputError

        try:
            return objective_scale(problem).divisor  # type: ignore[arg-type]
        except InputError:
            return None
    return 1


def on_lattice(value: float | None, step: int | None) -> float | None:
    """``value`` without float noise: onto the lattice of ``1 / step`` where within noise
    of a point of it, else (and for an unknown lattice) to 12 significant digits, an
    integral value to that integer (so 79.80000000000001 is 79.8, 1922.9999999999989 is
    1923.0). A value farther from the lattice is kept, for the checks to see."""
    if value is None or not math.isfinite(value):
        return value
    v = float(value)
    if step is not None:
        r = round(v * step)
        if abs(v * step - r) <= 1e-6 * max(1.0, abs(v * step)):
            return r / step
    r = round(v)
    if abs(v - r) <= 1e-9 * max(1.0, abs(v)):
        return float(r)
    return float(f"{v:.12g}")


def rounded(problem: Problem, result: Result) -> Result:
    """``result``'s objective, bound, trace and custom objective evaluation on the
    objective's lattice (:func:`on_lattice`), once here for every method."""
    step = lattice_step(problem, result)
    metrics = dict(result.metrics)  # the validator's own are exact; a model's evaluation of its objective is not
    if type(metrics.get("custom_objective_on_schedule")) is float:
        metrics["custom_objective_on_schedule"] = on_lattice(metrics["custom_objective_on_schedule"], None)
    trace = tuple(replace(p, objective=on_lattice(p.objective, step), bound=on_lattice(p.bound, step))
                  for p in result.trace)
    return replace(result, objective=on_lattice(result.objective, step), bound=on_lattice(result.bound, step),
                   metrics=metrics, trace=trace)


def _note(result: Result, text: str) -> str:
    return "; ".join(x for x in (result.message, text) if x)


def _validated(problem: Problem, result: Result) -> Result:
    from robosched.validate import metrics, validate

    if result.schedule is None or not result.status.has_schedule:
        return result
    # the one check of the result: where the method checked this same schedule object
    # already (heuristic_result does), validate() gives that verdict instead of running again
    violations = validate(problem, result.schedule)
    if violations:
        listed = "; ".join(str(v) for v in violations[:10])
        more = f" (+{len(violations) - 10} more)" if len(violations) > 10 else ""
        return replace(
            result,
            status=Status.UNKNOWN,
            schedule=None,
            objective=None,
            message=_note(result, f"schedule rejected by the validator: {listed}{more}"),
        )
    return replace(result, metrics={**dict(result.metrics), **metrics(problem, result.schedule)})


def _objective_agrees(problem: Problem, result: Result) -> Result:
    if result.schedule is None or not result.status.has_schedule:
        return result
    expected, what = expected_objective(problem, result)
    if expected is None:
        return result
    if result.objective is None or not same_objective(result.objective, expected):
        return replace(
            result,
            status=Status.UNKNOWN,
            message=_note(
                result,
                f"contract violation: the method reported objective {_fmt(result.objective)} but "
                f"{what} is {_fmt(expected)} (a bug; status set to unknown)",
            ),
        )
    return result


def expected_objective(problem: Problem, result: Result) -> tuple[float | None, str]:
    """What ``result.objective`` must equal for ``result.schedule`` (a valid one), and
    whose value that is; ``None`` where a custom model gave no evaluation of its own.
    Shared by :func:`enforce` and ``robosched validate``'s check of a result file's claims."""
    from robosched.validate import objective_value

    if result.metrics.get("objective_source") == CUSTOM:
        expected = result.metrics.get("custom_objective_on_schedule")
        return (None if expected is None else float(expected)), "the model's own objective evaluated on the schedule"
    assert result.schedule is not None
    return objective_value(problem, result.schedule), "the validator's objective of the schedule"


def same_objective(a: float, b: float) -> bool:
    """Whether ``a`` equals ``b`` on the objective's lattice (see :func:`tolerance`)."""
    return abs(float(a) - float(b)) <= tolerance(float(b))


def bound_beyond_objective(result: Result) -> bool:
    """Whether ``result.bound`` lies past ``result.objective`` (above it for a
    minimisation, below it for a maximisation), which no true bound can; False where
    either is missing."""
    if result.objective is None or result.bound is None:
        return False
    past = result.objective - result.bound if maximizing(result) else result.bound - result.objective
    return past > tolerance(result.objective)


def proves_optimal(result: Result) -> bool:
    """Whether objective and bound are both given and meet (within the tolerance): what
    ``optimal`` means."""
    if result.objective is None or result.bound is None:
        return False
    return abs(result.objective - result.bound) <= tolerance(result.objective)


def bound_below_objective(result: Result) -> Result:
    if bound_beyond_objective(result):
        return replace(
            result,
            status=Status.UNKNOWN,
            message=_note(
                result,
                f"contract violation: bound {_fmt(result.bound)} is {'below' if maximizing(result) else 'above'} "
                f"the objective {_fmt(result.objective)} (a bug; status set to unknown)",
            ),
        )
    return result


def _optimal_means_proved(result: Result) -> Result:
    if result.status is not Status.OPTIMAL or proves_optimal(result):
        return result
    return replace(
        result,
        status=Status.FEASIBLE,
        message=_note(
            result,
            f"not proved optimal: objective {_fmt(result.objective)}, bound {_fmt(result.bound)} "
            "(status set to feasible)",
        ),
    )


def _fmt(x: object) -> str:
    return "none" if x is None else f"{float(x):g}"  # type: ignore[arg-type]


__all__ = [
    "MAXIMIZE",
    "SENSE",
    "maximizing",
    "CUSTOM",
    "bound_below_objective",
    "bound_beyond_objective",
    "enforce",
    "expected_objective",
    "proves_optimal",
    "same_objective",
    "tolerance",
]
