"""Method ``dbgm``: the shipped DBGM checkpoint's schedule for a coalition problem.

Options: ``matching`` (``greedy``, Algorithm 2's traversal, or ``hungarian``, optimal
assignment on the masked rewards; the default is the one measured better, see
:data:`DEFAULT_MATCHING`), ``subteams`` (``always``, the default: every team competes,
since a pair may carry a task with less excess payload than any single robot;
``needed``: subteams compete only for tasks no single robot can still do, the paper's
rule), ``checkpoint`` (another
trained file), ``portfolio`` (``True``: roll out every matching x subteams variant,
four in all, and keep the schedule with the best objective; still milliseconds),
``samples`` and ``noise`` (that many extra rollouts with Gumbel noise on the rewards,
the best kept: a cheap search around the policy; ``0`` is the plain greedy rollout, and
the default ``auto`` is :func:`auto_samples`: 31 at 18 tasks, 5 at 100, none from 600
tasks on, so one schedule costs about 600 task placements or one rollout, whichever is
more; the search closes most of the greedy rollout's gap to CP-SAT in tens of
milliseconds, see docs/studies/dbgm.md). The checkpoint is read with ``torch.load(..., weights_only=True)``.

The checkpoint records the objectives it was trained on (``settings.extra.objectives``,
see :mod:`robosched.learning.coalition.objectives`); on an instance whose objective it
was not trained for the schedule still comes, with ``objective_trained: false`` and the
reason in ``metrics`` and an :class:`ObjectiveWarning`.

The schedule comes from the coalition heuristics' event core, so it is valid by
construction; an instance proven infeasible is ``infeasible`` with the reason, a rollout
that got stuck (a failure left a ready task without a team in time) is ``unknown``.
"""

from __future__ import annotations

import os
import time
import warnings
from pathlib import Path
from typing import Any

import torch  # noqa: F401  (imported with the method, like ortools for cpsat: not on the solve clock)

from robosched.analysis.coalition import objective_value
from robosched.errors import InputError
from robosched.heuristics.coalition_list import outcome_result
from robosched.learning.coalition.objectives import describe, untrained_reason
from robosched.learning.coalition.rollout import MATCHINGS, SUBTEAMS, RolloutStats, Shared, rollout
from robosched.problems.coalition import CoalitionProblem
from robosched.result import Result
from robosched.settings import SolveSettings

METHOD = "dbgm"
CHECKPOINT = Path(__file__).resolve().parent.parent / "checkpoints" / "dbgm-coalition.pt"
DEFAULT_MATCHING = "greedy"
DEFAULT_SUBTEAMS = "always"  # the shipped checkpoint was trained so
DEFAULT_NOISE = 0.1  # Gumbel scale of sampled rollouts (rewards span about 0..1)
DEFAULT_SAMPLES = "auto"
AUTO_PLACEMENTS = 600  # task placements "auto" sampling may spend per schedule
AUTO_MAX_SAMPLES = 31
#: the most tasks a waiting rollout is run for: its candidates add every ready task's teams
#: with a busy member, which at hundreds of tasks outnumber the offered ones by far
WAIT_MAX_TASKS = 200


class ObjectiveWarning(UserWarning):
    """The checkpoint was not trained for the instance's objective (its schedule may be poor for it)."""


def trained_objectives(info: dict[str, Any]) -> dict[str, Any] | None:
    """The objectives a checkpoint's ``info`` records (``None``: none recorded, an old file)."""
    extra = info.get("settings", {}).get("extra", {})
    found = extra.get("objectives") if isinstance(extra, dict) else None
    return found if isinstance(found, dict) else None


def objective_check(problem: CoalitionProblem, info: dict[str, Any]) -> dict[str, Any]:
    """The ``metrics`` entries saying whether the checkpoint was trained for ``problem``'s
    objective; warns (:class:`ObjectiveWarning`) when it was not."""
    trained = trained_objectives(info)
    reason = untrained_reason(problem, trained)
    out: dict[str, Any] = {
        "objective_trained": reason is None, "trained_objectives": describe(trained) if trained else "weighted 0.1",
    }
    if reason is not None:
        out["objective_warning"] = reason
        warnings.warn(reason, ObjectiveWarning, stacklevel=3)
    return out


