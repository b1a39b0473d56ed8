"""The DBGM network: 2-layer GAT over the task DAG, team embedding, Q-network.

* ``Psi`` (task embedding): two graph-attention layers of 32 dimensions (the paper's
  Eq. 1-2), ``h'_i = ELU(sum_j alpha_ij W h_j)``, ``alpha_ij = softmax_j
  LeakyReLU(a^T [W h_i || W h_j])`` over the task's neighbours in the dependency graph
  and itself;
* ``Phi`` (robot / subteam embedding): one linear layer over the team features
  (capabilities, payload, size, availability, time to failure);
* ``psi`` (Q-network): two linear layers with a ReLU on ``[h_r || h_t || excess]`` (the
  pair features: excess payload and its regret, see :mod:`~robosched.learning.coalition.state`).

No weight depends on the number of tasks, robots or teams. Plain PyTorch: a batch of
decision times is one big graph (:func:`collate`), so the rollout's single step and a
training mini-batch run the same code.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from robosched.learning.coalition.state import PAIR_FEATURES, TASK_FEATURES, TEAM_FEATURES, Decision

HIDDEN = 32


@dataclass
class Batch:
    x: torch.Tensor
    src: torch.Tensor
    dst: torch.Tensor
    team_x: torch.Tensor
    task_of: torch.Tensor
    excess: torch.Tensor
    counts: list[int]  # candidates per decision
    node_dec: torch.Tensor  # (N,) decision of each node
    pair_dec: torch.Tensor  # (P,) decision of each candidate


def collate(decisions: Sequence[Decision]) -> Batch:
    xs, srcs, dsts, teams, task_of, excess, counts = [], [], [], [], [], [], []
    off = 0
    for d in decisions:
        if len(d.pairs) == 0:
            raise ValueError("a decision needs at least one candidate pair")
        xs.append(d.x)
        srcs.append(d.src + off)
        dsts.append(d.dst + off)
        teams.append(d.team_x)
        task_of.append(d.task_of + off)
        excess.append(d.excess)
        counts.append(len(d.pairs))
        off += len(d.x)
    return Batch(
        torch.from_numpy(np.concatenate(xs)),
        torch.from_numpy(np.concatenate(srcs)),
        torch.from_numpy(np.concatenate(dsts)),
        torch.from_numpy(np.concatenate(teams)),
        torch.from_numpy(np.concatenate(task_of)),
        torch.from_numpy(np.concatenate(excess)),
        counts,
        torch.from_numpy(np.repeat(np.arange(len(decisions)), [len(d.x) for d in decisions])),
        torch.from_numpy(np.repeat(np.arange(len(decisions)), counts)),
    )


class GATLayer(nn.Module):
    def __init__(self, dim_in: int, dim_out: int) -> None:
        super().__init__()
        self.W = nn.Linear(dim_in, dim_out, bias=False)
        self.a_src = nn.Parameter(torch.empty(dim_out))
        self.a_dst = nn.Parameter(torch.empty(dim_out))
        nn.init.normal_(self.a_src, std=0.1)
        nn.init.normal_(self.a_dst, std=0.1)

    def forward(self, h: torch.Tensor, src: torch.Tensor, dst: torch.Tensor) -> torch.Tensor:
        wh = self.W(h)
        e = nn.functional.leaky_relu((wh * self.a_dst).sum(-1)[dst] + (wh * self.a_src).sum(-1)[src], 0.2)
        n = h.shape[0]
        e_max = torch.full((n,), -1e30, dtype=e.dtype).scatter_reduce(0, dst, e, reduce="amax", include_self=True)
        w = torch.exp(e - e_max[dst])
        denom = torch.zeros(n, dtype=e.dtype).index_add_(0, dst, w)
        alpha = w / denom[dst]
        out = torch.zeros_like(wh).index_add_(0, dst, alpha[:, None] * wh[src])
        return nn.functional.elu(out)


def segment_mean(v: torch.Tensor, seg: torch.Tensor, n: int, weight: torch.Tensor | None = None) -> torch.Tensor:
    w = torch.ones(len(v), dtype=v.dtype) if weight is None else weight
    tot = torch.zeros(n, v.shape[1], dtype=v.dtype).index_add_(0, seg, v * w[:, None])
    cnt = torch.zeros(n, dtype=v.dtype).index_add_(0, seg, w).clamp_min(1.0)
    return tot / cnt[:, None]


class DBGMNet(nn.Module):
    """``context=True`` adds two mean-pooled vectors to the Q-network's input: the
    embeddings of the tasks still waiting and of the teams on offer at this decision
    time (what else competes for the same robots); the paper's network is
    ``context=False``. ``waits`` is not a weight but how the network was trained and
    must be rolled out: ``True``, busy robots and subteams compete for the ready tasks
    too, and a task matched to one waits for it (see
    :mod:`robosched.learning.coalition.rollout`)."""

    def __init__(self, hidden: int = HIDDEN, context: bool = True, waits: bool = False) -> None:
        super().__init__()
        self.hidden = hidden
        self.context = context
        self.waits = waits
        self.gat1 = GATLayer(TASK_FEATURES, hidden)
        self.gat2 = GATLayer(hidden, hidden)
        self.phi = nn.Linear(TEAM_FEATURES, hidden)
        self.q1 = nn.Linear((4 if context else 2) * hidden + PAIR_FEATURES, hidden)
        self.q2 = nn.Linear(hidden, 1)

    def forward(self, b: Batch) -> torch.Tensor:
        """Rewards ``R`` of every candidate pair of the batch, flattened (``sum(counts)``,)."""
        h = self.gat1(b.x, b.src, b.dst)
        h = self.gat2(h, b.src, b.dst)
        hr = self.phi(b.team_x)
        parts = [hr, h[b.task_of], b.excess]
        if self.context:
            n = len(b.counts)
            waiting = b.x[:, 2] * (1.0 - b.x[:, 1])  # incomplete and not started
            parts.append(segment_mean(h, b.node_dec, n, waiting)[b.pair_dec])
            parts.append(segment_mean(hr, b.pair_dec, n)[b.pair_dec])
        z = torch.cat(parts, dim=-1)
        return self.q2(torch.relu(self.q1(z))).squeeze(-1)


@dataclass(frozen=True)
class Graph:
    """The task graph's edges sorted by destination, for segment reductions
    (``np.*.reduceat`` over ``starts``): every node has a self-loop, so no segment is
    empty. Sparse, so a decision costs O(edges), not O(tasks^2): at 2,000 tasks a dense
    attention matrix is 4 million entries per layer and decision."""

    src: np.ndarray
    dst: np.ndarray
    starts: np.ndarray


class FastScorer:
    """Inference-only numpy copy of a :class:`DBGMNet` (same numbers, far less overhead).

    One rollout step scores a few dozen pairs on a graph of tens of tasks, where
    PyTorch's per-operator overhead dominates; the GAT runs here as sparse attention
    over the (static) edges of the task graph (:class:`Graph`)."""

    def __init__(self, net: DBGMNet) -> None:
        # float32 like the network itself (a float64 matmul costs several times more here)
        sd = {k: np.ascontiguousarray(v.detach().float().numpy()) for k, v in net.state_dict().items()}
        self.context = net.context
        self.layers = [(np.ascontiguousarray(sd[f"{g}.W.weight"].T), sd[f"{g}.a_src"], sd[f"{g}.a_dst"])
                       for g in ("gat1", "gat2")]
        hid = net.hidden
        q1 = sd["q1.weight"].T  # rows: [hr | h_task | pair features | ctx_tasks | ctx_teams]
        cut = np.cumsum([hid, hid, PAIR_FEATURES, hid])
        q_team, q_task, q_pair, q_ctx, q_mean = np.split(q1, cut, axis=0)
        phi_w, phi_b = sd["phi.weight"].T, sd["phi.bias"]
        # psi's first layer folded into Phi (both linear): team_x @ (phi_w @ q_team) + phi_b @ q_team
        self.team_w = np.ascontiguousarray(phi_w @ q_team)
        self.team_b = phi_b @ q_team + sd["q1.bias"]
        self.task_w, self.pair_w = np.ascontiguousarray(q_task), np.ascontiguousarray(q_pair)
        self.phi_w, self.phi_b = np.ascontiguousarray(phi_w), phi_b
        self.ctx_w, self.mean_w = (np.ascontiguousarray(q_ctx), np.ascontiguousarray(q_mean)) if self.context \
            else (None, None)
        self.q2_w, self.q2_b = sd["q2.weight"][0], float(sd["q2.bias"][0])

    @staticmethod
    def adjacency(n: int, src: np.ndarray, dst: np.ndarray) -> Graph:
        """The :class:`Graph` of ``n`` nodes and edges ``src -> dst`` (node ``dst`` attends
        to ``src``), self-loops included."""
        order = np.argsort(dst, kind="stable")
        s, d = np.asarray(src)[order], np.asarray(dst)[order]
        starts = np.searchsorted(d, np.arange(n))
        if n and (len(d) == 0 or not np.array_equal(np.unique(d), np.arange(n))):
            raise ValueError("every node needs an incoming edge (a self-loop)")
        return Graph(s, d, starts)

    def __call__(self, d: Decision, g: Graph) -> np.ndarray:
        """The rewards of ``d``'s pairs. psi's first layer is applied block by block: the
        task block on the nodes before the gather, the context blocks once per decision."""
        h = np.asarray(d.x, dtype=np.float32)
        for W, a_src, a_dst in self.layers:
            wh = h @ W
            e = (wh @ a_dst)[g.dst] + (wh @ a_src)[g.src]
            e = np.where(e > 0, e, np.float32(0.2) * e)
            e -= np.maximum.reduceat(e, g.starts)[g.dst]
            w = np.exp(e)
            out = np.add.reduceat(w[:, None] * wh[g.src], g.starts, axis=0) / np.add.reduceat(w, g.starts)[:, None]
            h = np.where(out > 0, out, np.expm1(np.minimum(out, 0)))
        team_x = np.asarray(d.team_x, dtype=np.float32)
        z = team_x @ self.team_w + (h @ self.task_w)[d.task_of] + np.asarray(d.excess, dtype=np.float32) @ self.pair_w
        bias = self.team_b
        if self.context:
            waiting = np.asarray(d.x[:, 2] * (1.0 - d.x[:, 1]), dtype=np.float32)
            ctx = (waiting @ h) / max(1.0, float(waiting.sum()))
            hr_mean = team_x.mean(axis=0) @ self.phi_w + self.phi_b
            bias = bias + ctx @ self.ctx_w + hr_mean @ self.mean_w
        z += bias
        return np.maximum(z, 0.0) @ self.q2_w + np.float32(self.q2_b)
