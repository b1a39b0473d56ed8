"""The ``adapt`` command: a coalition plan re-planned after a robot fails, the executed prefix kept."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from robosched.cli.common import QUIET_HELP, check_run_options, finish_interrupted, run_method, show_and_write
from robosched.errors import InputError
from robosched.textsafe import terminal


def adapt(
    instance: Annotated[Path, typer.Argument(help="Coalition instance file (JSON).")],
    schedule: Annotated[Path, typer.Argument(help="The plan being executed: a schedule or result file.")],
    robot: Annotated[str, typer.Option(help="Id of the robot that fails.")],
    at: Annotated[int, typer.Option("--at", help="Time of the failure.")],
    method: Annotated[str, typer.Option("--method", "-m", help="What re-plans: cpsat or milp (exact), dbgm (the learned policy), dbgm+cpsat (its plan as CP-SAT hint) or greedy (list heuristic).")] = "cpsat",
    time_limit: Annotated[float, typer.Option("--time-limit", "-t", help="Time limit in seconds.")] = 10.0,
    threads: Annotated[int | None, typer.Option(help="Solver threads.")] = None,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Write the adapted result JSON here.")] = None,
    gantt: Annotated[Path | None, typer.Option(help="Draw the adapted schedule (PNG) here.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help=QUIET_HELP)] = False,
    save_instance: Annotated[
        Path | None,
        typer.Option(
            "--save-instance",
            help="Write the instance with the failure applied here, the instance the adapted plan and its "
            "metrics are for (re-check with `robosched validate THIS_FILE RESULT`). It does not fix the kept "
            "tasks, so solving it alone may do better than the adapted plan.",
        ),
    ] = None,
) -> None:
    """Re-plan a coalition schedule after a robot fails.

    DBGM failure adaptation.

    Tasks finished by the failure stay; tasks running on other robots keep running; a task
    running on the failed robot restarts; everything else is re-planned from the failure
    time on, with subteams where no single remaining robot suffices. The adapted schedule
    is validated against the instance with the failure added.

    The adapted plan, its objective and its metrics are for the instance with the failure
    added (the failed robot is not available after the failure, which changes the idle
    rate); --save-instance writes that instance, so `robosched validate` on it and the
    result gives the same metrics. "optimal" (and the bound) hold given the executed
    prefix, the kept tasks where they ran (metrics.conditional_on_prefix): that instance
    solved alone may have a better schedule.

    \b
    Example:
      robosched solve instances/coalition/failure-0000.json -o plan.json
      robosched adapt instances/coalition/failure-0000.json plan.json --robot R5 --at 9 \\
          -o adapted.json --save-instance failed.json
      robosched validate failed.json adapted.json
    """
    from robosched.adapt import adapt as replan
    from robosched.adapt import with_failure
    from robosched.io import load_problem, load_schedule
    from robosched.problems import CoalitionProblem, RobotFailure
    from robosched.problems.common import check_int
    from robosched.solve import checked

    _check_adapt_args(time_limit, threads, out, gantt, save_instance)
    check_int(at, "--at")  # a time: at most MAX_TIME, like the instance's, before any work
    problem = load_problem(instance)
    if not isinstance(problem, CoalitionProblem):
        raise InputError("kind", f"adapt needs a coalition instance, got {problem.kind!r}", file=str(instance))
    plan, _ = load_schedule(schedule)
    if plan is None:
        raise InputError("schedule", "holds no schedule to adapt", file=str(schedule))
    failure = RobotFailure(robot, at)
    result, interrupted = run_method(  # Ctrl-C: the best re-plan so far, exit 130
        problem,
        method,
        lambda: replan(problem, plan, failure, method=method, time_limit=time_limit, threads=threads),
        live=not quiet,
    )
    adapted_problem = with_failure(problem, failure)
    result = checked(adapted_problem, result)
    if save_instance is not None:  # first: a result file never refers to an instance not written
        from robosched.io import save_problem

        save_problem(adapted_problem, save_instance)
    show_and_write(adapted_problem, result, out, gantt, title=f"{problem.name}: {robot} fails at {at}")
    if save_instance is not None:
        typer.echo(f"wrote {save_instance} (the instance with {terminal(robot)} failing at {at}; it does not fix the "
                   "tasks kept from the executed plan, so solving it alone may do better)")
    if interrupted:
        finish_interrupted()


def _check_adapt_args(
    time_limit: float, threads: int | None, out: Path | None, gantt: Path | None, save_instance: Path | None
) -> None:
    """``adapt``'s option checks, before any work (time limit, threads, output paths)."""
    from robosched.io import check_writable

    check_run_options(time_limit, threads, out, gantt)
    check_writable(save_instance, "--save-instance", "instance.json")


def register(app: typer.Typer) -> None:
    """Add ``adapt`` to ``app``."""
    app.command()(adapt)
