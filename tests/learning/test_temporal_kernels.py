"""The rollout's compiled kernels against independent references.

The kernels replace array code on the rollout's hot path (robosched.learning.temporal.kernels), so
each is checked against something it does not share code with: the one-step mask against
trying every append on a copy of the STN, the lookahead and the node features against
their earlier array forms, the STN update against the array expression, over the states of rollouts on generated
instances (with and without a robot failure).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from robosched.errors import InputError
from robosched.generators import generate
from robosched.learning.temporal import kernels
from robosched.learning.temporal.state import _CLIP, ScheduleState
from robosched.problems import RobotFailure, TemporalProblem
from robosched.stn import TemporalSTN


def _append_is_consistent(state: ScheduleState, t: int, j: int) -> bool:
    """The definition: ready, and the append's edges keep a copy of the STN consistent
    (array update, no kernel), a failing robot's ``f_t <= T`` included."""
    if not state.consistent:
        return False  # the problem's own STN has no solution: no append is valid
    D = state.stn.distances
    un = np.flatnonzero(state.robot_of < 0)
    if (D[state.s_idx[t], state.s_idx[un]] < 0).any():
        return False  # waits for an unscheduled task that must start before it
    d = state.durations[t, j]
    if np.isnan(d):
        return False
    ev = state.stn.events
    s, f = int(state.s_idx[t]), int(state.f_idx[t])
    trial = state.stn.copy()
    edges = [(s, f, float(d)), (f, s, -float(d))]
    before = [int(state.last[j])] if state.last[j] >= 0 else []
    before += [int(c) for c in np.flatnonzero(state.conflict[t] & (state.robot_of >= 0))]
    edges += [(s, int(state.f_idx[c]), 0.0) for c in before]
    if np.isfinite(state.fail_time[j]):
        edges.append((0, f, float(state.fail_time[j])))
    return all(trial.add_constraint(ev[u], ev[v], b) for u, v, b in edges)


