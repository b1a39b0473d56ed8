"""The ``solve`` command: one method on one instance, its validated result printed and written."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from robosched.cli.common import QUIET_HELP, check_run_options, finish_interrupted, run_method, show_and_write
from robosched.errors import InputError


def _method_error(method: str, kind: str, exc: ModuleNotFoundError) -> InputError:
    """A registered method whose module cannot be imported, as an input error naming it."""
    return InputError(
        "--method", f"method {method!r} for {kind} is registered but not available (module {exc.name!r} is missing)"
    )


def parse_options(pairs: list[str]) -> dict[str, object]:
    """``["rule=spt", "num_workers=2"]`` -> ``{"rule": "spt", "num_workers": 2}``."""
    import json

    options: dict[str, object] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise InputError("--option", f"expected KEY=VALUE, got {pair!r}")
        try:
            options[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            options[key.strip()] = value
    return options


def _check_warm_start(problem: Any, warm: Any, path: Path) -> None:
    """A warm start with ids the instance lacks, or of another kind, is refused naming the file."""
    from robosched.identity import check_warm_start

    try:
        check_warm_start(problem, warm)
    except InputError as exc:
        raise InputError("schedule", exc.message, file=str(path)) from None


def solve(
    instance: Annotated[Path, typer.Argument(help="Instance file (JSON).")],
    method: Annotated[str, typer.Option("--method", "-m", help="Method name; see `robosched methods KIND`.")] = "cpsat",
    time_limit: Annotated[float, typer.Option("--time-limit", "-t", help="Time limit in seconds.")] = 10.0,
    warm_start: Annotated[
        Path | None, typer.Option(help="Schedule or result file to start from (exact methods use it as a hint).")
    ] = None,
    seed: Annotated[int, typer.Option(help="Random seed of the method.")] = 0,
    threads: Annotated[int | None, typer.Option(help="Solver threads (default: the method's choice).")] = None,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Write the result JSON here.")] = None,
    gantt: Annotated[Path | None, typer.Option(help="Draw the schedule as a Gantt chart (PNG) here.")] = None,
    log: Annotated[bool, typer.Option("--log", help="Show the solver's log.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help=QUIET_HELP)] = False,
    option: Annotated[
        list[str] | None,
        typer.Option(
            "--option",
            "-O",
            help="Method option KEY=VALUE, repeatable (e.g. -O rule=spt for priority, -O solver=cbc for milp, "
            "-O relative_gap_limit=0.01 for cpsat). Values are read as JSON where they parse, else as text.",
        ),
    ] = None,
) -> None:
    """Solve an instance.

    Prints status, objective, bound, gap and runtime.

    Every schedule returned has passed the independent validator. Exit 0 whenever the method
    ran, whatever the status (an infeasible instance is a result, not an error). Ctrl-C
    stops the solver: the best result so far is printed and written, exit 130. On a
    terminal, runs longer than 2 s show a live status line (incumbent, bound, gap) unless
    --quiet.

    \b
    Example:
      robosched solve instances/temporal/schedulenet-00374.json --method cpsat \\
          --time-limit 10 --out r.json --gantt r.png
    """
    from robosched.io import check_result_for, load_problem, load_schedule

    check_run_options(time_limit, threads, out, gantt)
    options = parse_options(option or [])
    problem = load_problem(instance)
    warm = None
    if warm_start is not None:
        warm, warm_result = load_schedule(warm_start)
        check_result_for(problem, warm_result, warm_start)
        if warm is None:
            raise InputError("schedule", "holds no schedule to warm-start from", file=str(warm_start))
        _check_warm_start(problem, warm, warm_start)

    def run() -> Any:
        from robosched import solve as solving

        try:
            solving.resolve(problem.kind, method)
            return solving.solve(
                problem, method, time_limit=time_limit, warm_start=warm, seed=seed, threads=threads, log=log, **options
            )
        except ModuleNotFoundError as exc:
            raise _method_error(method, problem.kind, exc) from None

    result, interrupted = run_method(problem, method, run, live=not (quiet or log))
    show_and_write(problem, result, out, gantt, title=f"{problem.name}: {method}, {result.status}")
    if interrupted:
        finish_interrupted()


def register(app: typer.Typer) -> None:
    """Add ``solve`` to ``app``."""
    app.command()(solve)
