"""Comparison reports: every method on every instance, side by side.

``make_report(specs, out, methods, time_limit, jobs, seed)`` runs the missing
(instance, method) pairs in parallel processes (resumable through ``out/rows.jsonl``),
tabulates them (``runs.csv``/``runs.parquet``) and writes ``report.md`` and a
self-contained ``report.html`` with PNG figures. ``robosched report`` is its CLI.
"""

from robosched.report.instances import ReportInstance, collect, expand
from robosched.report.pipeline import ReportOutcome, available_methods, make_report, plan
from robosched.report.runner import ERROR, Job, RunSummary, read_rows, run_job, run_jobs

__all__ = [
    "ERROR",
    "Job",
    "ReportInstance",
    "ReportOutcome",
    "RunSummary",
    "available_methods",
    "collect",
    "expand",
    "make_report",
    "plan",
    "read_rows",
    "run_job",
    "run_jobs",
]
