"""The default training mix of the hop policy, in a module of its own.

Why apart from :mod:`~robosched.learning.transport.hop_train`: the ``train transport-hop``
command shows this mix as its ``--mix`` default when the CLI starts, and the training
module imports torch; kept here, ``robosched --help`` and every other command start
without loading torch.
"""

from __future__ import annotations

#: (preset or "jobshop-NxM", share of the training mix)
DEFAULT_MIX: tuple[tuple[str, float], ...] = (
    ("jobshop-10x10", 0.15), ("jobshop-15x10", 0.1), ("jobshop-15x15", 0.15), ("jobshop-20x10", 0.1),
    ("jobshop-20x15", 0.1), ("ifac-random", 0.2), ("bilge-ulusoy-random", 0.1), ("cell-20j", 0.05), ("agv-30j", 0.05),
)

__all__ = ["DEFAULT_MIX"]
