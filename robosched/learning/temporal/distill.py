"""Distil the temporal RoboGNN into a narrower network whose rollout is faster.

Why: a rollout scores every valid (task, robot) pair at every decision, and three
quarters of its time is the forward pass, whose dense products grow with the width
squared. A network of width 32 with 4 heads needs a quarter of the multiply-adds of the
shipped width-64, 8-head one, and its forward pass takes about half the time (see
docs/studies/temporal-distilled.md). Training that narrower
network by imitation of CP-SAT again would cost the experts and DAgger rounds of the
shipped one; distilling it from the shipped network needs no solver: the teacher labels
any state in milliseconds.

**Targets.** For each state, the teacher's Q value of every valid pair. The loss is the
cross-entropy of the student's softmax over the pairs against the teacher's (temperature
``temperature``), which is what ranks the pairs of a greedy or backtracking rollout, plus
a small squared error on the Q values themselves (``mse_weight``), so that the student's
values keep the teacher's scale. That scale matters: the sampled rollouts add Gumbel
noise of a fixed size to Q.

**States.** Round 0 rolls the teacher out on generated instances (greedily, and with
Gumbel noise for more varied states). Each later round rolls the current student out on
the same instances and has the teacher label the states the *student* reaches (DAgger,
with the teacher as the expert), so the student learns to recover from its own
mistakes. The checkpoint kept is the best epoch on validation rollouts: solved share
first, then the mean makespan relative to the teacher's greedy makespan on the same
instances.

Deterministic per seed (one torch thread, seeded instances, noise and shuffling) when
numpy's BLAS runs one thread too (``OMP_NUM_THREADS=1``): the teacher's labels are numpy
products, and more threads round them differently (checked: the first epoch's loss of
``robosched train temporal-distill`` equals the shipped checkpoint's only so). The
checkpoint has the format of :mod:`robosched.learning.temporal.train`, so every temporal method
reads it through ``-O checkpoint=...``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from robosched.learning import checkpoint_io, imitation
from robosched.learning.temporal import train
from robosched.learning.temporal.network import FastScorer, RoboGNN, collate
from robosched.learning.temporal.rollout import greedy_rollout
from robosched.learning.temporal.state import ScheduleState, StateGraph
from robosched.problems.temporal import TemporalProblem


@dataclass
class DistillSettings:
    """The student's shape and how it is trained (stored in the checkpoint)."""

    hidden: int = 32
    heads: int = 4
    layers: int = 3
    rounds: int = 2  # rounds on the student's own states after the teacher's
    epochs: int = 6  # epochs per round
    lr: float = 1e-3
    batch_size: int = 16
    temperature: float = 1.0
    mse_weight: float = 0.02
    noise: float = 1.0  # Gumbel noise of the noisy collection rollouts
    noisy_rollouts: int = 1  # noisy rollouts per instance and round, besides the greedy one
    seed: int = 0
    teacher: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Labelled:
    """A state for the student and the teacher's Q of each of its pairs."""

    graph: StateGraph
    q: np.ndarray  # (pairs,) float32


def visit(
    problem: TemporalProblem, ranker: FastScorer, labeller: FastScorer, rng: np.random.Generator, noise: float
) -> list[Labelled]:
    """The states of one rollout of ``ranker`` (Gumbel ``noise`` on its Q; 0: greedy),
    each with ``labeller``'s Q values. The rollout stops at a dead end: the states before
    it are still states a policy reaches."""
    state = ScheduleState(problem)
    out: list[Labelled] = []
    if not state.consistent:
        return out
    while not state.done:
        mask = state.valid_mask()
        if not mask.any():
            break
        g = state.graph(mask)
        q_label = labeller(g).numpy().astype(np.float32)
        q = q_label if ranker is labeller else ranker(g).numpy()
        if len(g.pairs) > 1:
            out.append(Labelled(g, q_label))
        if noise > 0:
            q = q + noise * rng.gumbel(size=q.shape)
        t, r = (int(v) for v in g.pairs[int(np.argmax(q))])
        state.commit(t, r, in_place=True)
    return out


def collect(
    problems: Sequence[TemporalProblem], ranker: FastScorer, labeller: FastScorer, rng: np.random.Generator,
    s: DistillSettings,
) -> list[Labelled]:
    """One greedy and ``s.noisy_rollouts`` noisy rollouts of ``ranker`` per problem."""
    out: list[Labelled] = []
    with torch.inference_mode():
        for p in problems:
            out += visit(p, ranker, labeller, rng, 0.0)
            for _ in range(s.noisy_rollouts):
                out += visit(p, ranker, labeller, rng, s.noise)
    return out


