"""The imitation and DAgger loops every learned kind trains with.

Why one place: the temporal GNN and the coalition DBGM learn the same way. :func:`fit`
runs epochs of seeded mini-batches with a per-epoch validation callback and keeps the
best epoch as the checkpoint. :func:`run_dagger` then rolls the best policy out, has
CP-SAT label some of the states it reached (:func:`label_states`, in worker processes
with a deterministic time limit, so the labels are the same on every run), adds those
samples and trains again on the union. A kind supplies only its loss, its validation,
its rollout states and how a labelled state becomes samples.
"""

from __future__ import annotations

import contextlib
import functools
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

import numpy as np

from robosched.learning.settings import LoopSettings

T = TypeVar("T")


def holdout(experts: Sequence[T], fraction: float, rng: np.random.Generator) -> tuple[list[T], list[T]]:
    """(validation, training) experts: ``fraction`` of them held out, drawn by ``rng``,
    and none held out under 10 experts (too few to validate on)."""
    order = rng.permutation(len(experts))
    n_val = round(fraction * len(experts)) if len(experts) >= 10 else 0
    return [experts[i] for i in order[:n_val]], [experts[i] for i in order[n_val:]]


def begin(experts: Sequence[T], s: Any) -> tuple[np.random.Generator, list[T], list[T]]:
    """How every imitation ``train`` starts: no experts is an error, everything is seeded
    with ``s.seed``, and ``s.val_fraction`` of the experts are held out (:func:`holdout`).

    Returns (the shuffling generator, the validation experts, the training experts)."""
    if not experts:
        raise ValueError("no expert schedules to train on")
    rng = seed_everything(s.seed)
    return (rng, *holdout(experts, s.val_fraction, rng))


