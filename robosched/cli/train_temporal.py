"""``robosched train temporal`` and ``train temporal-distill``: CP-SAT experts + imitation
(then DAgger), and distillation into a narrower network.

The training itself is imported only when a command runs, so the CLI starts without torch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from robosched.cli.train import DEFAULT_CACHE, Experts, jobs_option, trained_line


def train_temporal(
    experts: Experts,
    epochs: int,
    out: str | Path,
    *,
    lr: float = 1e-4,
    batch_size: int = 8,
    show_progress: bool = True,
    dagger_rounds: int = 0,
    dagger_states: int = 4,
    dagger_epochs: int = 10,
    dagger_expert_time: float = 1.0,
    dagger_sizes: str = "",
    val_sizes: str = "",
    hidden: int = 64,
    heads: int = 8,
    layers: int = 3,
    dagger_steps: int = 0,
    choice_weight: float = 0.0,
    equivalent_labels: bool = False,
) -> list[dict[str, Any]]:
    """Generate (or reuse) ``experts.instances`` CP-SAT experts, train, write ``out`` and its PNG.

    ``experts.cluster`` (``tcp://host:port`` or ``local:N``) solves the experts on Dask
    instead of ``experts.workers`` local processes; the cached experts, and so the
    training, are the same. ``dagger_rounds`` rounds of DAgger follow the imitation (see
    :mod:`robosched.learning.temporal.train`), on the training instances and on
    ``dagger_sizes`` (``PRESET:COUNT,...``, generated with seed ``experts.seed + 1``);
    ``val_sizes`` (same form, seed ``experts.seed + 2``) adds CP-SAT experts of those
    presets to the validation rollouts that choose the checkpoint.
    """
    from robosched.errors import InputError
    from robosched.generators import generate
    from robosched.learning.expert_cache import experts_with_status
    from robosched.problems.common import check_time_limit

    experts = experts.checked(epochs)
    if dagger_rounds < 0:
        raise InputError("--dagger-rounds", f"must be >= 0, got {dagger_rounds}")
    if dagger_states < 1:
        raise InputError("--dagger-states", f"must be >= 1, got {dagger_states}")
    if dagger_epochs < 1:
        raise InputError("--dagger-epochs", f"must be >= 1, got {dagger_epochs}")
    dagger_expert_time = check_time_limit(dagger_expert_time, "--dagger-expert-time")
    check_network_shape(hidden, heads, layers)
    if dagger_steps < 0:
        raise InputError("--dagger-steps", f"must be >= 0, got {dagger_steps}")
    if not choice_weight >= 0:
        raise InputError("--choice-weight", f"must be >= 0, got {choice_weight}")
    extra_sizes = parse_sizes(dagger_sizes, "--dagger-sizes")
    validation_sizes = parse_sizes(val_sizes, "--val-sizes")
    from robosched.learning.temporal.experts import expert_dataset
    from robosched.learning.temporal.train import TrainSettings, train

    seed = experts.seed
    solved, console = experts_with_status(
        lambda progress: expert_dataset(experts.instances, **experts.dataset_options(progress=progress)),
        experts.instances,
        show_progress,
    )
    val_extra = []
    for preset, count in validation_sizes:
        val_extra += expert_dataset(count, **experts.dataset_options(seed=seed + 2, preset=preset))
    dagger_problems = [p for preset, count in extra_sizes for p in generate("temporal", preset, count, seed=seed + 1)]
    settings = TrainSettings(
        epochs=epochs, lr=lr, batch_size=batch_size, seed=seed, hidden=hidden, heads=heads, layers=layers,
        dagger_rounds=dagger_rounds, dagger_steps=dagger_steps, choice_weight=choice_weight,
        equivalent_labels=equivalent_labels,
        dagger_states=dagger_states, dagger_epochs=dagger_epochs, dagger_expert_time=dagger_expert_time,
        workers=experts.workers,
        extra={
            **experts.record("small"),
            "mask": "stn-exact+ready+lookahead(capacity)", "dagger_sizes": dagger_sizes, "val_sizes": val_sizes,
        },
    )
    _, history = train(
        solved, out, settings, show_progress=show_progress, dagger_problems=dagger_problems, val_extra=val_extra,
    )
    console.print(
        f"{trained_line(out, settings.extra.get('best_epoch'), history)}, "
        f"validation solved {history[-1]['val_solved']:.2f}"
    )
    return history


#: the instances the shipped fast checkpoint was distilled on, and validated on
DISTILL_SIZES = "small:120,small-r10:30,medium:60,medium-r10:20,large:20,large-r10:10"
DISTILL_VAL_SIZES = "small:8,medium:8,large-r5:6,large-r10:4,medium-r10:4"


def distill_temporal(
    out: str | Path,
    *,
    teacher: str = "default",
    sizes: str = DISTILL_SIZES,
    val_sizes: str = DISTILL_VAL_SIZES,
    seed: int = 0,
    hidden: int = 32,
    heads: int = 4,
    layers: int = 3,
    rounds: int = 1,
    epochs: int = 6,
    lr: float = 1e-3,
    show_progress: bool = True,
) -> list[dict[str, Any]]:
    """Distil ``teacher`` into a ``hidden``-wide network on generated ``sizes`` (generator
    seed ``seed + 100``, validation ``val_sizes`` with ``seed + 101``: instances the
    teacher's training and the benchmarks never drew); ``seed`` also seeds the student's
    initialisation, noise and shuffling. Writes ``out`` and its PNG."""
    from robosched.errors import InputError
    from robosched.generators import generate

    check_network_shape(hidden, heads, layers)
    if rounds < 0:
        raise InputError("--rounds", f"must be >= 0, got {rounds}")
    if epochs < 1:
        raise InputError("--epochs", f"must be >= 1, got {epochs}")
    if not lr > 0:
        raise InputError("--lr", f"must be > 0, got {lr}")
    train_sizes = parse_sizes(sizes, "--sizes")
    validation = parse_sizes(val_sizes, "--val-sizes")
    if not train_sizes:
        raise InputError("--sizes", "names no instances to distil on")
    from robosched.learning.temporal.distill import DistillSettings, distill
    from robosched.learning.temporal.policy import load_model

    try:
        model, _ = load_model(teacher)
    except InputError as exc:  # name the option the user typed, not the method option
        raise InputError("--teacher", exc.message) from None
    problems = [p for preset, count in train_sizes for p in generate("temporal", preset, count, seed=seed + 100)]
    val = [p for preset, count in validation for p in generate("temporal", preset, count, seed=seed + 101)]
    settings = DistillSettings(
        hidden=hidden, heads=heads, layers=layers, rounds=rounds, epochs=epochs, lr=lr, seed=seed, teacher=str(teacher),
        extra={"sizes": sizes, "val_sizes": val_sizes, "instance_seed": seed + 100},
    )
    _, history = distill(model, problems, val, out, settings, show_progress=show_progress)
    best = max(history, key=lambda h: (h["val_solved"], -h["val_ratio"]))
    print(f"wrote {out} and {Path(out).with_suffix('.png')}: best epoch {best['epoch']}, validation solved "
          f"{best['val_solved']:.2f}, makespan / teacher {best['val_ratio']:.3f}")
    return history


def check_network_shape(hidden: int, heads: int, layers: int) -> None:
    """A RoboGNN's width, heads and depth as the train commands take them; bad ones
    name their option."""
    from robosched.errors import InputError
    from robosched.learning.settings import MAX_HEADS, MAX_HIDDEN, MAX_LAYERS

    # the limits a checkpoint is loaded under: train nothing that could not be read back
    if not 1 <= heads <= MAX_HEADS:
        raise InputError("--heads", f"must be in [1, {MAX_HEADS}], got {heads}")
    if hidden < 1 or hidden > MAX_HIDDEN or hidden % heads:
        raise InputError("--hidden", f"must be a multiple of --heads ({heads}) in [1, {MAX_HIDDEN}], got {hidden}")
    if not 1 <= layers <= MAX_LAYERS:
        raise InputError("--layers", f"must be in [1, {MAX_LAYERS}], got {layers}")


def parse_sizes(text: str, field: str) -> list[tuple[str, int]]:
    """``"medium:120,medium-r10:40"`` -> [("medium", 120), ("medium-r10", 40)]; bad
    input names ``field``."""
    from robosched.errors import InputError
    from robosched.generators.temporal import presets

    out: list[tuple[str, int]] = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        preset, sep, count = part.partition(":")
        if not sep or not count.strip().isdigit() or int(count) < 1:
            raise InputError(field, f"expected PRESET:COUNT (COUNT >= 1), got {part!r}")
        if preset.strip() not in presets():
            raise InputError(field, f"unknown temporal preset {preset.strip()!r} (known: {', '.join(presets())})")
        out.append((preset.strip(), int(count)))
    return out


def register(group: typer.Typer) -> None:
    """Add ``temporal-distill`` and ``temporal`` to the ``train`` group."""

    @group.command("temporal-distill")
    def temporal_distill(
        out: Annotated[Path, typer.Option("--out", "-o", help="Checkpoint to write (and OUT.png).")] = Path(
            "temporal_gnn_fast.pt"),
        teacher: str = typer.Option("default", "--teacher", help="The network to imitate: a checkpoint file, or "
                                    "a shipped name (default, fast)."),
        sizes: str = typer.Option(DISTILL_SIZES, "--sizes", help="Generated instances, PRESET:COUNT,..."),
        val_sizes: str = typer.Option(DISTILL_VAL_SIZES, "--val-sizes", help="Validation instances, PRESET:COUNT,..."),
        seed: int = typer.Option(0, "--seed", help="Seeds the student, noise and shuffling; the instances use "
                                 "seed + 100 (validation: seed + 101)."),
        hidden: int = typer.Option(32, "--hidden", help="Width of the student's GAT layers and Q head."),
        heads: int = typer.Option(4, "--heads", help="Attention heads per layer (divides --hidden)."),
        layers: int = typer.Option(3, "--layers", help="GAT layers."),
        rounds: int = typer.Option(1, "--rounds", help="Rounds on the states the student itself reaches."),
        epochs: int = typer.Option(6, "--epochs", help="Epochs per round."),
        lr: float = typer.Option(1e-3, "--lr", help="Adam learning rate."),
    ) -> None:
        """Distil the temporal policy into a faster network.

        A narrower network; no solver: the teacher labels the states.
        """
        distill_temporal(out, teacher=teacher, sizes=sizes, val_sizes=val_sizes, seed=seed, hidden=hidden,
                         heads=heads, layers=layers, rounds=rounds, epochs=epochs, lr=lr)

    @group.command("temporal")
    def temporal(
        instances: int = typer.Option(300, "--instances", help="Generated small instances solved by CP-SAT."),
        epochs: int = typer.Option(20, "--epochs", help="Passes over the expert state-action pairs."),
        out: Annotated[Path, typer.Option("--out", "-o", help="Checkpoint to write (and OUT.png).")] = Path("temporal_gnn.pt"),
        seed: int = typer.Option(0, "--seed", help="Seeds instances, initialisation and shuffling."),
        cache: Annotated[Path, typer.Option("--cache", help="Folder for cached expert schedules.")] = Path(DEFAULT_CACHE),
        expert_time: float = typer.Option(5.0, "--expert-time", help="CP-SAT deterministic time per instance."),
        jobs: int | None = typer.Option(None, "--jobs", "-j", help="Parallel processes solving experts [default: 2]."),
        workers: int | None = typer.Option(None, "--workers", hidden=True, help="Old name of --jobs."),
        lr: float = typer.Option(1e-4, "--lr", help="Adam learning rate."),
        cluster: str | None = typer.Option(
            None,
            "--cluster",
            help="Solve the experts on Dask instead of local processes: tcp://HOST:PORT of a running scheduler, "
            "or local:N to start N worker processes here (1 thread each). Needs robosched[distributed].",
        ),
        dagger_rounds: int = typer.Option(
            0, "--dagger-rounds", help="Rounds of DAgger after imitation: CP-SAT completes partial schedules the "
            "policy built, and the network is retrained on them too.",
        ),
        dagger_states: int = typer.Option(4, "--dagger-states", help="Partial schedules labelled per instance and round."),
        dagger_epochs: int = typer.Option(10, "--dagger-epochs", help="Epochs per DAgger round."),
        dagger_expert_time: float = typer.Option(
            1.0, "--dagger-expert-time", help="CP-SAT deterministic seconds per DAgger label."
        ),
        dagger_sizes: str = typer.Option(
            "", "--dagger-sizes", help="Extra DAgger instances, PRESET:COUNT,... (e.g. medium:120,medium-r10:40)."
        ),
        val_sizes: str = typer.Option(
            "", "--val-sizes", help="Extra validation experts, PRESET:COUNT,... (e.g. medium:30)."
        ),
        hidden: int = typer.Option(64, "--hidden", help="Width of the GAT layers and the Q head."),
        heads: int = typer.Option(8, "--heads", help="Attention heads per layer (divides --hidden)."),
        layers: int = typer.Option(3, "--layers", help="GAT layers."),
        dagger_steps: int = typer.Option(
            0, "--dagger-steps", help="Samples kept after each DAgger state (0: its whole completion)."
        ),
        choice_weight: float = typer.Option(
            0.0, "--choice-weight", help="Weight of a cross-entropy term on the expert's pair (0: the paper's loss)."
        ),
        equivalent_labels: bool = typer.Option(
            False, "--equivalent-labels/--single-labels",
            help="Treat the expert's same-start pairs as equally right (not as wrong alternatives).",
        ),
    ) -> None:
        """Train the temporal RoboGNN policy.

        By imitation of CP-SAT schedules (then DAgger).
        """
        train_temporal(
            Experts(instances, seed, cache, expert_time, jobs_option(jobs, workers), cluster), epochs, out,
            lr=lr, dagger_rounds=dagger_rounds, dagger_states=dagger_states, dagger_epochs=dagger_epochs,
            dagger_expert_time=dagger_expert_time, dagger_sizes=dagger_sizes, val_sizes=val_sizes,
            hidden=hidden, heads=heads, layers=layers, dagger_steps=dagger_steps, choice_weight=choice_weight,
            equivalent_labels=equivalent_labels,
        )
