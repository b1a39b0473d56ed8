"""Training the learned dispatcher: imitation of expert schedules, then self-improvement.

An expert schedule becomes a decision sequence by replaying it on the list core: its
assignments in start order are appended one by one, and at each step the label is the
expert's next (task, robot) among the pairs the dispatcher scores (the other assignments
that start at the same time are equally right: appending them in any order gives the same
schedule). The loss is the cross-entropy of the label set under a softmax of the scores
over the step's pairs: the greedy rollout only uses the ranking. Steps whose label the
window left out are counted (``settings.extra["window_misses"]``), not trained on.

Self-improvement (``improve_rounds``): the best network so far rolls out ``improve_samples``
noisy schedules on every training instance; where one is shorter than the expert's, it
replaces the expert's as the target, and training goes on. Validation after each epoch:
greedy rollouts on held-out experts (solved share, then mean makespan / expert), the best
epoch kept. The loop, the checkpoint format and the curve are the shared ones of
:mod:`robosched.learning.imitation`, :mod:`robosched.learning.checkpoint_io` and
:mod:`robosched.learning.training_curve`. Deterministic per seed (one torch thread).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robosched.heuristics.temporal_list import TemporalListScheduler
from robosched.learning import checkpoint_io, imitation
from robosched.learning.settings import MAX_HIDDEN
from robosched.learning.temporal import dispatch_weights
from robosched.learning.temporal.dispatch_features import (
    N_FEATURES,
    PER_TASK,
    WINDOW,
    Tracker,
    features,
    select,
    static_info,
)
from robosched.learning.temporal.dispatch_network import NumpyNet, build
from robosched.learning.temporal.experts import Expert
from robosched.problems.schedule import Schedule
from robosched.problems.temporal import TemporalProblem

CHECKPOINT_FORMAT = "robosched-temporal-dispatch"
CHECKPOINT_VERSION = 1
WHAT = "temporal dispatcher"
FIGURES = imitation.EpochFigures(
    (("top1", "top-1 share"),),
    (("val_solved", "solved", ".3f", "solved share"), ("val_ratio", "makespan/expert", ".3f", "makespan / expert")),
)


@dataclass
class DispatchSettings:
    epochs: int = 12
    lr: float = 3e-3
    batch_size: int = 32
    hidden: int = 32
    seed: int = 0
    val_fraction: float = 0.1
    window: int = WINDOW
    per_task: int = PER_TASK
    improve_rounds: int = 0  # self-improvement rounds after imitation
    improve_samples: int = 8  # noisy rollouts per training instance and round
    improve_epochs: int = 4  # epochs per round
    improve_noise: float = 0.5
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Step:
    """One decision: the scored pairs' features and groups, and the label rows among them."""

    x: np.ndarray
    task_group: np.ndarray
    robot_group: np.ndarray
    labels: np.ndarray


def decision_steps(
    problem: TemporalProblem, schedule: Schedule, window: int = WINDOW, per_task: int = PER_TASK
) -> tuple[list[Step], int]:
    """The decision steps of replaying ``schedule`` in start order on the list core, and how
    many steps had their label outside the window. ``ValueError`` when an assignment is
    not a candidate the core accepts (the core's rules would exclude a valid schedule)."""
    sched = TemporalListScheduler(problem)
    static = static_info(sched)
    tracker = Tracker(sched, static)
    pos = {t: i for i, t in enumerate(sched.task_ids)}
    rpos = {r: j for j, r in enumerate(sched.robots)}
    rows = sorted(schedule.assignments, key=lambda a: (a.start, a.end, pos[a.task]))
    steps: list[Step] = []
    misses = 0
    for i, a in enumerate(rows):
        cands = sched.table()
        tracker.sync()
        t, r = pos[a.task], rpos[a.robots[0]]
        hit = np.flatnonzero((cands.task == t) & (cands.robot == r))
        if not len(hit):  # outside the core's window of urgent tasks (at scale): a miss, appended all the same
            cands = sched.pairs_of(np.array([t], dtype=np.int64))
            hit = np.flatnonzero(cands.robot == r)
            if not len(hit):
                raise ValueError(f"expert step ({a.task}, {a.robots[0]}) of {problem.name} is not a candidate")
            misses += 1
            if not sched.try_append(sched.candidate(cands, int(hit[0]))):
                raise ValueError(f"expert step ({a.task}, {a.robots[0]}) of {problem.name} is refused by the core")
            continue
        sel = select(cands, window, per_task)
        same = {(pos[b.task], rpos[b.robots[0]]) for b in rows[i:] if b.start == a.start}
        labels = np.array([j for j, k in enumerate(sel.tolist())
                           if (int(cands.task[k]), int(cands.robot[k])) in same], dtype=np.int64)
        if not len(labels):
            misses += 1
        elif len(sel) > 1:
            b = features(cands, sel, static, tracker)
            steps.append(Step(b.x, b.task_group, b.robot_group, labels))
        if not sched.try_append(sched.candidate(cands, int(hit[0]))):
            raise ValueError(f"expert step ({a.task}, {a.robots[0]}) of {problem.name} is refused by the core")
    return steps, misses