def label_in_workers(
    fn: Callable[[Any], Any], jobs: Sequence[Any], workers: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> list[Any]:
    """``fn(job)`` for every job, in ``workers`` processes (``<= 1``: here), in job order;
    ``None`` where ``fn`` returned none or its job failed. A DAgger round's CP-SAT labels:
    a hard state may have no label, but every job failing means a broken worker, so that
    raises RuntimeError. ``progress(done, total)`` is called as jobs finish."""
    from robosched.executors import run_unordered

    out: list[Any] = [None] * len(jobs)
    errors: list[BaseException] = []
    index = {id(j): k for k, j in enumerate(jobs)}
    results: Any = ((j, fn(j), None) for j in jobs) if workers <= 1 else run_unordered(fn, list(jobs), workers=workers)
    with contextlib.closing(results) if workers > 1 else contextlib.nullcontext():
        for n, (job, data, exc) in enumerate(results, 1):
            if exc is not None:
                errors.append(exc)
            else:
                out[index[id(job)]] = data
            if progress:
                progress(n, len(jobs))
    if jobs and len(errors) == len(jobs):
        raise RuntimeError(f"every DAgger label failed (first: {type(errors[0]).__name__}: {errors[0]})")
    return out


def seed_everything(seed: int) -> np.random.Generator:
    """One torch thread, seeded torch; the numpy generator for shuffling."""
    import torch

    torch.manual_seed(seed)
    torch.set_num_threads(1)
    return np.random.default_rng(seed)


def label_states(
    states: Sequence[Any],
    worker: Callable[[float, Any], dict | None],
    expert_time: float,
    workers: int = 2,
    progress: Callable[[int, int], None] | None = None,
    job: Callable[[Any], Any] | None = None,
) -> list[tuple[Any, Any]]:
    """Each state with its expert completion, a :class:`~robosched.problems.schedule.Schedule`
    (states the expert found none for are dropped). ``worker(expert_time, job(state))``
    (picklable) returns a schedule dict or ``None``; ``job`` turns a state into what
    travels to the worker (default: the state itself). A RuntimeError when every label
    failed (a broken worker, not a hard state)."""
    from robosched.problems.schedule import Schedule

    jobs = list(states) if job is None else [job(s) for s in states]
    data = label_in_workers(functools.partial(worker, float(expert_time)), jobs, workers, progress)
    return [(state, Schedule.from_dict(d)) for state, d in zip(states, data) if d is not None]


@dataclass
class LoopSpec:
    """What :func:`fit` needs from a kind.

    ``step(batch) -> (loss tensor, {part: float})`` for a list of samples;
    ``validate() -> {figure: float}`` after each epoch; ``better(row, best_row)`` says
    whether an epoch's row beats the best so far; ``save(history)`` writes the checkpoint
    of the current weights; ``describe(row)`` is the epoch's progress line."""

    step: Callable[[list[Any]], tuple[Any, dict[str, float]]]
    validate: Callable[[], dict[str, float]]
    better: Callable[[dict, dict], bool]
    save: Callable[[list[dict]], None]
    describe: Callable[[dict], str]
    curve: Callable[[list[dict]], None] | None = None


@dataclass(frozen=True)
class EpochFigures:
    """The figures of a kind's epoch rows, named once for the progress line and the curve.

    A row holds ``epoch``, ``loss`` and ``seconds``, the loss parts ``losses`` names as
    (key, name), and the validation figures ``validation`` names as (key, name in the
    line, format, name on the curve); ``seconds`` is the format of the epoch's time and
    ``title`` the validation panel's (``None``: the curve's default)."""

    losses: tuple[tuple[str, str], ...]
    validation: tuple[tuple[str, str, str, str], ...]
    seconds: str = ".0f"
    title: str | None = None

    def describe(self, row: dict) -> str:
        """The epoch's progress line (:attr:`LoopSpec.describe`)."""
        parts = ", ".join(f"{name} {row[key]:.4g}" for key, name in self.losses)
        figures = ", ".join(f"{name} {row[key]:{form}}" for key, name, form, _ in self.validation)
        return f"epoch {row['epoch']}: loss {row['loss']:.4g} ({parts}), validation {figures}, {row['seconds']:{self.seconds}} s"

    def draw(self, path: Any, history: list[dict]) -> None:
        """The training curve of ``history``, written to ``path`` (PNG)."""
        from robosched.learning import training_curve

        title = () if self.title is None else (self.title,)
        training_curve.write_curve(
            path, history, [("loss", "loss"), *self.losses], [(key, name) for key, _, _, name in self.validation], *title
        )


def fit(
    samples: Sequence[Any],
    params: Any,
    spec: LoopSpec,
    *,
    epochs: int,
    batch_size: int,
    lr: float,
    rng: np.random.Generator,
    show_progress: bool = True,
    label: str = "training",
    history: list[dict] | None = None,
    best: dict | None = None,
) -> tuple[list[dict], dict | None]:
    """Adam over seeded mini-batches of ``samples``; (history, best row).

    Each epoch: shuffle with ``rng``, one optimiser step per batch, then
    ``spec.validate()``; the checkpoint is saved whenever ``spec.better`` says so; the
    curve is drawn once, when the loop ends. ``history`` and ``best`` continue an earlier
    call (a DAgger round): epochs are numbered on, and only a row better than ``best``
    saves."""
    import torch
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    opt = torch.optim.Adam(params, lr=lr)
    history = [] if history is None else history
    first = len(history)
    # the live bar only on a terminal: written to a file or a pipe, rich would leave its last
    # frame cut to 80 columns ("tra… epoch 2: … make…") and wrap the epoch lines
    live = show_progress and sys.stdout.isatty()
    progress = Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
        TextColumn("{task.fields[info]}"), disable=not live,
    )
    n = len(samples)
    n_batches = (n + batch_size - 1) // batch_size
    with progress, contextlib.ExitStack() as stack:
        if spec.curve is not None:  # once at the end (also after Ctrl-C): matplotlib is slow
            stack.callback(lambda: history and spec.curve(history))
        bar = progress.add_task(label, total=epochs * n_batches, info="")
        for epoch in range(first + 1, first + epochs + 1):
            t0 = time.perf_counter()
            perm = rng.permutation(n)
            sums: dict[str, float] = {}
            for b in range(n_batches):
                chunk = [samples[i] for i in perm[b * batch_size : (b + 1) * batch_size]]
                loss, parts = spec.step(chunk)
                opt.zero_grad()
                loss.backward()
                opt.step()
                for k, v in parts.items():
                    sums[k] = sums.get(k, 0.0) + v * len(chunk)
                progress.advance(bar)
            row: dict[str, Any] = {"epoch": epoch, **{k: v / n for k, v in sums.items()}}
            row["seconds"] = time.perf_counter() - t0
            row.update(spec.validate())
            history.append(row)
            line = spec.describe(row)
            progress.update(bar, info=line)
            if live:
                progress.console.print(line, soft_wrap=True)
            elif show_progress:
                print(line, flush=True)  # one plain, whole line per epoch
            if best is None or spec.better(row, best):
                best = row
                spec.save(history)
    return history, best


