"""``HopEnv``: the transport cell as a Gymnasium environment whose actions are the legal hops.

Why a second env beside :class:`~.env.TransportEnv` (the paper's padded 2n+1 actions,
kept for method ``dqn``): here nothing is padded to a fixed shop. Every step it asks
:class:`~robosched.heuristics.transport_dispatch.Dispatcher` for the decision point's
hops (:func:`~.hop_rollout.decision_hops`, the policy's own: the active set with
robots, travel, set-up, blocking, buffers, zones, move conflicts, deadlock-safe, or
Giffler and Thompson's conflict set in a shop without robots) and applies the chosen
one with the rules' own code, so a finished episode's schedule is one the validator
accepts and the env cannot disagree with the rules or with method ``hopnet``.

* Observation: a :class:`gymnasium.spaces.Graph` whose nodes are the legal hops, one
  :data:`~.hop_features.N_FEATURES` row each (:mod:`.hop_features`), and no edges (the
  policy's attention treats the candidates as a complete graph); node ``i`` is hop ``i``.
* Actions: ``Discrete(n)``, ``n`` this instance's (or preset's) most hops a decision
  point can have (:func:`hop_bound`): action ``i`` plays node ``i``.
  ``info["action_mask"]`` (int8, length ``n``) marks the legal ones (the first
  ``len(nodes)``); an illegal action ends nothing and costs :data:`R_ILLEGAL`.
* Reward: minus the growth of the partial makespan (latest operation or move end) over
  the instance's mean processing time, so an episode's return is minus its makespan in
  those units (L2D's dense reward); terminated once every job is done.
* ``HopEnv(problem)`` for one instance, or ``HopEnv(preset="cell-20j")`` for a new
  generated instance at every reset (seeded by ``reset(seed=...)``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from robosched.errors import InputError
from robosched.heuristics.transport_dispatch import Dispatcher
from robosched.learning.transport.hop_features import N_FEATURES, HopFeatures
from robosched.learning.transport.hop_rollout import decision_hops, makespan_of
from robosched.problems import Schedule, TransportProblem

R_ILLEGAL = -1.0
PRESET_PROBES = 32  # draws of a preset whose largest bound sizes its action space


def hop_bound(problem: TransportProblem) -> int:
    """The most hops one decision point can offer: every job to every station (machines,
    buffers, its end) by every robot."""
    return max(1, len(problem.jobs) * len(problem.stations) * max(1, len(problem.robots)))


class HopEnv(gym.Env):
    """One transport instance (or a generator preset) as an MDP over its legal hops."""

    metadata = {"render_modes": []}  # noqa: RUF012

    def __init__(self, problem: TransportProblem | None = None, preset: str | None = None,
                 buffers: bool = True) -> None:
        if (problem is None) == (preset is None):
            raise InputError("env", "give a problem or a generator preset")
        self.preset = preset
        self.allow_buffers = buffers
        if problem is None:
            probes = [self._draw(np.random.default_rng(i)) for i in range(PRESET_PROBES)]
            n = 2 * max(hop_bound(p) for p in probes)
            problem = probes[0]
        else:
            n = hop_bound(problem)
        node = gym.spaces.Box(-10.0, 10.0, (N_FEATURES,), dtype=np.float32)
        self.observation_space = gym.spaces.Graph(node_space=node, edge_space=None)
        self.action_space = gym.spaces.Discrete(n)
        self._set_problem(problem)

    def _draw(self, rng: np.random.Generator) -> TransportProblem:
        from robosched.learning.transport.hop_train import draw

        return draw(self.preset or "ifac-random", rng, "env")

    def _set_problem(self, problem: TransportProblem) -> None:
        if hop_bound(problem) > self.action_space.n:
            raise InputError("problem", f"up to {hop_bound(problem)} hops per step; this env's action space "
                             f"holds {self.action_space.n} (make the env for this problem)")
        self.problem = problem
        self.core = Dispatcher(problem, buffers=self.allow_buffers)
        self.limit = self.core.step_limit()

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        if options and options.get("problem") is not None:
            self._set_problem(options["problem"])
        elif self.preset is not None:
            self._set_problem(self._draw(self.np_random))
        resume = (options or {}).get("resume")  # (operations, moves, now): re-plan from there
        self.state = self.core.start() if resume is None else self.core.resume(*resume)
        self.features = HopFeatures(self.core)
        self.steps = 0
        self.span = self._span()
        self._refresh()
        return self._obs(), self._info()

    def step(self, action: int) -> tuple[Any, float, bool, bool, dict]:
        self.steps += 1
        if not 0 <= int(action) < len(self.hops):
            return self._obs(), R_ILLEGAL, False, self.steps >= self.limit, self._info()
        self.core.apply(self.state, self.hops[int(action)])
        span = self._span()
        reward = -(span - self.span) / self.features.P
        self.span = span
        self._refresh()
        terminated = self.core.done(self.state) or not self.hops  # no hop: deadlock (the core avoids it)
        truncated = not terminated and self.steps >= self.limit
        return self._obs(), float(reward), terminated, truncated, self._info()

    # ------------------------------------------------------------------ helpers
    def _span(self) -> int:
        return max([*(r.end for r in self.state.runs), *(m.end for m in self.state.moves)], default=0)

    def _refresh(self) -> None:
        self.hops = [] if self.core.done(self.state) else decision_hops(self.core, self.state)
        self.rows = self.features.rows(self.state, self.hops)

    def _obs(self) -> Any:
        return gym.spaces.GraphInstance(nodes=self.rows.copy(), edges=None, edge_links=None)

    def action_mask(self) -> np.ndarray:
        mask = np.zeros(self.action_space.n, dtype=np.int8)
        mask[: len(self.hops)] = 1
        return mask

    def _info(self) -> dict[str, Any]:
        return {"action_mask": self.action_mask(), "hops": len(self.hops)}

    def solved(self) -> bool:
        return self.core.done(self.state)

    def schedule(self) -> Schedule | None:
        """The finished episode's schedule (None before the episode is done)."""
        return self.core.outcome(self.state).schedule if self.solved() else None

    def makespan(self) -> int | None:
        s = self.schedule()
        return makespan_of(s) if s is not None else None


__all__ = ["HopEnv", "hop_bound"]