def _collate(chunk: Sequence[Step]) -> tuple[Any, ...]:
    import torch

    x = torch.from_numpy(np.concatenate([s.x for s in chunk]))
    t_off = np.cumsum([0] + [int(s.task_group.max()) + 1 for s in chunk[:-1]])
    r_off = np.cumsum([0] + [int(s.robot_group.max()) + 1 for s in chunk[:-1]])
    tg = torch.from_numpy(np.concatenate([s.task_group + o for s, o in zip(chunk, t_off)]))
    rg = torch.from_numpy(np.concatenate([s.robot_group + o for s, o in zip(chunk, r_off)]))
    state = torch.from_numpy(np.repeat(np.arange(len(chunk)), [len(s.x) for s in chunk]))
    p_off = np.cumsum([0] + [len(s.x) for s in chunk[:-1]])
    label_rows = torch.from_numpy(np.concatenate([s.labels + o for s, o in zip(chunk, p_off)]))
    label_state = torch.from_numpy(np.repeat(np.arange(len(chunk)), [len(s.labels) for s in chunk]))
    return x, tg, rg, state, label_rows, label_state


def choice_loss(model: Any, chunk: Sequence[Step]) -> tuple[Any, float]:
    """Mean over steps of ``logsumexp(all scores) - logsumexp(label scores)``, and the
    share of steps whose best-scored pair is a label (what the greedy rollout would take)."""
    import torch

    x, tg, rg, state, label_rows, label_state = _collate(chunk)
    q = model(x, tg, rg, state, len(chunk))
    n = len(chunk)
    top = torch.full((n,), -torch.inf).scatter_reduce(0, state, q.detach(), reduce="amax", include_self=True)
    e = torch.exp(q - top[state])
    z = torch.zeros(n).index_add_(0, state, e)
    mass = torch.zeros(n).index_add_(0, label_state, e[label_rows])
    hit = torch.zeros(n).index_add_(0, label_state, (q.detach()[label_rows] >= top[label_state]).float())
    return (torch.log(z) - torch.log(mass.clamp_min(1e-30))).mean(), float((hit > 0).float().mean())


def evaluate(net: NumpyNet, cases: Sequence[tuple[TemporalProblem, float]], window: int, per_task: int
             ) -> dict[str, float]:
    """Greedy rollouts on ``(problem, reference makespan)`` cases, with the method's bounded
    backtracking (without it the solved share of a few small instances swings from epoch to
    epoch and picked an epoch-1 network as the best): solved share, mean makespan /
    reference over the solved ones, mean seconds."""
    from robosched.learning.temporal.dispatch_backtrack import DEFAULT_BACKTRACKS
    from robosched.learning.temporal.dispatch_policy import rollout

    solved, ratios, seconds = 0, [], []
    for problem, reference in cases:
        out = rollout(problem, net, window=window, per_task=per_task, max_backtracks=DEFAULT_BACKTRACKS)
        seconds.append(out.seconds)
        if out.outcome.schedule is not None:
            solved += 1
            ratios.append(out.makespan / reference if reference > 0 else 1.0)
    return {"val_solved": solved / max(1, len(cases)), "val_ratio": float(np.mean(ratios)) if ratios else float("nan"),
            "val_seconds": float(np.mean(seconds)) if seconds else 0.0}


def improved_targets(
    net: NumpyNet, targets: list[tuple[TemporalProblem, Schedule, float]], s: DispatchSettings, rng: np.random.Generator
) -> tuple[list[tuple[TemporalProblem, Schedule, float]], int]:
    """``targets`` with each schedule replaced by the best of ``s.improve_samples`` noisy
    rollouts (and the greedy one) where that is shorter; and how many were replaced."""
    from robosched.learning.temporal.dispatch_policy import rollout

    out, better = [], 0
    for problem, schedule, makespan in targets:
        best = (schedule, makespan)
        for k in range(s.improve_samples + 1):
            r = rollout(problem, net, noise=0.0 if k == 0 else s.improve_noise, rng=rng, window=s.window,
                        per_task=s.per_task)
            if r.outcome.schedule is not None and r.makespan < best[1]:
                best = (r.outcome.schedule, r.makespan)
        better += best[1] < makespan
        out.append((problem, *best))
    return out, better


