"""The size-agnostic hop-scoring network (method ``hopnet``) and its checkpoint.

Input: a decision point's candidate hops, one feature row each (:mod:`.hop_features`),
as a ``(batch, hops, features)`` tensor with a padding mask; output: one score per hop.
Architecture: a shared MLP embeds every row; ``blocks`` attention blocks (multi-head
self-attention over the candidates, residual, layer norm, feed-forward) let each hop see
what it competes with; the score head reads the hop's embedding beside the mean of all
candidates' (the decision's context). Every weight is shared across hops, so nothing in
the network fixes how many jobs, machines, buffers or robots an instance has: no padding
beyond a batch's longest candidate list, and no cap.

Why attention over the candidates and not a graph of the whole shop: the candidates
already carry their job's, machine's and robot's state (the features are relative to the
instance), so one set layer gives each choice its competition at the cost of
``hops^2``, a few hundred at most per step; a message-passing pass over every operation
each step would cost ``operations`` per step, 2000 at 100x20, for every one of its 2000
steps. Checkpoints go through :mod:`robosched.learning.checkpoint_io`
(``weights_only=True`` on load, sizes checked before a layer is built).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from robosched.learning.transport.hop_features import N_FEATURES

FORMAT = "robosched-transport-hopnet"
VERSION = 1
DEFAULT_CHECKPOINT = Path(__file__).resolve().parent.parent / "checkpoints" / "transport_hopnet.pt"


class Block(nn.Module):
    """Self-attention over a decision's candidates, then a feed-forward layer (pre-norm)."""

    def __init__(self, hidden: int, heads: int) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(hidden)
        self.attn = nn.MultiheadAttention(hidden, heads, batch_first=True)
        self.norm2 = nn.LayerNorm(hidden)
        self.ff = nn.Sequential(nn.Linear(hidden, 2 * hidden), nn.ReLU(), nn.Linear(2 * hidden, hidden))

    def forward(self, h: torch.Tensor, pad: torch.Tensor | None) -> torch.Tensor:
        z = self.norm1(h)
        a, _ = self.attn(z, z, z, key_padding_mask=pad, need_weights=False)
        h = h + a
        return h + self.ff(self.norm2(h))


class HopNet(nn.Module):
    """Scores every candidate hop of a decision point with shared weights."""

    def __init__(self, hidden: int = 64, blocks: int = 2, heads: int = 4) -> None:
        super().__init__()
        self.hidden, self.blocks, self.heads = hidden, blocks, heads
        self.embed = nn.Sequential(nn.Linear(N_FEATURES, hidden), nn.ReLU(), nn.Linear(hidden, hidden))
        self.layers = nn.ModuleList(Block(hidden, heads) for _ in range(blocks))
        self.norm = nn.LayerNorm(hidden)
        self.score = nn.Sequential(nn.Linear(2 * hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1))

    def forward(self, x: torch.Tensor, pad: torch.Tensor | None = None) -> torch.Tensor:
        """``x``: (hops, features) or (batch, hops, features); ``pad``: (batch, hops), True
        where a row is padding. Scores of the same shape without the feature axis; padding
        rows score ``-inf``."""
        flat = x.dim() == 2
        if flat:
            x = x[None]
        h = self.embed(x)
        for block in self.layers:
            h = block(h, pad)
        h = self.norm(h)
        if pad is None:
            ctx = h.mean(1, keepdim=True)
        else:
            keep = (~pad).unsqueeze(-1).float()
            ctx = (h * keep).sum(1, keepdim=True) / keep.sum(1, keepdim=True).clamp(min=1.0)
        s = self.score(torch.cat([h, ctx.expand_as(h)], -1)).squeeze(-1)
        if pad is not None:
            s = s.masked_fill(pad, float("-inf"))
        return s[0] if flat else s


