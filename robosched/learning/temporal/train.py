"""Imitation training of RoboGNN on expert schedules (the paper's L_ex + L_alt, plus L2).

For a state with expert action ``u*`` and discounted return ``R``:

    L_ex  = (Q(s, u*) - R)^2
    L_alt = (1 / N_alt) * sum_{u != u*} (Q(s, u) - min(Q(s, u), R - q_o))^2

and the loss is ``L_ex + alt_weight * L_alt + l2 * ||theta||^2`` with the paper's
``q_o = 5`` and ``alt_weight = 0.9`` (DESIGN.md); Adam with lr 1e-4. Only valid
alternatives count (the rollout never offers the others).

Why a validation rollout each epoch: the imitation loss says little about what matters,
the share of instances the greedy policy completes and its makespan; 10% of the experts
are held out and rolled out after every epoch, and the checkpoint kept is the best on
them (solved share first, then mean makespan relative to the expert).

``dagger_rounds > 0`` then runs DAgger (:mod:`robosched.learning.temporal.dagger`): each round
rolls the best network so far out on the training instances (and on ``dagger_problems``,
larger ones with no expert trajectory), has CP-SAT complete some of the partial schedules
it built, adds the completions' state-action pairs, and trains on the union from the
best weights. ``val_extra`` experts (e.g. medium instances) join the validation rollouts,
so the checkpoint kept is the best on the sizes DAgger trains on too.

Deterministic per seed: one torch thread, seeded initialisation and shuffling, experts
from the deterministic cache of :mod:`robosched.learning.temporal.experts`. The loops, the
checkpoint format and the curve are the shared ones of :mod:`robosched.learning.imitation`,
:mod:`robosched.learning.checkpoint_io` and :mod:`robosched.learning.training_curve`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from robosched.learning import checkpoint_io, imitation
from robosched.learning.settings import MAX_HEADS, MAX_HIDDEN, MAX_LAYERS
from robosched.learning.temporal.experts import Expert, Sample, decompose
from robosched.learning.temporal.network import RoboGNN, collate
from robosched.learning.temporal.rollout import greedy_rollout
from robosched.problems.temporal import TemporalProblem

CHECKPOINT_FORMAT = "robosched-temporal-gnn"
CHECKPOINT_VERSION = 1


@dataclass
class TrainSettings:
    epochs: int = 30
    lr: float = 1e-4
    l2: float = 1e-5
    q_o: float = 5.0
    alt_weight: float = 0.9
    gamma: float = 0.99
    batch_size: int = 8
    hidden: int = 64
    heads: int = 8
    layers: int = 3
    seed: int = 0
    val_fraction: float = 0.1
    dagger_rounds: int = 0  # rounds of DAgger after imitation (robosched.learning.temporal.dagger)
    dagger_states: int = 4  # partial schedules labelled per instance and round
    dagger_epochs: int = 10  # epochs per round, from the best weights so far
    dagger_expert_time: float = 1.0  # CP-SAT deterministic seconds per label
    workers: int = 2  # processes labelling DAgger states
    dagger_steps: int = 0  # samples kept after each labelled state (0: the whole completion)
    choice_weight: float = 0.0  # weight of choice_loss (0: the paper's loss alone)
    equivalent_labels: bool = False  # same-start expert pairs are no alternatives (Sample.equivalent)
    extra: dict[str, Any] = field(default_factory=dict)


def _offsets(counts: Sequence[int]) -> np.ndarray:
    """The flattened row of each state's first pair."""
    return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)


def _expert_rows(counts: Sequence[int], experts: Sequence[int]) -> tuple[torch.Tensor, torch.Tensor]:
    """The flattened row of each state's expert pair, and the state of every row."""
    ex_idx = torch.from_numpy(_offsets(counts) + np.asarray(experts, dtype=np.int64))
    return ex_idx, torch.from_numpy(np.repeat(np.arange(len(counts)), counts))


def _tie_rows(counts: Sequence[int], ties: Sequence[Sequence[int]] | None) -> tuple[torch.Tensor, torch.Tensor]:
    """Flattened rows of the pairs equivalent to the experts' and the state of each."""
    offs = _offsets(counts)
    rows = [offs[k] + np.asarray(t, dtype=np.int64) for k, t in enumerate(ties or ()) if len(t)]
    states = [np.full(len(t), k) for k, t in enumerate(ties or ()) if len(t)]
    if not rows:
        return torch.zeros(0, dtype=torch.long), torch.zeros(0, dtype=torch.long)
    return torch.from_numpy(np.concatenate(rows)), torch.from_numpy(np.concatenate(states))


