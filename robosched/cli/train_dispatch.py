"""``robosched train temporal-dispatch``: CP-SAT experts on several sizes + imitation (then
self-improvement) of the learned temporal dispatcher.

The training itself is imported only when the command runs, so the CLI starts without torch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from robosched.cli.train import DEFAULT_CACHE, jobs_option
from robosched.cli.train_temporal import parse_sizes

#: the experts the shipped dispatcher was trained on (ScheduleNet small to large; CP-SAT's xl schedules at 2 s were
#: worse than the dispatcher's own, and imitating them made it worse on xl)
DISPATCH_SIZES = "small:120,medium:60,large:30"
#: scale experts (``dispatch+lns`` schedules, see :mod:`robosched.learning.temporal.dispatch_experts`): none for the
#: shipped dispatcher. With ``xxl-r20:10,t1k-r50:6`` at 20 s each its held-out greedy schedules were no shorter
#: (t1k-r50 1.196 against 1.175 times the best known, t2k-r100 1.107 both; benchmarks/temporal_dispatch_compare.py)
SCALE_SIZES = ""
#: seconds of search per scale expert
SCALE_TIME = 20.0
DEFAULT_OUT = Path("temporal_dispatch.pt")
CACHE = Path(DEFAULT_CACHE)


def train_dispatch(
    out: str | Path,
    *,
    sizes: str = DISPATCH_SIZES,
    epochs: int = 12,
    seed: int = 0,
    cache: str | Path = DEFAULT_CACHE,
    expert_time: float = 2.0,
    workers: int = 2,
    lr: float = 3e-3,
    hidden: int = 32,
    improve_rounds: int = 1,
    improve_samples: int = 8,
    scale_sizes: str = SCALE_SIZES,
    scale_time: float = SCALE_TIME,
    show_progress: bool = True,
) -> list[dict[str, Any]]:
    """Solve (or reuse) the CP-SAT experts of ``sizes`` (``PRESET:COUNT,...``, seed ``seed``)
    and the ``dispatch+lns`` experts of ``scale_sizes`` (``scale_time`` seconds each, with
    the dispatcher shipped before), train the dispatcher on them, write ``out`` and its PNG
    (and its weights readable without torch); the epoch history."""
    from robosched.errors import InputError
    from robosched.learning.expert_cache import check_train_arguments, experts_with_status
    from robosched.learning.settings import MAX_HIDDEN

    presets = parse_sizes(sizes, "--sizes")
    scale = parse_sizes(scale_sizes, "--scale-sizes")
    if not scale_time > 0:
        raise InputError("--scale-time", f"must be > 0, got {scale_time}")
    if not presets:
        raise InputError("--sizes", "names no instances to train on")
    expert_time, _ = check_train_arguments(sum(c for _, c in presets), epochs, expert_time, None)
    if not 1 <= hidden <= MAX_HIDDEN:
        raise InputError("--hidden", f"must be in [1, {MAX_HIDDEN}], got {hidden}")
    if improve_rounds < 0 or improve_samples < 1:
        raise InputError("--improve-rounds", "rounds must be >= 0 and samples >= 1")
    if not lr > 0:
        raise InputError("--lr", f"must be > 0, got {lr}")
    from robosched.learning.temporal.dispatch_experts import scale_experts
    from robosched.learning.temporal.dispatch_train import DispatchSettings, train
    from robosched.learning.temporal.experts import expert_dataset

    def generate(progress: Any) -> list[Any]:
        small = [e for preset, count in presets for e in expert_dataset(
            count, seed=seed, cache_dir=cache, preset=preset, time_limit=expert_time, workers=workers,
            progress=progress)]
        return small + [e for preset, count in scale for e in scale_experts(
            count, seed=seed, cache_dir=cache, preset=preset, time_limit=scale_time, workers=workers,
            progress=progress)]

    experts, console = experts_with_status(generate, sum(c for _, c in presets + scale), show_progress)
    settings = DispatchSettings(
        epochs=epochs, lr=lr, hidden=hidden, seed=seed, improve_rounds=improve_rounds, improve_samples=improve_samples,
        extra={"sizes": sizes, "expert_time": expert_time, "expert_seed": seed, "scale_sizes": scale_sizes,
               "scale_time": scale_time},
    )
    _, history = train(experts, out, settings, show_progress=show_progress)
    best = settings.extra.get("best_epoch")
    row = next((h for h in history if h["epoch"] == best), history[-1])
    console.print(f"wrote {out} and {Path(out).with_suffix('.png')}: best epoch {best}, validation solved "
                  f"{row['val_solved']:.2f}, makespan / expert {row['val_ratio']:.3f}")
    return history


def temporal_dispatch(
    out: Annotated[Path, typer.Option("--out", "-o", help="Checkpoint to write (and OUT.png).")] = DEFAULT_OUT,
    sizes: str = typer.Option(DISPATCH_SIZES, "--sizes", help="Expert instances, PRESET:COUNT,..."),
    epochs: int = typer.Option(12, "--epochs", help="Passes over the expert decisions."),
    seed: int = typer.Option(0, "--seed", help="Seeds instances, initialisation and shuffling."),
    cache: Annotated[Path, typer.Option("--cache", help="Folder for cached expert schedules.")] = CACHE,
    expert_time: float = typer.Option(2.0, "--expert-time", help="CP-SAT deterministic time per instance."),
    jobs: int | None = typer.Option(None, "--jobs", "-j", help="Parallel processes solving experts [default: 2]."),
    lr: float = typer.Option(3e-3, "--lr", help="Adam learning rate."),
    hidden: int = typer.Option(32, "--hidden", help="Width of the pair encoder and the head."),
    improve_rounds: int = typer.Option(1, "--improve-rounds", help="Self-improvement rounds: noisy rollouts "
                                       "shorter than the expert's become the targets."),
    improve_samples: int = typer.Option(8, "--improve-samples", help="Noisy rollouts per instance and round."),
    scale_sizes: str = typer.Option(SCALE_SIZES, "--scale-sizes", help="Large instances whose experts are "
                                    "dispatch+lns schedules, PRESET:COUNT,... ('' for none)."),
    scale_time: float = typer.Option(SCALE_TIME, "--scale-time", help="Seconds of search per scale expert."),
) -> None:
    """Train the size-agnostic temporal dispatcher.

    By imitation of CP-SAT schedules on several sizes, then self-improvement.
    """
    train_dispatch(out, sizes=sizes, epochs=epochs, seed=seed, cache=cache, expert_time=expert_time,
                   workers=jobs_option(jobs, None), lr=lr, hidden=hidden, improve_rounds=improve_rounds,
                   improve_samples=improve_samples, scale_sizes=scale_sizes, scale_time=scale_time)


def register(group: typer.Typer) -> None:
    """Add ``temporal-dispatch`` (:func:`temporal_dispatch`) to the ``train`` group."""
    group.command("temporal-dispatch")(temporal_dispatch)
