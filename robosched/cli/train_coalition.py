"""``robosched train coalition``: CP-SAT experts on generated 6r-18t instances + DBGM imitation.

:func:`register` adds the ``coalition`` command to the ``train`` group that
:mod:`robosched.cli.train` creates; torch is imported only when it runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from robosched.cli.train import DEFAULT_CACHE, Experts, jobs_option, trained_line


def train_coalition(
    experts: Experts,
    epochs: int,
    out: str | Path,
    *,
    lr: float = 1e-3,
    preset: str = "6r-18t",
    show_progress: bool = True,
    **settings: Any,
) -> list[dict[str, Any]]:
    """Generate (or reuse) ``experts.instances`` CP-SAT experts of each preset in ``preset``
    (a comma-separated list: one training set over several distributions), train, write
    ``out`` and its PNG."""
    from robosched.learning.expert_cache import experts_with_status

    experts = experts.checked(epochs)
    from robosched.errors import InputError
    from robosched.generators import coalition as gen
    from robosched.learning.coalition.experts import expert_dataset
    from robosched.learning.coalition.objectives import MIX_SUFFIX
    from robosched.learning.coalition.train import TrainSettings, train

    presets = [p.strip() for p in preset.split(",") if p.strip()]
    known = gen.presets()
    # a "-mix" preset is its base preset's instances asked for every objective in turn
    unknown = [p for p in presets if p.removesuffix(MIX_SUFFIX) not in known]
    if not presets or unknown:
        raise InputError("--preset", f"unknown coalition preset {(unknown or [preset])[0]!r} (known: {', '.join(known)})")
    count = experts.instances

    def solve_all(progress: Any) -> list[Any]:
        out: list[Any] = []
        for k, name in enumerate(presets):
            out += expert_dataset(count, **experts.dataset_options(
                preset=name, progress=progress and (lambda done, _total, k=k: progress(k * count + done, total)),
            ))
        return out

    total = count * len(presets)
    solved, console = experts_with_status(solve_all, total, show_progress)
    s = TrainSettings(
        epochs=epochs, lr=lr, seed=experts.seed, workers=experts.workers,
        extra={**experts.record(preset), "expert_optimal": sum(e.optimal for e in solved)},
        **settings,
    )
    _, history = train(solved, out, s, show_progress=show_progress)
    console.print(trained_line(out, s.extra.get("best_epoch"), history))
    return history


def register(group: typer.Typer) -> None:
    """Add ``coalition`` to the ``train`` group."""

    @group.command("coalition")
    def coalition(
        instances: int = typer.Option(300, "--instances", help="Generated 6r-18t instances solved by CP-SAT."),
        epochs: int = typer.Option(40, "--epochs", help="Passes over the expert decision times."),
        out: Annotated[Path, typer.Option("--out", "-o", help="Checkpoint to write (and OUT.png).")] = Path(
            "dbgm-coalition.pt"
        ),
        seed: int = typer.Option(0, "--seed", help="Seeds instances, initialisation and shuffling."),
        cache: Annotated[Path, typer.Option("--cache", help="Folder for cached expert schedules.")] = Path(
            DEFAULT_CACHE
        ),
        expert_time: float = typer.Option(2.0, "--expert-time", help="CP-SAT deterministic time per instance."),
        jobs: int | None = typer.Option(None, "--jobs", "-j", help="Parallel processes solving experts [default: 2]."),
        workers: int | None = typer.Option(None, "--workers", hidden=True, help="Old name of --jobs."),
        lr: float = typer.Option(1e-3, "--lr", help="Adam learning rate."),
        lam: float = typer.Option(
            3.0, "--lam",
            help="Weight of L_non (Eq. 16) against L_exp. The paper uses 0.1; 3.0 (the default, and the shipped "
            "checkpoint's) gave a better validation objective here.",
        ),
        cluster: str | None = typer.Option(
            None, "--cluster",
            help="Solve the experts on Dask instead of local processes: tcp://HOST:PORT or local:N.",
        ),
        preset: str = typer.Option(
            "6r-18t", "--preset",
            help="Generator preset(s) of the training instances, comma-separated (--instances of each); "
            "PRESET-mix asks each instance for makespan, resource_cost and weighted in turn (one checkpoint for "
            "every objective).",
        ),
        wait: bool = typer.Option(
            False, "--wait/--no-wait",
            help="--wait lets busy robots and subteams compete, so the policy may keep a robot free for a task "
            "(as CP-SAT does); --no-wait (the default, the shipped checkpoint's) is the paper's non-delay rollout.",
        ),
        both: bool = typer.Option(
            False, "--both/--no-both",
            help="With --wait, each expert also gives its non-delay decision times (a waiting network rolls out "
            "both ways and keeps the better schedule).",
        ),
        subteams: str = typer.Option(
            "needed", "--subteams",
            help="Which teams compete in the training decision times: needed (the paper's rule) or always.",
        ),
        dagger_rounds: int = typer.Option(
            3, "--dagger-rounds", min=0,
            help="DAgger rounds after imitation: CP-SAT completes states the policy itself reached (0: imitation only).",
        ),
        dagger_states: int = typer.Option(6, "--dagger-states", min=1, help="States labelled per instance and round."),
        dagger_epochs: int = typer.Option(15, "--dagger-epochs", min=1, help="Epochs per DAgger round."),
    ) -> None:
        """Train the coalition DBGM policy.

        By imitation of CP-SAT schedules, then DAgger.
        """
        train_coalition(
            Experts(instances, seed, cache, expert_time, jobs_option(jobs, workers), cluster), epochs, out, lr=lr,
            preset=preset, lam=lam, wait=wait, both=both, subteams=subteams, dagger_rounds=dagger_rounds,
            dagger_states=dagger_states, dagger_epochs=dagger_epochs,
        )
