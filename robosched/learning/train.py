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

Deterministic per seed: one torch thread, seeded initialisation and shuffling, experts
from the deterministic cache of :mod:`robosched.learning.experts`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from robosched.learning.experts import Expert, Sample, decompose
from robosched.learning.model import RoboGNN, collate
from robosched.learning.rollout import greedy_rollout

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
    extra: dict[str, Any] = field(default_factory=dict)


def imitation_loss(
    q: torch.Tensor, counts: Sequence[int], experts: Sequence[int], returns: torch.Tensor, s: TrainSettings
) -> tuple[torch.Tensor, float, float]:
    """Mean over states of ``L_ex + alt_weight * L_alt``; also the two parts (floats)."""
    offs = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    ex_idx = torch.from_numpy(offs + np.asarray(experts, dtype=np.int64))
    q_ex = q[ex_idx]
    l_ex = (q_ex - returns) ** 2
    state_of = torch.from_numpy(np.repeat(np.arange(len(counts)), counts))
    is_alt = torch.ones_like(q, dtype=torch.bool)
    is_alt[ex_idx] = False
    target = (returns - s.q_o)[state_of]
    over = torch.relu(q - target) ** 2 * is_alt  # (Q - min(Q, R - q_o))^2
    n_alt = torch.as_tensor(np.maximum(np.asarray(counts) - 1, 1), dtype=q.dtype)
    l_alt = torch.zeros(len(counts), dtype=q.dtype).index_add_(0, state_of, over) / n_alt
    loss = (l_ex + s.alt_weight * l_alt).mean()
    return loss, float(l_ex.mean().detach()), float(l_alt.mean().detach())


def evaluate(model: RoboGNN, experts: Sequence[Expert]) -> dict[str, float]:
    """Greedy rollouts on ``experts``' problems: solved share, makespan / expert makespan."""
    solved, ratios, seconds = 0, [], []
    for e in experts:
        out = greedy_rollout(e.problem, model)
        seconds.append(out.seconds)
        if out.schedule is not None:
            solved += 1
            ratios.append(out.makespan / e.makespan if e.makespan > 0 else 1.0)
    return {
        "val_solved": solved / max(1, len(experts)),
        "val_ratio": float(np.mean(ratios)) if ratios else float("nan"),
        "val_seconds": float(np.mean(seconds)) if seconds else 0.0,
    }


def save_checkpoint(path: str | os.PathLike[str], model: RoboGNN, settings: TrainSettings, history: list[dict]) -> None:
    """Write the checkpoint atomically: state_dict + plain settings and history."""
    from robosched import __version__

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "robosched_version": __version__,
        "state_dict": {k: v.detach().clone() for k, v in model.state_dict().items()},
        "settings": asdict(settings),
        "history": history,
    }
    _atomic_save(payload, p)


