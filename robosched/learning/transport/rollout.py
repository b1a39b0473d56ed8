"""Greedy rollout of a Q-network over legal actions, and rule rollouts (the imitation expert).

Both play the same env, so a DQN schedule and a rule schedule come from the same core.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from robosched.heuristics.common import TIME_LIMIT_MESSAGE, past
from robosched.heuristics.transport_dispatch import Hop
from robosched.learning.transport.env import TransportEnv
from robosched.learning.transport.network import QNet, masked
from robosched.problems import Schedule, TransportProblem

Transition = tuple[np.ndarray, np.ndarray, int, float, np.ndarray, np.ndarray, bool]


def greedy(
    net: QNet, problem: TransportProblem, buffers: bool = True, resume: tuple | None = None,
    deadline: float | None = None,
) -> tuple[Schedule | None, int | None, str]:
    """(schedule, makespan, message): the argmax legal action at every step (``buffers=False``:
    never a buffer action, see :class:`TransportEnv`; ``resume``: (operations, moves, now),
    continue an executed state, see :meth:`Dispatcher.resume`); ``deadline`` (a
    :func:`time.perf_counter` value): past it, no schedule and the heuristics' time-limit
    message, checked before every step."""
    env = TransportEnv(problem, buffers=buffers)
    obs, info = env.reset(options={"resume": resume} if resume is not None else None)
    with torch.no_grad():
        while True:
            if past(deadline):
                return None, None, TIME_LIMIT_MESSAGE
            q = masked(net(torch.from_numpy(obs)), torch.from_numpy(info["action_mask"]))
            obs, _, term, trunc, info = env.step(int(torch.argmax(q)))
            if term or trunc:
                break
    if env.solved():
        return env.schedule(), env.makespan(), ""
    return None, None, "the DQN rollout hit the action limit" if trunc else "the DQN rollout deadlocked"


def rule_episode(
    env: TransportEnv, rule: Callable[[Hop], tuple], problem: TransportProblem
) -> tuple[list[Transition], int]:
    """One episode of ``rule`` (picking as the dispatcher does) and its transitions."""
    obs, info = env.reset(options={"problem": problem})
    out: list[Transition] = []
    while True:
        pick = min(env.legal, key=lambda h: (*rule(h), h.start, h.job_index, h.robot or ""))
        a = env.hop_action(pick)
        nobs, r, term, trunc, ninfo = env.step(a)
        out.append((obs, info["action_mask"], a, r, nobs, ninfo["action_mask"], term))
        obs, info = nobs, ninfo
        if term or trunc:
            return out, env.makespan()
