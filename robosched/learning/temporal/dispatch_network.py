"""The dispatcher's network: one MLP per candidate pair, pooled over tasks, robots and the step.

Why this shape: the weights are shared by every (task, robot) pair, and each pair sees its
task's other robots, its robot's other tasks and the whole candidate set only through
max and mean pooling, so the network is the same function on 20 tasks and on 10,000 and
costs O(pairs x width^2) per decision. Each pair's row is encoded (two layers), the
encodings are max-pooled per task, per robot and over the step and mean-pooled over the
step, and a head scores the pair from its encoding and the three contexts.

:class:`DispatchNet` (torch) trains; :class:`NumpyNet` runs the same arithmetic on numpy
arrays from its weights. Why both: a greedy rollout at 10,000 tasks makes 10,000
decisions of a few hundred pairs each, where torch's per-call overhead would be most of
the time; the tests check that both give the same scores.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from robosched.learning.temporal.dispatch_features import N_FEATURES

#: contexts concatenated to a pair's encoding before the head: task max, robot max, step max, step mean
CONTEXTS = 4


def _torch_module() -> Any:
    import torch
    from torch import nn

    class DispatchNet(nn.Module):
        """Scores candidate pairs; see the module docstring."""

        def __init__(self, n_features: int = N_FEATURES, hidden: int = 32) -> None:
            super().__init__()
            self.n_features, self.hidden = n_features, hidden
            self.enc1 = nn.Linear(n_features, hidden)
            self.enc2 = nn.Linear(hidden, hidden)
            self.head1 = nn.Linear(hidden * (1 + CONTEXTS), hidden)
            self.head2 = nn.Linear(hidden, 1)

        def forward(self, x: Any, task_group: Any, robot_group: Any, state: Any, n_states: int) -> Any:
            """Scores of the pairs of a batch of steps; groups are ids unique over the batch."""
            h = torch.relu(self.enc2(torch.relu(self.enc1(x))))

            def pool_max(group: Any, size: int) -> Any:
                idx = group[:, None].expand(-1, h.shape[1])
                out = torch.full((size, h.shape[1]), -1e9, dtype=h.dtype)
                return out.scatter_reduce(0, idx, h, reduce="amax", include_self=True)[group]

            n_t = int(task_group.max()) + 1
            n_r = int(robot_group.max()) + 1
            count = torch.zeros(n_states, dtype=h.dtype).index_add_(0, state, torch.ones_like(state, dtype=h.dtype))
            mean = torch.zeros(n_states, h.shape[1], dtype=h.dtype).index_add_(0, state, h) / count[:, None]
            ctx = [pool_max(task_group, n_t), pool_max(robot_group, n_r), pool_max(state, n_states), mean[state]]
            z = torch.relu(self.head1(torch.cat([h, *ctx], dim=1)))
            return self.head2(z).squeeze(1)

    return DispatchNet


def build(hidden: int = 32, n_features: int = N_FEATURES) -> Any:
    """A fresh :class:`DispatchNet` (torch is imported here, not with this module)."""
    return _torch_module()(n_features=n_features, hidden=hidden)


def _relu(a: np.ndarray) -> np.ndarray:
    return np.maximum(a, 0.0)


def group_max_numpy(h: np.ndarray, task_group: np.ndarray, robot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~robosched.learning.temporal.dispatch_kernels.group_max` on numpy (a max is
    exact in any order, so the same values): per row of ``h`` the column-wise max over its
    task group (rows sorted by it) and over its robot's rows."""
    first = np.flatnonzero(np.concatenate(([True], task_group[1:] != task_group[:-1])))
    sizes = np.diff(np.append(first, len(task_group)))
    tmax = np.repeat(np.maximum.reduceat(h, first, axis=0), sizes, axis=0)
    by_robot = np.argsort(robot, kind="stable")
    r = robot[by_robot]
    rfirst = np.flatnonzero(np.concatenate(([True], r[1:] != r[:-1])))
    pooled = np.maximum.reduceat(h[by_robot], rfirst, axis=0)
    rmax = np.empty_like(h)
    rmax[by_robot] = np.repeat(pooled, np.diff(np.append(rfirst, len(r))), axis=0)
    return tmax, rmax


class NumpyNet:
    """:class:`DispatchNet`'s forward pass on numpy (one step at a time), from a state_dict."""

    def __init__(self, state_dict: dict[str, Any]) -> None:
        w = {k: v.detach().cpu().numpy().astype(np.float32) if hasattr(v, "detach") else np.asarray(v, np.float32)
             for k, v in state_dict.items()}
        self.w1, self.b1 = w["enc1.weight"].T.copy(), w["enc1.bias"]
        self.w2, self.b2 = w["enc2.weight"].T.copy(), w["enc2.bias"]
        self.w3, self.b3 = w["head1.weight"].T.copy(), w["head1.bias"]
        self.w4, self.b4 = w["head2.weight"].T.copy(), w["head2.bias"]
        self.hidden = k = self.w1.shape[1]
        # the head's first layer as its five blocks: own, task max, robot max, step max, step mean
        self.w3_blocks = tuple(self.w3[i * k:(i + 1) * k] for i in range(1 + CONTEXTS))

    def scores(self, x: np.ndarray, task_group: np.ndarray, robot_group: np.ndarray, compiled: bool = False
               ) -> np.ndarray:
        """The scores of one step's pairs (higher: better); ``compiled``: pool through the
        numba kernel (the same values; numba is imported only then)."""
        if not len(x):
            return np.zeros(0, dtype=np.float32)
        h = _relu(_relu(x @ self.w1 + self.b1) @ self.w2 + self.b2)
        own, by_task, by_robot, step_max, step_mean = self.w3_blocks
        if compiled:
            from robosched.learning.temporal.dispatch_kernels import group_max
        else:
            group_max = group_max_numpy
        task_max, robot_max = group_max(h, task_group, robot_group)  # rows grouped by task (select)
        # the head's first layer on [h, task max, robot max, step max, step mean], block by block
        z = h @ own + task_max @ by_task + robot_max @ by_robot + (
            h.max(axis=0) @ step_max + h.mean(axis=0) @ step_mean + self.b3)
        return (_relu(z) @ self.w4 + self.b4)[:, 0]
