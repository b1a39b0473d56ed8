"""The ``robosched`` command line (typer + rich).

Commands: ``generate``, ``import``, ``info``, ``validate``, ``solve``, ``methods`` (and
``report`` / ``train`` when those packages register themselves, see the end of the file).

Error contract: any bad input (:class:`~robosched.errors.InputError`) becomes ONE line on
stderr, ``robosched: error: <file>: <field>: <message>``, and exit code 2, with no
traceback and no output file: every command computes everything first and writes last
(atomically). ``validate`` exits 0 for a feasible schedule and 1 with every violation (and
every false claim of a result file: objective, bound, status, metrics).
Ctrl-C during ``solve``/``adapt`` asks the solver to stop (a second one aborts), writes
the best result so far and exits 130; anywhere else it exits 130 with one line.
Heavy modules (solvers, torch, matplotlib) are imported only by the commands that use them.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

from robosched.errors import InputError
from robosched.textsafe import terminal

app = typer.Typer(
    name="robosched",
    help=(
        "Optimisation-first scheduling for teams of robots. Three problem kinds: temporal "
        "(ScheduleNet STN scheduling), coalition (heterogeneous robots, subteams, failures) and "
        "transport (job shop with transport robots). Try:\n\n"
        "  robosched info instances/temporal/schedulenet-00374.json\n\n"
        "  robosched solve instances/temporal/schedulenet-00374.json --method cpsat --time-limit 10"
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},  # every command and group inherits both
)


def _print_version(value: bool) -> None:
    if value:
        from robosched import __version__

        typer.echo(f"robosched {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", is_eager=True, callback=_print_version, help="Print the version and exit.")
    ] = False,
) -> None:
    """The group's options (``--version``); each command does the work."""

DEFAULT_PRESETS = {"temporal": "small-r5", "coalition": "6r-18t", "transport": "ifac-random"}


def _console() -> Any:
    from rich.console import Console

    return Console(highlight=False, soft_wrap=True)


def _esc(text: object) -> str:
    """User text (ids, names, paths) made safe to print through rich: ``[a; 1]`` is not markup,
    and control characters (escape sequences) are shown, not sent (:func:`~robosched.textsafe.terminal`)."""
    from rich.markup import escape

    return escape(terminal(text))


def _check_time_limit(time_limit: float) -> None:
    from robosched.problems.common import check_time_limit

    check_time_limit(time_limit, "--time-limit")


def _check_threads(threads: int | None) -> None:
    if threads is not None and threads < 1:
        raise InputError("--threads", f"must be >= 1, got {threads}")


# ---------------------------------------------------------------------------- generate
def _preset_help() -> str:
    """``generate --preset``'s help, listed from the generators' registry so it cannot go stale."""
    from robosched.generators import PRESETS

    listed = "; ".join(f"{kind}: {', '.join(names)}" for kind, names in PRESETS.items())
    defaults = " / ".join(DEFAULT_PRESETS[kind] for kind in PRESETS)
    return f"Distribution preset ({listed}). Default: {defaults}."


@app.command()
def generate(
    kind: Annotated[str, typer.Argument(help="Problem kind: temporal, coalition or transport.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Directory to write <name>.json files into.")],
    preset: Annotated[str | None, typer.Option(help=_preset_help())] = None,
    count: Annotated[int, typer.Option(help="How many instances.")] = 1,
    seed: Annotated[int, typer.Option(help="Random seed; the same seed gives the same files.")] = 0,
) -> None:
    """Generate random instances from a paper's distribution.

    Writes OUT/<preset>-NNNN.json, one file per instance (at most 100000), each as it is
    drawn; an interrupted run leaves the files printed so far, each complete.

    \b
    Example:
      robosched generate temporal --preset small-r5 --count 10 --seed 1 --out data/
    """
    from robosched.generators import iter_generate
    from robosched.io import check_out_dir, save_problem

    check_out_dir(out)
    problems = iter_generate(kind, preset or DEFAULT_PRESETS.get(kind, ""), count, seed)  # checks before any write
    for p in problems:  # one at a time: memory is one instance's, whatever the count
        path = out / f"{p.name}.json"
        save_problem(p, path)  # atomic: no half-written file
        typer.echo(str(path))


