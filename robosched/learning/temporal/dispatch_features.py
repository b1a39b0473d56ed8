"""Features of the learned dispatcher: one row per candidate (task, robot) pair of the list core.

Why these and not the STN: RoboGNN reads the STN's dense all-pairs distance matrix, which
is O(n^2) memory and work per decision. The dispatcher reads only what the list core's
candidate table (:meth:`~robosched.heuristics.temporal_list.TemporalListScheduler.table`)
already holds for each pair (its earliest start and finish, the latest finish the network
allows, the robot's free time, the duration) plus a few per-task numbers fixed at the start
(wait successors, tail work) and two counters kept up to date as tasks are placed (the
robot's queue and the task's unscheduled proximity neighbours). A step costs
O(candidates), and only the pairs of a window of the most urgent ready tasks, each with its
best few robots, are scored (:func:`select`), so a step's work does not grow with n.

Why the normalisation: every time is taken relative to the decision's time (the earliest
start of any candidate) and divided by the instance's mean shortest duration, counts are
small local integers, and unbounded values are squashed; so the same local situation gives
the same row on a 20-task and a 10,000-task instance (the size-agnostic property the tests
check). The only global figure is the share of tasks already placed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robosched.heuristics.temporal_list import Candidates, TemporalListScheduler, tail_work

#: the pair features, in column order
FEATURES = (
    "start",  # earliest start - now
    "finish",  # earliest finish - now
    "duration",  # duration on this robot
    "duration_ratio",  # duration on this robot / the task's shortest - 1
    "idle",  # the robot's idle time before the start (earliest start - robot free)
    "robot_free",  # the robot's free time - now
    "slack",  # latest finish - earliest finish, squashed
    "has_slack",  # 1 when the network bounds the finish at all
    "own_deadline",  # 1 when the task has a deadline of its own
    "finish_vs_task_best",  # earliest finish - the task's best finish over its robots
    "finish_vs_robot_best",  # earliest finish - the robot's best finish over its tasks
    "successors",  # wait successors (clipped at 5)
    "tail",  # tail work after the task (log)
    "neighbours",  # unscheduled proximity neighbours (log)
    "queue",  # tasks on the robot / the mean per robot
    "progress",  # share of tasks placed
    "ready_per_robot",  # window tasks per robot offered (log)
)
N_FEATURES = len(FEATURES)
#: ready tasks scored per step at most (the most urgent, see :func:`select`)
WINDOW = 24
#: robots scored per task at most (those that finish it first)
PER_TASK = 6
#: slack, relative to the unit, where the squash reaches one half
SLACK_SCALE = 8.0


@dataclass(frozen=True)
class Static:
    """Per-task numbers fixed for a run: the time unit and what the features read each step."""

    unit: float  # mean shortest duration: the instance's time scale
    task_min: np.ndarray  # shortest duration per task
    successors: np.ndarray  # wait successors per task, clipped at 5
    tail: np.ndarray  # log(1 + tail work / unit) per task
    own_deadline: np.ndarray  # 1.0 where the task has its own deadline
    nb_ptr: np.ndarray  # proximity neighbours as CSR rows
    nb_idx: np.ndarray
    log_open: np.ndarray  # log1p(k) for k = 0 .. the most neighbours of a task (the fast path's table)


def static_info(sched: TemporalListScheduler) -> Static:
    """The :class:`Static` of ``sched``'s problem (in its task order); O(n + waits + conflicts)."""
    problem = sched.problem
    ids = list(sched.task_ids)
    pos = {t: i for i, t in enumerate(ids)}
    task_min = np.array([problem.task(t).min_duration for t in ids], dtype=float)
    unit = float(task_min.mean()) if task_min.mean() > 0 else 1.0
    succ = np.zeros(len(ids))
    for w in problem.waits:
        succ[pos[w.first]] += 1
    tails = tail_work(problem)
    tail = np.log1p(np.array([tails[t] - problem.task(t).mean_duration for t in ids]) / unit)
    own = np.array([problem.task(t).deadline is not None for t in ids], dtype=float)
    ptr, idx = np.asarray(sched.conflict_ptr, dtype=np.int64), np.asarray(sched.conflict_idx, dtype=np.int64)
    log_open = np.log1p(np.arange(int(np.diff(ptr).max(initial=0)) + 1, dtype=float))
    return Static(unit, task_min, np.minimum(succ, 5.0), tail, own, ptr, idx, log_open)