def _atomic_save(payload: dict[str, Any], path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def write_curve(path: str | os.PathLike[str], history: list[dict]) -> None:
    """Training curve: loss per epoch, and the validation solved share and makespan ratio."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = [h["epoch"] for h in history]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    axes[0].plot(ep, [h["loss"] for h in history], marker="o", label="loss")
    axes[0].plot(ep, [h["l_ex"] for h in history], marker=".", label="L_ex")
    axes[0].plot(ep, [h["l_alt"] for h in history], marker=".", label="L_alt")
    axes[0].set_yscale("log")
    axes[0].set_xlabel("epoch")
    axes[0].legend()
    axes[0].set_title("imitation loss")
    axes[1].plot(ep, [h["val_solved"] for h in history], marker="o", label="solved share")
    axes[1].plot(ep, [h["val_ratio"] for h in history], marker="s", label="makespan / expert")
    axes[1].set_xlabel("epoch")
    axes[1].legend()
    axes[1].set_title("validation rollouts")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def train(
    experts: Sequence[Expert],
    out: str | os.PathLike[str],
    settings: TrainSettings | None = None,
    *,
    show_progress: bool = True,
    curve: str | os.PathLike[str] | None = None,
) -> tuple[RoboGNN, list[dict]]:
    """Train on ``experts``; write the best checkpoint to ``out`` and the curve PNG."""
    s = settings or TrainSettings()
    if not experts:
        raise ValueError("no expert schedules to train on")
    torch.manual_seed(s.seed)
    torch.set_num_threads(1)
    rng = np.random.default_rng(s.seed)
    order = rng.permutation(len(experts))
    n_val = round(s.val_fraction * len(experts)) if len(experts) >= 10 else 0
    val = [experts[i] for i in order[:n_val]]
    fit = [experts[i] for i in order[n_val:]]
    samples: list[Sample] = []
    for e in fit:
        samples += [x for x in decompose(e.problem, e.schedule, s.gamma) if len(x.graph.pairs) > 1]
    if not samples:
        raise ValueError("the experts give no state with a choice to learn from")
    model = RoboGNN(hidden=s.hidden, heads=s.heads, layers=s.layers)
    opt = torch.optim.Adam(model.parameters(), lr=s.lr)
    history: list[dict] = []
    best_key: tuple[float, float] | None = None
    curve = curve if curve is not None else Path(out).with_suffix(".png")

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    progress = Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
        TextColumn("{task.fields[info]}"), disable=not show_progress,
    )
    n_batches = (len(samples) + s.batch_size - 1) // s.batch_size
    with progress:
        bar = progress.add_task("training", total=s.epochs * n_batches, info="")
        for epoch in range(1, s.epochs + 1):
            t0 = time.perf_counter()
            perm = rng.permutation(len(samples))
            tot, tot_ex, tot_alt = 0.0, 0.0, 0.0
            model.train()
            for b in range(n_batches):
                chunk = [samples[i] for i in perm[b * s.batch_size : (b + 1) * s.batch_size]]
                batch = collate([x.graph for x in chunk])
                q = model(batch)
                returns = torch.tensor([x.ret for x in chunk], dtype=torch.float32)
                loss, l_ex, l_alt = imitation_loss(q, batch.state_actions, [x.expert for x in chunk], returns, s)
                l2 = sum((p**2).sum() for p in model.parameters())
                total = loss + s.l2 * l2
                opt.zero_grad()
                total.backward()
                opt.step()
                tot += float(loss.detach()) * len(chunk)
                tot_ex += l_ex * len(chunk)
                tot_alt += l_alt * len(chunk)
                progress.advance(bar)
            row = {
                "epoch": epoch,
                "loss": tot / len(samples),
                "l_ex": tot_ex / len(samples),
                "l_alt": tot_alt / len(samples),
                "seconds": time.perf_counter() - t0,
            }
            row.update(evaluate(model, val) if val else {"val_solved": float("nan"), "val_ratio": float("nan")})
            history.append(row)
            progress.update(
                bar, info=f"epoch {epoch} loss {row['loss']:.3g} val solved {row['val_solved']:.2f} "
                f"ratio {row['val_ratio']:.3f}",
            )
            if show_progress:
                progress.console.print(
                    f"epoch {epoch}: loss {row['loss']:.4g} (L_ex {row['l_ex']:.4g}, L_alt {row['l_alt']:.4g}), "
                    f"validation solved {row['val_solved']:.3f}, makespan/expert {row['val_ratio']:.3f}, "
                    f"{row['seconds']:.0f} s"
                )
            key = (row["val_solved"], -row["val_ratio"]) if val else (float(epoch), 0.0)
            if best_key is None or not (key <= best_key):
                best_key = key
                s.extra = {
                    **s.extra, "best_epoch": epoch, "train_states": len(samples),
                    "train_instances": len(fit), "val_instances": len(val),
                }
                save_checkpoint(out, model, s, history)
            write_curve(curve, history)
    # the file holds the best epoch's weights; reload them so the caller gets that model
    best = load_checkpoint(out)
    model.load_state_dict(best["state_dict"])
    best["history"] = history
    _atomic_save(best, Path(out))  # keep the best weights, with the full history
    return model, history


def load_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a checkpoint safely (``weights_only=True``) and check its format."""
    data = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(data, dict) or data.get("format") != CHECKPOINT_FORMAT:
        from robosched.errors import InputError

        raise InputError("checkpoint", f"{path} is not a robosched temporal GNN checkpoint")
    return data


def model_from_checkpoint(data: dict[str, Any]) -> RoboGNN:
    """The network of a checkpoint; refuses one built for other node features."""
    from robosched.errors import InputError
    from robosched.learning.graphs import NODE_FEATURES

    s = data["settings"]
    node_dim = int(data["state_dict"]["layers.0.W.weight"].shape[1])
    if node_dim != NODE_FEATURES:
        raise InputError(
            "checkpoint",
            f"trained with {node_dim} node features, this robosched builds {NODE_FEATURES}: retrain it",
        )
    model = RoboGNN(hidden=s["hidden"], heads=s["heads"], layers=s["layers"])
    model.load_state_dict(data["state_dict"])
    model.eval()
    return model