def _lookahead_reference(state: ScheduleState, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lookahead in its earlier array form, ``(P, U)`` matrices: (pruned mask, doomed tasks)."""
    mask = mask.copy()
    D = state.stn.distances
    ui = np.flatnonzero(state.robot_of < 0)
    close = state.conflict & (state.robot_of >= 0)[:, None]
    s, f = state.s_idx, state.f_idx
    earliest, latest = -D[:, 0], D[0, :]
    es, ef, ls, lf = earliest[s], earliest[f], latest[s], latest[f]
    close_f = np.where(close, ef[:, None], -np.inf).max(axis=0)
    pairs = np.argwhere(mask)
    tp, jp = pairs[:, 0], pairs[:, 1]
    d = state.durations[tp, jp]
    ready = np.where(state.last[jp] >= 0, ef[np.maximum(state.last[jp], 0)], 0.0)
    F = np.maximum.reduce([es[tp], close_f[tp], ready, ef[tp] - d]) + d
    lf_k = np.minimum(lf[:, None], state.fail_time[None, :])
    with np.errstate(invalid="ignore"):
        best_latest = np.nanmax(np.minimum(ls[:, None], lf_k - state.durations), axis=1)
    lb = F[:, None] - D[np.ix_(s[ui], f[tp])].T
    lb = np.where(state.conflict[np.ix_(tp, ui)], np.maximum(lb, F[:, None]), lb)
    lb = np.maximum(lb, es[ui][None, :])
    doomed = lb > best_latest[ui][None, :]
    R = state.durations.shape[1]
    ready_all = np.array([ef[state.last[k]] if state.last[k] >= 0 else 0.0 for k in range(R)])
    with np.errstate(invalid="ignore"):
        latest_k = np.minimum(ls[ui][:, None], lf_k[ui] - state.durations[ui])
    latest_k = np.where(state.can[ui], latest_k, -np.inf)
    usable = np.where(ready_all[None, :] <= latest_k, latest_k, -np.inf)
    others = np.full_like(usable, -np.inf)
    for j in range(R if R > 1 else 0):
        others[:, j] = np.delete(usable, j, axis=1).max(axis=1)
    fits = (lb <= others[:, jp].T) | (np.maximum(lb, F[:, None]) <= latest_k[:, jp].T)
    doomed = (doomed | ~fits) & (ui[None, :] != tp[:, None])
    bad = doomed.any(axis=1)
    mask[tp[bad], jp[bad]] = False
    counts = doomed.sum(axis=0)
    return mask, (ui[counts == counts.max()] if counts.size and counts.max() > 0 else ui[:0])


def _features_reference(state: ScheduleState, mask: np.ndarray) -> np.ndarray:
    """The node features in their earlier array form (``ScheduleState.graph`` before the kernel)."""
    D = state.stn.distances
    x = state._static.copy()
    R = x.shape[0]
    U = 10.0 * state.unit
    earliest = -np.asarray(D[:, 0])
    latest = np.asarray(D[0, :])
    slack = np.clip(np.nan_to_num((latest - earliest) / U, posinf=_CLIP), 0.0, _CLIP)
    sched = state.robot_of >= 0
    # every per-task feature is written to the task's start and finish node at once,
    # for all robot views together (same values as per-view loops, fewer numpy calls)
    sf = np.concatenate([state.s_idx, state.f_idx])
    views = np.arange(R)
    mine = state.robot_of[None, :] == views[:, None]  # (R, T)
    x[:, sf, 3] = np.tile(mine.astype(np.float32), 2)
    x[:, sf, 4] = np.tile((sched[None, :] & ~mine).astype(np.float32), 2)
    x[:, sf, 5] = np.tile((~sched).astype(np.float32), (R, 2))
    x[:, sf, 16] = np.tile(mask.T.astype(np.float32), 2)
    has_last = state.last >= 0
    lastv = np.maximum(state.last, 0)
    ready_e = np.where(has_last, earliest[state.f_idx[lastv]], 0.0)
    x[views[has_last], state.s_idx[state.last[has_last]], 15] = 1.0
    x[views[has_last], state.f_idx[state.last[has_last]], 15] = 1.0
    x[:, :, 13] = np.clip((earliest[None, :] - ready_e[:, None]) / U, -_CLIP, _CLIP)
    x[:, :, 14] = slack
    # what appending t to r now would mean: r's idle time before t, the slack left to
    # t's latest start, and the growth of the makespan (robot-specific, relative times)
    es, ef = earliest[state.s_idx], earliest[state.f_idx]
    ls, lf = latest[state.s_idx], latest[state.f_idx]
    close = state.conflict & sched[:, None]
    close_f = np.where(close, ef[:, None], -np.inf).max(axis=0)
    span = float(ef[sched].max()) if sched.any() else 0.0
    min_d = np.nanmin(state.durations, axis=1)
    remaining = max(state.unit, float(min_d[~sched].sum()) / R)
    progress = float(sched.mean())
    d = np.nan_to_num(state.durations.T, nan=0.0)  # (R, T)
    ready = np.where(has_last, ef[lastv], 0.0)[:, None]  # (R, 1)
    start = np.maximum(np.maximum(np.maximum(es[None, :], close_f[None, :]), ready), ef[None, :] - d)
    # a failing robot's latest finish is also its failure time (inf otherwise: no change)
    late = np.minimum(ls[None, :], np.minimum(lf[None, :], state.fail_time[:, None]) - d)
    feats = (
        np.clip((start - ready) / U, 0.0, _CLIP),
        np.clip(np.nan_to_num((late - start) / U, posinf=_CLIP), -_CLIP, _CLIP),
        np.clip((start + d - span) / U, -_CLIP, _CLIP),
    )
    # scale-free versions, so that urgency reads the same on 20 and 100 tasks:
    # slack over the remaining work per robot, and the slack's rank among the
    # unscheduled tasks (0: most urgent), and the share of tasks scheduled
    with np.errstate(invalid="ignore"):
        room = np.nan_to_num((late - start) / remaining, nan=_CLIP, posinf=_CLIP)
    slack_now = np.where(sched[None, :] | ~state.can.T, np.inf, late - start)
    rank = np.empty(slack_now.shape)
    np.put_along_axis(rank, np.argsort(slack_now, axis=1, kind="stable"), np.arange(slack_now.shape[1])[None, :], 1)
    feats += (
        np.clip(room, -_CLIP, _CLIP),
        rank / max(1, int((~sched).sum()) - 1),
        np.full(start.shape, progress),
    )
    for k, v in enumerate(feats):
        x[:, sf, 17 + k] = np.tile(np.where(sched[None, :], 0.0, v), 2)
    # proximity congestion (robot-independent): unscheduled close tasks and their work
    crowd = state.conflict & ~sched[None, :]
    x[:, sf, 23] = np.tile(np.where(sched, 0.0, np.clip(crowd.sum(axis=1) / 10.0, 0.0, _CLIP)), 2)[None, :]
    work = crowd.astype(np.float64) @ np.nan_to_num(min_d, nan=0.0) / U
    x[:, sf, 24] = np.tile(np.where(sched, 0.0, np.clip(work, 0.0, _CLIP)), 2)[None, :]
    return x


def _states(problem: TemporalProblem, seed: int, limit: int = 40):  # type: ignore[no-untyped-def]
    """States along a random rollout (uniform over the valid pairs) until a dead end."""
    rng = np.random.default_rng(seed)
    state = ScheduleState(problem)
    for _ in range(limit):
        yield state
        mask = state.valid_mask()
        if state.done or not mask.any():
            return
        pairs = np.argwhere(mask)
        t, j = pairs[rng.integers(len(pairs))]
        state.commit(int(t), int(j))


@settings(max_examples=16, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    preset=st.sampled_from(["small-r2", "small-r5", "medium-r5"]),
    seed=st.integers(0, 10_000),
    fails=st.booleans(),
    restricted=st.booleans(),
)
def test_mask_kernels_equal_their_references(preset: str, seed: int, fails: bool, restricted: bool) -> None:
    problem = generate("temporal", preset, 1, seed=seed)[0]
    if fails:
        problem = replace(problem, failures=(RobotFailure(problem.robots[0], 25),))
    if restricted:  # robot 0 cannot do every third task: the kernels' paths for a missing duration
        tasks = tuple(
            replace(t, durations={r: d for r, d in t.durations.items() if r != problem.robots[0]}) if i % 3 == 0 else t
            for i, t in enumerate(problem.tasks)
        )
        try:
            problem = replace(problem, tasks=tasks)
        except InputError:  # e.g. a deadline that only robot 0 could meet: not an instance
            assume(False)
    for state in _states(problem, seed):
        if state.done:
            break
        if not state.consistent:  # the problem's STN alone has no solution: nothing is offered
            assert not state.valid_mask().any()
            break
        raw = state.copy()
        raw.lookahead = False
        one_step = raw.valid_mask()
        T, R = one_step.shape
        want = np.array([[_append_is_consistent(state, t, j) if state.robot_of[t] < 0 else False
                          for j in range(R)] for t in range(T)])
        np.testing.assert_array_equal(one_step, want)
        pruned = state.valid_mask()
        ref_mask, ref_doomed = _lookahead_reference(state, one_step)
        np.testing.assert_array_equal(pruned, ref_mask)
        np.testing.assert_array_equal(state.doomed_tasks, ref_doomed)
        np.testing.assert_array_equal(state.graph(pruned).x, _features_reference(state, pruned))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tighten_is_the_array_update(seed: int) -> None:
    problem = generate("temporal", "medium-r5", 1, seed=seed)[0]
    rng = np.random.default_rng(seed)
    compiled, plain = TemporalSTN.from_problem(problem), TemporalSTN.from_problem(problem)
    ev = compiled.events
    added = 0
    for _ in range(60):
        u, v = (int(i) for i in rng.integers(0, len(ev), 2))
        bound = float(rng.integers(-5, 40)) + 0.5 * float(rng.integers(0, 2))
        ok = plain.add_constraint(ev[u], ev[v], bound)
        assert compiled.add_constraint(ev[u], ev[v], bound, tighten=kernels.tighten) == ok
        added += ok
        np.testing.assert_array_equal(compiled.distances, plain.distances)
    assert added > 10  # the comparison covered real updates



def test_in_place_commit_is_the_copying_commit() -> None:
    """The greedy rollout's in-place STN update reaches the same states as the copying one
    (which keeps snapshots intact), and only the copying one leaves a snapshot alone."""
    problem = generate("temporal", "medium-r5", 1, seed=5)[0]
    copying, in_place = ScheduleState(problem), ScheduleState(problem)
    snapshot = copying.copy()
    before = snapshot.stn.distances.copy()
    for _ in range(12):
        mask = copying.valid_mask()
        np.testing.assert_array_equal(mask, in_place.valid_mask())
        if not mask.any():
            break
        t, j = (int(v) for v in np.argwhere(mask)[0])
        copying.commit(t, j)
        in_place.commit(t, j, in_place=True)
        np.testing.assert_array_equal(copying.stn.distances, in_place.stn.distances)
    assert copying.order == in_place.order and len(copying.order) >= 5
    np.testing.assert_array_equal(snapshot.stn.distances, before)


def test_softmax_exponential_matches_numpy_over_its_range() -> None:
    """The attention's own exponential (a polynomial, vectorised) is as accurate as
    numpy's float32 ``exp`` on ``[-87, 0]``: scores are shifted by their maximum and
    clamped at -50, so no other argument occurs. A wrong coefficient or exponent bit
    shows as a relative error far above float32's rounding."""
    x = np.concatenate([
        -np.linspace(0.0, 87.0, 200_001, dtype=np.float32),
        np.float32([0.0, -1e-30, -50.0, -0.5, -0.6931472, -0.6931471]),
    ])
    out = np.empty_like(x)
    bits = np.empty(x.shape, np.int32)
    kernels._exp_nonpositive(x, out, bits, bits.view(np.float32))
    exact = np.exp(x.astype(np.float64))
    assert np.max(np.abs(out - exact) / exact) < 3e-7  # float32's epsilon is 1.2e-7
    assert out[len(x) - 6] == np.float32(1.0)