class Tracker:
    """The two counters that change as tasks are placed: tasks per robot and each task's
    unscheduled proximity neighbours. Synced from the scheduler's ``placed`` mask, so it
    follows whatever the core appended (one vectorised comparison per step)."""

    def __init__(self, sched: TemporalListScheduler, static: Static) -> None:
        self.sched = sched
        self.static = static
        self.placed = np.zeros(len(sched.task_ids), dtype=bool)
        self.queue = np.zeros(len(sched.robots))
        self.open_nb = np.diff(static.nb_ptr).astype(float)
        self.robot_pos = {r: j for j, r in enumerate(sched.robots)}
        self.count = 0  # tasks placed

    def sync(self) -> None:
        """Count what the core placed since the last call: the one task of a step is the
        core's last ``robot_of`` entry (O(1)); more, by the ``placed`` mask."""
        robot_of = self.sched.robot_of
        if len(robot_of) == self.count + 1:
            new = [self.sched.task_pos[next(reversed(robot_of))]]
        elif len(robot_of) != self.count:
            new = np.flatnonzero(np.asarray(self.sched.placed) & ~self.placed).tolist()
        else:
            return
        for i in new:
            self.placed[i] = True
            self.count += 1
            self.queue[self.robot_pos[robot_of[self.sched.task_ids[i]]]] += 1
            nb = self.static.nb_idx[self.static.nb_ptr[i]:self.static.nb_ptr[i + 1]]
            self.open_nb[nb] -= 1


def _group_min(keys: np.ndarray, values: np.ndarray, size: int) -> np.ndarray:
    out = np.full(size, np.inf)
    np.minimum.at(out, keys, values)
    return out


def _firsts(sorted_keys: np.ndarray) -> np.ndarray:
    """The index of each run's first element in ``sorted_keys`` (non-empty)."""
    return np.flatnonzero(np.concatenate(([True], sorted_keys[1:] != sorted_keys[:-1])))


