"""RoboGNN: graph attention over the STN for directed weighted graphs, and a Q head.

The layer follows the paper's equations (seeds/robognn-stn-gat-imitation.txt):

    h'_i = ReLU( sum_{j in N(i)} alpha_ij (W h_j + W_e e_ji) )
    alpha_ij = softmax_j( LeakyReLU( a^T [W h_i || W h_j || W_e e_ji] ) )

with ``N(i)`` the *incoming* neighbours of ``i`` (messages follow the edge direction) plus
a self-loop of weight 0, and multi-head attention (heads concatenated). Robot-specific
node features give one copy of the graph per robot ("view"): the robot embedding is the
mean of its view's node embeddings, the state embedding the mean of the robot embeddings,
and an action ``(task, robot)`` is represented by the task's start and finish node
embeddings in that robot's view. A fully connected head maps
``[h_start || h_finish || robot || state]`` to Q. No weight depends on the number of tasks
or robots, so one model serves every instance size.

Plain PyTorch: a batch is a set of views flattened into one big graph (:class:`Batch`),
so the same code runs one rollout step (all candidate pairs in one forward pass) and a
training mini-batch of many states.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from robosched.learning.graphs import NODE_FEATURES, StateGraph


@dataclass
class Batch:
    """Flattened views: nodes ``x``, edges ``src -> dst`` with features ``w``, pooling indices."""

    x: torch.Tensor  # (M, F)
    src: torch.Tensor  # (E,)
    dst: torch.Tensor  # (E,)
    w: torch.Tensor  # (E, 1)
    node_view: torch.Tensor  # (M,) view of each node
    view_state: torch.Tensor  # (V,) state of each view
    n_views: int
    n_states: int
    act_s: torch.Tensor  # (A,) flattened index of the action's start node
    act_f: torch.Tensor  # (A,) ... finish node
    act_view: torch.Tensor  # (A,) view (robot of a state) of the action
    act_state: torch.Tensor  # (A,) state of the action
    state_actions: list[int]  # number of actions per state


def collate(graphs: Sequence[StateGraph]) -> Batch:
    """Stack states into one graph: one copy of each state's edges per robot view."""
    xs, srcs, dsts, ws, node_view, view_state = [], [], [], [], [], []
    act_s, act_f, act_view, act_state, counts = [], [], [], [], []
    node_off = 0
    view_off = 0
    for k, g in enumerate(graphs):
        R, n = g.n_robots, g.n_nodes
        xs.append(g.x.reshape(R * n, -1))
        loops = np.arange(n, dtype=np.int64)
        src = np.concatenate([g.src, loops])
        dst = np.concatenate([g.dst, loops])
        w = np.concatenate([g.w, np.zeros(n, dtype=np.float32)])
        offs = node_off + n * np.arange(R, dtype=np.int64)[:, None]
        srcs.append((src[None, :] + offs).ravel())
        dsts.append((dst[None, :] + offs).ravel())
        ws.append(np.tile(w, R))
        node_view.append(np.repeat(np.arange(view_off, view_off + R), n))
        view_state.append(np.full(R, k))
        t, r = g.pairs[:, 0], g.pairs[:, 1]
        base = node_off + n * r
        act_s.append(base + 1 + 2 * t)
        act_f.append(base + 2 + 2 * t)
        act_view.append(view_off + r)
        act_state.append(np.full(len(t), k))
        counts.append(len(t))
        node_off += R * n
        view_off += R

    def cat(parts: list[np.ndarray], dtype: torch.dtype) -> torch.Tensor:
        return torch.from_numpy(np.concatenate(parts)).to(dtype)

    return Batch(
        x=cat(xs, torch.float32),
        src=cat(srcs, torch.long),
        dst=cat(dsts, torch.long),
        w=cat(ws, torch.float32)[:, None],
        node_view=cat(node_view, torch.long),
        view_state=cat(view_state, torch.long),
        n_views=view_off,
        n_states=len(graphs),
        act_s=cat(act_s, torch.long),
        act_f=cat(act_f, torch.long),
        act_view=cat(act_view, torch.long),
        act_state=cat(act_state, torch.long),
        state_actions=counts,
    )


def _segment_mean(values: torch.Tensor, index: torch.Tensor, size: int) -> torch.Tensor:
    out = torch.zeros(size, values.shape[1], dtype=values.dtype).index_add_(0, index, values)
    count = torch.zeros(size, dtype=values.dtype).index_add_(0, index, torch.ones_like(index, dtype=values.dtype))
    return out / count.clamp_min(1.0)[:, None]