def auto_samples(n_tasks: int) -> int:
    """Extra sampled rollouts for ``samples="auto"``: about ``AUTO_PLACEMENTS`` task
    placements in all, at most ``AUTO_MAX_SAMPLES`` (deterministic, unlike a time budget)."""
    return max(0, min(AUTO_MAX_SAMPLES, AUTO_PLACEMENTS // max(1, n_tasks) - 1))


def rollout_plan(model: Any, k: int, n_tasks: int, n_robots: int = 0) -> tuple[bool, bool]:
    """(wait, noisy) of rollout ``k`` of a schedule. A network trained to wait (see
    :mod:`robosched.learning.coalition.rollout`) rolls out waiting first, then non-delay,
    noise-free both, then alternates the two with noise: waiting wins where excess
    payload counts (keep the right robot for a task), non-delay often where time does
    (no idle robot), and the better schedule is kept. Above :data:`WAIT_MAX_TASKS` tasks
    or :data:`~robosched.learning.coalition.rollout.FLEET_ROBOTS` robots (a waiting
    rollout's candidates hold every busy team: at 30 robots and 90 tasks half a million
    pairs), and for a network trained non-delay, every rollout is non-delay (at fleet
    scale through :mod:`~robosched.learning.coalition.fleet`), noisy from ``k = 1``."""
    from robosched.learning.coalition.rollout import FLEET_ROBOTS

    if not getattr(model, "waits", False) or n_tasks > WAIT_MAX_TASKS or n_robots > FLEET_ROBOTS:
        return False, k > 0
    return k % 2 == 0, k > 1


def resolve_samples(samples: object, n_tasks: int) -> int:
    """``samples`` as a count (``"auto"``: :func:`auto_samples`); bad values are bad input."""
    if samples == "auto":
        return auto_samples(n_tasks)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 0:
        raise InputError("samples", f"must be an integer >= 0 or 'auto', got {samples!r}")
    return samples


def load_model(path: str | os.PathLike[str] | None = None) -> tuple[Any, dict[str, Any]]:
    """The DBGM network of ``path`` (default: the shipped checkpoint) and its settings."""
    from robosched.learning.checkpoint_io import load_model as load_checkpoint_model

    return load_checkpoint_model(path, CHECKPOINT, "robosched.learning.coalition.train", "robosched train coalition")


def check_options(matching: object, subteams: object) -> None:
    if matching not in MATCHINGS:
        raise InputError("matching", f"must be one of {', '.join(MATCHINGS)}, got {matching!r}")
    if subteams not in SUBTEAMS:
        raise InputError("subteams", f"must be one of {', '.join(SUBTEAMS)}, got {subteams!r}")


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: CoalitionProblem,
    settings: SolveSettings,
    *,
    matching: str = DEFAULT_MATCHING,
    subteams: str = DEFAULT_SUBTEAMS,
    checkpoint: str | os.PathLike[str] | None = None,
    portfolio: bool = False,
    samples: int | str = DEFAULT_SAMPLES,
    noise: float = DEFAULT_NOISE,
) -> Result:
    """The DBGM rollout (``warm_start`` is not needed; one rollout takes milliseconds).

    ``samples > 0`` adds that many sampled rollouts per variant (Gumbel noise of scale
    ``noise`` on the rewards, seeded by ``seed``) and keeps the best schedule; sampling
    stops at ``time_limit``. Deterministic for a given ``seed``."""
    check_options(matching, subteams)
    if not isinstance(problem, CoalitionProblem):
        raise InputError("kind", "the dbgm method schedules coalition problems only")
    if not isinstance(portfolio, bool):
        raise InputError("portfolio", f"must be true or false, got {portfolio!r}")
    samples = resolve_samples(samples, len(problem.tasks))
    if isinstance(noise, bool) or not isinstance(noise, int | float) or not 0 < noise < 100:
        raise InputError("noise", f"must be a number in (0, 100), got {noise!r}")
    t0 = settings.started
    model, info = load_model(checkpoint)
    trained = objective_check(problem, info)
    shared = Shared(problem, model)
    variants = [(m, t) for m in MATCHINGS for t in SUBTEAMS] if portfolio else [(matching, subteams)]
    best = None
    total = RolloutStats()
    runs = 0
    for m, t in variants:
        for k in range(samples + 1):
            if k > 0 and time.perf_counter() - t0 > settings.time_limit:
                break
            wait, noisy = rollout_plan(model, k, len(problem.tasks), len(problem.robots))
            out, stats = rollout(problem, model, matching=m, subteams=t, noise=noise if noisy else 0.0,
                                 seed=settings.seed * 1_000_003 + k, wait=wait, deadline=settings.deadline(),
                                 shared=shared)
            runs += 1
            total.decisions += stats.decisions
            total.pairs_scored += stats.pairs_scored
            total.seconds += stats.seconds
            value = None if out.schedule is None else objective_value(problem, out.schedule)
            if best is None or (value is not None and (best[0] is None or value < best[0] - 1e-9)):
                best = (value, out, m, t, k)
    _, out, matching, subteams, sample = best
    if settings.log:
        print(f"dbgm: {runs} rollouts, {total.decisions} matchings over {total.pairs_scored} pairs "
              f"in {total.seconds:.3f} s")
    metrics = {
        "matching": matching, "subteams": subteams, "decisions": total.decisions, "pairs_scored": total.pairs_scored,
        "policy_s": total.seconds, "checkpoint_version": info.get("version"), "portfolio": portfolio,
        "rollouts": runs, "best_sample": sample, "samples": samples, **trained,
    }
    return outcome_result(problem, METHOD, out, t0, metrics=metrics)