def _window(task: np.ndarray, start: np.ndarray, slack: np.ndarray, window: int) -> np.ndarray:
    """Positions (ascending) of the window's tasks: the least-slack third (a deadline task
    whose start proximity keeps pushing back must still be seen before its deadline
    passes), then the earliest starts (ties: the least slack)."""
    urgent = np.lexsort((task, start, slack))[:window // 3]
    urgent = urgent[np.isfinite(slack[urgent])]
    rest = np.ones(len(task), dtype=bool)
    rest[urgent] = False
    early = np.flatnonzero(rest)[np.lexsort((task[rest], slack[rest], start[rest]))[:window - len(urgent)]]
    return np.sort(np.concatenate([urgent, early]))


def select(cands: Candidates, window: int = WINDOW, per_task: int = PER_TASK) -> np.ndarray:
    """The rows of ``cands`` to score: the ``window`` most urgent ready tasks (:func:`_window`),
    each with the ``per_task`` robots that finish it first (ties: the table's order).
    Sorted by task, then by earliest finish."""
    if not len(cands):
        return np.zeros(0, dtype=np.int64)
    task = cands.task
    by_task = np.arange(len(task)) if np.all(task[1:] >= task[:-1]) else np.argsort(task, kind="stable")
    first = _firsts(task[by_task])
    sizes = np.diff(np.append(first, len(by_task)))
    if len(first) > window:
        start = np.minimum.reduceat(cands.est_start[by_task], first)
        slack = np.minimum.reduceat((cands.deadline - cands.est_finish)[by_task], first)
        keep = _window(task[by_task[first]], start, slack, window)
        starts, sizes = first[keep], sizes[keep]
        by_task = by_task[np.repeat(starts - np.cumsum(sizes) + sizes, sizes) + np.arange(int(sizes.sum()))]
        first = np.cumsum(sizes) - sizes
    # each task's pairs as one row of a padded matrix, sorted along the row by earliest finish
    rank = np.arange(len(by_task)) - np.repeat(first, sizes)
    grid = np.full((len(first), int(sizes.max())), np.inf)
    grid[np.repeat(np.arange(len(first)), sizes), rank] = cands.est_finish[by_task]
    best = np.argsort(grid, axis=1, kind="stable")[:, :per_task]
    k = np.minimum(sizes, per_task)
    cols = best[np.arange(best.shape[1])[None, :] < k[:, None]]
    return by_task[np.repeat(first, k) + cols]


@dataclass(frozen=True)
class PairBatch:
    """One state's scored pairs: features, each pair's task group (dense ids from 0, rows
    sorted by it), its robot (the group of the robot pooling), and its row in the step's
    :class:`Candidates`."""

    x: np.ndarray  # (pairs, N_FEATURES) float32
    task_group: np.ndarray
    robot_group: np.ndarray
    rows: np.ndarray

    def __len__(self) -> int:
        return len(self.rows)


def features(cands: Candidates, rows: np.ndarray, static: Static, tracker: Tracker) -> PairBatch:
    """The :class:`PairBatch` of ``cands``' ``rows`` (from :func:`select`)."""
    task, robot = cands.task[rows], cands.robot[rows]
    est, fin, dur = cands.est_start[rows], cands.est_finish[rows], cands.duration[rows].astype(float)
    free, late = cands.robot_free[rows], cands.deadline[rows]
    u = static.unit
    now = float(est.min()) if len(est) else 0.0
    if not len(rows):
        return PairBatch(np.zeros((0, N_FEATURES), np.float32), task, robot, rows)
    first = _firsts(task)  # rows come sorted by task (select)
    sizes = np.diff(np.append(first, len(task)))
    tg = np.repeat(np.arange(len(first)), sizes)
    task_best = np.repeat(np.minimum.reduceat(fin, first), sizes)
    robot_best = _group_min(robot, fin, len(tracker.queue))[robot]
    n_robots = len(np.flatnonzero(np.bincount(robot)))
    finite = np.isfinite(late)
    slack = np.where(finite, np.maximum(late - fin, 0.0) / u, 0.0)
    n = len(static.task_min)
    mean_queue = max(1.0, tracker.placed.sum() / max(1, len(tracker.queue)))
    cols = [
        (est - now) / u,
        (fin - now) / u,
        dur / u,
        dur / np.maximum(static.task_min[task], 1.0) - 1.0,
        (est - np.minimum(free, est)) / u,
        (free - now) / u,
        np.where(finite, slack / (slack + SLACK_SCALE), 1.0),
        finite.astype(float),
        static.own_deadline[task],
        (fin - task_best) / u,
        (fin - robot_best) / u,
        static.successors[task],
        static.tail[task],
        np.log1p(np.maximum(tracker.open_nb[task], 0.0)),
        tracker.queue[robot] / mean_queue,
        np.full(len(rows), tracker.placed.sum() / max(1, n)),
        np.full(len(rows), np.log1p(len(first) / n_robots)),
    ]
    x = np.clip(np.stack(cols, axis=1), -50.0, 50.0).astype(np.float32)
    return PairBatch(x, tg, robot.astype(np.int64), rows)


def fast_batch(cands: Candidates, static: Static, tracker: Tracker, window: int = WINDOW,
               per_task: int = PER_TASK) -> PairBatch:
    """``features(cands, select(cands, window, per_task), static, tracker)`` by the compiled
    kernels of :mod:`~robosched.learning.temporal.dispatch_kernels`: the same rows, groups
    and float32 features (bitwise), in a few calls instead of about a hundred. The kernels
    (and numba) are imported here, on first use, not with this module: see
    :func:`~robosched.learning.temporal.dispatch_policy.compiled_pays`."""
    from robosched.learning.temporal.dispatch_kernels import pair_columns, select_rows

    rows = select_rows(cands.task, cands.est_start, cands.est_finish, cands.deadline, window, per_task)
    if not len(rows):
        return features(cands, rows, static, tracker)
    placed = tracker.count
    mean_queue = max(1.0, placed / max(1, len(tracker.queue)))
    x, tg, groups, robots = pair_columns(
        rows, cands.task, cands.robot, cands.est_start, cands.est_finish, cands.duration, cands.robot_free,
        cands.deadline, static.unit, static.task_min, static.own_deadline, static.successors, static.tail,
        static.log_open, tracker.open_nb, tracker.queue, mean_queue, placed / max(1, len(static.task_min)),
        SLACK_SCALE, N_FEATURES,
    )
    x[:, N_FEATURES - 1] = np.clip(np.log1p(groups / robots), -50.0, 50.0)
    return PairBatch(x, tg, cands.robot[rows].astype(np.int64), rows)