class DirectedWeightedGAT(nn.Module):
    """One graph-attention layer for a directed, edge-weighted graph (see module doc)."""

    def __init__(self, in_dim: int, out_dim: int, heads: int, edge_dim: int = 1) -> None:
        super().__init__()
        if out_dim % heads:
            raise ValueError("out_dim must be divisible by heads")
        self.heads, self.dh = heads, out_dim // heads
        self.W = nn.Linear(in_dim, out_dim, bias=False)
        self.We = nn.Linear(edge_dim, out_dim, bias=False)
        # a = [a_i || a_j || a_e], one vector per head
        self.a_i = nn.Parameter(torch.empty(heads, self.dh))
        self.a_j = nn.Parameter(torch.empty(heads, self.dh))
        self.a_e = nn.Parameter(torch.empty(heads, self.dh))
        for p in (self.a_i, self.a_j, self.a_e):
            nn.init.xavier_uniform_(p)
        self.leaky = nn.LeakyReLU(0.2)

    def forward(self, x: torch.Tensor, src: torch.Tensor, dst: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        M, H, dh = x.shape[0], self.heads, self.dh
        E = src.shape[0]
        h = self.W(x)  # (M, H*dh), head k in columns k*dh:(k+1)*dh
        # the edge attribute is one number, so W_e e_ji = w_ji * u (u = W_e's column): the
        # edge terms are computed on (E, H) arrays and never materialised as (E, H*dh)
        u = self.We.weight[:, 0]  # (H*dh,)
        # per-head dot products as one matmul with block-diagonal (H*dh, H) matrices
        s_i = h @ torch.block_diag(*self.a_i.unsqueeze(-1))
        s_j = h @ torch.block_diag(*self.a_j.unsqueeze(-1))
        s_e = (u.view(H, dh) * self.a_e).sum(-1)  # (H,)
        # a^T [W h_i || W h_j || W_e e_ji] per head; i = dst (receiver), j = src (sender)
        score = self.leaky(s_i.index_select(0, dst) + s_j.index_select(0, src) + w * s_e)  # (E, H)
        # softmax over each node's incoming edges; one global shift (softmax is shift
        # invariant) instead of a per-node max, clamped so that nothing underflows to 0/0
        ex = torch.exp((score - score.max().detach()).clamp_min(-50.0))
        den = torch.zeros(M, H, dtype=ex.dtype).index_add_(0, dst, ex)
        alpha = ex / den.index_select(0, dst)
        msg = (h.index_select(0, src).view(E, H, dh) * alpha.unsqueeze(-1)).view(E, H * dh)
        out = torch.zeros(M, H * dh, dtype=msg.dtype).index_add_(0, dst, msg)
        # sum_j alpha_ij w_ji u: the edge part of the messages
        edge = torch.zeros(M, H, dtype=alpha.dtype).index_add_(0, dst, alpha * w)
        out = out + (edge.unsqueeze(-1) * u.view(H, dh)).view(M, H * dh)
        return torch.relu(out)


class RoboGNN(nn.Module):
    """Stacked directed weighted GAT layers and a fully connected Q head."""

    def __init__(
        self, node_dim: int = NODE_FEATURES, hidden: int = 64, heads: int = 8, layers: int = 3, q_scale: float = 10.0
    ) -> None:
        super().__init__()
        self.node_dim = node_dim  # inputs read: the first node_dim features (older checkpoints: fewer)
        dims = [node_dim] + [hidden] * layers
        self.layers = nn.ModuleList(DirectedWeightedGAT(a, b, heads) for a, b in itertools.pairwise(dims))
        self.head = nn.Sequential(
            nn.Linear(4 * hidden, hidden), nn.ReLU(), nn.Linear(hidden, hidden // 2), nn.ReLU(), nn.Linear(hidden // 2, 1)
        )
        self.q_scale = q_scale
        # returns are negative makespan increments (tens of time units on small instances):
        # start the head there rather than at 0 so the first epochs fit shape, not offset
        nn.init.constant_(self.head[-1].bias, -2.0)

    def forward(self, b: Batch) -> torch.Tensor:
        """Q value of every action of the batch, ``(A,)``."""
        h = b.x[:, : self.node_dim]
        for layer in self.layers:
            h = layer(h, b.src, b.dst, b.w)
        robot = _segment_mean(h, b.node_view, b.n_views)
        state = _segment_mean(robot, b.view_state, b.n_states)
        z = torch.cat(
            [h.index_select(0, b.act_s), h.index_select(0, b.act_f), robot.index_select(0, b.act_view),
             state.index_select(0, b.act_state)],
            dim=1,
        )
        return self.head(z).squeeze(-1) * self.q_scale


class FastScorer:
    """Inference-only Q values of one state, bitwise equal to ``model(collate([g]))``.

    Why a second code path: a rollout scores one state per step, hundreds of times, and
    the generic batched forward spends much of its time in per-row overhead of gathers
    and ``index_add_`` over one row per (edge, view), in broadcast products over 8-wide
    heads (slow strided loops on CPU) and in rebuilding constants. This path does the
    same floating-point operations in the same order (so the policy's choices are
    exactly the same) but lays nodes out node-major (one row per edge for all views),
    spreads per-head factors over their columns by exact 0/1 matrix products (one
    nonzero term per output, so each product is rounded exactly as the broadcast one)
    and computes the per-layer constants once per rollout. Build it after the weights
    are final (it snapshots derived constants); training keeps :meth:`RoboGNN.forward`.
    ``tests/test_learning.py`` checks the equality on the shipped and a random model.
    """

    def __init__(self, model: RoboGNN) -> None:
        self.model = model
        self.layers = []
        with torch.inference_mode():
            for layer in model.layers:
                H, dh = layer.heads, layer.dh
                u = layer.We.weight[:, 0]
                rep = torch.repeat_interleave(torch.eye(H), dh, dim=1)  # (H, H*dh) 0/1
                self.layers.append((
                    layer,
                    torch.block_diag(*layer.a_i.unsqueeze(-1)),
                    torch.block_diag(*layer.a_j.unsqueeze(-1)),
                    (u.view(H, dh) * layer.a_e).sum(-1),
                    rep,
                    rep * u[None, :],  # exact: one nonzero per column
                ))

    def __call__(self, g: StateGraph) -> torch.Tensor:
        """Q of every pair of ``g.pairs``, ``(A,)`` (call under ``torch.inference_mode``).

        The views share one edge list, so nodes are laid out node-major, ``(n, R, .)``:
        a gather or an ``index_add_`` then moves one row of all views per edge instead of
        one row per edge and view (the per-row overhead dominated); every output element
        still sums the same terms in the same (edge) order.
        """
        R, n = g.n_robots, g.n_nodes
        loops = np.arange(n, dtype=np.int64)
        src = torch.from_numpy(np.concatenate([g.src, loops]))
        dst = torch.from_numpy(np.concatenate([g.dst, loops]))
        w = torch.from_numpy(np.concatenate([g.w, np.zeros(n, dtype=np.float32)]))[:, None, None]
        x = g.x[:, :, : self.model.node_dim]
        h = torch.from_numpy(np.ascontiguousarray(x.transpose(1, 0, 2)).reshape(n * R, -1))
        for layer, Bi, Bj, s_e, rep, rep_u in self.layers:
            h = self._layer(layer, h, n, R, src, dst, w, Bi, Bj, s_e, rep, rep_u)
        h3 = h.view(n, R, -1)
        robot = torch.zeros(1, h.shape[1] * R).index_add_(0, torch.zeros(n, dtype=torch.long), h.view(n, -1))
        robot = robot.view(R, -1) / torch.full((R,), float(n))[:, None]
        state = torch.zeros(1, robot.shape[1]).index_add_(0, torch.zeros(R, dtype=torch.long), robot) / float(R)
        t = torch.from_numpy(g.pairs[:, 0].copy())
        r = torch.from_numpy(g.pairs[:, 1].copy())
        z = torch.cat([h3[1 + 2 * t, r], h3[2 + 2 * t, r], robot.index_select(0, r), state.expand(len(t), -1)], dim=1)
        return self.model.head(z).squeeze(-1) * self.model.q_scale

    @staticmethod
    def _layer(layer, x, n, R, src, dst, w, Bi, Bj, s_e, rep, rep_u):  # type: ignore[no-untyped-def]
        H, dh = layer.heads, layer.dh
        E = src.shape[0]
        h = layer.W(x)  # (n*R, H*dh), node-major
        s_i = (h @ Bi).view(n, R, H)
        s_j = (h @ Bj).view(n, R, H)
        score = layer.leaky(s_i.index_select(0, dst) + s_j.index_select(0, src) + w * s_e)  # (E, R, H)
        ex = torch.exp((score - score.max()).clamp_min(-50.0))
        den = torch.zeros(n, R, H).index_add_(0, dst, ex)
        alpha = ex / den.index_select(0, dst)
        spread = (alpha.view(E * R, H) @ rep).view(E, R, H * dh)
        msg = h.view(n, R, H * dh).index_select(0, src) * spread
        out = torch.zeros(n, R, H * dh).index_add_(0, dst, msg)
        edge = torch.zeros(n, R, H).index_add_(0, dst, alpha * w)
        out = out + (edge.view(n * R, H) @ rep_u).view(n, R, H * dh)
        return torch.relu(out).view(n * R, H * dh)
