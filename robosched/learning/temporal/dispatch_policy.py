"""Method ``dispatch``: the learned dispatcher's list schedule for a temporal problem.

Each step the list core (:class:`~robosched.heuristics.temporal_list.TemporalListScheduler`)
offers its candidate (task, robot) pairs; the dispatcher scores a window of them
(:mod:`~robosched.learning.temporal.dispatch_features`, :mod:`~robosched.learning.temporal.dispatch_network`)
and the core appends the best-scored pair it accepts (a pair that would make the network
inconsistent is skipped for the next; after the scored pairs the rest follow by earliest
finish, so the window never makes a rollout fail that the full table would finish).
Greedy by default; ``samples`` more rollouts rank by score plus Gumbel noise (seeded by
``seed``) while time is left, and the best schedule is kept. Where the greedy rollout
dead-ends (a deadline missed by the greedy order), it first backtracks, bounded by
``max_backtracks`` (:mod:`~robosched.learning.temporal.dispatch_backtrack`: the stuck task
promoted to an earlier decision that competes with it; ``metrics.backtracks`` and
``metrics.undone``); where that finds none either, up to :data:`RETRIES` more noisy
rollouts look for a schedule (``metrics.rollouts`` counts them all).

Each decision's regret (how far the chosen pair's score was above the best pair of another
task) is recorded in :class:`Decision` rows, so a neighbourhood search can revisit the
choices the policy was least sure of (``dispatch+lns``).

The checkpoint (``checkpoints/temporal_dispatch.pt``) is read from its side file of
float32 weights (:mod:`~robosched.learning.temporal.dispatch_weights`) while that matches
the ``.pt``, else with ``torch.load(..., weights_only=True)`` through
:mod:`robosched.learning.checkpoint_io`; the scoring itself runs on numpy
(:class:`~robosched.learning.temporal.dispatch_network.NumpyNet`), so a fresh process
that solves with the shipped checkpoint never imports torch.

Two paths give the same decisions (bitwise the same features and scores): the numpy
``select``/``features`` and pooling, and the numba kernels of
:mod:`~robosched.learning.temporal.dispatch_kernels`. The kernels cost less per decision
but importing numba and loading its cached kernels is a fixed cost of a fresh process
that outweighs what they save at 1,000 tasks x 50 robots, so :func:`compiled_pays`
takes them only from :data:`COMPILED_FROM_PAIRS` task-robot pairs, and numba is imported
only then.
"""

from __future__ import annotations

import functools
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from robosched.docstrings import shared
from robosched.errors import InputError, closest
from robosched.heuristics.common import TIME_LIMIT_MESSAGE, heuristic_result, past
from robosched.heuristics.temporal_list import (
    Candidates,
    ListOutcome,
    TemporalListScheduler,
    failure_refusal,
    lower_bound,
    problem_stn,
    timed_out,
)
from robosched.learning.temporal.dispatch_backtrack import DEFAULT_BACKTRACKS, search
from robosched.learning.temporal.dispatch_features import (
    PER_TASK,
    WINDOW,
    Static,
    Tracker,
    fast_batch,
    features,
    select,
    static_info,
)
from robosched.learning.temporal.dispatch_network import NumpyNet
from robosched.learning.temporal.dispatch_weights import read as read_side_file
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, TracePoint
from robosched.settings import SolveSettings
from robosched.stn import STNTimeoutError

METHOD = "dispatch"
CHECKPOINT = Path(__file__).parent.with_name("checkpoints") / "temporal_dispatch.pt"
TRAIN_MODULE = "robosched.learning.temporal.dispatch_train"
TRAIN_COMMAND = "robosched train temporal-dispatch"
#: noisy rollouts tried after the greedy one (and the ``samples``) dead-ended, while time is left
RETRIES = 8
#: tasks x robots from which the rollout runs on the compiled kernels (see :func:`compiled_pays`)
COMPILED_FROM_PAIRS = 150_000


def compiled_pays(problem: TemporalProblem) -> bool:
    """Whether the numba kernels pay for their fixed cost on ``problem``: from
    :data:`COMPILED_FROM_PAIRS` tasks x robots (the candidate table, and so the numpy
    path's cost per decision, grows with the robots; the decisions grow with the tasks).
    Why a size rule: in a fresh process numba's import and cached kernels cost more than
    they save at 1,000 tasks x 50 robots, and less at 2,000 x 100
    (``benchmarks/temporal_dispatch_fresh.py``, docs/studies/temporal-dispatch.md)."""
    return len(problem.tasks) * len(problem.robots) >= COMPILED_FROM_PAIRS


