"""The ``train`` group: one command per learned policy (temporal, coalition, transport).

Each command's module imports its training code only when it runs, so registering the
group costs no torch import.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import typer

from robosched.errors import InputError

DEFAULT_CACHE = ".robosched-cache/experts"


@dataclass(frozen=True)
class Experts:
    """The CP-SAT experts an imitation ``train`` command learns from, as its options give
    them: ``instances`` generated instances (generator seed ``seed``), ``expert_time``
    deterministic seconds of CP-SAT each, solved by ``workers`` processes or on
    ``cluster`` (``tcp://HOST:PORT``, ``local:N`` or ``None``), cached in ``cache``.

    One record, so the temporal and coalition commands check, solve and describe their
    experts the same way."""

    instances: int
    seed: int
    cache: str | Path
    expert_time: float
    workers: int
    cluster: Any

    def checked(self, epochs: int) -> Experts:
        """These options (and the command's ``epochs``) checked before anything runs: the
        expert time as seconds, the cluster parsed (bad ones: one line, exit 2)."""
        from robosched.learning.expert_cache import check_train_arguments

        expert_time, spec = check_train_arguments(self.instances, epochs, self.expert_time, self.cluster)
        return replace(self, expert_time=expert_time, cluster=spec)

    def dataset_options(self, **more: Any) -> dict[str, Any]:
        """The keywords of a kind's ``expert_dataset`` for these experts; ``more`` adds or overrides."""
        return {
            "seed": self.seed, "cache_dir": self.cache, "time_limit": self.expert_time, "workers": self.workers,
            "cluster": self.cluster, **more,
        }

    def record(self, preset: str) -> dict[str, Any]:
        """What a checkpoint's ``settings.extra`` says about these experts (of ``preset``)."""
        return {"instances": self.instances, "expert_time": self.expert_time, "preset": preset, "expert_seed": self.seed}


def trained_line(out: str | Path, best_epoch: Any, history: list[dict[str, Any]]) -> str:
    """The line a train command ends with: what it wrote, its best epoch and last loss."""
    return (
        f"wrote {out} and {Path(out).with_suffix('.png')}: best epoch {best_epoch}, "
        f"last loss {history[-1]['loss']:.4g}"
    )


def jobs_option(jobs: int | None, workers: int | None, default: int = 2) -> int:
    """The train commands' parallelism: ``--jobs``/``-j``, named as ``report``'s; ``--workers``,
    the old name, still works (hidden from the help), but not both at once."""
    if jobs is not None and workers is not None:
        raise InputError("--workers", "is the old name of --jobs; give only --jobs")
    return next((n for n in (jobs, workers) if n is not None), default)


def register(app: typer.Typer) -> None:
    """Add the ``train`` group to ``app`` (or reuse one registered already) with its commands."""
    group = next(
        (g.typer_instance for g in app.registered_groups if g.name == "train" and g.typer_instance is not None), None
    )
    if group is None:
        group = typer.Typer(help="Train learned policies.", no_args_is_help=True)
        app.add_typer(group, name="train")

    from robosched.cli import train_coalition, train_dispatch, train_hop, train_temporal, train_transport

    train_coalition.register(group)  # ``train coalition`` (DBGM)
    train_transport.register(group)  # ``train transport`` (DQN)
    train_hop.register(group)  # ``train transport-hop`` (the size-agnostic hop policy)
    train_temporal.register(group)  # ``train temporal-distill`` and ``train temporal`` (RoboGNN)
    train_dispatch.register(group)  # ``train temporal-dispatch`` (the learned dispatcher)
