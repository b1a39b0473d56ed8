"""``robosched simulate INSTANCE RESULT``: run a plan under disturbances, N times per policy.

Writes into ``--out`` (a folder): ``runs.csv`` (one row per run and policy), ``summary.csv``
and ``summary.json`` (per policy: share completed and valid, makespan distribution,
deadline misses, re-plan count and latency), ``makespans.png`` (the distribution per
policy), ``gantt.png`` (run 0 of the last policy, failures marked) and ``executed/``
(every run's executed schedule as JSON). Everything is checked before the first run
(options that do not apply to the instance's kind included) and written only after the
last, into a temporary folder whose files then replace their namesakes in ``--out`` (so
bad input leaves nothing behind, a symbolic link there is replaced, not written through,
and ``executed/`` holds this simulation's runs only). Ctrl-C (or SIGTERM) keeps the runs
finished so far: they are written, and the command says so and exits 130 (143).
"""

from __future__ import annotations

import csv
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

T = TypeVar("T")

def replan_help() -> str:
    """``simulate --replan``'s help, listed from the re-planners' registries so it cannot go stale."""
    from robosched.adapt import REPLAN_METHODS as COALITION
    from robosched.execution.transport import REPLAN_METHODS as TRANSPORT
    from robosched.solve import methods_for

    listed = {"temporal": methods_for("temporal"), "coalition": COALITION, "transport": TRANSPORT}
    return ("Re-planning policies, comma-separated: none (keep the plan), or a method ("
            + "; ".join(f"{kind}: {', '.join(names)}" for kind, names in listed.items()) + ").")


def register(app: typer.Typer) -> None:
    @app.command()
    def simulate(
        instance: Annotated[Path, typer.Argument(help="Instance file (JSON): temporal, coalition or transport.")],
        result: Annotated[Path, typer.Argument(help="The plan: a schedule or result file.")],
        noise: Annotated[float, typer.Option("--noise", help="Duration noise scale (0.1: about 10%).")] = 0.0,
        distribution: Annotated[str, typer.Option("--distribution", help="lognormal, normal or uniform.")] = "lognormal",
        failures: Annotated[str | None, typer.Option("--failures", help="Robot failures, e.g. R3@40,R1@90.")] = None,
        random_failures: Annotated[int, typer.Option("--random-failures", help="More failures at random robots and times.")] = 0,
        breakdowns: Annotated[str | None, typer.Option(
            "--breakdowns", help="Transport machine breakdowns, MACHINE@TIME+REPAIR, e.g. M2@40+30.",
        )] = None,
        random_breakdowns: Annotated[int, typer.Option(
            "--random-breakdowns", help="More breakdowns of random machines at random times (transport).",
        )] = 0,
        repair_time: Annotated[int | None, typer.Option(
            "--repair-time", help="Repair time of a random breakdown (default: a tenth of the planned makespan).",
        )] = None,
        random_arrivals: Annotated[int, typer.Option(
            "--random-arrivals", help="New tasks arriving during execution, each like a random instance task.",
        )] = 0,
        delay_threshold: Annotated[float | None, typer.Option(
            "--delay-threshold", help="Also re-plan when a task ends later than planned by more than this share "
            "of the planned makespan (e.g. 0.05).",
        )] = None,
        replan: Annotated[str, typer.Option(
            "--replan", help=replan_help(),
        )] = "none",
        replan_budget: Annotated[float, typer.Option("--replan-budget", help="Seconds per re-plan (model building included).")] = 1.0,
        runs: Annotated[int, typer.Option("--runs", help="Runs per policy (the same seeds for every policy).")] = 30,
        seed: Annotated[int, typer.Option("--seed", help="Seeds every run's noise and random failures.")] = 0,
        out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = Path("sim"),
    ) -> None:
        """Execute a plan under disturbances, N runs per policy.

        Duration noise, robot failures, machine breakdowns and task arrivals, with or
        without re-planning.

        \b
        Example:
          robosched solve instances/coalition/failure-0000.json -o plan.json
          robosched simulate instances/coalition/failure-0000.json plan.json --noise 0.1 \\
              --failures R5@9 --replan none,greedy,cpsat --runs 30 --out sim/
          robosched simulate instances/transport/ifac-fixed.json cell.json --noise 0.1 \\
              --random-breakdowns 1 --replan none,priority,dqn,cpsat --replan-budget 0.1
        """
        from rich.progress import Progress

        from robosched.errors import InputError
        from robosched.execution import Disturbances, parse_failures
        from robosched.execution import simulate as run_all
        from robosched.execution.disturbances import parse_breakdowns
        from robosched.execution.kinds import machines_of, robots_of
        from robosched.execution.simulate import check_options_for_kind, check_supported, summary
        from robosched.io import load_problem, load_schedule

        problem = load_problem(instance)
        check_supported(problem)
        check_options_for_kind(problem, bool(breakdowns), random_breakdowns, repair_time, random_arrivals)
        if runs < 1:
            raise InputError("--runs", f"must be >= 1, got {runs}")
        plan, _ = load_schedule(result)
        if plan is None:
            raise InputError("result", "holds no schedule to simulate", file=str(result))
        if replan_budget <= 0:
            raise InputError("--replan-budget", f"must be > 0, got {replan_budget}")
        policies = [p.strip() for p in replan.split(",") if p.strip()]
        if not policies:
            raise InputError("--replan", "no policy given")
        _check_policies(problem, policies)
        if out.exists() and not out.is_dir():
            raise InputError("--out", f"{out} exists and is not a folder")
        d = Disturbances(noise, distribution, parse_failures(failures, robots_of(problem)), random_failures,
                         delay_threshold, random_arrivals, parse_breakdowns(breakdowns, machines_of(problem)),
                         random_breakdowns, repair_time)
        check_supported(problem, d)
        from robosched.validate import validate

        bad = validate(problem, plan)
        if bad:
            raise InputError("result", f"the plan is not valid for the instance: {bad[0]}", file=str(result))
        records: list = []
        interrupted = False
        try:
            with Progress(transient=True) as bar:
                task = bar.add_task("simulating", total=runs * len(policies))
                run_all(problem, plan, d, runs, seed, policies, replan_budget,
                        progress=lambda done, _total: bar.update(task, completed=done), into=records)
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: keep the finished runs
            from robosched import progress

            interrupted = True
            word = "interrupted" if progress.signal_words() == "Ctrl-C" else f"terminated ({progress.signal_words()})"
            if not records:
                typer.echo(f"{word} before any run finished: nothing was written", err=True)
                raise typer.Exit(progress.exit_status()) from None
        policies_all, policies = policies, [p for p in policies if any(r.policy == p for r in records)]
        shown = publish(out, lambda folder: _write(folder, problem, records, policies, {
            "instance": str(instance), "plan": str(result), "noise": noise, "distribution": distribution,
            "failures": failures or "", "random_failures": random_failures, "delay_threshold": delay_threshold,
            "random_arrivals": random_arrivals, "breakdowns": breakdowns or "",
            "random_breakdowns": random_breakdowns, "repair_time": repair_time,
            "runs": runs, "seed": seed, "replan_budget_s": replan_budget,
            "interrupted": interrupted, "runs_finished": len(records),
        }))
        for s in summary(records):
            typer.echo(summary_line(s))
        typer.echo(f"wrote {out}/ (runs.csv, summary.csv, summary.json, makespans.png, gantt.png, executed/)")
        typer.echo(f"gantt.png shows run #{shown.run} of {shown.policy}, executed/{shown.policy}-run{shown.run:03d}.json "
                   f"({'finished' if shown.completed else 'no run finished'})")
        if interrupted:
            from robosched import progress

            typer.echo(f"{word}: {len(records)} of {runs * len(policies_all)} runs finished; they are in {out}/",
                       err=True)
            raise typer.Exit(progress.exit_status())