def other_task_best_numpy(score: np.ndarray, task_group: np.ndarray) -> np.ndarray:
    """:func:`~robosched.learning.temporal.dispatch_kernels.other_task_best` on numpy (the
    same values): per pair the best score of a pair of another task, ``-inf`` where none;
    rows sorted by ``task_group``."""
    first = np.flatnonzero(np.concatenate(([True], task_group[1:] != task_group[:-1])))
    best = np.maximum.reduceat(score, first)
    top = int(np.argmax(best))
    second = float(np.max(np.delete(best, top))) if len(best) > 1 else -np.inf
    return np.where(task_group == task_group[first[top]], second, float(best[top]))


def load_model(path: str | os.PathLike[str] | None = None) -> tuple[NumpyNet, dict[str, Any]]:
    """The dispatcher's network of ``path`` (default: the shipped checkpoint) and its settings:
    from the side file of weights where it matches the checkpoint (no torch), else through torch."""
    from robosched.learning.checkpoint_io import load_model as load_checkpoint_model

    p = Path(path) if path is not None else CHECKPOINT
    if p.is_file():
        found = _side_model(str(p.resolve()), p.stat().st_mtime)
        if found is not None:
            return found
    return load_checkpoint_model(path, CHECKPOINT, TRAIN_MODULE, TRAIN_COMMAND)


@functools.lru_cache(maxsize=8)
def _side_model(path: str, mtime: float) -> tuple[NumpyNet, dict[str, Any]] | None:
    """The network of ``path``'s side file (cached per checkpoint version ``mtime``), or None
    where there is none or its weights do not fit this robosched's network (the torch path
    then says why)."""
    from robosched.learning.settings import MAX_HIDDEN
    from robosched.learning.temporal.dispatch_features import N_FEATURES

    got = read_side_file(path)
    if got is None:
        return None
    state, info = got
    enc = state.get("enc1.weight")
    if enc is None or enc.ndim != 2 or enc.shape[1] != N_FEATURES or not 1 <= enc.shape[0] <= MAX_HIDDEN:
        return None
    try:
        net = NumpyNet(state)
        net.scores(np.zeros((1, N_FEATURES), np.float32), np.zeros(1, np.int64), np.zeros(1, np.int64))
    except (KeyError, ValueError, IndexError):
        return None
    return net, info


@dataclass(frozen=True, slots=True)
class Decision:
    """One appended pair: task and robot (indices of the problem's tasks and robots), and the
    regret: its score minus the best score of a pair of another task (0: a tie; inf: alone)."""

    task: int
    robot: int
    regret: float


@dataclass
class DispatchOrder:
    """The list core's :data:`~robosched.heuristics.temporal_list.Order` of the dispatcher.

    Why a class: the core asks for a ranking each step and appends the first pair it
    accepts; the pair last yielded before the next call is the one it took, so the order
    records the decisions (and their regret) without a hook in the core."""

    net: NumpyNet
    static: Static
    tracker: Tracker
    noise: float = 0.0
    rng: np.random.Generator | None = None
    window: int = WINDOW
    per_task: int = PER_TASK
    decisions: list[Decision] = field(default_factory=list)
    _last: tuple[int, int, float] | None = None
    reference: bool = False  # the numpy select, features and pooling, not the kernels (see compiled_pays)

    def __call__(self, cands: Candidates) -> Iterator[int]:
        self.commit()
        self.tracker.sync()
        if self.reference:
            batch = features(cands, select(cands, self.window, self.per_task), self.static, self.tracker)
        else:
            batch = fast_batch(cands, self.static, self.tracker, self.window, self.per_task)
        rows = batch.rows
        score = self.net.scores(batch.x, batch.task_group, batch.robot_group, compiled=not self.reference
                                ).astype(float)
        if self.noise > 0 and self.rng is not None:
            score = score + self.noise * self.rng.gumbel(size=len(score))
        ranked = np.argsort(-score, kind="stable")
        if not len(score):
            other_best = score
        elif self.reference:
            other_best = other_task_best_numpy(score, batch.task_group)
        else:
            from robosched.learning.temporal.dispatch_kernels import other_task_best

            other_best = other_task_best(score, batch.task_group)
        for k in ranked.tolist():
            regret = float(score[k] - other_best[k])
            self._last = (int(cands.task[rows[k]]), int(cands.robot[rows[k]]), regret)
            yield int(rows[k])
        rest = np.setdiff1d(np.arange(len(cands)), rows)
        for k in rest[np.lexsort((cands.deadline[rest], cands.est_finish[rest]))].tolist():
            self._last = (int(cands.task[k]), int(cands.robot[k]), float("-inf"))
            yield int(k)

    def commit(self) -> None:
        """Record the pair the core took last (call once more after the run ends); none
        when the last pair yielded was refused (the window's pairs all were, and the core
        asks again with the full table)."""
        if self._last is not None and self.tracker.sched.placed[self._last[0]]:
            self.decisions.append(Decision(*self._last))
        self._last = None