# ---------------------------------------------------------------------------- import
@app.command("import")
def import_(
    format: Annotated[str, typer.Argument(help="Peer format: schedulenet, jssp or bilge-ulusoy.")],
    path: Annotated[
        str,
        typer.Argument(
            help="schedulenet: the four files' common prefix (e.g. .../00374); jssp: the instance file; "
            "bilge-ulusoy: the benchmark file jobsets_and_layouts.txt."
        ),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Instance file (JSON) to write.")],
    instance: Annotated[
        str | None,
        typer.Option(help="bilge-ulusoy only, required: EXij = job set i (1..10) with layout j (1..4), e.g. EX11."),
    ] = None,
    return_to_end: Annotated[
        bool, typer.Option("--return-to-end", help="bilge-ulusoy only: jobs must be carried back to L/U.")
    ] = False,
) -> None:
    """Convert an instance from a peer format.

    Writes robosched's JSON.

    \b
    Examples:
      robosched import schedulenet ../shared/benchmarks/schedulenet-r5t17-00374/00374 --out 00374.json
      robosched import jssp ../shared/benchmarks/jssp/ft06.txt --out ft06.json
      robosched import bilge-ulusoy ../shared/benchmarks/bilge-ulusoy/jobsets_and_layouts.txt \\
          --instance EX11 --out ex11.json
    """
    from robosched.importers import FORMATS
    from robosched.io import check_writable, save_problem

    check_writable(out, "--out", "instance.json")
    if format not in FORMATS:
        raise InputError("FORMAT", f"unknown format {format!r} (one of {', '.join(FORMATS)})")
    if format == "bilge-ulusoy":
        if instance is None:  # no silent default: the file holds 40 instances
            from robosched.importers.bilge_ulusoy import INSTANCE_CHOICES

            raise InputError("--instance", f"bilge-ulusoy needs one instance: {INSTANCE_CHOICES}")
        problem = FORMATS[format](path, instance=instance, return_to_end=return_to_end)
    else:
        if instance is not None or return_to_end:
            raise InputError("--instance", "--instance and --return-to-end apply to bilge-ulusoy only")
        problem = FORMATS[format](path)
    save_problem(problem, out)
    typer.echo(f"{out}: {problem.kind} instance {terminal(repr(problem.name))}")


# ---------------------------------------------------------------------------- info
def _summary(problem: Any) -> list[tuple[str, str]]:
    rows: list[tuple[str, str]] = [("kind", problem.kind), ("name", problem.name)]
    if problem.kind == "temporal":
        durations = [d for t in problem.tasks for d in t.durations.values()]
        rows += [
            ("robots", f"{len(problem.robots)}: {', '.join(problem.robots)}"),
            ("tasks", str(len(problem.tasks))),
            ("durations", f"{min(durations)}..{max(durations)}"),
            ("deadlines", str(sum(t.deadline is not None for t in problem.tasks))),
            ("releases", str(sum(t.release is not None for t in problem.tasks))),
            ("waits", str(len(problem.waits))),
            ("stn edges", str(len(problem.stn_edges))),
            ("located tasks", str(sum(t.location is not None for t in problem.tasks))),
            (
                "proximity",
                "none"
                if problem.proximity is None
                else f"{problem.proximity.metric} <= {problem.proximity.threshold:g}: "
                f"{len(problem.conflicting_pairs())} pairs may not overlap",
            ),
        ]
    elif problem.kind == "coalition":
        # no single robot covers it (read from the robots: listing its teams can be exponential)
        needs_team = sum(not any(problem.team_covers((r.id,), t.id) for r in problem.robots) for t in problem.tasks)
        rows += [
            ("capabilities", ", ".join(problem.capabilities)),
            (
                "robots",
                f"{len(problem.robots)}: "
                + ", ".join(f"{r.id}[{'+'.join(sorted(r.capabilities))}; {r.payload}]" for r in problem.robots),
            ),
            ("tasks", f"{len(problem.tasks)} ({needs_team} need a subteam)"),
            ("durations", f"{min(t.duration for t in problem.tasks)}..{max(t.duration for t in problem.tasks)}"),
            ("precedence", str(len(problem.precedence))),
            ("max team size", str(problem.max_team_size)),
            ("failures", ", ".join(f"{f.robot} at {f.time}" for f in problem.failures) or "none"),
            ("objective", f"{problem.objective} (resource weight {problem.resource_weight:g})"),
        ]
    else:
        by_kind: dict[str, list[str]] = {}
        for s in problem.stations:
            extra = [f"setup {s.setup}"] if s.setup else []
            if s.kind != "machine" and s.capacity is not None:
                extra.append(f"capacity {s.capacity}")
            by_kind.setdefault(s.kind, []).append(s.id + (f"({', '.join(extra)})" if extra else ""))
        n_ops = sum(len(j.operations) for j in problem.jobs)
        rows += [
            ("stations", "; ".join(f"{k}: {', '.join(v)}" for k, v in by_kind.items())),
            ("jobs", f"{len(problem.jobs)} with {n_ops} operations"),
            ("robots", ", ".join(f"{r.id}@{r.start}" for r in problem.robots) or "none (classic job shop)"),
            ("blocking", str(problem.blocking)),
            ("return to end", str(problem.return_to_end)),
            ("zones", ", ".join(f"{z.id}={{{','.join(sorted(z.stations))}}}" for z in problem.zones) or "none"),
            (
                "move conflicts",
                ", ".join(f"{'->'.join(c.first)} vs {'->'.join(c.second)}" for c in problem.move_conflicts) or "none",
            ),
        ]
    rows.append(("horizon", str(problem.horizon())))
    return rows


@app.command()
def info(instance: Annotated[Path, typer.Argument(help="Instance file (JSON).")]) -> None:
    """Summarise an instance.

    Kind, sizes, robots, constraint counts and horizon.
    """
    from rich.table import Table

    from robosched.io import load_problem

    problem = load_problem(instance)
    table = Table(title=_esc(instance), show_header=False)
    table.add_column("field", style="bold")
    table.add_column("value")
    for k, v in _summary(problem):
        table.add_row(_esc(k), _esc(v))
    _console().print(table)


# ---------------------------------------------------------------------------- validate
@app.command()
def validate(
    instance: Annotated[Path, typer.Argument(help="Instance file (JSON).")],
    schedule: Annotated[Path, typer.Argument(help="Schedule file, or a result file from `robosched solve --out`.")],
) -> None:
    """Check a schedule, and a result file's claims.

    The kind's independent validator checks the schedule.

    A result file's status, objective, bound and metrics are checked too: the objective and
    metrics are recomputed from the schedule, the bound may not pass the objective,
    `optimal` needs objective == bound and `infeasible` holds no schedule.

    Exit 0: feasible and every claim holds (prints its metrics); 1: infeasible, one
    violation per line, or a false claim, one per line; 2: unreadable input.
    """
    from robosched.io import check_result_for, load_problem, load_schedule
    from robosched.validate import metrics
    from robosched.validate import validate as check
    from robosched.validate.claims import false_claims, unverifiable

    problem = load_problem(instance)
    sched, result = load_schedule(schedule)
    check_result_for(problem, result, schedule)
    claims = [] if result is None else false_claims(problem, result)
    if sched is None:
        status = result.status if result is not None else "unknown"
        typer.echo(f"no schedule in {schedule} (result status {status})")
        _echo_false_claims(claims, schedule)
        raise typer.Exit(1)
    violations = check(problem, sched)
    if violations:
        for v in violations:
            typer.echo(terminal(str(v).replace("\n", " ")))
        typer.echo(f"infeasible: {len(violations)} violation(s)", err=True)
        _echo_false_claims(claims, schedule)
        raise typer.Exit(1)
    if claims:
        _echo_false_claims(claims, schedule)
        raise typer.Exit(1)
    note = None if result is None else unverifiable(result)
    if note:
        typer.echo(note)
    m = metrics(problem, sched)
    typer.echo("feasible: " + ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in m.items()))


