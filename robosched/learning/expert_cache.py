"""The expert cache every imitation-trained policy learns from, and its command helpers.

Why one place: the temporal GNN and the coalition DBGM both imitate CP-SAT on generated
instances, so one cache (one JSON file per instance in a folder named after the recipe,
solved in local processes or on a Dask cluster through :mod:`robosched.executors`, with
only the driver writing files) lets an interrupted run resume and a second training run
with other settings reuse the same experts. :func:`decision_times` splits an expert
schedule into the (state, action) steps of an event-driven policy.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any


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


@dataclass(frozen=True)
class ExpertRecipe:
    """How one kind's experts are made and read back, for :func:`solved_experts`.

    ``solve_one(preset, seed, time_limit, index)`` (module-level, so it pickles to a
    worker) generates instance ``index`` and returns its cache record
    (:func:`expert_record`); ``expert(record)`` turns a solved record into the kind's
    expert; ``kind`` names the cache folders; ``preset`` and ``time_limit`` are the
    kind's defaults."""

    kind: str
    solve_one: Callable[[str, int, float, int], dict[str, Any]]
    expert: Callable[[dict[str, Any]], Any]
    preset: str
    time_limit: float


def solved_experts(
    recipe: ExpertRecipe,
    count: int,
    *,
    seed: int = 0,
    cache_dir: str | os.PathLike[str] = ".robosched-cache/experts",
    preset: str | None = None,
    time_limit: float | None = None,
    workers: int = 2,
    cluster: Any = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[Any]:
    """The experts of instances ``0..count-1`` of ``preset`` under ``seed`` (default: the
    recipe's preset and time limit), solved by :func:`cached_experts` into
    ``cache_dir/KIND-PRESET-seedSEED-dtTIME``; instances CP-SAT found no schedule for are
    skipped. ``workers`` local processes (``<= 1``: one by one here) or the Dask
    ``cluster`` (``tcp://host:port`` or ``local:N``, see :mod:`robosched.executors`) solve
    them; the cache files, written here only, are the same either way. Raises
    :class:`ExpertCacheError` after the others are cached when some could not be solved."""
    from robosched.executors import parse_cluster
    from robosched.problems.common import check_time_limit

    time_limit = check_time_limit(recipe.time_limit if time_limit is None else time_limit, "expert_time")
    spec = parse_cluster(cluster, "cluster")
    preset = recipe.preset if preset is None else preset
    paths = cached_experts(
        Path(cache_dir) / f"{recipe.kind}-{preset}-seed{seed}-dt{time_limit:g}", count,
        functools.partial(recipe.solve_one, preset, seed, float(time_limit)),
        workers=workers, cluster=spec, progress=progress,
    )
    return [recipe.expert(data) for data in map(read_cached, paths) if data is not None]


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
