"""The ``robosched report`` command (registered on the CLI's typer app by ``register``)."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from robosched.errors import InputError

HELP = (
    "Compare methods on instances in a report.\n\n"
    "Runs methods on instances and writes a comparison report (report.md, report.html, runs.csv, PNGs). "
    "Instances: directories of instance JSON files, single files, or presets kind:preset:count. "
    "Resumable: finished runs are kept in OUT/rows.jsonl and not recomputed."
)


def split_specs(values: list[str]) -> list[str]:
    """Flatten repeated and comma-separated values, dropping empty pieces."""
    return [p.strip() for v in values for p in v.split(",") if p.strip()]


def _progress_runner(total_hint: bool) -> tuple[Any, Any]:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    progress = Progress(
        TextColumn("[bold]report"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("{task.description}"),
        console=Console(stderr=True),
        disable=not total_hint,
    )
    task = progress.add_task("", total=None)

    def on_row(row: dict[str, Any], done: int, total: int) -> None:
        progress.update(task, total=total, completed=done)
        if row:
            progress.update(task, description=f"{row.get('instance')} / {row.get('method')}: {row.get('status')}")

    return progress, on_row


def interrupted_message(out: Path, signal_words: str = "Ctrl-C") -> str:
    """What an interrupted report says: where its finished runs are, only where they are
    (a report stopped before its first run finished has kept nothing)."""
    from robosched.report.runner import count_rows

    word = "interrupted" if signal_words == "Ctrl-C" else f"terminated ({signal_words})"
    rows = out / "rows.jsonl"
    kept = count_rows(rows)
    if kept:
        return (
            f"{word}: {kept} finished run(s) are kept in {rows}; run the same command again to continue"
        )
    return f"{word} before any run finished: nothing was kept; run the same command again to start over"


def register(app: typer.Typer) -> None:
    """Add the ``report`` command to ``app``."""

    @app.command("report", help=HELP)
    def report(
        instances: Annotated[
            list[str],
            typer.Option(
                "--instances",
                "-i",
                help="Directory, instance file or preset kind:preset:count (repeatable, or comma-separated).",
            ),
        ],
        out: Annotated[Path, typer.Option("--out", "-o", help="Output folder, e.g. reports/NAME/.")],
        more: Annotated[
            list[str] | None, typer.Argument(help="More instance specs (so --instances A B works).")
        ] = None,
        methods: Annotated[
            str | None,
            typer.Option("--methods", "-m", help="Comma-separated methods; default: every available method per kind."),
        ] = None,
        time_limit: Annotated[float, typer.Option("--time-limit", "-t", help="Seconds per run.")] = 10.0,
        jobs: Annotated[
            int, typer.Option("--jobs", "-j", help="Runs in parallel (processes); 0 = one by one in this process.")
        ] = 2,
        seed: Annotated[int, typer.Option("--seed", help="Seed for presets and methods.")] = 0,
        threads: Annotated[int, typer.Option("--threads", help="Solver threads per run.")] = 1,
        fresh: Annotated[bool, typer.Option("--fresh", help="Forget earlier rows and recompute everything.")] = False,
        title: Annotated[str | None, typer.Option("--title", help="Report title.")] = None,
        progress: Annotated[bool, typer.Option("--progress/--no-progress", help="Show a progress bar.")] = True,
        cluster: Annotated[
            str | None,
            typer.Option(
                "--cluster",
                help="Run on Dask instead of local processes: tcp://HOST:PORT of a running scheduler, "
                "or local:N to start N worker processes here (1 thread each). --jobs is then unused. "
                "Needs robosched[distributed].",
            ),
        ] = None,
        robustness: Annotated[
            list[Path] | None,
            typer.Option(
                "--robustness",
                help="A `robosched simulate` output folder to show in a robustness section (repeatable).",
            ),
        ] = None,
    ) -> None:
        from robosched.executors import parse_cluster
        from robosched.problems.common import check_time_limit

        check_time_limit(time_limit, "--time-limit")
        spec = parse_cluster(cluster, "--cluster")
        for sim in robustness or []:
            if not (Path(sim) / "summary.json").is_file():
                raise InputError("--robustness", f"{sim} is not a `robosched simulate` output folder (no summary.json)")
        specs = split_specs(list(instances) + list(more or []))
        method_list = split_specs([methods]) if methods else None
        if method_list is not None and not method_list:
            raise InputError("methods", "empty method list")
        argv = sys.argv
        command = None
        if "report" in argv:
            command = "robosched report " + " ".join(shlex.quote(a) for a in argv[argv.index("report") + 1 :])
        try:  # a Ctrl-C anywhere from here (imports, instances, runs) ends with the resume hint
            from robosched.report.pipeline import make_report

            bar, on_row = _progress_runner(progress and sys.stderr.isatty())
            with bar:
                outcome = make_report(
                    specs,
                    out,
                    methods=method_list,
                    time_limit=time_limit,
                    jobs=jobs,
                    seed=seed,
                    threads=threads,
                    fresh=fresh,
                    on_row=on_row,
                    title=title,
                    command=command,
                    cluster=spec,
                    robustness=list(robustness or []),
                )
        except KeyboardInterrupt:
            from robosched import progress

            typer.echo(interrupted_message(Path(out), progress.signal_words()), err=True)
            raise typer.Exit(progress.exit_status()) from None
        s = outcome.summary
        typer.echo(
            f"{len(s.computed)} runs computed, {len(s.skipped)} already done, {len(s.errors)} errors; "
            f"report: {Path(out) / 'report.md'} and {Path(out) / 'report.html'}"
        )