def _echo_false_claims(claims: list[str], path: Path) -> None:
    """Each false claim of a result file on a line of its own, then a count on stderr."""
    for claim in claims:
        typer.echo(f"false claim: {terminal(' '.join(claim.split()))}")
    if claims:
        typer.echo(f"{path}: {len(claims)} false claim(s)", err=True)


# ---------------------------------------------------------------------------- solve
def _method_error(method: str, kind: str, exc: ModuleNotFoundError) -> InputError:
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


def _check_figure(path: Path | None, option: str) -> None:
    """Refuse, before any work, a figure path whose suffix matplotlib cannot write (``g.txt``
    solved and then crashed); no suffix is PNG."""
    if path is None or not path.suffix:
        return
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    if path.suffix.lstrip(".").lower() not in formats:
        raise InputError(option, f"cannot draw a figure as {path.suffix!r} (one of {', '.join(sorted(formats))})")


def _show_and_write(problem: Any, result: Any, out: Path | None, gantt: Path | None, title: str) -> None:
    """Print a result's summary, then write its JSON and Gantt chart where asked
    (shared by ``solve`` and ``adapt``)."""
    from robosched.io import save_result

    def fmt(x: float | None) -> str:
        return "-" if x is None else f"{x:g}"

    gap = result.gap
    # names, ids and messages come from files: printed with their control characters made visible
    typer.echo(f"instance   {terminal(result.instance)} ({result.kind})")
    typer.echo(f"method     {terminal(result.method)}")
    typer.echo(f"status     {result.status}" + (f" ({terminal(result.solver_status)})" if result.solver_status else ""))
    typer.echo(f"objective  {fmt(result.objective)}")
    typer.echo(f"bound      {fmt(result.bound)}")
    typer.echo(f"gap        {'-' if gap is None else f'{100 * gap:.2f}%'}")
    typer.echo(f"runtime_s  {result.runtime_s:.3f}")
    if result.message:
        typer.echo(f"message    {terminal(result.message)}")
    if out is not None:
        save_result(result, out)
        typer.echo(f"wrote {out}")
    if gantt is not None:
        if result.schedule is None:
            typer.echo("no schedule to draw; --gantt skipped", err=True)
        else:
            from robosched.plotting import gantt as draw

            draw(problem, result.schedule, gantt, title=title, objective=result.objective)  # objective in the title (#8, 17)
            typer.echo(f"wrote {gantt}")