def imitation_loss(
    q: torch.Tensor, counts: Sequence[int], experts: Sequence[int], returns: torch.Tensor, s: TrainSettings,
    ties: Sequence[Sequence[int]] | None = None,
) -> tuple[torch.Tensor, float, float]:
    """Mean over states of ``L_ex + alt_weight * L_alt``; also the two parts (floats).
    ``ties``: per state, the pairs equivalent to the expert's (see
    :attr:`~robosched.learning.temporal.experts.Sample.equivalent`), which are no alternatives."""
    ex_idx, state_of = _expert_rows(counts, experts)
    q_ex = q[ex_idx]
    l_ex = (q_ex - returns) ** 2
    is_alt = torch.ones_like(q, dtype=torch.bool)
    is_alt[ex_idx] = False
    is_alt[_tie_rows(counts, ties)[0]] = False
    target = (returns - s.q_o)[state_of]
    over = torch.relu(q - target) ** 2 * is_alt  # (Q - min(Q, R - q_o))^2
    n_alt = torch.as_tensor(np.maximum(np.asarray(counts) - 1, 1), dtype=q.dtype)
    l_alt = torch.zeros(len(counts), dtype=q.dtype).index_add_(0, state_of, over) / n_alt
    loss = (l_ex + s.alt_weight * l_alt).mean()
    return loss, float(l_ex.mean().detach()), float(l_alt.mean().detach())


def choice_loss(
    q: torch.Tensor, counts: Sequence[int], experts: Sequence[int], ties: Sequence[Sequence[int]] | None = None
) -> torch.Tensor:
    """Mean over states of the cross-entropy of the expert's pair under a softmax of Q over
    the state's valid pairs: ``logsumexp_u Q(s, u) - Q(s, u*)``; with ``ties``, of the
    expert's set of equivalent pairs: ``logsumexp_u Q(s, u) - logsumexp_{u in ties} Q(s, u)``.

    Why next to the paper's loss: the greedy policy only ever uses Q's *ranking*, and
    L_ex + L_alt fit values first. L_ex regresses one pair's Q on a noisy return, and
    L_alt only pushes the others below ``R - q_o``. A wrong pair left within the margin
    costs the loss nothing but can still win the argmax. The cross-entropy is zero only
    when the expert's pair is ranked first with room to spare."""
    ex_idx, state_of = _expert_rows(counts, experts)
    top = torch.full((len(counts),), -torch.inf, dtype=q.dtype).scatter_reduce(
        0, state_of, q.detach(), reduce="amax", include_self=True
    )
    e = torch.exp(q - top[state_of])
    z = torch.zeros(len(counts), dtype=q.dtype).index_add_(0, state_of, e)
    # the probability mass of the expert's set: its own row, or its equivalent rows
    rows, of = _tie_rows(counts, ties)
    has_ties = torch.zeros(len(counts), dtype=torch.bool)
    has_ties[of] = True
    mass = torch.where(has_ties, torch.zeros(len(counts), dtype=q.dtype).index_add_(0, of, e[rows]), e[ex_idx])
    return (torch.log(z) - torch.log(mass.clamp_min(1e-30))).mean()


def evaluate(model: RoboGNN, experts: Sequence[Expert]) -> dict[str, float]:
    """Greedy rollouts on ``experts``' problems: solved share, makespan / expert makespan."""
    return evaluate_against(model, [(e.problem, e.makespan) for e in experts])


def evaluate_against(model: RoboGNN, cases: Sequence[tuple[TemporalProblem, float]]) -> dict[str, float]:
    """Greedy rollouts on ``(problem, reference makespan)`` cases: solved share, mean
    makespan / reference over the solved ones, mean seconds (the validation figures of
    imitation and of distillation)."""
    solved, ratios, seconds = 0, [], []
    for problem, reference in cases:
        out = greedy_rollout(problem, model)
        seconds.append(out.seconds)
        if out.schedule is not None:
            solved += 1
            ratios.append(out.makespan / reference if reference > 0 else 1.0)
    return {
        "val_solved": solved / max(1, len(cases)),
        "val_ratio": float(np.mean(ratios)) if ratios else float("nan"),
        "val_seconds": float(np.mean(seconds)) if seconds else 0.0,
    }


def save_checkpoint(path: str | os.PathLike[str], model: RoboGNN, settings: Any, history: list[dict]) -> None:
    """Write the checkpoint atomically: state_dict + plain settings (a settings dataclass:
    :class:`TrainSettings`, or the distillation's) and history."""
    checkpoint_io.save_checkpoint(path, CHECKPOINT_FORMAT, CHECKPOINT_VERSION, model.state_dict(), asdict(settings), history)


#: an epoch's loss parts and validation figures, for its progress line and the curve
FIGURES = imitation.EpochFigures(
    (("l_ex", "L_ex"), ("l_alt", "L_alt")),
    (("val_solved", "solved", ".3f", "solved share"), ("val_ratio", "makespan/expert", ".3f", "makespan / expert")),
)


def write_curve(path: str | os.PathLike[str], history: list[dict]) -> None:
    """Training curve: loss per epoch, and the validation solved share and makespan ratio."""
    FIGURES.draw(path, history)