@dataclass(frozen=True)
class Rollout:
    outcome: ListOutcome
    decisions: tuple[Decision, ...]
    seconds: float
    backtracks: int = 0  # backtracks taken after a dead end (see dispatch_backtrack)
    undone: int = 0  # decisions they undid in all

    @property
    def makespan(self) -> float:
        s = self.outcome.schedule
        return float(max(a.end for a in s.assignments)) if s is not None else float("inf")


def rollout(
    problem: TemporalProblem, net: NumpyNet, *, base: Any = None, deadline: float | None = None, noise: float = 0.0,
    rng: np.random.Generator | None = None, window: int = WINDOW, per_task: int = PER_TASK, reference: bool = False,
    max_backtracks: int = 0,
) -> Rollout:
    """One rollout of ``net`` on ``problem`` (``base``: the problem's own network, copied
    instead of built again; ``deadline``: a :func:`time.perf_counter` value, past which the
    outcome is ``timed_out``; ``reference``: score through the numpy ``select`` and
    ``features`` instead of the compiled kernels, the same decisions more slowly: the tests'
    and the benchmark's reference; ``max_backtracks``: after a dead end, at most this many
    backtracks of :mod:`~robosched.learning.temporal.dispatch_backtrack` (0: none), which
    roll on greedily; a rollout without a dead end is the same either way)."""
    t0 = time.perf_counter()
    sched = TemporalListScheduler(problem, base=base, deadline=deadline)
    static = static_info(sched)
    order = DispatchOrder(net, static, Tracker(sched, static), noise, rng, window, per_task, reference=reference)
    out = sched.run(order, deadline)
    if out.schedule is not None:
        order.commit()
    if out.schedule is not None or out.timed_out or max_backtracks <= 0:
        return Rollout(out, tuple(order.decisions), time.perf_counter() - t0)
    if base is None:
        base = problem_stn(problem, deadline=deadline)

    def resume(at: TemporalListScheduler, prefix: list[tuple[int, int, float]]) -> tuple[
            ListOutcome, list[tuple[int, int, float]], TemporalListScheduler]:
        more = DispatchOrder(net, static, Tracker(at, static), window=window, per_task=per_task, reference=reference,
                             decisions=[Decision(*d) for d in prefix])
        got = at.run(more, deadline)
        if got.schedule is not None:
            more.commit()
        return got, [(d.task, d.robot, d.regret) for d in more.decisions], at

    found, decisions, info = search(problem, base, sched, [(d.task, d.robot, d.regret) for d in order.decisions],
                                    resume, max_backtracks, deadline)
    seconds = time.perf_counter() - t0
    if found is None:
        timed = past(deadline)
        return Rollout(replace(out, timed_out=timed, message=(TIME_LIMIT_MESSAGE if timed else out.message)),
                       tuple(order.decisions), seconds, info.backtracks, info.undone)
    return Rollout(found, tuple(Decision(*d) for d in decisions), seconds, info.backtracks, info.undone)


def _check(samples: Any, noise: Any, window: Any, per_task: Any, max_backtracks: Any, options: dict[str, Any]) -> None:
    for name, value in (("samples", samples), ("window", window), ("per_task", per_task),
                        ("max_backtracks", max_backtracks)):
        low = 0 if name in ("samples", "max_backtracks") else 1
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise InputError(name, f"must be an integer >= {low}, got {value!r}")
    if isinstance(noise, bool) or not isinstance(noise, int | float) or not noise > 0:
        raise InputError("noise", f"must be a number > 0, got {noise!r}")
    if options:
        names = ("checkpoint", "samples", "noise", "window", "per_task", "max_backtracks")
        first = sorted(options)[0]
        raise InputError("options", f"unknown dispatch option(s): {', '.join(sorted(options))}{closest(first, names)}")