# ---------------------------------------------------------------------------- Ctrl-C and live progress
INTERRUPTED = 130  # the shell's exit status for SIGINT


STOP_GRACE_S = 2.0  # after a Ctrl-C, how long a solve may take to return its best so far
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)  # both stop a solve politely (exit 130 or 143)


def _solver_running() -> bool:
    """Whether a solver has registered a stop function (it will return its best on a stop)."""
    from robosched import progress

    return progress.running()


@contextlib.contextmanager
def _sigint_stops() -> Iterator[None]:
    """While the block runs, the first Ctrl-C asks the running solver to stop and return
    its best so far (:func:`robosched.progress.request_stop`; the CP-SAT run layer polls
    it, HiGHS registered its interrupt). Where nothing stops within ``STOP_GRACE_S``
    (model building, a heuristic), and on a second Ctrl-C, KeyboardInterrupt is raised
    in the block, which ends it promptly."""
    import _thread

    from robosched import progress

    progress.reset_stop()
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    state = {"inside": True, "timer": None}
    lock = threading.Lock()

    def give_up() -> None:  # the grace is over: interrupt the main thread for real
        with lock:
            if state["inside"]:
                _thread.interrupt_main(signal.SIGINT)

    def on_sigint(signum: int, frame: Any) -> None:
        progress.note_signal(signum)
        again = progress.stop_requested()
        progress.request_stop()
        if again:
            raise KeyboardInterrupt
        if not _solver_running():
            timer = threading.Timer(STOP_GRACE_S, give_up)
            timer.daemon = True
            state["timer"] = timer
            timer.start()

    # SIGTERM (timeout, CI runners, container stops) is a stop request like Ctrl-C
    previous = {sig: signal.signal(sig, on_sigint) for sig in STOP_SIGNALS}
    try:
        yield
    finally:
        with lock:
            state["inside"] = False
            if state["timer"] is not None:
                state["timer"].cancel()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


