"""What every learned scheduler in robosched shares (temporal GNN, coalition DBGM, ...).

A learned kind adds only its state, network and rollout; this module holds the rest:

* **expert cache** (:func:`cached_experts`): one JSON file per generated instance
  (problem, status, objective, schedule) in a folder named after the recipe, solved in
  parallel local processes or on a Dask cluster through :mod:`robosched.executors`;
  only the driver writes files, so an interrupted run resumes and a second training
  run with other settings reuses the same experts;
* **decision times** (:func:`decision_times`): an expert schedule split into the
  (state, action) steps of an event-driven policy, one step per distinct start time;
* **determinism** (:func:`seed_everything`): one torch thread, seeded torch and numpy;
* **checkpoints** (:func:`save_checkpoint`, :func:`load_checkpoint`): a plain dict with
  ``format``, ``version``, ``robosched_version``, ``state_dict``, ``settings`` and
  ``history``, written atomically with ``torch.save`` and read back with
  ``torch.load(weights_only=True)`` (nothing executable is ever unpickled);
* **training curve** (:func:`write_curve`): loss parts per epoch and validation figures,
  one PNG;
* **training loop** (:func:`fit`): epochs of seeded mini-batches, a per-epoch
  validation callback, the best epoch kept as the checkpoint, a rich progress bar.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# --------------------------------------------------------------------------- experts


class ExpertCacheError(RuntimeError):
    """Some expert instances could not be solved (their worker died); retried next run."""


def expert_record(problem: Any, result: Any) -> dict[str, Any]:
    """An expert cache file's content: the instance and what CP-SAT made of it."""
    return {
        "problem": problem.to_dict(),
        "status": str(result.status),
        "objective": result.objective,
        "schedule": None if result.schedule is None else result.schedule.to_dict(),
    }


def check_train_arguments(instances: int, epochs: int, expert_time: float, cluster: Any) -> tuple[float, Any]:
    """A ``train`` command's common arguments, checked before anything runs:
    (the expert time limit, the parsed cluster spec or ``None``)."""
    from robosched.errors import InputError
    from robosched.executors import EXTRA_HINT, distributed_available, parse_cluster
    from robosched.problems.common import check_time_limit

    expert_time = check_time_limit(expert_time, "--expert-time")
    if instances < 1:
        raise InputError("instances", f"must be >= 1, got {instances}")
    if epochs < 1:
        raise InputError("epochs", f"must be >= 1, got {epochs}")
    spec = parse_cluster(cluster, "--cluster")
    if spec is not None and not distributed_available():
        raise InputError("--cluster", f"--cluster {spec} needs dask.distributed: {EXTRA_HINT}")
    return expert_time, spec


def experts_with_status(
    generate: Callable[[Callable[[int, int], None]], list[Any]], instances: int, show_progress: bool
) -> tuple[list[Any], Any]:
    """Run ``generate(progress)`` under a rich status line; (the experts, the console).

    A failed expert run (:class:`ExpertCacheError`) and an empty result are bad input
    for the command: one line, exit 2."""
    from rich.console import Console

    from robosched.errors import InputError

    console = Console(stderr=True, quiet=not show_progress, soft_wrap=True)  # whole lines off a terminal
    with console.status("solving expert instances with CP-SAT") as status:

        def progress(done: int, total: int) -> None:
            status.update(f"solving expert instances with CP-SAT: {done}/{total}")

        try:
            experts = generate(progress)
        except ExpertCacheError as exc:
            raise InputError("--instances", str(exc)) from None
    console.print(f"{len(experts)} of {instances} instances have an expert schedule")
    if not experts:
        raise InputError("instances", "CP-SAT found no schedule for any generated instance")
    return experts, console


