"""``TransportEnv``: a Gymnasium environment of a transport cell, on the dispatcher's own core.

Why no second simulator: every step asks
:class:`~robosched.heuristics.transport_dispatch.Dispatcher` for its legal hops (robots,
travel, set-up, blocking, buffers, zones, move conflicts, deadlock-safe) and applies the
chosen one with the same code the rules use, so a finished episode's schedule is one the
validator accepts (tested), and the env cannot disagree with FIFO or the priority rules.

* Actions: ``Discrete(2 * MAX_JOBS + 1)`` (see :mod:`.actions`): job ``j`` to its next
  machine, job ``j`` to a buffer, wait until the cell's next event (legal while an event
  is pending, at most one wait per operation of the instance so that a waiting policy
  cannot run out the action limit; ``wait=False`` masks it always). ``buffers=False``
  plans as if the cell had no buffers (buffer actions masked, deadlock avoidance without
  them), for a schedule that CP-SAT's default transport model, which has no buffer
  visits, can hold.
  ``info["action_mask"]`` (int8) marks the legal ones.
* Observation: ``Box(0, 1, (OBS_SIZE,))`` (see :mod:`.state`).
* Rewards (the paper's Table 1): an action that cannot be executed (absent or finished
  job, no such hop at all) -2.5; one that cannot be executed *currently* (the job has
  such a hop, but not in the conflict set now; or a wait with nothing pending) -1.25; a
  wait -0.05; a job placed at a buffer
  +0.04, at a machine or its end station +0.08; all jobs processed: ``1 + 10 * (1 -
  makespan / T)`` clipped to [1, 11]. A state with no legal hop (deadlock; the core
  avoids it) ends the episode with -2.5.
* Limits: the time limit ``T`` scaling the global reward is the problem's serial horizon
  (:meth:`TransportProblem.horizon`, one job at a time: every dispatcher schedule is
  shorter); the action limit is ``3 * (operations + 2 * jobs) + 10`` actions plus the
  wait allowance, illegal ones included, after which the episode is truncated (not solved).
* ``TransportEnv(problem)`` for one instance, or ``TransportEnv(preset="ifac-random")``
  for a new generated instance at every reset (seeded by ``reset(seed=...)``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from robosched.errors import InputError
from robosched.heuristics.transport_dispatch import Dispatcher, Hop
from robosched.learning.transport.actions import action_table, wait_action
from robosched.learning.transport.state import MAX_JOBS, N_ACTIONS, OBS_SIZE, fits, observe
from robosched.problems import Schedule, TransportProblem

R_CANNOT, R_NOT_NOW, R_WAIT, R_BUFFER, R_PLACE = -2.5, -1.25, -0.05, 0.04, 0.08


def global_reward(makespan: float, horizon: float) -> float:
    """Table 1's final reward: 11 for a makespan of 0, 1 at the time limit or beyond."""
    return float(1.0 + 10.0 * min(1.0, max(0.0, 1.0 - makespan / max(1.0, horizon))))