class _LiveStatus:
    """A transient rich status line on stderr: elapsed time, incumbent, bound and gap,
    fed by :mod:`robosched.progress`; it appears only after ``delay`` seconds. Notes
    (e.g. "warm start accepted") are printed once each, as lines of their own."""

    def __init__(self, console: Any, delay: float = 2.0) -> None:
        self.console = console
        self.delay = delay
        self.t0 = time.monotonic()
        self.objective: float | None = None
        self.bound: float | None = None
        self.source = ""
        self.notes: set[str] = set()
        self._status: Any = None
        self._timer: threading.Timer | None = None
        self._lock = threading.Lock()

    def __call__(self, p: Any) -> None:  # a progress listener
        if p.note and p.note not in self.notes:
            self.notes.add(p.note)
            self.console.print(_esc(p.note))
        if p.objective is not None:
            self.objective = p.objective
        if p.bound is not None:
            self.bound = p.bound
        if p.source:
            self.source = p.source

    def text(self) -> str:
        from robosched.result import relative_gap

        def fmt(x: float | None) -> str:
            return "-" if x is None else f"{x:g}"

        gap = relative_gap(self.objective, self.bound)
        shown = "-" if gap is None else f"{100 * gap:.2f}%"
        source = f"{self.source}  " if self.source else ""
        return (
            f"{source}{time.monotonic() - self.t0:.1f} s  incumbent {fmt(self.objective)}  "
            f"bound {fmt(self.bound)}  gap {shown}"
        )

    def __rich__(self) -> str:
        return _esc(self.text())

    def _show(self) -> None:
        from rich.live import Live
        from rich.spinner import Spinner

        with self._lock:
            if self._timer is None:  # already closed
                return
            # no redirection of sys.stdout/sys.stderr: solvers capture those themselves
            self._status = Live(
                Spinner("dots", text=self), console=self.console, refresh_per_second=4, transient=True,
                redirect_stdout=False, redirect_stderr=False,
            )
            self._status.start()

    def __enter__(self) -> _LiveStatus:
        self._timer = threading.Timer(self.delay, self._show)
        self._timer.daemon = True
        self._timer.start()
        return self

    def __exit__(self, *exc: object) -> None:
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None
            if self._status is not None:
                self._status.stop()
                self._status = None


@contextlib.contextmanager
def _live_progress(enabled: bool) -> Iterator[None]:
    """The live status line on a terminal's stderr, unless ``enabled`` is false."""
    if not enabled or not sys.stderr.isatty():
        yield
        return
    import os

    from rich.console import Console

    from robosched import progress

    # A duplicate of the terminal's descriptor: HiGHS (through Pyomo) redirects fds 1 and 2
    # while it runs, and the line must stay on the terminal meanwhile.
    try:
        stream = os.fdopen(os.dup(sys.stderr.fileno()), "w", buffering=1, encoding="utf-8", errors="replace")
    except (OSError, ValueError, AttributeError):
        stream = sys.stderr
    try:
        with _LiveStatus(Console(file=stream, highlight=False)) as live, progress.listening(live):
            yield
    finally:
        if stream is not sys.stderr:
            stream.close()