def fast_scorer(net: HopNet) -> Callable[[np.ndarray], np.ndarray]:
    """The network's forward pass on one decision point, from a snapshot of its weights,
    as plain functional torch calls: the same scores as ``net(x)`` (tested to 1e-5) at a
    fraction of the cost. Why: a rollout scores one small candidate set per step,
    thousands of times (2000 at 100x20), where the modules' per-call dispatch (and
    ``nn.MultiheadAttention``'s checks) cost ~1 ms a step and the arithmetic microseconds.
    Why torch and not NumPy: NumPy's BLAS starts its own threads for a 50-hop step, which
    on two busy cores made one step 30 ms; torch runs on the caller's one thread
    (:func:`~.hop_rollout.one_thread`)."""
    import torch.nn.functional as F

    w = {k: v.detach().clone() for k, v in net.state_dict().items()}
    heads, hidden = net.heads, net.hidden
    dh = hidden // heads
    scale = 1.0 / float(np.sqrt(dh))

    def norm(x: torch.Tensor, name: str) -> torch.Tensor:
        return F.layer_norm(x, (hidden,), w[f"{name}.weight"], w[f"{name}.bias"])

    def score(x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            t = torch.from_numpy(x)
            h = F.linear(F.relu(F.linear(t, w["embed.0.weight"], w["embed.0.bias"])), w["embed.2.weight"],
                         w["embed.2.bias"])
            n = h.shape[0]
            for b in range(net.blocks):
                pre = f"layers.{b}"
                z = norm(h, f"{pre}.norm1")
                qkv = F.linear(z, w[f"{pre}.attn.in_proj_weight"], w[f"{pre}.attn.in_proj_bias"])
                q, k, v = qkv.view(n, 3, heads, dh).permute(1, 2, 0, 3)
                att = torch.softmax(q @ k.transpose(1, 2) * scale, -1)
                a = (att @ v).transpose(0, 1).reshape(n, hidden)
                h = h + F.linear(a, w[f"{pre}.attn.out_proj.weight"], w[f"{pre}.attn.out_proj.bias"])
                f = F.relu(F.linear(norm(h, f"{pre}.norm2"), w[f"{pre}.ff.0.weight"], w[f"{pre}.ff.0.bias"]))
                h = h + F.linear(f, w[f"{pre}.ff.2.weight"], w[f"{pre}.ff.2.bias"])
            h = norm(h, "norm")
            both = torch.cat([h, h.mean(0, keepdim=True).expand_as(h)], 1)
            s = F.linear(F.relu(F.linear(both, w["score.0.weight"], w["score.0.bias"])), w["score.2.weight"],
                         w["score.2.bias"])
            return s[:, 0].numpy()

    return score


def save(path: str | os.PathLike[str], net: HopNet, settings: dict[str, Any], history: list[dict]) -> None:
    from robosched.learning.checkpoint_io import save_checkpoint

    settings = {**settings, "hidden": net.hidden, "blocks": net.blocks, "heads": net.heads, "features": N_FEATURES}
    save_checkpoint(path, FORMAT, VERSION, net.state_dict(), settings, history)


def load_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    from robosched.learning.checkpoint_io import load_checkpoint as load

    return load(path, FORMAT, "transport hopnet")


def model_from_checkpoint(data: dict[str, Any]) -> HopNet:
    from robosched.errors import InputError
    from robosched.learning import checkpoint_io
    from robosched.learning.settings import MAX_HEADS, MAX_HIDDEN, MAX_LAYERS

    if data.get("version") != VERSION or data["settings"].get("features") != N_FEATURES:
        raise InputError(
            "checkpoint", f"written for hop features layout {data.get('version')}/{data['settings'].get('features')}, "
            f"this robosched reads {VERSION}/{N_FEATURES}; retrain it with robosched train transport-hop",
        )
    hidden = checkpoint_io.checked_setting(data, "hidden", 64, MAX_HIDDEN)
    blocks = checkpoint_io.checked_setting(data, "blocks", 2, MAX_LAYERS, low=0)
    heads = checkpoint_io.checked_setting(data, "heads", 4, MAX_HEADS)
    if hidden % heads:
        raise InputError("checkpoint", f"settings.hidden ({hidden}) must be a multiple of settings.heads ({heads})")
    return checkpoint_io.build_checked(lambda: HopNet(hidden, blocks, heads), data["state_dict"])


def load_model(path: str | os.PathLike[str] | None = None) -> tuple[HopNet, dict[str, Any]]:
    """The network of ``path`` (default: the shipped checkpoint), cached per file version."""
    from robosched.learning.checkpoint_io import load_model as load

    return load(path, DEFAULT_CHECKPOINT, "robosched.learning.transport.hop_network", "robosched train transport-hop")


__all__ = ["DEFAULT_CHECKPOINT", "HopNet", "load_model", "fast_scorer", "save"]
