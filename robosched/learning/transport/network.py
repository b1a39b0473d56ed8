"""The Q-network and its checkpoint.

Input: the padded observation (:data:`~.state.OBS_SIZE`); output: one Q-value per
action (:data:`~.state.N_ACTIONS`). Two architectures (``arch``):

* ``"shared"`` (default, the shipped one): one MLP (ReLU hidden layers, linear output, as
  in the paper) scores every job slot from that job's features plus the context (the
  machine, buffer, robot and global features and the mean job row), giving the job's
  two Q-values (to its machine, to a buffer); the wait action's Q comes from the context.
  Shared weights make the network permutation-equivariant over jobs, so what it learns
  about one job slot holds for all; a flat MLP over the padded vector generalised worse
  (validation 568 against the shared net's, see the checkpoint JSON);
* ``"mlp"``: the paper's plain MLP over the whole vector.
 Masked actions get ``-inf`` before any argmax,
so an illegal action is never taken at inference. Checkpoints go through
:mod:`robosched.learning.checkpoint_io` (``weights_only=True`` on load).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch
from torch import nn

from robosched.learning.transport.state import JOB_FEATURES, MAX_JOBS, N_ACTIONS, OBS_SIZE

FORMAT = "robosched-transport-dqn"
VERSION = 1
DEFAULT_CHECKPOINT = Path(__file__).resolve().parent.parent / "checkpoints" / "transport_dqn.pt"
# the paper's first regime: trained (and evaluated) on the one fixed IFAC cell only
FIXED_CHECKPOINT = DEFAULT_CHECKPOINT.with_name("transport_dqn_fixed.pt")
ALIASES = {"default": DEFAULT_CHECKPOINT, "fixed": FIXED_CHECKPOINT}


def _mlp(width: int, hidden: int, layers: int, out: int) -> nn.Sequential:
    mods: list[nn.Module] = []
    for _ in range(layers):
        mods += [nn.Linear(width, hidden), nn.ReLU()]
        width = hidden
    mods.append(nn.Linear(width, out))
    return nn.Sequential(*mods)


class QNet(nn.Module):
    def __init__(self, hidden: int = 128, layers: int = 2, arch: str = "shared") -> None:
        super().__init__()
        self.hidden, self.layers, self.arch = hidden, layers, arch
        if arch == "mlp":
            self.net = _mlp(OBS_SIZE, hidden, layers, N_ACTIONS)
        elif arch == "shared":
            ctx = OBS_SIZE - MAX_JOBS * JOB_FEATURES + JOB_FEATURES
            self.job = _mlp(JOB_FEATURES + ctx, hidden, layers, 2)
            self.wait = nn.Linear(ctx, 1)
        else:
            raise ValueError(f"unknown architecture {arch!r}")

    @property
    def in_features(self) -> int:
        return OBS_SIZE

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if self.arch == "mlp":
            return self.net(obs)
        flat = obs.dim() == 1
        x = obs[None] if flat else obs
        jobs = x[:, : MAX_JOBS * JOB_FEATURES].reshape(-1, MAX_JOBS, JOB_FEATURES)
        ctx = torch.cat([x[:, MAX_JOBS * JOB_FEATURES:], jobs.mean(1)], 1)
        q = self.job(torch.cat([jobs, ctx[:, None].expand(-1, MAX_JOBS, -1)], 2))  # (B, jobs, 2)
        out = torch.cat([q[..., 0], q[..., 1], self.wait(ctx)], 1)
        return out[0] if flat else out


def masked(q: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Q-values with illegal actions at -inf (``mask``: 1 legal, 0 not)."""
    return q.masked_fill(mask <= 0, float("-inf"))


def save(path: str | os.PathLike[str], net: QNet, settings: dict[str, Any], history: list[dict]) -> None:
    from robosched.learning.checkpoint_io import save_checkpoint

    settings = {**settings, "hidden": net.hidden, "layers": net.layers, "arch": net.arch}
    save_checkpoint(path, FORMAT, VERSION, net.state_dict(), settings, history)


def load_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    from robosched.learning.checkpoint_io import load_checkpoint as load

    return load(path, FORMAT, "transport DQN")


def model_from_checkpoint(data: dict[str, Any]) -> QNet:
    if data.get("version") != VERSION:
        from robosched.errors import InputError

        raise InputError(
            "checkpoint", f"written for observation layout {data.get('version')}, this robosched reads {VERSION}; "
            "retrain it with robosched train transport",
        )
    from robosched.errors import InputError
    from robosched.learning import checkpoint_io
    from robosched.learning.settings import MAX_HIDDEN, MAX_LAYERS

    hidden = checkpoint_io.checked_setting(data, "hidden", 128, MAX_HIDDEN)
    layers = checkpoint_io.checked_setting(data, "layers", 2, MAX_LAYERS)
    arch = data["settings"].get("arch", "mlp")
    if arch not in ("mlp", "shared"):
        raise InputError("checkpoint", f"settings.arch must be 'mlp' or 'shared', got {arch!r}")
    return checkpoint_io.build_checked(lambda: QNet(hidden, layers, arch), data["state_dict"])


def load_model(path: str | os.PathLike[str] | None = None) -> tuple[QNet, dict[str, Any]]:
    """The network of ``path`` (default: the shipped checkpoint for arbitrary cells;
    ``"fixed"``: the shipped one trained on the fixed IFAC cell only), cached per file version."""
    from robosched.learning.checkpoint_io import load_model as load

    if isinstance(path, str) and path in ALIASES:
        path = ALIASES[path]
    return load(path, DEFAULT_CHECKPOINT, "robosched.learning.transport.network", "robosched train transport")
