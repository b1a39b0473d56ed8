"""The scheduling state the RoboGNN policy sees: the problem's STN plus a partial schedule.

Why one class for state *and* transitions: the rollout, the expert decomposition and the
features must agree exactly on what "appending task t to robot r" means, or the policy
would be trained on states it never meets. :class:`ScheduleState` keeps

* the :class:`~robosched.stn.TemporalSTN` of the problem, updated incrementally with every
  decision (the chosen robot's duration, the robot's sequence edge ``s_t >= f_last``, and
  one ordering edge ``s_t >= f_c`` for every already scheduled task ``c`` within the
  proximity threshold of ``t``), so the earliest-time solution of the STN is always a
  schedule that satisfies every constraint of the problem for the scheduled tasks;
* the same edges as arrays (the STN's constraint graph, on which the GNN runs), and
* an exact validity test for every (unscheduled task, robot) pair (compiled loops:
  :mod:`robosched.learning.temporal.kernels`).

Validity (exact, derived from the reduced graph on ``{s_t, f_t}``): appending ``t`` with
duration ``d`` after the events ``X`` (the robot's last finish and the finishes of the
scheduled tasks close to ``t``) keeps the STN consistent iff

    d + D[f, s] >= 0,  D[s, f] - d >= 0,  min_x D[x, s] >= 0,  min_x D[x, f] >= d,

where ``D`` is the current all-pairs distance matrix: any negative cycle through the new
edges ``s->f (d)``, ``f->s (-d)``, ``s->x (0)`` is a cycle of that two-node graph. So a
pair that would make the STN inconsistent is never offered to the policy.
A robot failing at ``T`` adds one edge ``origin -> f_t`` (weight ``T``: ``f_t <= T``) when
``t`` is appended to it, so it is offered ``t`` only when ``t``'s earliest finish after the
append, ``d + max(es_t, ef_t - d, max_x ef_x)``, is at most ``T`` (exact by the same
reduction; the lookahead's latest starts on that robot are capped by ``T - d`` too).
Without failures nothing changes, so the shipped network sees the states it was trained on.
Besides, a task is offered only once every unscheduled task that must start strictly
before it (``D[s_t, s_u] < 0``, e.g. its wait predecessors) is scheduled: appending it
first would put its predecessor after it in the append order, which can only end in a
dead end. Expert schedules decomposed by start time always satisfy this rule, and some
task always satisfies it (strict precedences have no cycle in a consistent STN).

Lookahead (on by default): a pair after which some unscheduled task surely has no place
left (its earliest possible start would pass its latest start on every robot, see
:meth:`ScheduleState._prune_doomed`) is not offered either. The test is a necessary
condition of success, so it never removes an expert's step; on small instances it turns
most of the greedy policy's dead ends into completed schedules.

Features (per robot "view" r, per STN node): node type, whether the task is scheduled to
r / to another robot / unscheduled, location, r's duration for the task and whether r can
do it, the mean duration, deadline flag, earliest time relative to r's ready time, slack
(latest - earliest), whether the node is r's last task, whether (task, r) is a valid
action now, and for unscheduled tasks what appending to r now implies (r's idle time
before the task, the slack left to its latest start, the makespan's growth), with the
slack also divided by the remaining work per robot and ranked among the unscheduled
tasks, and the share of tasks already scheduled (scale-free: they read the same on small
and large instances, which matters because training sees small ones only). Last, the
proximity congestion of each unscheduled task: how many unscheduled tasks are close to it
and how much work they hold. Why: the graph's edges link a task only to the *scheduled*
tasks close to it, so without these the network cannot see that a task sits in a crowded
area whose tasks must run one after another. All times are divided by a per-instance unit so that the features do not
depend on the size of the instance.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from robosched.learning.temporal import kernels
from robosched.problems.schedule import Assignment, Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.stn import TemporalSTN

NODE_FEATURES = 25
#: the features of the first checkpoints; a network trained on them reads only these
#: (the later features are appended, so its inputs, and its schedules, stay the same)
LEGACY_NODE_FEATURES = 23
#: the mean duration of ScheduleNet's generator; times are measured in units of
#: ``mean duration / REFERENCE_MEAN_DURATION`` so its instances keep their raw times
REFERENCE_MEAN_DURATION = 5.5
_CLIP = 5.0


def time_unit(problem: TemporalProblem) -> float:
    """The time unit of rewards and features (1 for ScheduleNet-like instances)."""
    mean = float(np.mean([t.mean_duration for t in problem.tasks]))
    return max(1.0, mean / REFERENCE_MEAN_DURATION)


def edge_feature(weights: np.ndarray, unit: float) -> np.ndarray:
    """Signed log of the edge bound in time units: bounded, keeps sign and order."""
    w = np.asarray(weights, dtype=np.float64) / unit
    return (np.sign(w) * np.log1p(np.abs(w)) / 3.0).astype(np.float32)


@dataclass(frozen=True)
class StateGraph:
    """One state for the network: per-robot node features over a shared edge list.

    ``x`` is ``(robots, nodes, NODE_FEATURES)``; ``src -> dst`` are STN edges (messages
    follow the edge direction) with feature ``w``; ``pairs`` are the candidate actions
    as ``(task index, robot index)`` rows.
    """

    x: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    w: np.ndarray
    pairs: np.ndarray

    @property
    def n_robots(self) -> int:
        return int(self.x.shape[0])

    @property
    def n_nodes(self) -> int:
        return int(self.x.shape[1])


class DeadEnd(Exception):
    """No valid (task, robot) pair remains although tasks are unscheduled."""


def _check(deadline: float | None) -> None:
    """Raise :class:`TimeoutError` once ``deadline`` has passed (between the state's parts)."""
    if deadline is not None and time.perf_counter() >= deadline:
        raise TimeoutError("the time limit passed while the rollout's state was built")


class ScheduleState:
    """A partial schedule built by appending tasks to robots, with its STN."""

    def __init__(
        self, problem: TemporalProblem, stn: TemporalSTN | None = None, lookahead: bool = True,
        deadline: float | None = None,
    ) -> None:
        """``deadline`` (a :func:`time.perf_counter` value; ``None``: none): raise
        :class:`TimeoutError` (the STN's :class:`~robosched.stn.STNTimeoutError` while its
        distances are computed) once it has passed. Why: at 5000 tasks the STN alone takes
        13 s and the rest of the state 2 s, all before a rollout's first decision."""
        self.problem = problem
        self.lookahead = lookahead
        self.stn = stn if stn is not None else TemporalSTN.from_problem(problem, deadline=deadline)
        self.consistent = self.stn.is_consistent()
        if self.consistent:  # an inconsistent STN is a proof, however late it came
            _check(deadline)
        self.task_ids = list(problem.task_ids)
        self.robots = list(problem.robots)
        T, R = len(self.task_ids), len(self.robots)
        self.unit = time_unit(problem)
        self.s_idx = np.array([self.stn.index[f"{t}:start"] for t in self.task_ids])
        self.f_idx = np.array([self.stn.index[f"{t}:finish"] for t in self.task_ids])
        dur = np.full((T, R), np.nan)
        for i, t in enumerate(problem.tasks):
            for j, r in enumerate(self.robots):
                if r in t.durations:
                    dur[i, j] = t.durations[r]
        self.durations = dur
        self.can = ~np.isnan(dur)
        # per robot: when it stops for good (inf: never)
        self.fail_time = np.array(
            [np.inf if problem.failure_time(r) is None else float(problem.failure_time(r)) for r in self.robots]  # type: ignore[arg-type]
        )
        self.conflict = np.zeros((T, T), dtype=bool)
        pos = {t: i for i, t in enumerate(self.task_ids)}
        for a, b in problem.conflicting_pairs():
            self.conflict[pos[a], pos[b]] = self.conflict[pos[b], pos[a]] = True
        _check(deadline)
        self.robot_of = np.full(T, -1)  # robot index per task, -1: unscheduled
        self.last = np.full(R, -1)  # last task index per robot
        self.order: list[tuple[int, int]] = []
        #: after :meth:`valid_mask`: the unscheduled tasks its lookahead found doomed by the
        #: most candidate pairs (empty when it pruned nothing)
        self.doomed_tasks = np.zeros(0, dtype=np.int64)
        # the STN constraint graph as arrays; duration edges are updated in place
        edges = self.stn.edges
        self._src = [e.source for e in edges]
        self._dst = [e.target for e in edges]
        self._wt = [float(e.weight) for e in edges]
        self._dur_edge: dict[int, tuple[int, int]] = {}
        for k, e in enumerate(edges):
            if e.label.startswith("duration of "):
                task = (e.source - 1) // 2
                hi, lo = self._dur_edge.get(task, (-1, -1))
                if e.target == e.source + 1:
                    hi = k
                else:
                    lo = k
                self._dur_edge[task] = (hi, lo)
        self._static = self._static_features()

    # ------------------------------------------------------------------ queries
    @property
    def n_tasks(self) -> int:
        return len(self.task_ids)

    @property
    def done(self) -> bool:
        return len(self.order) == self.n_tasks

    def valid_mask(self) -> np.ndarray:
        """``(tasks, robots)`` bool: appending the task to the robot keeps the STN consistent."""
        T, R = self.durations.shape
        mask = np.zeros((T, R), dtype=bool)
        if not self.consistent:
            return mask
        D = self.stn.distances
        un = self.robot_of < 0
        if not un.any():
            return mask
        mask = kernels.append_mask(D, self.s_idx, self.f_idx, self.durations, self.robot_of, self.last,
                                   self.conflict, self.fail_time)
        ui = np.flatnonzero(un)
        self.doomed_tasks = ui[:0]
        if self.lookahead and mask.any():
            self._prune_doomed(mask, D, ui)
        return mask

    def _prune_doomed(self, mask: np.ndarray, D: np.ndarray, ui: np.ndarray) -> None:
        """Drop pairs after which some unscheduled task surely has no valid place left.

        After appending ``t`` to ``j``, ``f_t >= F`` (F: a lower bound from the current
        earliest times) and so ``s_u >= F - D[s_u, f_t]`` for every other task ``u``,
        ``s_u >= F`` when ``u`` is close to ``t``, and on robot ``k`` ``s_u`` is at least
        ``k``'s ready time (F on ``j``). If on every robot able to do ``u`` that exceeds
        ``u``'s latest start there, no completion exists: the pair is a sure dead end. Expert schedules never take such a pair (their continuation is a
        solution), so pruning loses nothing the policy could learn from.
        """
        # the bounds and the (pair, task) test in compiled loops (kernels.lookahead)
        counts = kernels.lookahead(
            mask, D, self.s_idx, self.f_idx, self.durations, self.robot_of, self.last, self.conflict,
            self.fail_time, ui,
        )
        # the tasks doomed by the most pairs: what a backtracking search should place earlier
        self.doomed_tasks = ui[counts == counts.max()] if counts.size and counts.max() > 0 else ui[:0]

    def earliest(self) -> np.ndarray:
        """Earliest time of every STN event (index order of the STN)."""
        return -np.asarray(self.stn.distances[:, 0])

    def makespan(self) -> float:
        """The earliest-time makespan of the scheduled tasks (0 when none)."""
        sched = self.robot_of >= 0
        if not sched.any():
            return 0.0
        return float(self.earliest()[self.f_idx[sched]].max())

    # ------------------------------------------------------------------ transition
    def copy(self, *, deep: bool = False) -> ScheduleState:
        """A snapshot for backtracking search. By default cheap: :meth:`commit` without
        ``in_place`` never changes the STN in place (it replaces it by an updated copy),
        so the snapshot shares the STN object and the static features and copies only the
        per-decision arrays. ``deep=True`` copies the STN too, so that either state may
        then commit in place."""
        new = object.__new__(ScheduleState)
        new.__dict__.update(self.__dict__)
        if deep:
            new.stn = self.stn.copy()
        new.robot_of = self.robot_of.copy()
        new.last = self.last.copy()
        new.order = list(self.order)
        new._src = list(self._src)
        new._dst = list(self._dst)
        new._wt = list(self._wt)
        return new

    def commit(self, task: int, robot: int, *, in_place: bool = False) -> None:
        """Append ``task`` to ``robot``'s schedule; the pair must be valid.

        By default the STN is replaced by an updated copy, so that snapshots
        (:meth:`copy`) sharing the old one stay as they were. ``in_place=True`` updates it
        where it is, for a caller that holds no shallow snapshot of this state (the
        rollout, whose snapshots are deep copies): on 500 tasks the copy of the distance
        matrix (8 MB) is most of a commit."""
        if self.robot_of[task] >= 0:
            raise ValueError(f"task {self.task_ids[task]!r} is already scheduled")
        d = self.durations[task, robot]
        if np.isnan(d):
            raise ValueError(f"robot {self.robots[robot]!r} cannot do task {self.task_ids[task]!r}")
        s, f = int(self.s_idx[task]), int(self.f_idx[task])
        ev = self.stn.events
        new: list[tuple[int, int, float]] = [(s, f, float(d)), (f, s, -float(d))]
        before = [int(self.last[robot])] if self.last[robot] >= 0 else []
        before += [int(c) for c in np.flatnonzero(self.conflict[task] & (self.robot_of >= 0))]
        trial = self.stn if in_place else self.stn.copy()
        for u, v, b in new:
            if not trial.add_constraint(ev[u], ev[v], b, tighten=kernels.tighten):
                raise ValueError(f"appending {self.task_ids[task]!r} to {self.robots[robot]!r} is inconsistent")
        seq: list[tuple[int, int, float]] = []
        for c in before:
            fc = int(self.f_idx[c])
            if trial.distances[s, fc] <= 0:  # f_c <= s_t already implied
                continue
            if not trial.add_constraint(
                ev[s], ev[fc], 0.0, f"order {self.task_ids[c]}->{self.task_ids[task]}", tighten=kernels.tighten
            ):
                raise ValueError(f"appending {self.task_ids[task]!r} to {self.robots[robot]!r} is inconsistent")
            seq.append((s, fc, 0.0))
        fail = float(self.fail_time[robot])
        if np.isfinite(fail):  # the robot stops at its failure: f_t <= T, an edge like a deadline's
            if not trial.add_constraint(
                ev[0], ev[f], fail, f"failure of {self.robots[robot]} at {fail:g}", tighten=kernels.tighten
            ):
                raise ValueError(f"appending {self.task_ids[task]!r} to {self.robots[robot]!r} ends after it fails")
            seq.append((0, f, fail))
        self.stn = trial
        hi, lo = self._dur_edge.get(task, (-1, -1))
        if hi >= 0:
            self._wt[hi] = float(d)
        if lo >= 0:
            self._wt[lo] = -float(d)
        for u, v, b in seq:
            self._src.append(u)
            self._dst.append(v)
            self._wt.append(b)
        self.robot_of[task] = robot
        self.last[robot] = task
        self.order.append((task, robot))

    def schedule(self, **metadata: object) -> Schedule:
        """The earliest-time schedule of the scheduled tasks (integer times)."""
        e = self.earliest()
        rows = []
        for task, robot in sorted(self.order, key=lambda p: (e[self.s_idx[p[0]]], p[0])):
            start = round(float(e[self.s_idx[task]]))
            rows.append(
                Assignment(self.task_ids[task], (self.robots[robot],), start, start + int(self.durations[task, robot]))
            )
        return Schedule(assignments=tuple(rows), metadata=dict(metadata))

    # ------------------------------------------------------------------ features
    def _static_features(self) -> np.ndarray:
        """The features that never change during a rollout, ``(robots, nodes, F)``."""
        R = self.durations.shape[1]
        n = len(self.stn.events)
        x = np.zeros((R, n, NODE_FEATURES), dtype=np.float32)
        U = 10.0 * self.unit
        x[:, 0, 0] = 1.0
        x[:, self.s_idx, 1] = 1.0
        x[:, self.f_idx, 2] = 1.0
        locs = [t.location for t in self.problem.tasks]
        located = [loc for loc in locs if loc is not None]
        scale = max((max(abs(c) for c in loc) for loc in located), default=1.0) or 1.0
        mean_d = np.array([t.mean_duration for t in self.problem.tasks]) / U
        has_ddl = np.array([t.deadline is not None for t in self.problem.tasks], dtype=np.float32)
        for i, loc in enumerate(locs):
            for k in (self.s_idx[i], self.f_idx[i]):
                if loc is not None:
                    x[:, k, 6] = 1.0
                    x[:, k, 7] = loc[0] / scale
                    x[:, k, 8] = loc[1] / scale
                x[:, k, 11] = mean_d[i]
                x[:, k, 12] = has_ddl[i]
        for j in range(R):
            can = self.can[:, j].astype(np.float32)
            dur = np.nan_to_num(self.durations[:, j], nan=0.0) / U
            for idx in (self.s_idx, self.f_idx):
                x[j, idx, 9] = can
                x[j, idx, 10] = dur
        return x

    def graph(self, mask: np.ndarray | None = None) -> StateGraph:
        """The network's view of this state; ``pairs`` are the valid actions."""
        if mask is None:
            mask = self.valid_mask()
        x = self._static.copy()
        # the per-decision features (described in the module docstring), written in one
        # compiled pass over (robot, task): see kernels.state_features
        kernels.state_features(
            x, self.stn.distances, self.s_idx, self.f_idx, self.robot_of, self.last, mask, self.durations,
            self.conflict, self.fail_time, float(self.unit), _CLIP,
        )
        pairs = np.argwhere(mask)
        src = np.asarray(self._src, dtype=np.int64)
        dst = np.asarray(self._dst, dtype=np.int64)
        w = edge_feature(np.asarray(self._wt), self.unit)
        return StateGraph(x=x, src=src, dst=dst, w=w, pairs=pairs.astype(np.int64))