def train(
    experts: Sequence[Expert],
    out: str | os.PathLike[str],
    settings: TrainSettings | None = None,
    *,
    show_progress: bool = True,
    dagger_problems: Sequence[TemporalProblem] = (),
    val_extra: Sequence[Expert] = (),
) -> tuple[RoboGNN, list[dict]]:
    """Train on ``experts`` (then DAgger, see the module docstring); write the best
    checkpoint to ``out`` and the curve PNG beside it."""
    s = settings or TrainSettings()
    rng, val, fit = imitation.begin(experts, s)
    val += list(val_extra)
    samples: list[Sample] = []
    for e in fit:
        samples += [x for x in decompose(e.problem, e.schedule, s.gamma) if len(x.graph.pairs) > 1]
    if not samples:
        raise ValueError("the experts give no state with a choice to learn from")
    model = RoboGNN(hidden=s.hidden, heads=s.heads, layers=s.layers)
    curve = Path(out).with_suffix(".png")

    def step(chunk: list[Sample]) -> tuple[torch.Tensor, dict[str, float]]:
        batch = collate([x.graph for x in chunk])
        q = model(batch)
        returns = torch.tensor([x.ret for x in chunk], dtype=torch.float32)
        experts = [x.expert for x in chunk]
        ties = [x.equivalent for x in chunk] if s.equivalent_labels else None
        loss, l_ex, l_alt = imitation_loss(q, batch.state_actions, experts, returns, s, ties)
        parts = {"l_ex": l_ex, "l_alt": l_alt}
        if s.choice_weight > 0:
            l_choice = choice_loss(q, batch.state_actions, experts, ties)
            loss = loss + s.choice_weight * l_choice
            parts["l_choice"] = float(l_choice.detach())
        l2 = sum((p**2).sum() for p in model.parameters())
        return loss + s.l2 * l2, {"loss": float(loss.detach()), **parts}

    def key(row: dict) -> tuple[float, float]:
        return (row["val_solved"], -row["val_ratio"]) if val else (float(row["epoch"]), 0.0)

    def save_now(history: list[dict]) -> None:
        s.extra = {
            **s.extra, "best_epoch": history[-1]["epoch"], "train_states": len(samples),
            "train_instances": len(fit), "val_instances": len(val), "dagger_instances": len(dagger_problems),
        }
        save_checkpoint(out, model, s, history)

    spec = imitation.LoopSpec(
        step=step,
        validate=lambda: evaluate(model, val) if val else {"val_solved": float("nan"), "val_ratio": float("nan")},
        better=lambda row, best: not (key(row) <= key(best)),
        save=save_now,
        describe=FIGURES.describe,
        curve=lambda h: FIGURES.draw(curve, h),
    )
    history, best_row = imitation.imitate(samples, model, spec, s, rng=rng, show_progress=show_progress)
    if s.dagger_rounds > 0:
        from robosched.learning.temporal import dagger

        def samples_of(state: dagger.VisitedState, completion: Any) -> list[Sample]:
            return [
                x
                for x in decompose(state.problem, completion, s.gamma, prefix=state.prefix, strict=False,
                                   keep=s.dagger_steps or None)
                if len(x.graph.pairs) > 1
            ]

        history, best_row = imitation.run_dagger(
            samples, model, spec, s, kind=dagger, on=[e.problem for e in fit] + list(dagger_problems),
            samples_of=samples_of, best_weights=lambda: load_checkpoint(out)["state_dict"], rng=rng,
            history=history, best=best_row, show_progress=show_progress,
        )
    checkpoint_io.keep_best(out, CHECKPOINT_FORMAT, "temporal GNN", model, history)  # the caller gets the best epoch
    return model, history


def load_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a checkpoint safely (``weights_only=True``) and check its format."""
    return checkpoint_io.load_checkpoint(path, CHECKPOINT_FORMAT, "temporal GNN")


def model_from_checkpoint(data: dict[str, Any]) -> RoboGNN:
    """The network of a checkpoint; refuses one built for other node features."""
    from robosched.errors import InputError
    from robosched.learning.temporal.state import LEGACY_NODE_FEATURES, NODE_FEATURES

    node_dim = checkpoint_io.weight_shape(data, "layers.0.W.weight")[1]
    if node_dim not in (LEGACY_NODE_FEATURES, NODE_FEATURES):
        raise InputError(
            "checkpoint",
            f"trained with {node_dim} node features, this robosched builds {NODE_FEATURES}: retrain it",
        )
    hidden = checkpoint_io.checked_setting(data, "hidden", None, MAX_HIDDEN)
    heads = checkpoint_io.checked_setting(data, "heads", None, MAX_HEADS)
    layers = checkpoint_io.checked_setting(data, "layers", None, MAX_LAYERS)
    if hidden % heads:
        raise InputError("checkpoint", f"settings.hidden ({hidden}) is not a multiple of settings.heads ({heads})")
    model = checkpoint_io.build_checked(
        lambda: RoboGNN(node_dim=node_dim, hidden=hidden, heads=heads, layers=layers), data["state_dict"]
    )
    return model
