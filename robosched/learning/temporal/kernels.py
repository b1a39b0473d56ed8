"""Compiled kernels of the GNN rollout's hot path (numba), for inference only.

Why compiled loops: a rollout makes one decision per task, and each decision scores the
whole state graph, tests every (task, robot) append for STN consistency, looks one step
ahead, rebuilds the node features and updates the all-pairs distances. In array form
each of these is dozens of numpy or torch operations over ``(tasks, robots)``,
``(pairs, tasks)`` or ``(edges, views, 64)`` arrays, every one written to memory and read
back; on ScheduleNet's sizes the per-operation overhead and the temporaries were most of
the time. Here each is one loop nest:

* :func:`edge_scores` and :func:`aggregate`: one graph-attention layer, with the edges
  sorted by receiver (CSR), so one loop per receiver computes its softmax and sums its
  messages in place. The arithmetic is the layer's own
  (:class:`~robosched.learning.temporal.network.DirectedWeightedGAT`: one global shift of the
  scores, clamped at -50, before the exponential, which here is a vectorised polynomial
  as accurate as numpy's), so the Q values equal the training forward's to float32
  rounding; the sums run in another order, so they are not bitwise the same
  (``tests/learning/test_temporal_gnn.py`` checks the agreement and the greedy choice).
* :func:`append_mask`, :func:`doomed_pairs`, :func:`state_features`, :func:`tighten`: the
  move mask, its lookahead, the node features and the STN update, with the array forms'
  float64 arithmetic, so their results are exactly the same
  (``tests/learning/test_temporal_kernels.py`` checks them against independent references).

The kernels are compiled on first use and cached on disk (``cache=True``, beside this
file), so only the first process after an install pays the compilation (a few seconds).
"""

from __future__ import annotations

import numpy as np
from numba import njit


def by_receiver(src: np.ndarray, dst: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The edges sorted by receiver (stable, so each receiver keeps the edge order):
    ``(order, ptr)``, where receiver ``i``'s edges are ``order[ptr[i]:ptr[i + 1]]``."""
    order = np.argsort(dst, kind="stable")
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(dst, minlength=n), out=ptr[1:])
    return order, ptr


@njit(cache=True, fastmath=True)
def edge_scores(  # pragma: no cover - compiled
    hs: np.ndarray, views: int, heads: int, ptr: np.ndarray, src: np.ndarray, w: np.ndarray, s_e: np.ndarray,
    slope: float,
) -> tuple[np.ndarray, float]:
    """``LeakyReLU(a_i . W h_i + a_j . W h_j + w_ji s_e)`` per edge ``j -> i`` (CSR order)
    and per (view, head): ``(edges, views * heads)``, and the largest of them (the
    softmax's global shift, see :func:`aggregate`).

    ``hs``: ``(nodes * views, H*dh + 2H)``, node-major rows; its last ``2H`` columns are
    the per-head projections on ``a_i`` and ``a_j``."""
    n = ptr.shape[0] - 1
    hd = hs.shape[1] - 2 * heads
    m = views * heads
    sl = np.float32(slope)
    # the projections as contiguous (node, view * head) rows: the edge loop below then
    # runs over one contiguous row of each end
    s_dst = np.empty((n, m), np.float32)
    s_src = np.empty((n, m), np.float32)
    s_w = np.empty(m, np.float32)
    for i in range(n):
        for r in range(views):
            for k in range(heads):
                s_dst[i, r * heads + k] = hs[i * views + r, hd + k]
                s_src[i, r * heads + k] = hs[i * views + r, hd + heads + k]
    for r in range(views):
        for k in range(heads):
            s_w[r * heads + k] = s_e[k]
    score = np.empty((src.shape[0], m), np.float32)
    top = np.float32(-np.inf)
    for i in range(n):
        for e in range(ptr[i], ptr[i + 1]):
            j = src[e]
            we = w[e]
            for c in range(m):
                s = s_dst[i, c] + s_src[j, c] + we * s_w[c]
                s = s if s > 0 else s * sl
                score[e, c] = s
                top = max(top, s)
    return score, top