# registered in robosched.methods; the call is robosched.methods.registry.Method
@shared(note="``seed`` seeds the sampled rollouts")
def solve(
    problem: TemporalProblem,
    settings: SolveSettings,
    *,
    checkpoint: str | os.PathLike[str] | None = None,
    samples: int = 0,
    noise: float = 1.0,
    window: int = WINDOW,
    per_task: int = PER_TASK,
    max_backtracks: int = DEFAULT_BACKTRACKS,
    **options: Any,
) -> Result:
    """The dispatcher's greedy schedule, then up to ``samples`` noisy rollouts while time is left.

    {method}
    checkpoint
        A checkpoint file (default: the shipped one).
    samples, noise
        Extra rollouts ranked by score plus ``noise`` times Gumbel noise; the best is kept.
    window, per_task
        Ready tasks scored per step, robots scored per task.
    max_backtracks
        After the greedy rollout dead-ends, at most this many backtracks, undoing at most
        :data:`~robosched.learning.temporal.dispatch_backtrack.UNDO_ROLLOUTS` times n
        decisions in all (0: none); the noisy retries follow only where they found no schedule.

    Returns
    -------
    Result
        ``feasible`` with the best validated schedule, or ``unknown`` with the reason (a
        dead end or the time limit); ``infeasible`` only with a proof (robot failures, or
        temporal constraints inconsistent on their own). ``metrics["decisions"]`` is not
        kept; :func:`best_rollout` gives the decisions to a caller that wants them.
    """
    _check(samples, noise, window, per_task, max_backtracks, options)
    if not isinstance(problem, TemporalProblem):
        raise InputError("kind", "the dispatch method schedules temporal problems only")
    result, _ = best_rollout(problem, settings, checkpoint=checkpoint, samples=samples, noise=noise, window=window,
                             per_task=per_task, max_backtracks=max_backtracks)
    return result


def best_rollout(
    problem: TemporalProblem, settings: SolveSettings, *, checkpoint: str | os.PathLike[str] | None = None,
    samples: int = 0, noise: float = 1.0, window: int = WINDOW, per_task: int = PER_TASK, method: str = METHOD,
    max_backtracks: int = DEFAULT_BACKTRACKS,
) -> tuple[Result, Rollout | None]:
    """:func:`solve`'s result and the rollout that gave it (``None`` without a schedule)."""
    t0 = settings.started
    refused = failure_refusal(problem, method, t0)
    if refused is not None:
        return refused, None
    net, info = load_model(checkpoint)
    deadline = settings.deadline()
    try:
        base = problem_stn(problem, deadline=deadline)
    except STNTimeoutError:
        return timed_out(problem, method, t0), None
    bound = lower_bound(problem, base)
    if bound is None:
        cycle = base.negative_cycle() or []
        from robosched.heuristics.common import infeasible_result

        return infeasible_result(problem, method, t0, "the temporal constraints alone are inconsistent: "
                                 + "; ".join(cycle)), None
    reference = not compiled_pays(problem)
    best = rollout(problem, net, base=base, deadline=deadline, window=window, per_task=per_task,
                   max_backtracks=max_backtracks, reference=reference)
    backtracks, undone = best.backtracks, best.undone
    trace = [TracePoint(time.perf_counter() - t0, best.makespan, bound, method)] if best.outcome.schedule else []
    rng, kept, greedy_s, k = np.random.default_rng(settings.seed), 0, best.seconds, 0
    while not past(deadline) and not best.outcome.timed_out:
        if k >= samples and (best.outcome.schedule is not None or k >= samples + RETRIES):
            break
        k += 1
        other = rollout(problem, net, base=base, deadline=deadline, noise=float(noise), rng=rng, window=window,
                        per_task=per_task, reference=reference)
        if other.outcome.schedule is not None and other.makespan < best.makespan:
            best, kept = other, k
            trace.append(TracePoint(time.perf_counter() - t0, best.makespan, bound, method))
    metrics = {"checkpoint": str(checkpoint or "default"), "checkpoint_version": info.get("version"),
               "rollout_s": greedy_s, "samples": samples, "rollouts": 1 + k, "best_sample": kept,
               "window": window, "per_task": per_task, "backtracks": backtracks, "undone": undone,
               "compiled": not reference}
    result = heuristic_result(problem, method, best.outcome.schedule, t0, message=best.outcome.message, bound=bound,
                              metrics=metrics)
    if best.outcome.schedule is not None and result.schedule is not None:
        result = replace(result, trace=tuple(trace))
    return result, best if result.schedule is not None else None