def distill_loss(
    q: torch.Tensor, counts: Sequence[int], target: torch.Tensor, s: DistillSettings
) -> tuple[torch.Tensor, float, float]:
    """(loss, cross-entropy part, squared-error part) of one batch's Q values ``q``
    against the teacher's ``target``, both flattened over the states' pairs."""
    ce = q.new_zeros(())
    start = 0
    for c in counts:
        qs, qt = q[start : start + c], target[start : start + c]
        p_t = torch.softmax(qt / s.temperature, dim=0)
        ce = ce - (p_t * torch.log_softmax(qs / s.temperature, dim=0)).sum()
        start += c
    ce = ce / max(1, len(counts))
    mse = ((q - target) ** 2).mean()
    return ce + s.mse_weight * mse, float(ce.detach()), float(mse.detach())


def evaluate(model: RoboGNN, problems: Sequence[TemporalProblem], reference: Sequence[float | None]) -> dict[str, float]:
    """Greedy rollouts on the problems the teacher solves (``reference``: its greedy
    makespan, None where it dead-ends): solved share and mean makespan / teacher's."""
    cases = [(p, ref) for p, ref in zip(problems, reference, strict=True) if ref is not None]
    return train.evaluate_against(model, cases)


#: an epoch's loss parts and validation figures, for its progress line and the curve
FIGURES = imitation.EpochFigures(
    (("ce", "cross-entropy"), ("mse", "squared error")),
    (("val_solved", "solved", ".3f", "solved share"), ("val_ratio", "makespan/teacher", ".3f", "makespan / teacher")),
    title="validation rollouts (student)",
)


def distill(
    teacher: RoboGNN,
    problems: Sequence[TemporalProblem],
    val_problems: Sequence[TemporalProblem],
    out: str | os.PathLike[str],
    settings: DistillSettings | None = None,
    *,
    show_progress: bool = True,
) -> tuple[RoboGNN, list[dict]]:
    """Train a student of ``settings``' shape on the teacher's Q values (see the module
    docstring); write the best epoch's checkpoint to ``out`` and its curve to OUT.png."""
    s = settings or DistillSettings()
    if not problems:
        raise ValueError("no instances to distil on")
    rng = imitation.seed_everything(s.seed)
    teacher = teacher.eval()
    t_scorer = FastScorer(teacher)
    reference = []
    for p in val_problems:
        r = greedy_rollout(p, teacher)
        reference.append(r.makespan if r.schedule is not None else None)
    model = RoboGNN(node_dim=teacher.node_dim, hidden=s.hidden, heads=s.heads, layers=s.layers)
    model.q_scale = teacher.q_scale
    samples = collect(problems, t_scorer, t_scorer, rng, s)

    def step(chunk: list[Labelled]) -> tuple[torch.Tensor, dict[str, float]]:
        batch = collate([x.graph for x in chunk])
        q = model(batch)
        target = torch.from_numpy(np.concatenate([x.q for x in chunk]))
        loss, ce, mse = distill_loss(q, batch.state_actions, target, s)
        return loss, {"loss": float(loss.detach()), "ce": ce, "mse": mse}

    def key(row: dict) -> tuple[float, float]:
        return row["val_solved"], -row["val_ratio"]

    def save_now(history: list[dict]) -> None:
        s.extra = {**s.extra, "best_epoch": history[-1]["epoch"], "train_states": len(samples),
                   "train_instances": len(problems), "val_instances": len(val_problems)}
        train.save_checkpoint(out, model, s, history)

    spec = imitation.LoopSpec(
        step=step,
        validate=lambda: evaluate(model, val_problems, reference),
        better=lambda row, best: not (key(row) <= key(best)),
        save=save_now,
        describe=FIGURES.describe,
        curve=lambda h: FIGURES.draw(Path(out).with_suffix(".png"), h),
    )
    history: list[dict] = []
    best_row = None
    for round_ in range(s.rounds + 1):
        if round_:
            model.load_state_dict(train.load_checkpoint(out)["state_dict"])
            model.eval()
            added = collect(problems, FastScorer(model), t_scorer, rng, s)
            samples += added
            s.extra = {**s.extra, f"round_{round_}_states": len(added)}
            if show_progress:
                print(f"round {round_}: {len(added)} states the student reached, labelled by the teacher "
                      f"({len(samples)} in all)", flush=True)
        model.train()
        history, best_row = imitation.fit(
            samples, model.parameters(), spec, epochs=s.epochs, batch_size=s.batch_size, lr=s.lr, rng=rng,
            show_progress=show_progress, label=f"distillation round {round_}", history=history, best=best_row,
        )
    checkpoint_io.keep_best(out, train.CHECKPOINT_FORMAT, "temporal GNN", model, history)
    model.eval()
    return model, history

