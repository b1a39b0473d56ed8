"""Compiled kernels of the dispatcher's greedy rollout (numba): pair selection, features, pooling.

Why compiled loops: a rollout makes one decision per task, and in array form each decision
was about a hundred small numpy calls (grouping the candidate table by task, the window's
two orders, a padded matrix sorted per task, seventeen feature columns, the pooled
network), each on a few hundred to a few thousand values, so the per-call overhead was most
of a decision's cost. Here each part is one loop over the pairs it reads:

* :func:`select_rows` is :func:`~robosched.learning.temporal.dispatch_features.select`
  (the same rows in the same order: the window's two orders by stable sorts, each task's
  fastest robots by an insertion into ``per_task`` slots, ties by the table's order);
* :func:`pair_columns` is :func:`~robosched.learning.temporal.dispatch_features.features`
  with the same float64 arithmetic, term by term, so the float32 rows are bitwise the same
  (the logarithms come from numpy, as tables or scalars, so no libm differs);
* :func:`group_max` is the network's max pooling per task and per robot (a max is exact
  in any order).

The tests check both paths give the same rows, features, scores and schedules
(``tests/learning/temporal/test_dispatch_fast.py``). Compiled on first use and cached on
disk (``cache=True``, beside this file), like :mod:`robosched.learning.temporal.kernels`.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _stable_by(keys2: np.ndarray, keys1: np.ndarray, pos: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """``pos`` ordered by ``keys1[pos]``, ties by ``keys2[pos]``, then by the order of ``pos``
    (two stable sorts: ``np.lexsort((pos, keys2[pos], keys1[pos]))`` for ascending ``pos``)."""
    order = np.argsort(keys2[pos], kind="mergesort")
    p = pos[order]
    order = np.argsort(keys1[p], kind="mergesort")
    return p[order]


@njit(cache=True)
def select_rows(  # pragma: no cover - compiled
    task: np.ndarray, est: np.ndarray, fin: np.ndarray, late: np.ndarray, window: int, per_task: int
) -> np.ndarray:
    """The rows :func:`~robosched.learning.temporal.dispatch_features.select` picks, for a
    table sorted by task (the core's order): the window's tasks, then per task its
    ``per_task`` earliest finishes (ties: table order), by task, then finish."""
    n = task.shape[0]
    out = np.empty(0, np.int64)
    if n == 0:
        return out
    # the task groups: first row and size of each
    first = np.empty(n, np.int64)
    g = 0
    for i in range(n):
        if i == 0 or task[i] != task[i - 1]:
            first[g] = i
            g += 1
    first = first[:g]
    ends = np.empty(g, np.int64)
    ends[:g - 1] = first[1:]
    ends[g - 1] = n
    keep = np.arange(g)
    if g > window:
        start = np.empty(g)
        slack = np.empty(g)
        for j in range(g):
            s, sl = np.inf, np.inf
            for i in range(first[j], ends[j]):
                s = min(s, est[i])
                sl = min(sl, late[i] - fin[i])
            start[j], slack[j] = s, sl
        ranked = _stable_by(start, slack, np.arange(g))[:window // 3]
        taken = np.zeros(g, np.bool_)
        m = 0
        for j in ranked:
            if np.isfinite(slack[j]):
                taken[j] = True
                m += 1
        rest = np.flatnonzero(~taken)
        early = _stable_by(slack, start, rest)[:window - m]
        taken[early] = True
        keep = np.flatnonzero(taken)
    out = np.empty(len(keep) * per_task, np.int64)
    slot = np.empty(per_task, np.int64)
    k = 0
    for j in keep:
        filled = 0
        for i in range(first[j], ends[j]):  # insertion after equal finishes: ties keep table order
            if filled == per_task and fin[i] >= fin[slot[filled - 1]]:
                continue
            p = min(filled, per_task - 1)
            while p > 0 and fin[slot[p - 1]] > fin[i]:
                slot[p] = slot[p - 1]
                p -= 1
            slot[p] = i
            filled = min(filled + 1, per_task)
        out[k:k + filled] = slot[:filled]
        k += filled
    return out[:k]


@njit(cache=True)
def pair_columns(  # pragma: no cover - compiled
    rows: np.ndarray, task_all: np.ndarray, robot_all: np.ndarray, est_all: np.ndarray, fin_all: np.ndarray,
    dur_all: np.ndarray, free_all: np.ndarray, late_all: np.ndarray, unit: float, task_min: np.ndarray,
    own_deadline: np.ndarray, successors: np.ndarray, tail: np.ndarray, log_open: np.ndarray, open_nb: np.ndarray,
    queue: np.ndarray, mean_queue: float, progress: float, slack_scale: float, n_features: int,
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """:func:`~robosched.learning.temporal.dispatch_features.features`' rows of ``rows``
    (sorted by task) but the last column (left 0: a numpy logarithm of the two counts
    returned): ``(x, task group, task groups, distinct robots)``."""
    p = rows.shape[0]
    x = np.zeros((p, n_features), np.float32)
    tg = np.empty(p, np.int64)
    now = np.inf
    for a in range(p):
        now = min(now, est_all[rows[a]])
    # per task (rows are grouped) its best finish, per robot its best finish
    task_best = np.empty(p)
    robot_best = np.full(queue.shape[0], np.inf)
    seen = np.zeros(queue.shape[0], np.bool_)
    groups, robots, a = 0, 0, 0
    while a < p:
        b, best = a, np.inf
        while b < p and task_all[rows[b]] == task_all[rows[a]]:
            best = min(best, fin_all[rows[b]])
            b += 1
        for c in range(a, b):
            task_best[c] = best
            tg[c] = groups
            r = robot_all[rows[c]]
            robot_best[r] = min(robot_best[r], fin_all[rows[c]])
            if not seen[r]:
                seen[r] = True
                robots += 1
        groups += 1
        a = b
    for a in range(p):
        i = rows[a]
        t, r = task_all[i], robot_all[i]
        est, fin, dur, free, late = est_all[i], fin_all[i], float(dur_all[i]), free_all[i], late_all[i]
        finite = np.isfinite(late)
        slack = max(late - fin, 0.0) / unit if finite else 0.0
        col = (
            (est - now) / unit,
            (fin - now) / unit,
            dur / unit,
            dur / max(task_min[t], 1.0) - 1.0,
            (est - min(free, est)) / unit,
            (free - now) / unit,
            slack / (slack + slack_scale) if finite else 1.0,
            1.0 if finite else 0.0,
            own_deadline[t],
            (fin - task_best[a]) / unit,
            (fin - robot_best[r]) / unit,
            successors[t],
            tail[t],
            log_open[max(int(open_nb[t]), 0)],
            queue[r] / mean_queue,
            progress,
        )
        for j in range(16):
            x[a, j] = min(max(col[j], -50.0), 50.0)
    return x, tg, groups, robots


@njit(cache=True)
def group_max(h: np.ndarray, task_group: np.ndarray, robot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    """Per row of ``h`` the column-wise max over the rows of its task group (sorted) and of
    its robot, each broadcast back to ``h``'s shape."""
    p, k = h.shape
    tmax = np.empty_like(h)
    a = 0
    while a < p:
        b = a
        while b < p and task_group[b] == task_group[a]:
            b += 1
        for j in range(k):
            m = h[a, j]
            for c in range(a + 1, b):
                m = max(m, h[c, j])
            for c in range(a, b):
                tmax[c, j] = m
        a = b
    n_r = 0
    for c in range(p):
        n_r = max(n_r, robot[c] + 1)
    pooled = np.full((n_r, k), -np.inf, np.float32)
    for c in range(p):
        for j in range(k):
            pooled[robot[c], j] = max(pooled[robot[c], j], h[c, j])
    rmax = np.empty_like(h)
    for c in range(p):
        rmax[c] = pooled[robot[c]]
    return tmax, rmax


@njit(cache=True)
def other_task_best(score: np.ndarray, task_group: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Per pair, the best score of a pair of another task (``-inf`` when there is none, so
    its regret is ``inf``): the best task's best, or the runner-up task's for the best
    task's own pairs. ``task_group``: rows sorted by it."""
    p = score.shape[0]
    out = np.empty(p)
    top, top_group, second = -np.inf, -1, -np.inf
    a = 0
    while a < p:
        b, best = a, -np.inf
        while b < p and task_group[b] == task_group[a]:
            best = max(best, score[b])
            b += 1
        if best > top:
            top, top_group, second = best, task_group[a], top
        elif best > second:
            second = best
        a = b
    for c in range(p):
        out[c] = second if task_group[c] == top_group else top
    return out
