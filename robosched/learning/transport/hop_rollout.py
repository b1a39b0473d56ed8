"""Rollouts of the hop policy on the dispatcher's core: greedy, sampled, or by a rule.

Why one driver (:func:`play`): the greedy method, the sampling method, the training
loop's self-labelling rollouts, the rules' and CP-SAT's demonstrations all walk the same
decision points (:func:`decision_hops`) and differ only in the chooser. A chooser sees
the candidate rows and returns an index; the driver applies the hop with the rules' own
code, so every schedule is one the validator re-derives.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
import torch

from robosched.heuristics.common import TIME_LIMIT_MESSAGE, past
from robosched.heuristics.transport_dispatch import Dispatcher, Hop
from robosched.learning.transport.hop_features import HopFeatures
from robosched.problems import Schedule, TransportProblem

Chooser = Callable[[np.ndarray, list[Hop]], int]
T = TypeVar("T")


@dataclass
class Episode:
    """One rollout: its schedule (None if it failed), makespan, and, when recorded, the
    decision points' feature rows with the index chosen at each."""

    schedule: Schedule | None
    makespan: int | None
    message: str = ""
    states: list[np.ndarray] = field(default_factory=list)
    choices: list[int] = field(default_factory=list)


def makespan_of(schedule: Schedule) -> int:
    return max([*(r.end for r in schedule.operations), *(m.end for m in schedule.moves)], default=0)


def decision_hops(core: Dispatcher, st: object) -> list[Hop]:
    """The hops the policy chooses among at this step.

    With robots: the dispatcher's active set (:meth:`Dispatcher.legal_hops`), whose hops
    on different machines still compete for robots, zones and buffer slots. Without
    robots: Giffler and Thompson's conflict set proper, the active hops to the machine of
    the hop that finishes first. Why narrower there: the active set spans every machine,
    and a choice between hops to different machines commutes (neither delays the other;
    the one not taken is still a candidate next step), so its label in a demonstration
    is arbitrary and only the order on the contested machine matters. On CP-SAT's job
    shop schedules the imitation loss fell from 1.28 to 0.58 nats with it; the conflict
    set still reaches every active schedule, an optimal one among them."""
    hops = core.legal_hops(st, "active")  # type: ignore[arg-type]
    if len(hops) <= 1 or core.p.robots:
        return hops
    first = min(hops, key=lambda h: (h.finish, h.start))
    return [h for h in hops if h.dest == first.dest]


def play(
    problem: TransportProblem, choose: Chooser, *, buffers: bool = True, resume: tuple | None = None,
    deadline: float | None = None, record: bool = False, core: Dispatcher | None = None,
) -> Episode:
    """Dispatch ``problem`` with ``choose`` picking among :func:`decision_hops`.

    ``buffers=False``: the cell planned without its buffers (a schedule CP-SAT's default
    model can hold); ``resume``: (operations, moves, now), continue an executed state;
    ``deadline`` (a :func:`time.perf_counter` value), checked before every step."""
    core = core or Dispatcher(problem, buffers=buffers)
    st = core.start() if resume is None else core.resume(*resume)
    feats = HopFeatures(core)
    ep = Episode(None, None)
    limit = core.step_limit()
    while not core.done(st):
        if past(deadline):
            ep.message = TIME_LIMIT_MESSAGE
            return ep
        limit -= 1
        hops = decision_hops(core, st)
        if not hops or limit < 0:
            ep.message = core.stuck(st).message
            return ep
        if len(hops) == 1:
            i = 0
        else:
            x = feats.rows(st, hops)
            i = choose(x, hops)
            if record:
                ep.states.append(x)
                ep.choices.append(i)
        core.apply(st, hops[i])
    ep.schedule = core.outcome(st).schedule
    assert ep.schedule is not None
    ep.makespan = makespan_of(ep.schedule)
    return ep


def greedy_chooser(net: torch.nn.Module) -> Chooser:
    """The highest-scoring hop (first of equals), scored by :func:`~.hop_network.fast_scorer`."""
    from robosched.learning.transport.hop_network import fast_scorer

    score = fast_scorer(net)  # type: ignore[arg-type]

    def choose(x: np.ndarray, _hops: list[Hop]) -> int:
        return int(np.argmax(score(x)))

    return choose


def sampling_chooser(net: torch.nn.Module, rng: np.random.Generator, temperature: float = 1.0) -> Chooser:
    """Draws each hop from the softmax of the scores (Self-Labeling's sampling)."""
    from robosched.learning.transport.hop_network import fast_scorer

    score = fast_scorer(net)  # type: ignore[arg-type]

    def choose(x: np.ndarray, _hops: list[Hop]) -> int:
        s = score(x) / temperature
        p = np.exp(s - s.max())
        return int(rng.choice(len(p), p=p / p.sum()))

    return choose


def rule_chooser(rule: Callable[[Hop], tuple], scheme: str = "active") -> Chooser:
    """The rule dispatcher's own pick (``scheme="non-delay"``: among the hops that start
    earliest, a subset of the active set), as an index into the active set."""

    def choose(_x: np.ndarray, hops: list[Hop]) -> int:
        pool = range(len(hops))
        if scheme == "non-delay":
            first = min(h.start for h in hops)
            pool = [i for i in pool if hops[i].start == first]
        return min(pool, key=lambda i: (*rule(hops[i]), hops[i].start, hops[i].job_index, hops[i].robot or ""))

    return choose


def one_thread(fn: Callable[[], T]) -> T:
    """``fn()`` on one torch thread (a small network per step: more threads only contend)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return fn()
    finally:
        torch.set_num_threads(before)


__all__ = ["Episode", "decision_hops", "greedy_chooser", "makespan_of", "one_thread", "play", "rule_chooser", "sampling_chooser"]
