"""Imitation training of DBGM on CP-SAT schedules (the paper's Eqs. 15-16), then DAgger.

An expert schedule is decomposed (:func:`decompose`) into its decision times. With
``wait`` (see :mod:`robosched.learning.coalition.rollout`) the expert is
first left-shifted (:func:`left_shifted`: never worse) and every event where the core
would ask the policy (a start or an end, with some pair on offer) is a sample: the state
is everything that started before ``t``; the expert pairs are the rows that start at
``t`` plus, for every ready task whose expert team is still busy, that (task, busy team)
pair (the expert waits for it, so the policy learns to reserve it); the other pairs are
the candidates the rollout would score at ``t`` (:func:`~robosched.learning.coalition.
rollout.candidate_pairs`). Without ``wait`` (the default, and the shipped checkpoint's:
it validated better, see docs/studies/dbgm.md) the samples are the expert's start times and the
candidates the non-delay core's offers (the paper's set-up). For an expert pair (team
``i``, task ``j``) the target is the accumulated reward

    Q_ij = sum_{k < d_j} beta^k q,   q = exp(-(w_i - w_j) / w_i)

over the task's duration, ``beta = 0.01`` (the paper's discount; ``q`` is the paper's
immediate reward with the sign that rewards *less* excess payload, which is what its
Eq. 7 minimises). The loss is ``L = L_exp + lambda * L_non`` (the paper's lambda is 0.1;
the shipped checkpoint uses 3.0, which validated better):

    L_exp = |R_ij - Q_ij|                          over expert pairs (Eq. 15)
    L_non = |R_kl - min(R_kl, Q* - z)|             over non-expert pairs (Eq. 16)

with ``Q*`` the smallest expert target at that decision time and the margin ``z``;
Adam (the paper's ADMM adds nothing). Each epoch ends with greedy rollouts on held-out
experts; the checkpoint keeps the epoch with the best mean objective ratio to CP-SAT.

``dagger_rounds > 0`` then runs DAgger (:mod:`robosched.learning.coalition.dagger`):
each round rolls the best policy so far out on the training instances, has CP-SAT
complete some of the states it reached, adds those completions' samples (from the state
on) and trains on the union, from the best weights; the validation rule stays the same.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from robosched.learning import checkpoint_io, expert_cache, imitation
from robosched.learning.coalition.experts import CoalitionExpert
from robosched.learning.coalition.network import HIDDEN, DBGMNet, collate
from robosched.learning.coalition.objectives import coverage
from robosched.learning.coalition.state import Decision, Static
from robosched.learning.settings import MAX_HIDDEN
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.schedule import Schedule

CHECKPOINT_FORMAT = "robosched-coalition-dbgm"
CHECKPOINT_VERSION = 2  # 2: the objective among the team features, ``extra.objectives`` recorded


@dataclass
class TrainSettings:
    epochs: int = 30
    lr: float = 1e-3
    batch_size: int = 32
    hidden: int = HIDDEN
    lam: float = 0.1  # the paper's lambda between the two losses
    beta: float = 0.01  # the paper's discount
    margin: float = 0.5  # z of Eq. 16
    seed: int = 0
    val_fraction: float = 0.1
    context: bool = True  # see DBGMNet
    ce_weight: float = 0.0  # weight of an added cross-entropy on the expert's choice (0: the paper's loss)
    matching: str = "greedy"
    subteams: str = "needed"
    teacher: str = "expert"  # "core": the expert re-timed through the event core (see retimed; wait=False only)
    wait: bool = False  # True: busy teams compete and a policy may wait (see rollout); False: non-delay, the paper's
    both: bool = False  # with wait: each expert also gives its non-delay samples (a waiting network rolls out both ways)
    dagger_rounds: int = 0  # rounds of DAgger after imitation (see robosched.learning.coalition.dagger)
    dagger_states: int = 4  # decision times labelled per training instance and round
    dagger_epochs: int = 15  # epochs per round, from the best weights so far
    dagger_expert_time: float = 1.0  # CP-SAT deterministic time per label
    workers: int = 2  # processes labelling DAgger states
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class Sample:
    decision: Decision
    expert: np.ndarray  # (P,) bool
    target: np.ndarray  # (P,) Q for expert pairs, 0 elsewhere


def expert_target(static: Static, tid: str, team: tuple[str, ...], beta: float) -> float:
    w_team = sum(static.payload[r] for r in team)
    w_task = static.need[tid][1]
    q = math.exp(-(w_team - w_task) / max(1, w_team))
    d = max(1, static.duration[tid])
    return q * (1 - beta**d) / (1 - beta)


def retimed(problem: CoalitionProblem, schedule: Schedule) -> Schedule:
    """The expert's choices replayed through the event core the rollout uses: at each
    event, the offered (task, team) of the expert with the earliest expert start (else
    the earliest-starting expert task with the least excess). Its decision times are the
    rollout's own (no idle robot next to a startable task), which CP-SAT's are not."""
    from robosched.analysis.coalition import team_for
    from robosched.heuristics.coalition_list import Option, run

    rank = {a.task: (a.start, i) for i, a in enumerate(schedule.assignments)}
    team = {a.task: team_for(problem, a.task, tuple(dict.fromkeys(a.robots))) for a in schedule.assignments}

    def follow(opts: list[Option]) -> Option:
        same = [o for o in opts if o.team == team[o.task]]
        if same:
            return min(same, key=lambda o: rank[o.task])
        return min(opts, key=lambda o: (rank[o.task], o.excess))

    out = run(problem, follow, name="expert replay")
    return out.schedule if out.schedule is not None else schedule


def left_shifted(
    problem: CoalitionProblem, schedule: Schedule, fixed: dict[str, int] | None = None, release: int = 0
) -> Schedule:
    """The expert with every task as early as its teams' orders and precedence allow
    (never later, so never worse): then a task whose team and predecessors are all free at
    an event starts there, which is what a waiting policy can imitate exactly. ``fixed``
    tasks keep their starts and the others start at ``release`` or later (a DAgger
    state's prefix, which the policy chose)."""
    from robosched.analysis.coalition import left_shift, make_schedule, team_for

    rows = schedule.assignments
    teams = {a.task: team_for(problem, a.task, tuple(dict.fromkeys(a.robots))) or tuple(a.robots) for a in rows}
    starts = left_shift(problem, teams, {a.task: float(a.start) for a in rows}, fixed=fixed, release=release)
    return make_schedule(problem, teams, starts)


def decompose(
    problem: CoalitionProblem, schedule: Schedule, s: TrainSettings, *, prefix: dict[str, int] | None = None,
    since: int = 0,
) -> list[Sample]:
    """The expert's decision times as training samples (see the module docstring).

    ``prefix``/``since`` (DAgger): the rows of ``prefix`` were chosen by the policy, not
    the expert; they keep their starts and only the decision times from ``since`` on, where
    the expert's completion takes over, become samples."""
    from robosched.analysis.coalition import team_for
    from robosched.learning.coalition.rollout import candidate_pairs

    if s.wait:
        schedule = left_shifted(problem, schedule, prefix, since)
    elif s.teacher == "core":
        schedule = retimed(problem, schedule)

    static = Static(problem)
    rows = list(schedule.assignments)
    teams = [team_for(problem, a.task, tuple(dict.fromkeys(a.robots))) or tuple(a.robots) for a in rows]
    if s.wait:  # every event: a start, or an end after which the expert may have waited
        events = sorted({float(a.start) for a in rows} | {float(a.end) for a in rows})
        times = [(t, [i for i, a in enumerate(rows) if a.start == t]) for t in events]
    else:
        times = expert_cache.decision_times([a.start for a in rows])
    out: list[Sample] = []
    for t, idx in times:
        if t < since:
            continue
        before = [i for i, a in enumerate(rows) if a.start < t]
        started = {rows[i].task: float(rows[i].start) for i in before}
        finish = {rows[i].task: float(rows[i].end) for i in before}
        free_at: dict[str, float] = {}
        for i in before:
            for r in rows[i].robots:
                free_at[r] = max(free_at.get(r, 0.0), float(rows[i].end))
        offered = static.offered(t, started, finish, free_at)
        if not offered:  # the core asks the policy nothing at this event
            continue
        pairs = candidate_pairs(static, t, offered, s.subteams, s.wait, started, finish, free_at)
        chosen = [(rows[i].task, teams[i]) for i in idx]
        if s.wait:  # a ready task whose expert team is busy, or taken by a start at t, waits for it
            waiting = set(static.reservable(t, started, finish, free_at)) | set(offered)
            chosen += [
                (a.task, teams[i]) for i, a in enumerate(rows) if a.start > t and (a.task, teams[i]) in waiting
            ]
        if not chosen:
            continue
        pairs += [p for p in chosen if p not in pairs]
        dec = static.decision(t, started, finish, free_at, pairs)
        expert = np.zeros(len(pairs), dtype=bool)
        target = np.zeros(len(pairs), dtype=np.float32)
        pos = {p: k for k, p in enumerate(pairs)}
        for p in chosen:
            expert[pos[p]] = True
            target[pos[p]] = expert_target(static, p[0], p[1], s.beta)
        out.append(Sample(dec, expert, target))
    return out


def both_ways(problem: CoalitionProblem, schedule: Schedule, s: TrainSettings, **kw: Any) -> list[Sample]:
    """:func:`decompose`, and with ``s.both`` (and ``s.wait``) the non-delay samples too."""
    out = decompose(problem, schedule, s, **kw)
    if s.wait and s.both:
        out += decompose(problem, schedule, replace(s, wait=False), **kw)
    return out


def imitation_loss(r: torch.Tensor, samples: Sequence[Sample], s: TrainSettings) -> tuple[torch.Tensor, float, float]:
    """Mean over decision times of ``L_exp + lambda * L_non``; also both parts."""
    expert = torch.from_numpy(np.concatenate([x.expert for x in samples]))
    target = torch.from_numpy(np.concatenate([x.target for x in samples]))
    counts = [len(x.expert) for x in samples]
    state_of = torch.from_numpy(np.repeat(np.arange(len(samples)), counts))
    n = len(samples)
    n_exp = torch.from_numpy(np.array([max(1, x.expert.sum()) for x in samples], dtype=np.float32))
    n_non = torch.from_numpy(np.array([max(1, (~x.expert).sum()) for x in samples], dtype=np.float32))
    q_star = torch.from_numpy(
        np.array([x.target[x.expert].min() if x.expert.any() else 0.0 for x in samples], dtype=np.float32)
    )
    l_exp_each = (r - target).abs() * expert
    l_non_each = torch.relu(r - (q_star - s.margin)[state_of]) * ~expert
    l_exp = torch.zeros(n).index_add_(0, state_of, l_exp_each) / n_exp
    l_non = torch.zeros(n).index_add_(0, state_of, l_non_each) / n_non
    loss = (l_exp + s.lam * l_non).mean()
    if s.ce_weight > 0:
        r_max = torch.full((n,), -1e30).scatter_reduce(0, state_of, r.detach(), reduce="amax", include_self=True)
        ex = torch.exp(r - r_max[state_of])
        log_z = torch.log(torch.zeros(n).index_add_(0, state_of, ex)) + r_max
        nll = torch.zeros(n).index_add_(0, state_of, (log_z[state_of] - r) * expert) / n_exp
        loss = loss + s.ce_weight * nll.mean()
    return loss, float(l_exp.mean().detach()), float(l_non.mean().detach())


def evaluate(model: DBGMNet, experts: Sequence[CoalitionExpert], s: TrainSettings) -> dict[str, float]:
    """Greedy rollouts on ``experts``' problems (a waiting network's best of waiting and
    non-delay, as :func:`~robosched.learning.coalition.policy.rollout_plan` uses it):
    objective / CP-SAT objective, share within 5%, and each objective's mean."""
    from robosched.analysis.coalition import objective_value
    from robosched.learning.coalition.rollout import rollout

    model.eval()
    ratios = []
    by_objective: dict[str, list[float]] = {}
    modes = (True, False) if model.waits else (False,)  # a waiting network is used in both modes
    for e in experts:
        ratio = float("inf")
        for wait in modes:
            out, _ = rollout(e.problem, model, matching=s.matching, subteams=s.subteams, wait=wait)
            if out.schedule is not None:
                ratio = min(ratio, objective_value(e.problem, out.schedule) / max(1e-9, e.objective))
        ratios.append(ratio)
        by_objective.setdefault(e.problem.objective, []).append(ratio)
    model.train()
    arr = np.asarray(ratios)
    row = {
        "val_ratio": float(arr.mean()) if len(arr) else float("nan"),
        "val_within5": float((arr <= 1.05 + 1e-9).mean()) if len(arr) else float("nan"),
    }
    if len(by_objective) > 1:  # a mixed validation set: each objective's mean too
        row.update({f"val_ratio_{k}": float(np.mean(v)) for k, v in sorted(by_objective.items())})
    return row


def save(path: str | os.PathLike[str], model: DBGMNet, s: TrainSettings, history: list[dict]) -> None:
    checkpoint_io.save_checkpoint(path, CHECKPOINT_FORMAT, CHECKPOINT_VERSION, model.state_dict(), asdict(s), history)


def load_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    return checkpoint_io.load_checkpoint(path, CHECKPOINT_FORMAT, "coalition DBGM")


def model_from_checkpoint(data: dict[str, Any]) -> DBGMNet:
    from robosched.errors import InputError
    from robosched.learning.coalition.state import TASK_FEATURES, TEAM_FEATURES

    dims = (checkpoint_io.weight_shape(data, "gat1.W.weight")[1], checkpoint_io.weight_shape(data, "phi.weight")[1])
    if dims != (TASK_FEATURES, TEAM_FEATURES):
        raise InputError(
            "checkpoint",
            f"trained with {dims[0]} task / {dims[1]} team features, this robosched builds "
            f"{TASK_FEATURES} / {TEAM_FEATURES}: retrain it (robosched train coalition)",
        )
    settings = data["settings"]
    hidden = checkpoint_io.checked_setting(data, "hidden", None, MAX_HIDDEN)
    context, waits = bool(settings.get("context", False)), bool(settings.get("wait", False))
    return checkpoint_io.build_checked(lambda: DBGMNet(hidden=hidden, context=context, waits=waits), data["state_dict"])


#: an epoch's loss parts and validation figures, for its progress line and the curve
FIGURES = imitation.EpochFigures(
    (("l_exp", "L_exp"), ("l_non", "L_non")),
    (("val_ratio", "objective/CP-SAT", ".4f", "objective / CP-SAT"), ("val_within5", "within 5%", ".2f", "share within 5%")),
    seconds=".1f",
)


def train(
    experts: Sequence[CoalitionExpert],
    out: str | os.PathLike[str],
    settings: TrainSettings | None = None,
    *,
    show_progress: bool = True,
) -> tuple[DBGMNet, list[dict]]:
    """Train on ``experts``; the best epoch's checkpoint at ``out``, the curve PNG beside it."""
    s = settings or TrainSettings()
    rng, val, fit_on = imitation.begin(experts, s)
    samples: list[Sample] = []
    for e in fit_on:
        samples += both_ways(e.problem, e.schedule, s)
    if not samples:
        raise ValueError("the experts give no decision time to learn from")
    model = DBGMNet(hidden=s.hidden, context=s.context, waits=s.wait)
    curve = Path(out).with_suffix(".png")
    s.extra = {**s.extra, "train_instances": len(fit_on), "val_instances": len(val), "train_states": len(samples),
               "objectives": coverage(e.problem for e in experts)}

    def step(chunk: list[Sample]) -> tuple[torch.Tensor, dict[str, float]]:
        r = model(collate([x.decision for x in chunk]))
        loss, l_exp, l_non = imitation_loss(r, chunk, s)
        return loss, {"loss": float(loss.detach()), "l_exp": l_exp, "l_non": l_non}

    def better(row: dict, best: dict) -> bool:
        if not val:
            return True
        return (row["val_ratio"], -row["val_within5"]) < (best["val_ratio"], -best["val_within5"])

    def save_now(history: list[dict]) -> None:
        s.extra = {**s.extra, "best_epoch": history[-1]["epoch"]}
        save(out, model, s, history)

    spec = imitation.LoopSpec(
        step=step,
        validate=(lambda: evaluate(model, val, s)) if val else (lambda: {"val_ratio": float("nan"), "val_within5": float("nan")}),
        better=better,
        save=save_now,
        describe=FIGURES.describe,
        curve=lambda h: FIGURES.draw(curve, h),
    )
    history, best_row = imitation.imitate(
        samples, model, spec, s, rng=rng, show_progress=show_progress, label="training dbgm"
    )
    if s.dagger_rounds > 0:
        from robosched.learning.coalition import dagger

        def samples_of(state: dagger.State, completion: Schedule) -> list[Sample]:
            prefix = {t: st for t, (_, st) in state.frozen.items()}
            return both_ways(state.problem, completion, s, prefix=prefix, since=state.time)

        history, best_row = imitation.run_dagger(
            samples, model, spec, s, kind=dagger, on=fit_on, samples_of=samples_of,
            best_weights=lambda: load_checkpoint(out)["state_dict"], rng=rng, history=history, best=best_row,
            show_progress=show_progress,
        )
    checkpoint_io.keep_best(out, CHECKPOINT_FORMAT, "coalition DBGM", model, history)  # the caller gets the best epoch
    model.eval()
    return model, history
