"""``robosched train transport``: imitation of a rule-rollout (pilot) expert, DAgger, then Double DQN.

The paper's two regimes: ``--instances ifac-fixed`` (the fixed IFAC cell) and
``--instances ifac-random`` (a new generated cell per training instance); both together
plus the Bilge-Ulusoy-shaped cells (``ifac-random,bilge-ulusoy-random,ifac-fixed``, the
default) is what the shipped checkpoint used: one network for both shapes. Instance files (JSON)
may be listed too. :func:`register` adds the command to the ``train`` group that
:mod:`robosched.cli.train` creates.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer


def instance_sets(instances: str, count: int, val: int, seed: int) -> tuple[list[Any], list[Any]]:
    """(training, validation) problems for a comma-separated list of presets / JSON files.
    Generated presets give ``count`` training instances (seed ``seed``) and ``val``
    validation ones (seed ``seed + 1000``, never trained on); a fixed instance is in both."""
    from robosched.errors import InputError
    from robosched.generators import generate
    from robosched.generators.transport import presets
    from robosched.io import load_problem
    from robosched.problems import TransportProblem

    train_set: list[Any] = []
    val_set: list[Any] = []
    for item in (x.strip() for x in instances.split(",") if x.strip()):
        if item == "ifac-fixed":
            p = generate("transport", item, 1, seed)
            train_set += p
            val_set += p
        elif item in presets():
            train_set += generate("transport", item, count, seed)
            val_set += generate("transport", item, val, seed + 1000)
        elif Path(item).exists():
            p = load_problem(item)
            if not isinstance(p, TransportProblem):
                raise InputError("--instances", f"{item} is not a transport instance")
            train_set.append(p)
            val_set.append(p)
        else:
            raise InputError("--instances", f"{item!r} is neither a transport preset ({', '.join(presets())}) nor a file")
    if not train_set:
        raise InputError("--instances", "no training instances")
    return train_set, val_set


def train_transport(
    instances: str, episodes: int, out: str | Path, *, count: int = 200, val: int = 20, seed: int = 0,
    show_progress: bool = True, **settings: Any,
) -> list[dict[str, Any]]:
    """Build the instance sets, train (see :mod:`.train`), write ``out``, ``out.png`` and ``out.json``."""
    from rich.console import Console

    from robosched.errors import InputError
    from robosched.learning.transport.train import DqnSettings, train

    if episodes < 0 or count < 1 or val < 1:
        raise InputError("--episodes", "episodes must be >= 0, count and val >= 1")
    from robosched.learning.settings import MAX_HIDDEN

    hidden = settings.get("hidden", 1)
    if not 1 <= hidden <= MAX_HIDDEN:  # the limit a checkpoint is loaded under
        raise InputError("--hidden", f"must be in [1, {MAX_HIDDEN}], got {hidden}")
    console = Console(stderr=True, quiet=not show_progress, soft_wrap=True)  # whole lines off a terminal
    train_set, val_set = instance_sets(instances, count, val, seed)
    s = DqnSettings(episodes=episodes, seed=seed, **settings)
    s.extra.update(instances=instances, count=count, val=val)
    history = train(train_set, val_set, out, s, progress=lambda m: console.print(m))
    summary = {
        "command": f"robosched train transport --instances {instances} --episodes {episodes} --count {count} "
        f"--val {val} --seed {seed} --imitation-epochs {s.imitation_epochs} --hidden {s.hidden} "
        f"--dagger-rounds {s.dagger_rounds} --dagger-instances {s.dagger_instances} --value-weight {s.value_weight} "
        f"--arch {s.arch} --out {out}",
        "train_s": s.extra["train_s"], "best_episode": s.extra["best_episode"],
        "validation": {"instances": len(val_set), "solved": s.extra["best_val_solved"],
                       "mean_makespan": s.extra["best_val_makespan"], "mean_vs_bound": s.extra["best_val_ratio"]},
        "demonstrations": {"rules": s.extra["demo_rules"], "mean_makespan": s.extra["demo_makespan"]},
    }
    Path(out).with_suffix(".json").write_text(json.dumps(summary, indent=2) + "\n")
    console.print(f"wrote {out}, {Path(out).with_suffix('.png')} and {Path(out).with_suffix('.json')}: best episode "
                  f"{summary['best_episode']}, validation solved {summary['validation']['solved']:.2f}, "
                  f"mean makespan {summary['validation']['mean_makespan']:.1f}")
    return history


def register(group: typer.Typer) -> None:
    """Add ``transport`` to the ``train`` group."""

    @group.command("transport")
    def transport(
        instances: str = typer.Option(
            "ifac-random,bilge-ulusoy-random,ifac-fixed", "--instances",
            help="Comma-separated transport presets (ifac-random, ifac-fixed, bilge-ulusoy-random, tiny) and/or instance JSON files.",
        ),
        episodes: int = typer.Option(300, "--episodes", help="Deep Q-learning episodes after imitation."),
        out: Annotated[Path, typer.Option("--out", "-o", help="Checkpoint to write (and OUT.png, OUT.json).")] = Path(
            "transport_dqn.pt"
        ),
        count: int = typer.Option(200, "--count", help="Training instances per generated preset."),
        val: int = typer.Option(20, "--val", help="Validation instances per generated preset (other seed)."),
        seed: int = typer.Option(0, "--seed", help="Seeds instances, initialisation, exploration and sampling."),
        imitation_epochs: int = typer.Option(30, "--imitation-epochs", min=0, help="Imitation epochs on the pilot expert's episodes."),
        hidden: int = typer.Option(128, "--hidden", help="Hidden units per layer."),
        dagger_rounds: int = typer.Option(2, "--dagger-rounds", min=0, help="DAgger rounds after imitation."),
        dagger_instances: int = typer.Option(150, "--dagger-instances", min=1, help="Training instances the network drives per DAgger round."),
        arch: str = typer.Option("shared", "--arch", help="Q-network: shared (per-job weights) or mlp (flat)."),
        value_weight: float = typer.Option(
            1.0, "--value-weight", min=0.0,
            help="Weight of the value loss in imitation: Q regressed on the pilot's completion of every legal action.",
        ),
    ) -> None:
        """Train the transport DQN.

        Imitation of a pilot expert (every legal action completed by the rules), DAgger, then Double DQN.
        """
        train_transport(instances, episodes, out, count=count, val=val, seed=seed,
                        imitation_epochs=imitation_epochs, hidden=hidden, dagger_rounds=dagger_rounds,
                        dagger_instances=dagger_instances, arch=arch, value_weight=value_weight)