@njit(cache=True, fastmath=True)
def _exp_nonpositive(  # pragma: no cover - compiled
    x: np.ndarray, out: np.ndarray, scale_bits: np.ndarray, scale: np.ndarray,
) -> None:
    """``out = exp(x)`` for ``-87 <= x <= 0`` (float32, within 2 ulp, as numpy's own
    ``exp``); ``scale_bits`` is a work array and ``scale`` the same memory as float32.

    Why not ``np.exp``: the attention softmax exponentiates every (edge, view, head)
    score, and numpy's passes over that array (shift, clamp, exponential) were a sixth of
    a forward pass on 500 tasks. This is Cephes' ``expf``: ``exp(x) = 2^k p(r)`` with
    ``r = x - k ln 2``, as straight-line loops that the compiler vectorises (four times
    numpy's speed); ``2^k`` is built from its exponent bits."""
    for i in range(x.shape[0]):
        v = x[i]
        k = np.floor(v * np.float32(1.44269504088896341) + np.float32(0.5))
        r = v - k * np.float32(0.693359375) - k * np.float32(-2.12194440e-4)
        p = np.float32(1.9875691500e-4)
        p = p * r + np.float32(1.3981999507e-3)
        p = p * r + np.float32(8.3334519073e-3)
        p = p * r + np.float32(4.1665795894e-2)
        p = p * r + np.float32(1.6666665459e-1)
        p = p * r + np.float32(5.0000001201e-1)
        out[i] = p * r * r + r + np.float32(1.0)
        scale_bits[i] = (np.int32(k) + np.int32(127)) << 23
    for i in range(x.shape[0]):
        out[i] *= scale[i]


@njit(cache=True, fastmath=True)
def aggregate(  # pragma: no cover - compiled
    score: np.ndarray, top: float, hs: np.ndarray, views: int, heads: int, ptr: np.ndarray, src: np.ndarray,
    w: np.ndarray, u: np.ndarray,
) -> np.ndarray:
    """``ReLU(sum_j alpha_ij (W h_j + w_ji u))`` for every receiver ``i`` and view, with
    ``alpha_ij = ex_ji / sum_j ex_ji`` per (view, head) column and
    ``ex = exp(max(score - top, -50))``: one global shift, clamped so that nothing
    underflows to 0/0, as in :class:`~robosched.learning.temporal.network.DirectedWeightedGAT`.

    ``score``: ``(edges, views * heads)`` from :func:`edge_scores`, CSR order, with its
    largest value ``top``; ``hs``: as in :func:`edge_scores` (its first ``H*dh`` columns
    are ``W h``); ``u``: ``(H, dh)``, the edge weight's column of ``W_e``. Returns
    ``(nodes * views, H*dh)``, node-major. Each receiver's scores are exponentiated into a
    small buffer just before they are used, so the exponentials never make a pass of
    their own over memory."""
    n = ptr.shape[0] - 1
    dh = u.shape[1]
    hd = heads * dh
    m = views * heads
    out = np.zeros((n * views, hd), np.float32)
    inv = np.empty(m, np.float32)
    ew = np.empty(m, np.float32)
    deg = 1
    for i in range(n):
        deg = max(deg, ptr[i + 1] - ptr[i])
    shifted = np.empty(deg * m, np.float32)
    ex = np.empty(deg * m, np.float32)
    scale_bits = np.empty(deg * m, np.int32)
    scale = scale_bits.view(np.float32)
    t = np.float32(top)
    for i in range(n):
        e0 = ptr[i]
        size = (ptr[i + 1] - e0) * m
        for e in range(ptr[i + 1] - e0):
            for c in range(m):
                v = score[e0 + e, c] - t
                shifted[e * m + c] = v if v > np.float32(-50.0) else np.float32(-50.0)
        _exp_nonpositive(shifted[:size], ex[:size], scale_bits[:size], scale[:size])
        inv[:] = 0.0
        for e in range(ptr[i + 1] - e0):
            for c in range(m):
                inv[c] += ex[e * m + c]
        for c in range(m):
            inv[c] = 1.0 / inv[c]
        ew[:] = 0.0
        for e in range(ptr[i + 1] - e0):
            j = src[e0 + e]
            we = w[e0 + e]
            for r in range(views):
                o = out[i * views + r]
                hj = hs[j * views + r]
                for k in range(heads):
                    c = r * heads + k
                    a = ex[e * m + c] * inv[c]
                    ew[c] += a * we
                    for d in range(dh):
                        o[k * dh + d] += a * hj[k * dh + d]
        for r in range(views):
            o = out[i * views + r]
            for k in range(heads):
                c = r * heads + k
                for d in range(dh):
                    v = o[k * dh + d] + ew[c] * u[k, d]
                    o[k * dh + d] = v if v > 0 else np.float32(0.0)
    return out


