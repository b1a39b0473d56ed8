"""Comparison reports: every method on every instance, side by side.

``make_report(specs, out, methods, time_limit, jobs, seed)`` runs the missing
(instance, method) pairs in parallel processes (resumable through ``out/rows.jsonl``),
tabulates them (``runs.csv``/``runs.parquet``) and writes ``report.md`` and a
self-contained ``report.html`` with PNG figures. ``robosched report`` is its CLI.

Names are loaded lazily: the CLI registers the ``report`` command on every start, and
importing pandas and matplotlib for that would slow every other command down.
"""

from __future__ import annotations

from robosched.lazy import lazy_attributes

_EXPORTS = {
    "ReportInstance": "robosched.report.instances",
    "collect": "robosched.report.instances",
    "expand": "robosched.report.instances",
    "ReportOutcome": "robosched.report.pipeline",
    "available_methods": "robosched.report.pipeline",
    "make_report": "robosched.report.pipeline",
    "plan": "robosched.report.pipeline",
    "ERROR": "robosched.report.runner",
    "Job": "robosched.report.runner",
    "RunSummary": "robosched.report.runner",
    "read_rows": "robosched.report.runner",
    "run_job": "robosched.report.runner",
    "run_jobs": "robosched.report.runner",
}


__getattr__, __dir__ = lazy_attributes(__name__, _EXPORTS, globals())

__all__ = sorted(_EXPORTS)