def _run_interruptibly(run: Callable[[], Any], on_interrupt: Callable[[float], Any], *, live: bool) -> tuple[Any, bool]:
    """``run()`` under the Ctrl-C handler (and the live status line when ``live``).

    Returns (result, interrupted). A Ctrl-C that could not stop a solver politely
    (none was running yet, or a second Ctrl-C) gives ``on_interrupt(elapsed)``, the best
    result available without one."""
    from robosched import progress

    t0 = time.perf_counter()
    with _sigint_stops():
        try:
            with _live_progress(live):
                result = run()
        except KeyboardInterrupt:
            progress.request_stop()
            result = on_interrupt(time.perf_counter() - t0)
        return result, progress.stop_requested()


def _interrupted_result(problem: Any, method: str, elapsed: float) -> Any:
    from robosched.identity import fingerprint
    from robosched.result import Result, Status

    return Result(
        method=method,
        status=Status.UNKNOWN,
        kind=problem.kind,
        instance=problem.name,
        runtime_s=elapsed,
        message="interrupted before the solver returned a result",
        instance_fingerprint=fingerprint(problem),
    )


def _check_warm_start(problem: Any, warm: Any, path: Path) -> None:
    """A warm start with ids the instance lacks, or of another kind, is refused naming the file."""
    from robosched.identity import check_warm_start

    try:
        check_warm_start(problem, warm)
    except InputError as exc:
        raise InputError("schedule", exc.message, file=str(path)) from None


def _note_interrupt(result: Any) -> Any:
    from dataclasses import replace

    from robosched import progress

    note = "interrupted by the user (Ctrl-C)" if progress.signal_words() == "Ctrl-C" else "interrupted by SIGTERM"
    if "interrupted" in result.message:  # the run layer said so already
        return result
    return replace(result, message=f"{result.message}; {note}" if result.message else note)


def _finish_interrupted() -> None:
    from robosched import progress

    typer.echo("interrupted" if progress.signal_words() == "Ctrl-C" else "terminated (SIGTERM)", err=True)
    raise typer.Exit(progress.exit_status())


QUIET_HELP = "No live status line on the terminal (it shows only when stderr is a terminal)."


@app.command()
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
    from robosched.io import check_result_for, check_writable, load_problem, load_schedule

    _check_time_limit(time_limit)
    _check_threads(threads)
    check_writable(out, "--out")
    check_writable(gantt, "--gantt", "gantt.png")
    _check_figure(gantt, "--gantt")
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

    result, interrupted = _run_interruptibly(
        run, lambda elapsed: _interrupted_result(problem, method, elapsed), live=not (quiet or log)
    )
    if interrupted:
        result = _note_interrupt(result)
    _show_and_write(problem, result, out, gantt, title=f"{problem.name}: {method}, {result.status}")
    if interrupted:
        _finish_interrupted()


# ---------------------------------------------------------------------------- adapt
@app.command()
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
    from robosched.formulations.coalition_adapt import adapt as replan
    from robosched.formulations.coalition_adapt import with_failure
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
    result, interrupted = _run_interruptibly(  # Ctrl-C: the best re-plan so far, exit 130
        lambda: replan(problem, plan, failure, method=method, time_limit=time_limit, threads=threads),
        lambda elapsed: _interrupted_result(problem, method, elapsed),
        live=not quiet,
    )
    adapted_problem = with_failure(problem, failure)
    result = checked(adapted_problem, _note_interrupt(result) if interrupted else result)
    if save_instance is not None:  # first: a result file never refers to an instance not written
        from robosched.io import save_problem

        save_problem(adapted_problem, save_instance)
    _show_and_write(adapted_problem, result, out, gantt, title=f"{problem.name}: {robot} fails at {at}")
    if save_instance is not None:
        typer.echo(f"wrote {save_instance} (the instance with {terminal(robot)} failing at {at}; it does not fix the "
                   "tasks kept from the executed plan, so solving it alone may do better)")
    if interrupted:
        _finish_interrupted()