def publish(out: Path, write: Callable[[Path], T]) -> T:
    """Run ``write(folder)`` on a fresh temporary folder beside ``out``, then move what it
    wrote into ``out``: each file replaces its namesake (a symbolic link there is replaced,
    not written through) and ``executed/`` is replaced whole (no stale runs of an earlier,
    longer simulation stay). A failure or Ctrl-C while writing leaves ``out`` as it was.
    Other files in ``out`` are left alone."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    try:
        value = write(tmp)
        out.mkdir(exist_ok=True)
        for entry in sorted(tmp.iterdir()):
            target = out / entry.name
            if entry.is_dir():
                if target.is_symlink() or target.exists():
                    os.rename(target, tmp / f".old-{entry.name}")  # removed with tmp below
                os.rename(entry, target)
            else:
                os.replace(entry, target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return value


def _write(folder: Path, problem: Any, records: list[Any], policies: list[str], settings: dict[str, Any]) -> Any:
    """Every output of a simulation into ``folder`` (fresh and empty); the run gantt.png shows."""
    from robosched.execution.plots import gantt_run, gantt_with_disturbances, makespan_plot
    from robosched.execution.simulate import summary
    from robosched.io import write_json

    rows = summary(records)
    with open(folder / "runs.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(records[0].row()))
        w.writeheader()
        w.writerows(r.row() for r in records)
    with open(folder / "summary.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    write_json(folder / "summary.json", {**settings, "policies": rows})
    for r in records:
        write_json(folder / "executed" / f"{r.policy}-run{r.run:03d}.json", r.schedule.to_dict())
    runs = settings["runs"]
    done = max(sum(r.policy == p for r in records) for p in policies)
    over = f"{runs} runs" if done == runs else f"{done} finished runs (of {runs}, interrupted)"
    makespan_plot(records, folder / "makespans.png", title=f"{problem.name}: makespan over {over}")
    shown = gantt_run(records, policies)
    gantt_with_disturbances(problem, shown, folder / "gantt.png", runs=runs)
    return shown


def summary_line(s: dict[str, object]) -> str:
    """One policy's summary for the terminal; what no run measured (no run finished, no
    re-plan) is left out or written n/a, never Python's None."""
    line = f"{s['policy']:>8}: completed {s['completed']:.0%}, valid {s['valid']:.0%}, "
    if s.get("makespan_mean") is None:
        line += f"makespan n/a (no run finished; planned {s['planned_makespan']})"
    else:
        line += f"makespan mean {s['makespan_mean']} (p90 {s['makespan_p90']}, planned {s['planned_makespan']})"
    line += f", re-plans {s['replans_mean']:g}"
    if s.get("replan_latency_mean_s") is not None:
        line += f" at {s['replan_latency_mean_s']:g} s"
    return line


def _check_policies(problem: object, policies: list[str]) -> None:
    from robosched.errors import InputError

    kind = getattr(problem, "kind", "")
    if kind == "coalition":
        from robosched.adapt import REPLAN_METHODS

        allowed = ("none", *REPLAN_METHODS)
    elif kind == "transport":
        from robosched.execution.transport import REPLAN_METHODS as TRANSPORT_REPLAN

        allowed = ("none", *TRANSPORT_REPLAN)
    else:
        from robosched.solve import methods_for

        allowed = ("none", *methods_for(kind))
    for p in policies:
        if p not in allowed:
            raise InputError("--replan", f"unknown {kind} re-planning policy {p!r} (one of {', '.join(allowed)})")
