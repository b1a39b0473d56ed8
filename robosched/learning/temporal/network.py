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

from robosched.learning.temporal import kernels
from robosched.learning.temporal.state import NODE_FEATURES, StateGraph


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
    """Inference-only Q values of one state, equal to ``model(collate([g]))`` to float32
    rounding (``tests/learning/test_temporal_gnn.py`` checks it on the shipped and a random model).

    Why a second code path: a rollout scores one state per decision, hundreds of times,
    and the batched training forward spends most of its time moving ``(edges, views,
    64)`` arrays through memory. Here the views share one edge list sorted by receiver,
    nodes are laid out node-major (``(n, R, .)``), and each layer's attention and message
    sums run in one compiled pass (:mod:`robosched.learning.temporal.kernels`). The Q head's first
    layer is split by its four inputs, so the robot and state parts are computed once per
    robot instead of once per pair. Build it after the weights are final (it snapshots
    derived constants); training keeps :meth:`RoboGNN.forward`.
    """

    def __init__(self, model: RoboGNN) -> None:
        self.model = model
        self.layers = []
        with torch.inference_mode():
            for layer in model.layers:
                H, dh = layer.heads, layer.dh
                u = layer.We.weight[:, 0]
                Wt = layer.W.weight.T  # (in, H*dh)
                # one product gives W h and both attention projections (a_i, a_j per head)
                joint = torch.cat(
                    [Wt, Wt @ torch.block_diag(*layer.a_i.unsqueeze(-1)), Wt @ torch.block_diag(*layer.a_j.unsqueeze(-1))],
                    dim=1,
                ).contiguous()
                self.layers.append((
                    H, joint,
                    np.ascontiguousarray((u.view(H, dh) * layer.a_e).sum(-1).numpy(), dtype=np.float32),
                    np.ascontiguousarray(u.view(H, dh).numpy(), dtype=np.float32),
                    float(layer.leaky.negative_slope),
                ))
            head = list(model.head)
            if not (len(head) == 5 and all(isinstance(head[i], nn.Linear) for i in (0, 2, 4))
                    and all(isinstance(head[i], nn.ReLU) for i in (1, 3))):
                raise TypeError("FastScorer expects RoboGNN's head: Linear, ReLU, Linear, ReLU, Linear")
            first = head[0]
            hidden = first.in_features // 4
            W = first.weight.detach().numpy()

            def part(a: np.ndarray) -> np.ndarray:
                return np.ascontiguousarray(a.T, dtype=np.float32)

            # the head as numpy products on float32 arrays: as a dozen small torch calls
            # it cost a fifth of a 100-task forward pass, mostly in dispatch
            self.head_start = part(W[:, :hidden])  # (hidden, out): the pair's start node
            self.head_finish = part(W[:, hidden : 2 * hidden])
            self.head_robot = part(W[:, 2 * hidden : 3 * hidden])
            self.head_state = part(W[:, 3 * hidden :])
            self.head_bias = first.bias.detach().numpy().astype(np.float32)
            self.head_rest = [(part(lin.weight.detach().numpy()), lin.bias.detach().numpy().astype(np.float32)) for lin in (head[2], head[4])]
            self.q_scale = np.float32(model.q_scale)

    def __call__(self, g: StateGraph) -> torch.Tensor:
        """Q of every pair of ``g.pairs``, ``(A,)`` (call under ``torch.inference_mode``)."""
        R, n = g.n_robots, g.n_nodes
        loops = np.arange(n, dtype=np.int64)
        src = np.concatenate([g.src, loops])
        dst = np.concatenate([g.dst, loops])
        w = np.concatenate([g.w, np.zeros(n, dtype=np.float32)]).astype(np.float32, copy=False)
        order, ptr = kernels.by_receiver(src, dst, n)
        src, w = src[order], w[order]
        x = g.x[:, :, : self.model.node_dim]
        h = torch.from_numpy(np.ascontiguousarray(x.transpose(1, 0, 2)).reshape(n * R, -1))
        for H, joint, s_e, u, slope in self.layers:
            hs = (h @ joint).numpy()  # (n*R, H*dh + 2H): W h, then the a_i and a_j projections
            score, top = kernels.edge_scores(hs, R, H, ptr, src, w, s_e, slope)
            h = torch.from_numpy(kernels.aggregate(score, top, hs, R, H, ptr, src, w, u))
        hn = h.numpy()
        robot = hn.reshape(n, -1).sum(axis=0).reshape(R, -1) / np.float32(n)  # the views' node means
        state = robot.mean(axis=0, keepdims=True)
        t, r = g.pairs[:, 0], g.pairs[:, 1]
        per_robot = robot @ self.head_robot + (state @ self.head_state + self.head_bias)
        z = hn[(1 + 2 * t) * R + r] @ self.head_start
        z += hn[(2 + 2 * t) * R + r] @ self.head_finish
        z += per_robot[r]
        np.maximum(z, 0.0, out=z)
        (W2, b2), (W3, b3) = self.head_rest
        z = z @ W2
        z += b2
        np.maximum(z, 0.0, out=z)
        q = z @ W3
        q += b3
        return torch.from_numpy(q[:, 0] * self.q_scale)