class TransportEnv(gym.Env):
    """One transport instance (or a generator preset) as a masked discrete-action MDP."""

    metadata = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self, problem: TransportProblem | None = None, preset: str | None = None, wait: bool = True,
        buffers: bool = True,
    ) -> None:
        if (problem is None) == (preset is None):
            raise InputError("env", "give a problem or a generator preset")
        self.preset = preset
        self.allow_wait = wait
        self.allow_buffers = buffers  # False: buffer actions masked (a schedule CP-SAT's default model can hold)
        self.observation_space = gym.spaces.Box(0.0, 1.0, (OBS_SIZE,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(N_ACTIONS)
        self._set_problem(problem if problem is not None else self._draw(np.random.default_rng(0)))

    # ------------------------------------------------------------------ instance
    def _draw(self, rng: np.random.Generator) -> TransportProblem:
        from robosched.generators.transport import generate_one

        return generate_one(self.preset or "ifac-random", rng, "env")

    def _set_problem(self, problem: TransportProblem) -> None:
        why = fits(problem)
        if why is not None:
            raise InputError("problem", why)
        self.problem = problem
        self.core = Dispatcher(problem, buffers=self.allow_buffers)
        self.horizon = float(problem.horizon())
        ops = sum(len(j.operations) for j in problem.jobs)
        self.max_waits = ops if self.allow_wait else 0
        self.action_limit = 3 * (ops + 2 * len(problem.jobs)) + 10 + self.max_waits
        self.index = {j.id: i for i, j in enumerate(problem.jobs)}

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if options and options.get("problem") is not None:
            self._set_problem(options["problem"])
        elif self.preset is not None:
            self._set_problem(self._draw(self.np_random))
        resume = (options or {}).get("resume")  # (operations, moves, now): re-plan from there
        self.state = self.core.start() if resume is None else self.core.resume(*resume)
        self.actions = 0
        self.waits = 0
        self._refresh()
        return self._obs(), self._info()

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        a = int(action)
        self.actions += 1
        hop = self.table.get(a)
        if hop is not None:
            self.core.apply(self.state, hop)
            reward = R_BUFFER if hop.slot is not None else R_PLACE
            self._refresh()
        elif a == wait_action(MAX_JOBS) and self.can_wait:
            self.core.wait(self.state, self.all_hops)
            self.waits += 1
            reward = R_WAIT
            self._refresh()
        else:
            reward = self._penalty(a)
        terminated = self.core.done(self.state)
        if terminated:
            reward += global_reward(self.makespan(), self.horizon)
        elif not self.table:
            terminated = True  # deadlock (never reached by the deadlock-safe core)
            reward += R_CANNOT
        truncated = not terminated and self.actions >= self.action_limit
        return self._obs(), float(reward), terminated, truncated, self._info()

    # ------------------------------------------------------------------ helpers
    def _refresh(self) -> None:
        self.all_hops = self.core.all_hops(self.state)
        self.legal = self.core.legal_hops(self.state, "active", self.all_hops)
        self.table: dict[int, Hop] = action_table(self.legal, MAX_JOBS)
        self.can_wait = self.waits < self.max_waits and self.core.next_event(self.state, self.all_hops) is not None

    def _penalty(self, a: int) -> float:
        if a == wait_action(MAX_JOBS):
            return R_NOT_NOW
        j = a % MAX_JOBS
        if j >= len(self.problem.jobs) or self.state.jobs[self.problem.jobs[j].id].done:
            return R_CANNOT
        to_buffer = a >= MAX_JOBS
        exists = any(h.job_index == j and (h.slot is not None) == to_buffer for h in self.all_hops)
        return R_NOT_NOW if exists else R_CANNOT

    def action_mask(self) -> np.ndarray:
        mask = np.zeros(N_ACTIONS, dtype=np.int8)
        for a in self.table:
            mask[a] = 1
        mask[wait_action(MAX_JOBS)] = int(self.can_wait)
        return mask

    def _obs(self) -> np.ndarray:
        return observe(self.core, self.state, self.table, self.actions, self.action_limit, self.horizon)

    def _info(self) -> dict[str, Any]:
        return {"action_mask": self.action_mask(), "actions": self.actions}

    def solved(self) -> bool:
        return self.core.done(self.state)

    def schedule(self) -> Schedule | None:
        """The finished episode's schedule (None before the episode is done)."""
        return self.core.outcome(self.state).schedule if self.solved() else None

    def makespan(self) -> int:
        """The validator's makespan of the schedule built so far (the one objective)."""
        from robosched.validate import makespan

        return makespan(self.problem, self.core.outcome(self.state).schedule)  # type: ignore[arg-type]

    def hop_action(self, hop: Hop) -> int:
        """The action that plays ``hop``'s class (for imitating a rule's pick)."""
        return self.index[hop.job] + (MAX_JOBS if hop.slot is not None else 0)
