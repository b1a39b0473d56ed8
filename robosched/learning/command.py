"""``robosched train temporal`` (and ``train coalition``): expert generation + imitation training.

``register(app)`` adds the ``train`` group (or reuses one another module registered) with
the ``temporal`` command; the CLI module calls it, so torch is imported only when the
command runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

DEFAULT_CACHE = ".robosched-cache/experts"


def train_temporal(
    instances: int,
    epochs: int,
    out: str | Path,
    *,
    seed: int = 0,
    cache: str | Path = DEFAULT_CACHE,
    expert_time: float = 5.0,
    workers: int = 2,
    lr: float = 1e-4,
    batch_size: int = 8,
    show_progress: bool = True,
    cluster: str | None = None,
) -> list[dict[str, Any]]:
    """Generate (or reuse) ``instances`` CP-SAT experts, train, write ``out`` and its PNG.

    ``cluster`` (``tcp://host:port`` or ``local:N``) solves the experts on Dask instead of
    ``workers`` local processes; the cached experts, and so the training, are the same.
    """
    from robosched.learning.core import check_train_arguments, experts_with_status

    expert_time, spec = check_train_arguments(instances, epochs, expert_time, cluster)
    from robosched.learning.experts import expert_dataset
    from robosched.learning.train import TrainSettings, train

    experts, console = experts_with_status(
        lambda progress: expert_dataset(
            instances, seed=seed, cache_dir=cache, time_limit=expert_time, workers=workers, progress=progress,
            cluster=spec,
        ),
        instances,
        show_progress,
    )
    settings = TrainSettings(
        epochs=epochs, lr=lr, batch_size=batch_size, seed=seed,
        extra={
            "instances": instances, "expert_time": expert_time, "preset": "small", "expert_seed": seed,
            "mask": "stn-exact+ready+lookahead(capacity)",
        },
    )
    _, history = train(experts, out, settings, show_progress=show_progress)
    last = history[-1]
    console.print(
        f"wrote {out} and {Path(out).with_suffix('.png')}: best epoch {settings.extra.get('best_epoch')}, "
        f"last loss {last['loss']:.4g}, validation solved {last['val_solved']:.2f}"
    )
    return history


def register(app: typer.Typer) -> None:
    """Add ``train temporal`` to ``app`` (creating the ``train`` group if needed)."""
    group = next(
        (g.typer_instance for g in app.registered_groups if g.name == "train" and g.typer_instance is not None), None
    )
    if group is None:
        group = typer.Typer(help="Train learned policies.", no_args_is_help=True)
        app.add_typer(group, name="train")

    from robosched.learning.coalition.command import register as register_coalition

    register_coalition(group)  # ``train coalition`` (DBGM)

    from robosched.learning.transport.command import register as register_transport

    register_transport(group)  # ``train transport`` (DQN)

    @group.command("temporal")
    def temporal(
        instances: int = typer.Option(300, "--instances", help="Generated small instances solved by CP-SAT."),
        epochs: int = typer.Option(20, "--epochs", help="Passes over the expert state-action pairs."),
        out: Annotated[Path, typer.Option("--out", help="Checkpoint to write (and OUT.png).")] = Path("temporal_gnn.pt"),
        seed: int = typer.Option(0, "--seed", help="Seeds instances, initialisation and shuffling."),
        cache: Annotated[Path, typer.Option("--cache", help="Folder for cached expert schedules.")] = Path(DEFAULT_CACHE),
        expert_time: float = typer.Option(5.0, "--expert-time", help="CP-SAT deterministic time per instance."),
        workers: int = typer.Option(2, "--workers", help="Parallel processes solving experts."),
        lr: float = typer.Option(1e-4, "--lr", help="Adam learning rate."),
        cluster: str | None = typer.Option(
            None,
            "--cluster",
            help="Solve the experts on Dask instead of local processes: tcp://HOST:PORT of a running scheduler, "
            "or local:N to start N worker processes here (1 thread each). Needs robosched[distributed].",
        ),
    ) -> None:
        """Train the temporal RoboGNN policy by imitation of CP-SAT schedules."""
        train_temporal(
            instances, epochs, out, seed=seed, cache=cache, expert_time=expert_time, workers=workers, lr=lr,
            cluster=cluster,
        )