def imitate(
    samples: Sequence[Any], model: Any, spec: LoopSpec, s: LoopSettings, *, rng: np.random.Generator,
    show_progress: bool = True, label: str = "training",
) -> tuple[list[dict], dict | None]:
    """The imitation phase of a kind's ``train``: ``model`` in training mode, then
    :func:`fit` for ``s.epochs`` epochs of ``s.batch_size`` samples at ``s.lr``; (history, best row)."""
    model.train()
    return fit(
        samples, model.parameters(), spec, epochs=s.epochs, batch_size=s.batch_size, lr=s.lr, rng=rng,
        show_progress=show_progress, label=label,
    )


class DaggerStates(Protocol):
    """What :func:`run_dagger` needs from a kind's ``dagger`` module."""

    def visited_states(self, on: Sequence[Any], model: Any, per_instance: int, rng: np.random.Generator) -> list[Any]:
        ...

    def label_states(self, states: Sequence[Any], expert_time: float, workers: int = 2) -> list[tuple[Any, Any]]:
        ...


def run_dagger(
    samples: list[Any],
    model: Any,
    spec: LoopSpec,
    s: LoopSettings,
    *,
    kind: DaggerStates,
    on: Sequence[Any],
    samples_of: Callable[[Any, Any], list[Any]],
    best_weights: Callable[[], dict[str, Any]],
    rng: np.random.Generator,
    history: list[dict],
    best: dict | None,
    show_progress: bool = True,
) -> tuple[list[dict], dict | None]:
    """``s.dagger_rounds`` rounds of DAgger after imitation; (history, best row).

    Each round loads the best weights so far (``best_weights()``), rolls the policy out
    on ``on`` (``kind.visited_states``), has the expert label up to ``s.dagger_states``
    states per instance (``kind.label_states``), adds ``samples_of(state, completion)``
    to ``samples`` (in place) and trains ``s.dagger_epochs`` more epochs with
    :func:`fit`, numbering on. Each round's counts go to ``s.extra``."""
    for round_ in range(1, s.dagger_rounds + 1):
        model.load_state_dict(best_weights())
        model.eval()
        states = kind.visited_states(on, model, s.dagger_states, rng)
        labelled = kind.label_states(states, s.dagger_expert_time, s.workers)
        added = [x for state, completion in labelled for x in samples_of(state, completion)]
        samples += added
        s.extra = {**s.extra, f"dagger_round_{round_}": {
            "states": len(states), "labelled": len(labelled), "samples_added": len(added), "train_states": len(samples),
        }}
        if show_progress:
            print(f"DAgger round {round_}: {len(labelled)} of {len(states)} visited states labelled by CP-SAT, "
                  f"{len(added)} samples added ({len(samples)} in all)", flush=True)
        model.train()
        history, best = fit(
            samples, model.parameters(), spec, epochs=s.dagger_epochs, batch_size=s.batch_size, lr=s.lr, rng=rng,
            show_progress=show_progress, label=f"dagger round {round_}", history=history, best=best,
        )
    return history, best