def _check_adapt_args(
    time_limit: float, threads: int | None, out: Path | None, gantt: Path | None, save_instance: Path | None
) -> None:
    """``adapt``'s option checks, before any work (time limit, threads, output paths)."""
    from robosched.io import check_writable

    _check_time_limit(time_limit)
    _check_threads(threads)
    check_writable(out, "--out")
    check_writable(gantt, "--gantt", "gantt.png")
    _check_figure(gantt, "--gantt")
    check_writable(save_instance, "--save-instance", "instance.json")


# ---------------------------------------------------------------------------- methods
@app.command()
def methods(kind: Annotated[str | None, typer.Argument(help="Only this kind (temporal, coalition, transport).")] = None) -> None:
    """List the registered methods per kind.

    With whether each is installed.
    """
    from rich.table import Table

    from robosched.problems import KINDS
    from robosched.solve import METHODS

    if kind is not None and kind not in KINDS:
        raise InputError("KIND", f"unknown kind {kind!r} (one of {', '.join(KINDS)})")
    table = Table("kind", "method", "available", "module")
    for (k, m), target in METHODS.items():
        if kind is not None and k != kind:
            continue
        module = target.split(":")[0]
        try:
            available = importlib.util.find_spec(module) is not None
        except ModuleNotFoundError:
            available = False
        table.add_row(_esc(k), _esc(m), "yes" if available else "no", _esc(module))
    _console().print(table)


# ---------------------------------------------------------------------------- entry point
def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _on_sigterm(signum: int, frame: Any) -> None:
    """SIGTERM outside a solve ends the command as Ctrl-C does (its clean-up runs, its
    finished work is kept), exit 143; inside one :func:`_sigint_stops` takes over."""
    from robosched import progress

    progress.note_signal(signum)
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> None:
    """Console entry point: runs the app; bad input -> one line on stderr, exit 2."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        app(args=argv, prog_name="robosched")
    except InputError as exc:
        sys.stderr.write(f"robosched: error: {terminal(_one_line(str(exc)))}\n")
        sys.exit(2)
    except OSError as exc:  # an output path that cannot be written (a file where a folder should be, ...)
        where = f"{exc.filename}: " if exc.filename else ""
        sys.stderr.write(f"robosched: error: {terminal(where)}{terminal(_one_line(exc.strerror or str(exc)))}\n")
        sys.exit(2)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM outside a solve: one line, no traceback
        _exit_interrupted()
    except SystemExit as exc:
        if _swallowed_interrupt(exc):  # typer turned the Ctrl-C (or SIGTERM) into a silent exit 130
            _exit_interrupted()
        raise


def _exit_interrupted() -> None:
    """One line saying which stop it was, and the shell's exit status for it (130 or 143)."""
    from robosched import progress

    sys.stderr.write("interrupted\n" if progress.signal_words() == "Ctrl-C" else "terminated (SIGTERM)\n")
    sys.exit(progress.exit_status())


def _swallowed_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is typer's ``Exit(130)`` raised *from* a KeyboardInterrupt that no
    command handled (a command that handles one says so itself and exits on its own)."""
    seen: BaseException | None = exc
    while seen is not None:
        if isinstance(seen.__cause__, KeyboardInterrupt):
            return getattr(seen, "exit_code", getattr(seen, "code", None)) == INTERRUPTED
        seen = seen.__context__
    return False


# Extension hook: colleagues' packages add `report` and `train` commands when present.
for _mod in ("robosched.report.command", "robosched.learning.command", "robosched.execution.command"):
    with contextlib.suppress(ModuleNotFoundError):  # not written yet, or its dependencies are absent
        importlib.import_module(_mod).register(app)


if __name__ == "__main__":
    main()
