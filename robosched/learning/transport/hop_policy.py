"""Method ``hopnet``: the size-agnostic hop policy, greedy, or greedy plus sampled rollouts.

The rollout walks the rule dispatcher's decision points (:mod:`.hop_rollout`), so its
schedule is valid by construction (``solve`` still validates it), for any number of
jobs, machines, buffers and robots: nothing is padded and nothing refused. Option
``samples``: after the greedy rollout, that many more rollouts drawing each hop from the
softmax of the scores (at ``temperature``), seeded by the run's seed; the best schedule
is kept, and sampling stops at the time limit with the best so far. Option
``checkpoint``: another trained file (read with ``torch.load(..., weights_only=True)``).
"""

from __future__ import annotations

import os
import time

import numpy as np

from robosched.errors import InputError
from robosched.heuristics.common import heuristic_result
from robosched.heuristics.transport_dispatch import Dispatcher, lower_bound
from robosched.learning.transport.hop_network import load_model
from robosched.learning.transport.hop_rollout import Episode, greedy_chooser, one_thread, play, sampling_chooser
from robosched.problems import TransportProblem
from robosched.result import Result
from robosched.settings import SolveSettings

METHOD = "hopnet"


def rollouts(
    problem: TransportProblem, checkpoint: str | os.PathLike[str] | None = None, *, samples: int = 0,
    temperature: float = 1.0, seed: int = 0, deadline: float | None = None, buffers: bool = True,
    resume: tuple | None = None,
) -> tuple[Episode, int]:
    """(the best episode, how many sampled rollouts ran): greedy first, then ``samples``
    sampled ones while ``deadline`` allows.

    A sample starts only where the time left holds one more rollout as long as the
    longest so far: one cut off at the deadline is time spent for nothing, and a caller
    with a budget (a re-plan at 100 ms) gets its answer within it rather than just after."""
    net, _ = load_model(checkpoint)
    core = Dispatcher(problem, buffers=buffers)  # built once: every rollout starts from its start or resume

    def run() -> tuple[Episode, int]:
        started = time.perf_counter()
        best = play(problem, greedy_chooser(net), resume=resume, deadline=deadline, core=core)
        longest = time.perf_counter() - started
        rng = np.random.default_rng(seed)
        done = 0
        for _ in range(samples):
            began = time.perf_counter()
            if deadline is not None and began + longest > deadline:
                break
            ep = play(problem, sampling_chooser(net, rng, temperature), resume=resume, deadline=deadline, core=core)
            longest = max(longest, time.perf_counter() - began)
            if ep.makespan is not None:
                done += 1
                if best.makespan is None or ep.makespan < best.makespan:
                    best = ep
        return best, done

    return one_thread(run)


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TransportProblem,
    settings: SolveSettings,
    *,
    checkpoint: str | os.PathLike[str] | None = None,
    samples: int = 0,
    temperature: float = 1.0,
) -> Result:
    if not isinstance(samples, int) or isinstance(samples, bool) or not 0 <= samples <= 100_000:
        raise InputError("samples", f"must be an integer in [0, 100000], got {samples!r}")
    if not isinstance(temperature, int | float) or not 0.01 <= float(temperature) <= 100:
        raise InputError("temperature", f"must be a number in [0.01, 100], got {temperature!r}")
    t0 = settings.started  # the checkpoint's load counts
    best, done = rollouts(problem, checkpoint, samples=samples, temperature=float(temperature), seed=settings.seed,
                          deadline=settings.deadline())
    return heuristic_result(problem, METHOD, best.schedule, t0, message=best.message, bound=lower_bound(problem),
                            metrics={"samples": done})