def cached_experts(
    folder: str | os.PathLike[str],
    count: int,
    solve_one: Callable[[int], dict[str, Any]],
    *,
    workers: int = 2,
    cluster: Any = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[Path]:
    """Make sure ``folder/00000.json .. folder/{count-1}.json`` exist; their paths.

    ``solve_one(index)`` (picklable: a module-level function or a ``functools.partial``)
    returns a file's content; it runs in ``workers`` processes (``<= 1``: here, one by
    one) or on the Dask ``cluster``. Instances already cached are not solved again. A
    worker that died leaves its instance uncached: :class:`ExpertCacheError` after the
    others are written.
    """
    from robosched.executors import run_unordered
    from robosched.io import write_json

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = [folder / f"{i:05d}.json" for i in range(count)]
    todo = [i for i, p in enumerate(paths) if not p.exists()]
    done = count - len(todo)
    if progress:
        progress(done, count)
    failed: list[tuple[int, BaseException]] = []
    if todo:
        if workers <= 1 and cluster is None:
            for i in todo:
                write_json(paths[i], solve_one(i))
                done += 1
                if progress:
                    progress(done, count)
        else:
            results = run_unordered(solve_one, todo, workers=workers, cluster=cluster)
            with contextlib.closing(results):  # Ctrl-C: the workers stop, the files written stay
                for i, data, exc in results:
                    if exc is not None:
                        failed.append((i, exc))
                        continue
                    write_json(paths[i], data)
                    done += 1
                    if progress:
                        progress(done, count)
    if failed:
        i, exc = failed[0]
        raise ExpertCacheError(
            f"{len(failed)} of {len(todo)} expert instances failed (first: {i}: {type(exc).__name__}: {exc}); "
            "the others are cached, run again to retry these"
        )
    return paths


def read_cached(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """A cache file's content; ``None`` when its solver found no schedule."""
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    if data.get("schedule") is None or data.get("status") not in ("optimal", "feasible"):
        return None
    return data


def decision_times(starts: Sequence[int | float]) -> list[tuple[float, list[int]]]:
    """Rows grouped by start time, earliest first: ``[(time, [row indices]), ...]``.

    An event-driven policy decides at each of these times; the expert's action at a
    time is the set of rows that start then (the state is everything before it)."""
    groups: dict[float, list[int]] = {}
    for i, s in enumerate(starts):
        groups.setdefault(float(s), []).append(i)
    return sorted(groups.items())


# --------------------------------------------------------------------------- determinism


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


# --------------------------------------------------------------------------- checkpoints


def checkpoint_payload(
    fmt: str, version: int, state_dict: dict[str, Any], settings: dict[str, Any], history: list[dict]
) -> dict[str, Any]:
    from robosched import __version__

    return {
        "format": fmt,
        "version": version,
        "robosched_version": __version__,
        "state_dict": {k: v.detach().clone() for k, v in state_dict.items()},
        "settings": settings,
        "history": history,
    }


def atomic_save(payload: dict[str, Any], path: str | os.PathLike[str]) -> None:
    """``torch.save`` to a temporary file, then rename: never a half-written checkpoint."""
    import torch

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.tmp")
    torch.save(payload, tmp)
    os.replace(tmp, p)


def keep_best(path: str | os.PathLike[str], fmt: str, what: str, model: Any, history: list[dict]) -> None:
    """After a training loop: load the best epoch's weights (the file at ``path`` holds
    them) into ``model``, and rewrite the file with the full ``history``."""
    best = load_checkpoint(path, fmt, what)
    model.load_state_dict(best["state_dict"])
    best["history"] = history
    atomic_save(best, path)


def save_checkpoint(
    path: str | os.PathLike[str], fmt: str, version: int, state_dict: dict[str, Any], settings: dict[str, Any],
    history: list[dict],
) -> None:
    atomic_save(checkpoint_payload(fmt, version, state_dict, settings, history), path)


# A checkpoint is input like any other file: its sizes are checked before a layer is built,
# so a file cannot make robosched allocate 160 GB (``hidden=200000``) or build layers for
# minutes (``layers=100000``). The shipped networks are 32-256 wide and 2-3 layers deep.
MAX_CHECKPOINT_BYTES = 1 << 30
MAX_HIDDEN = 4096
MAX_LAYERS = 16
MAX_HEADS = 64
_NOT_A_CHECKPOINT = "not a readable torch checkpoint (corrupt, truncated or another format)"


def _open_regular(path: str | os.PathLike[str]) -> Any:
    """``path`` opened for reading, refused unless it is a regular file of a sane size.
    Why non-blocking: opening a FIFO blocks until a writer comes, ignoring every time
    limit; with ``O_NONBLOCK`` the open returns and ``fstat`` tells what it is."""
    import stat

    from robosched.errors import InputError

    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise InputError("checkpoint", exc.strerror or "cannot be opened", file=str(path)) from None
    info = os.fstat(fd)
    problem = (
        "not a regular file" if not stat.S_ISREG(info.st_mode)
        else "empty file" if info.st_size == 0
        else f"larger than {MAX_CHECKPOINT_BYTES >> 20} MiB" if info.st_size > MAX_CHECKPOINT_BYTES
        else None
    )
    if problem:
        os.close(fd)
        raise InputError("checkpoint", problem, file=str(path))
    os.set_blocking(fd, True)
    return os.fdopen(fd, "rb")


def load_checkpoint(path: str | os.PathLike[str], fmt: str, what: str) -> dict[str, Any]:
    """Read a checkpoint safely (``weights_only=True``) and check its ``format`` and
    layout. Every failure is one :class:`~robosched.errors.InputError` naming the file;
    torch's own text is dropped, since it suggests ``weights_only=False``."""
    import torch

    from robosched.errors import InputError

    with _open_regular(path) as fh:
        try:
            data = torch.load(fh, map_location="cpu", weights_only=True)
        except Exception:  # UnpicklingError, EOFError, RuntimeError (zip), ...: all the same to the user
            raise InputError("checkpoint", _NOT_A_CHECKPOINT, file=str(path)) from None
    if not isinstance(data, dict) or data.get("format") != fmt:
        raise InputError("checkpoint", f"not a robosched {what} checkpoint", file=str(path))
    weights = data.get("state_dict")
    if not isinstance(weights, dict) or not weights or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in weights.items()
    ):
        raise InputError("checkpoint", "state_dict: missing or not a dict of tensors", file=str(path))
    if not isinstance(data.get("settings"), dict):
        raise InputError("checkpoint", "settings: missing or not a dict", file=str(path))
    return data


def checked_setting(data: dict[str, Any], name: str, default: int | None, high: int, low: int = 1) -> int:
    """Integer network setting ``name`` of a checkpoint (``default`` when absent), in
    ``[low, high]``; anything else is an :class:`~robosched.errors.InputError`."""
    from robosched.errors import InputError

    value = data["settings"].get(name, default)
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
        raise InputError("checkpoint", f"settings.{name} must be an integer in [{low}, {high}], got {value!r}")
    return value


def weight_shape(data: dict[str, Any], key: str, dims: int = 2) -> tuple[int, ...]:
    """The shape of weight ``key`` of a checkpoint; missing or of another rank is an
    :class:`~robosched.errors.InputError` (not a ``KeyError``)."""
    from robosched.errors import InputError

    tensor = data["state_dict"].get(key)
    if tensor is None or tensor.dim() != dims:
        raise InputError("checkpoint", f"state_dict: no {dims}-d weight {key!r}")
    return tuple(tensor.shape)


def build_checked(factory: Callable[[], Any], state_dict: dict[str, Any]) -> Any:
    """``factory()``'s network with ``state_dict`` loaded, in eval mode. The network is
    first built on torch's ``meta`` device (no memory) and its parameter names and shapes
    compared with the file's, so settings that disagree with the weights fail in
    microseconds with a message instead of allocating first."""
    import torch

    from robosched.errors import InputError

    with torch.device("meta"):
        probe = factory()
    want = {k: tuple(v.shape) for k, v in probe.state_dict().items()}
    got = {k: tuple(v.shape) for k, v in state_dict.items()}
    if want != got:
        wrong = sorted(set(want) ^ set(got)) or sorted(k for k in want if want[k] != got[k])
        raise InputError(
            "checkpoint", f"state_dict does not match its settings (first difference: {wrong[0]!r})"
        )
    model = factory()
    model.load_state_dict(state_dict)
    model.eval()
    return model


# --------------------------------------------------------------------------- curve


@functools.lru_cache(maxsize=8)
def cached_model(train_module: str, path: str, mtime: float) -> tuple[Any, dict[str, Any]]:
    """The network of the checkpoint at ``path`` (and its settings), read through
    ``train_module``'s ``load_checkpoint`` / ``model_from_checkpoint``; cached per file
    version (``mtime``), so a rollout does not reload torch weights each call."""
    from robosched.errors import InputError

    module = importlib.import_module(train_module)
    data = module.load_checkpoint(path)
    info = {k: v for k, v in data.items() if k not in ("state_dict", "history")}
    try:
        return module.model_from_checkpoint(data), info
    except InputError as exc:  # settings or weights that do not fit: name the file
        raise exc if exc.file else exc.with_file(path) from None


def load_model(
    path: str | os.PathLike[str] | None, default: Path, train_module: str, train_command: str
) -> tuple[Any, dict[str, Any]]:
    """A policy's network from ``path`` (default: its shipped checkpoint ``default``)."""
    from robosched.errors import InputError

    p = Path(path) if path is not None else default
    if not p.exists():
        raise InputError("checkpoint", f"no checkpoint at {p} (train one with `{train_command}`)")
    return cached_model(train_module, str(p.resolve()), p.stat().st_mtime)


def write_curve(
    path: str | os.PathLike[str],
    history: list[dict],
    loss_keys: Sequence[tuple[str, str]],
    val_keys: Sequence[tuple[str, str]],
    val_title: str = "validation rollouts",
) -> None:
    """Left: the loss parts per epoch (log scale); right: the validation figures."""
    fig = curve_figure(history, loss_keys, val_keys, val_title)
    from robosched.io import save_figure

    save_figure(fig, path, dpi=90)


def curve_figure(
    history: list[dict],
    loss_keys: Sequence[tuple[str, str]],
    val_keys: Sequence[tuple[str, str]],
    val_title: str = "validation rollouts",
) -> Any:
    """The figure :func:`write_curve` saves. Epochs are whole numbers, so the x ticks are
    too (not 1.2, 1.4, ... on a short run); both panels name their y axis."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    ep = [h["epoch"] for h in history]
    fig = Figure(figsize=(9, 3.5))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharex=True)
    for i, (key, label) in enumerate(loss_keys):
        axes[0].plot(ep, [h[key] for h in history], marker="o" if i == 0 else ".", label=label)
    axes[0].set_yscale("log")
    axes[0].set_ylabel("loss (log scale)")
    axes[0].legend()
    axes[0].set_title("imitation loss")
    for i, (key, label) in enumerate(val_keys):
        axes[1].plot(ep, [h[key] for h in history], marker="os^v"[i % 4], label=label)
    axes[1].set_ylabel(" / ".join(label for _, label in val_keys))
    axes[1].legend()
    if not any(h.get(k) == h.get(k) and h.get(k) is not None for h in history for k, _ in val_keys):  # all NaN
        axes[1].text(0.5, 0.5, "no validation figures\n(no instances held out)", ha="center",
                     va="center", transform=axes[1].transAxes, color="0.35")
    axes[1].set_title(val_title)
    for ax in axes:
        ax.set_xlabel("epoch")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------- loop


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
