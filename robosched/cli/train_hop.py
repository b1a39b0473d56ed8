"""``robosched train transport-hop``: the size-agnostic hop policy (method ``hopnet``).

Imitation of the best demonstration (the rules', CP-SAT's on job shops), then
self-labelling rounds (see :mod:`robosched.learning.transport.hop_train`)
on a mix of generated job shops and robot cells; the benchmark sets (Taillard, the fixed
IFAC cell, Bilge-Ulusoy's instances) are never trained on. :func:`register` adds the
command to the ``train`` group that :mod:`robosched.cli.train` creates.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer


def parse_mix(text: str) -> tuple[tuple[str, float], ...]:
    """``"jobshop-10x10:0.3,ifac-random:0.7"`` -> the mix; bad names or weights are InputError."""
    from robosched.errors import InputError
    from robosched.generators.transport import presets

    out = []
    for item in (x.strip() for x in text.split(",") if x.strip()):
        name, _, weight = item.partition(":")
        try:
            w = float(weight) if weight else 1.0
        except ValueError:
            raise InputError("--mix", f"weight of {name!r} is not a number: {weight!r}") from None
        if w <= 0:
            raise InputError("--mix", f"weight of {name!r} must be > 0, got {w}")
        if name.startswith("jobshop-"):
            size = name.removeprefix("jobshop-").split("x")
            if len(size) != 2 or not all(s.isdigit() and 1 <= int(s) <= 200 for s in size):
                raise InputError("--mix", f"{name!r}: a job shop is jobshop-NxM with 1 <= N, M <= 200")
        elif name not in presets():
            raise InputError("--mix", f"{name!r} is neither jobshop-NxM nor a transport preset ({', '.join(presets())})")
        out.append((name, w))
    if not out:
        raise InputError("--mix", "no families")
    return tuple(out)


def register(group: typer.Typer) -> None:
    """Add ``transport-hop`` to the ``train`` group."""
    from robosched.learning.transport.hop_mix import DEFAULT_MIX

    default_mix = ",".join(f"{f}:{w}" for f, w in DEFAULT_MIX)

    @group.command("transport-hop")
    def transport_hop(
        out: Annotated[Path, typer.Option("--out", "-o", help="Checkpoint to write (and OUT.json).")] = Path(
            "transport_hopnet.pt"),
        mix: str = typer.Option(default_mix, "--mix", help="Training families and weights: jobshop-NxM or presets."),
        instances: int = typer.Option(240, "--instances", min=1, help="Training instances in all."),
        val: int = typer.Option(6, "--val", min=1, help="Validation instances per family (other seeds)."),
        rounds: int = typer.Option(5, "--rounds", min=0, help="Self-labelling rounds after imitation."),
        samples: int = typer.Option(16, "--samples", min=1, help="Sampled rollouts per instance and round."),
        imitation_epochs: int = typer.Option(8, "--imitation-epochs", min=0,
                                             help="Epochs of imitation of the best demonstration."),
        expert_time: float = typer.Option(0.02, "--expert-time", min=0.0, max=10.0,
                                          help="CP-SAT's seconds per operation of a job shop's demonstration (0: none)."),
        epochs: int = typer.Option(3, "--epochs", min=1, help="Epochs per self-labelling round."),
        hidden: int = typer.Option(64, "--hidden", min=4, max=1024, help="Embedding width."),
        blocks: int = typer.Option(2, "--blocks", min=0, max=8, help="Attention blocks."),
        seed: int = typer.Option(0, "--seed", min=0, help="Seeds instances, initialisation and sampling."),
        init: Annotated[Path | None, typer.Option("--init", help="Continue from this hopnet checkpoint.")] = None,
    ) -> None:
        """Train hopnet, the size-agnostic transport policy.

        Imitation of the best rule or CP-SAT schedule, then self-labelling rounds on
        generated job shops and robot cells.
        """
        import time

        from rich.console import Console

        from robosched.errors import InputError
        from robosched.learning.transport.hop_train import HopSettings, train

        if hidden % 4:
            raise InputError("--hidden", f"must be a multiple of 4 (the attention heads), got {hidden}")
        console = Console(stderr=True, soft_wrap=True)
        s = HopSettings(instances=instances, val_instances=val, rounds=rounds, samples=samples,
                        imitation_epochs=imitation_epochs, expert_time=expert_time, epochs=epochs, hidden=hidden,
                        blocks=blocks, seed=seed, mix=parse_mix(mix), init=None if init is None else str(init))
        t0 = time.perf_counter()
        history = train(s, out, progress=lambda m: console.print(m))
        best = min(history, key=lambda r: r["val_ratio"])
        summary = {
            "command": f"robosched train transport-hop --mix {mix} --instances {instances} --val {val} "
            f"--rounds {rounds} --samples {samples} --imitation-epochs {imitation_epochs} --expert-time {expert_time:g} "
            f"--epochs {epochs} "
            f"--hidden {hidden} --blocks {blocks} --seed {seed} --out {out}" + (f" --init {init}" if init else ""),
            "train_s": round(time.perf_counter() - t0, 1),
            "best_phase": best["phase"], "validation_vs_best_rule": best["val_ratio"],
            "validation_by_family": best["val_by_family"],
            "history": history,
        }
        Path(out).with_suffix(".json").write_text(json.dumps(summary, indent=2) + "\n")
        console.print(f"wrote {out} and {Path(out).with_suffix('.json')}: best {best['phase']}, validation "
                      f"{best['val_ratio']:.4f} x the best rule per instance")