@njit(cache=True)
def doomed_pairs(  # pragma: no cover - compiled
    D: np.ndarray, s: np.ndarray, f: np.ndarray, tp: np.ndarray, jp: np.ndarray, F: np.ndarray, ui: np.ndarray,
    conflict: np.ndarray, es: np.ndarray, best_latest: np.ndarray, others: np.ndarray, latest_k: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The lookahead of :meth:`~robosched.learning.temporal.state.ScheduleState._prune_doomed`
    over every (candidate pair ``p``, unscheduled task ``q``): whether the pair dooms
    some task, ``(P,)``, and how many pairs doom each task, ``(U,)``.

    ``u = ui[q]`` is doomed by ``p = (t, j)`` (``t != u``) when its earliest start after
    the append, ``lb = max(F_p - D[s_u, f_t], F_p if u is close to t, es_u)``, passes its
    best latest start, or fits neither on another robot (``others[q, j]``) nor on ``j``
    after ``F_p`` (``latest_k[q, j]``). The same float64 comparisons as the array form,
    so the mask is the same; loops instead of ``(P, U)`` temporaries."""
    P, U = tp.shape[0], ui.shape[0]
    bad = np.zeros(P, np.bool_)
    counts = np.zeros(U, np.int64)
    # contiguous per-task rows, so the inner loop below reads only contiguous arrays
    es_u = np.empty(U)
    best_u = np.empty(U)
    for q in range(U):
        es_u[q] = es[ui[q]]
        best_u[q] = best_latest[ui[q]]
    others_t = np.ascontiguousarray(others.T)  # (R, U)
    latest_t = np.ascontiguousarray(latest_k.T)
    to_t = np.empty(U)  # D[s_u, f_t] and closeness to t: gathered once per task, not per pair
    close_t = np.empty(U, np.bool_)
    doomed = np.empty(U, np.bool_)
    current = -1
    for p in range(P):
        t, j, Fp = tp[p], jp[p], F[p]
        if t != current:
            current = t
            ft = f[t]
            for q in range(U):
                to_t[q] = D[s[ui[q]], ft]
                close_t[q] = conflict[t, ui[q]]
        oj = others_t[j]
        lj = latest_t[j]
        hit = 0
        for q in range(U):  # branch-free, so that it vectorises
            lb = Fp - to_t[q]
            lb = max(lb, Fp) if close_t[q] else lb
            lb = max(lb, es_u[q])
            dq = (lb > best_u[q]) | ~((lb <= oj[q]) | (max(lb, Fp) <= lj[q]))
            dq = dq & (ui[q] != t)
            doomed[q] = dq
            hit += dq
        if hit:
            bad[p] = True
            for q in range(U):
                if doomed[q]:
                    counts[q] += 1
    return bad, counts


@njit(cache=True)
def append_mask(  # pragma: no cover - compiled
    D: np.ndarray, s: np.ndarray, f: np.ndarray, durations: np.ndarray, robot_of: np.ndarray, last: np.ndarray,
    conflict: np.ndarray, fail_time: np.ndarray,
) -> np.ndarray:
    """The exact one-step validity test of
    :meth:`~robosched.learning.temporal.state.ScheduleState.valid_mask` (lookahead aside), for
    every (unscheduled task ``t``, robot ``j``): ``t`` is ready (no unscheduled task must
    start strictly before it), ``j`` can do it, and appending it after ``j``'s last task
    and the scheduled tasks close to it keeps the STN consistent
    (``d + D[f,s] >= 0``, ``D[s,f] - d >= 0``, ``min_x D[x,s] >= 0``, ``min_x D[x,f] >= d``)
    and, on a failing robot, ends by the failure. The array form's float64 arithmetic,
    in loops: no ``(tasks, tasks)`` temporaries per decision."""
    T, R = durations.shape
    mask = np.zeros((T, R), np.bool_)
    unscheduled = np.flatnonzero(robot_of < 0)
    for t in unscheduled:
        st, ft = s[t], f[t]
        ready = True
        for u in unscheduled:
            if D[st, s[u]] < 0:
                ready = False
                break
        if not ready:
            continue
        px_s = np.inf
        px_f = np.inf
        close_f = -np.inf  # the latest earliest finish of a scheduled close task
        for c in range(T):
            if robot_of[c] >= 0 and conflict[c, t]:
                fc = f[c]
                px_s = min(px_s, D[fc, st])
                px_f = min(px_f, D[fc, ft])
                close_f = max(close_f, -D[fc, 0])
        for j in range(R):
            d = durations[t, j]
            if np.isnan(d):
                continue
            xs, xf = px_s, px_f
            if last[j] >= 0:
                fl = f[last[j]]
                xs = min(xs, D[fl, st])
                xf = min(xf, D[fl, ft])
            ok = d + D[ft, st] >= 0 and D[st, ft] - d >= 0 and xs >= 0 and xf >= d
            if ok and np.isfinite(fail_time[j]):
                ready_j = -D[f[last[j]], 0] if last[j] >= 0 else 0.0
                start = max(max(-D[st, 0], -D[ft, 0] - d), max(close_f, ready_j))
                ok = d + start <= fail_time[j] + 1e-9
            mask[t, j] = ok
    return mask


@njit(cache=True)
def tighten(d: np.ndarray, iu: int, iv: int, bound: float) -> None:  # pragma: no cover - compiled
    """``D = min(D, D[:, u] + bound + D[v, :])`` in place: the all-pairs distances after
    adding ``X_v - X_u <= bound`` (the caller has checked consistency). The array form's
    sums in the same order, without its ``(n, n)`` temporary; rows that cannot reach
    ``u`` are skipped."""
    n = d.shape[0]
    col = d[:, iu].copy()
    row = d[iv, :].copy()
    for i in range(n):
        a = col[i] + bound
        if a == np.inf:
            continue
        for j in range(n):
            v = a + row[j]
            if v < d[i, j]:
                d[i, j] = v


@njit(cache=True)
def _clip(v: float, lo: float, hi: float) -> float:  # pragma: no cover - compiled
    """``np.clip`` after ``np.nan_to_num(v, posinf=hi)``: NaN -> 0, +inf -> hi, -inf -> lo."""
    if np.isnan(v):
        v = 0.0
    return min(max(v, lo), hi)


@njit(cache=True)
def state_features(  # pragma: no cover - compiled
    x: np.ndarray, D: np.ndarray, s: np.ndarray, f: np.ndarray, robot_of: np.ndarray, last: np.ndarray,
    mask: np.ndarray, durations: np.ndarray, conflict: np.ndarray, fail_time: np.ndarray, unit: float,
    clip: float,
) -> None:
    """Write the per-decision node features of
    :meth:`~robosched.learning.temporal.state.ScheduleState.graph` into ``x`` (``(robots, nodes,
    features)``, holding the static features; see that method and the module docstring of
    :mod:`robosched.learning.temporal.state` for what each one means). The array form's float64
    arithmetic, in loops: one pass per (robot, task) instead of some sixty array
    operations, each over every (robot, task)."""
    R, n = x.shape[0], x.shape[1]
    T = s.shape[0]
    U = 10.0 * unit
    earliest = np.empty(n)
    latest = np.empty(n)
    for k in range(n):
        earliest[k] = 0.0 - D[k, 0]
        latest[k] = D[0, k]
    ready = np.zeros(R)
    for r in range(R):
        if last[r] >= 0:
            ready[r] = earliest[f[last[r]]]
            x[r, s[last[r]], 15] = 1.0
            x[r, f[last[r]], 15] = 1.0
    for r in range(R):
        for k in range(n):
            x[r, k, 13] = _clip((earliest[k] - ready[r]) / U, -clip, clip)
            x[r, k, 14] = _clip((latest[k] - earliest[k]) / U, 0.0, clip)
    # per task: the latest earliest finish of its scheduled close tasks, the shortest
    # duration, the makespan so far, the congestion of unscheduled close tasks
    close_f = np.full(T, -np.inf)
    min_d = np.full(T, np.nan)
    span = 0.0
    any_sched = False
    n_sched = 0
    for t in range(T):
        for r in range(R):
            d = durations[t, r]
            if not np.isnan(d) and not (d >= min_d[t]):
                min_d[t] = d
        if robot_of[t] >= 0:
            n_sched += 1
            e = earliest[f[t]]
            span = e if not any_sched or e > span else span
            any_sched = True
    left = 0.0
    for t in range(T):
        if robot_of[t] < 0:
            left += min_d[t]
    remaining = max(unit, left / R)
    progress = n_sched / T
    n_left = T - n_sched
    crowd = np.zeros(T)
    work = np.zeros(T)
    for t in range(T):
        for c in range(T):
            if conflict[c, t]:
                if robot_of[c] >= 0:
                    close_f[t] = max(close_f[t], earliest[f[c]])
                else:
                    crowd[t] += 1.0
                    work[t] += 0.0 if np.isnan(min_d[c]) else min_d[c]
    slack_now = np.empty(T)
    feats = np.zeros((T, 6))
    for r in range(R):
        for t in range(T):
            st, ft = s[t], f[t]
            mine = robot_of[t] == r
            done = robot_of[t] >= 0
            for k in (st, ft):
                x[r, k, 3] = 1.0 if mine else 0.0
                x[r, k, 4] = 1.0 if done and not mine else 0.0
                x[r, k, 5] = 0.0 if done else 1.0
                x[r, k, 16] = 1.0 if mask[t, r] else 0.0
            d = durations[t, r]
            able = not np.isnan(d)
            if not able:
                d = 0.0
            es, ef, ls, lf = earliest[st], earliest[ft], latest[st], latest[ft]
            start = max(max(max(es, close_f[t]), ready[r]), ef - d)
            late = min(ls, min(lf, fail_time[r]) - d)
            feats[t, 0] = _clip((start - ready[r]) / U, 0.0, clip)
            feats[t, 1] = _clip((late - start) / U, -clip, clip)
            feats[t, 2] = _clip((start + d - span) / U, -clip, clip)
            room = (late - start) / remaining
            feats[t, 3] = _clip(clip if np.isnan(room) else room, -clip, clip)
            slack_now[t] = np.inf if done or not able else late - start
        rank = np.empty(T)
        order = np.argsort(slack_now, kind="mergesort")  # stable: ties keep the task order
        for pos in range(T):
            rank[order[pos]] = pos
        for t in range(T):
            done = robot_of[t] >= 0
            vals = (feats[t, 0], feats[t, 1], feats[t, 2], feats[t, 3], rank[t] / max(1, n_left - 1), progress)
            for k in (s[t], f[t]):
                for q in range(6):
                    x[r, k, 17 + q] = 0.0 if done else vals[q]
                x[r, k, 23] = 0.0 if done else min(max(crowd[t] / 10.0, 0.0), clip)
                x[r, k, 24] = 0.0 if done else min(max(work[t] / U, 0.0), clip)


@njit(cache=True)
def lookahead(  # pragma: no cover - compiled
    mask: np.ndarray, D: np.ndarray, s: np.ndarray, f: np.ndarray, durations: np.ndarray, robot_of: np.ndarray,
    last: np.ndarray, conflict: np.ndarray, fail_time: np.ndarray, ui: np.ndarray,
) -> np.ndarray:
    """:meth:`~robosched.learning.temporal.state.ScheduleState._prune_doomed` whole: clears in
    ``mask`` the pairs after which some unscheduled task surely has no place left, and
    returns how many pairs doom each task of ``ui`` (see that method for the bounds).

    Per pair ``p = (t, j)``: ``F_p = d + max(es_t, ef_t - d, j's ready time, the latest
    earliest finish of a scheduled task close to t)``. Per task ``u`` and robot ``k``: the
    latest start ``min(ls_u, min(lf_u, k's failure) - d_uk)`` (``-inf`` where ``k`` cannot
    do ``u``), the best of those over ``k`` (``best_latest``), and, per pair robot ``j``,
    the best over the other robots whose ready time is not past it (``others``)."""
    T, R = durations.shape
    n = D.shape[0]
    earliest = np.empty(n)
    latest = np.empty(n)
    for k in range(n):
        earliest[k] = -D[k, 0]
        latest[k] = D[0, k]
    close_f = np.full(T, -np.inf)
    for c in range(T):
        if robot_of[c] >= 0:
            e = earliest[f[c]]
            for t in range(T):
                if conflict[c, t] and e > close_f[t]:
                    close_f[t] = e
    ready_all = np.zeros(R)
    for k in range(R):
        if last[k] >= 0:
            ready_all[k] = earliest[f[last[k]]]
    # per (task, robot): the latest start there (-inf where the robot cannot do the task),
    # and per task the best over the robots that can (NaN where none can, as nanmax gives)
    late_tk = np.full((T, R), -np.inf)
    best_latest = np.full(T, np.nan)
    for t in range(T):
        for k in range(R):
            d = durations[t, k]
            if not np.isnan(d):
                v = min(latest[s[t]], min(latest[f[t]], fail_time[k]) - d)
                late_tk[t, k] = v
                if not (v <= best_latest[t]):  # nanmax: the first non-NaN, then the largest
                    best_latest[t] = v
    U = ui.shape[0]
    latest_k = np.empty((U, R))
    for q in range(U):
        latest_k[q] = late_tk[ui[q]]
    others = np.full((U, R), -np.inf)
    for q in range(U):
        for j in range(R):
            for k in range(R):
                if k != j and ready_all[k] <= latest_k[q, k] and latest_k[q, k] > others[q, j]:
                    others[q, j] = latest_k[q, k]
    P = 0
    for t in range(T):
        for j in range(R):
            P += mask[t, j]
    tp = np.empty(P, np.int64)
    jp = np.empty(P, np.int64)
    F = np.empty(P)
    p = 0
    for t in range(T):  # row-major, as np.argwhere
        for j in range(R):
            if mask[t, j]:
                d = durations[t, j]
                ready = earliest[f[last[j]]] if last[j] >= 0 else 0.0
                es, ef = earliest[s[t]], earliest[f[t]]
                tp[p], jp[p] = t, j
                F[p] = max(max(es, close_f[t]), max(ready, ef - d)) + d
                p += 1
    es_all = np.empty(T)
    for t in range(T):
        es_all[t] = earliest[s[t]]
    bad, counts = doomed_pairs(D, s, f, tp, jp, F, ui, conflict, es_all, best_latest, others, latest_k)
    for p in range(P):
        if bad[p]:
            mask[tp[p], jp[p]] = False
    return counts
