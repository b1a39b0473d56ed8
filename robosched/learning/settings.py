"""Settings every learned kind shares: network size bounds and the fields the loops read.

Why one place: a ``train`` command refuses the same sizes a checkpoint may not ask for,
and the shared imitation and DAgger loops (:mod:`robosched.learning.imitation`) read the
same fields from each kind's own settings dataclass, so those are named once here.
"""

from __future__ import annotations

from typing import Any, Protocol

# A checkpoint is input like any other file: its sizes are checked before a layer is built,
# so a file cannot make robosched allocate 160 GB (``hidden=200000``) or build layers for
# minutes (``layers=100000``). The shipped networks are 32-256 wide and 2-3 layers deep.
MAX_HIDDEN = 4096
MAX_LAYERS = 16
MAX_HEADS = 64


class LoopSettings(Protocol):
    """The fields of a kind's training settings that :func:`~robosched.learning.imitation.imitate`
    and :func:`~robosched.learning.imitation.run_dagger` read and write (each kind's
    ``TrainSettings`` dataclass has them)."""

    epochs: int
    batch_size: int
    lr: float
    dagger_rounds: int
    dagger_states: int
    dagger_epochs: int
    dagger_expert_time: float
    workers: int
    extra: dict[str, Any]