def _steps_of(targets: Sequence[tuple[TemporalProblem, Schedule, float]], s: DispatchSettings) -> list[Step]:
    steps: list[Step] = []
    misses = 0
    for problem, schedule, _ in targets:
        got, missed = decision_steps(problem, schedule, s.window, s.per_task)
        steps += got
        misses += missed
    s.extra = {**s.extra, "window_misses": s.extra.get("window_misses", 0) + misses}
    return steps


def train(
    experts: Sequence[Expert], out: str | os.PathLike[str], settings: DispatchSettings | None = None, *,
    show_progress: bool = True, curve: str | os.PathLike[str] | None = None,
) -> tuple[Any, list[dict]]:
    """Imitate ``experts`` (then self-improve); write the best checkpoint to ``out`` and its PNG."""
    s = settings or DispatchSettings()
    rng, val, fit = imitation.begin(experts, s)
    targets = [(e.problem, e.schedule, e.makespan) for e in fit]
    steps = _steps_of(targets, s)
    if not steps:
        raise ValueError("the experts give no decision with a choice to learn from")
    model = build(hidden=s.hidden)
    curve = curve if curve is not None else Path(out).with_suffix(".png")
    cases = [(e.problem, e.makespan) for e in val]

    def step(chunk: list[Step]) -> tuple[Any, dict[str, float]]:
        loss, top1 = choice_loss(model, chunk)
        return loss, {"loss": float(loss.detach()), "top1": top1}

    def key(row: dict) -> tuple[float, float]:
        return (row["val_solved"], -row["val_ratio"]) if val else (float(row["epoch"]), 0.0)

    def save_now(history: list[dict]) -> None:
        s.extra = {**s.extra, "best_epoch": history[-1]["epoch"], "train_steps": len(steps),
                   "train_instances": len(fit), "val_instances": len(val)}
        checkpoint_io.save_checkpoint(out, CHECKPOINT_FORMAT, CHECKPOINT_VERSION, model.state_dict(), asdict(s),
                                      history)

    spec = imitation.LoopSpec(
        step=step,
        validate=lambda: evaluate(NumpyNet(model.state_dict()), cases, s.window, s.per_task) if val else {
            "val_solved": float("nan"), "val_ratio": float("nan")},
        better=lambda row, best: not (key(row) <= key(best)),
        save=save_now,
        describe=FIGURES.describe,
        curve=lambda h: FIGURES.draw(curve, h),
    )
    history, best = imitation.imitate(steps, model, spec, s, rng=rng, show_progress=show_progress)
    for round_ in range(1, s.improve_rounds + 1):
        model.load_state_dict(load_checkpoint(out)["state_dict"])
        targets, better = improved_targets(NumpyNet(model.state_dict()), targets, s, rng)
        steps[:] = _steps_of(targets, s)
        s.extra = {**s.extra, f"improve_round_{round_}": {"replaced": better, "train_steps": len(steps)}}
        if show_progress:
            print(f"self-improvement round {round_}: {better} of {len(targets)} targets replaced", flush=True)
        history, best = imitation.fit(steps, model.parameters(), spec, epochs=s.improve_epochs,
                                      batch_size=s.batch_size, lr=s.lr / 3, rng=rng, show_progress=show_progress,
                                      label=f"improve round {round_}", history=history, best=best)
    checkpoint_io.keep_best(out, CHECKPOINT_FORMAT, WHAT, model, history)
    dispatch_weights.export(out, load_checkpoint(out))  # the same weights, readable without torch
    return model, history


def load_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a dispatcher checkpoint safely (``weights_only=True``) and check its format."""
    return checkpoint_io.load_checkpoint(path, CHECKPOINT_FORMAT, WHAT)


def model_from_checkpoint(data: dict[str, Any]) -> NumpyNet:
    """The numpy network of a checkpoint, its shapes checked against its settings first."""
    from robosched.errors import InputError

    n_features = checkpoint_io.weight_shape(data, "enc1.weight")[1]
    if n_features != N_FEATURES:
        raise InputError("checkpoint", f"trained with {n_features} pair features, this robosched builds "
                         f"{N_FEATURES}: retrain it")
    hidden = checkpoint_io.checked_setting(data, "hidden", None, MAX_HIDDEN)
    model = checkpoint_io.build_checked(lambda: build(hidden=hidden), data["state_dict"])
    return NumpyNet(model.state_dict())
