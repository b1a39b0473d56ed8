"""Comparison reports: every method on every instance, side by side.

``make_report(specs, out, methods, time_limit, jobs, seed)`` runs the missing
(instance, method) pairs in parallel processes (resumable through ``out/rows.jsonl``),
tabulates them (``runs.csv``/``runs.parquet``) and writes ``report.md`` and a
self-contained ``report.html`` with PNG figures. ``robosched report`` is its CLI.

Names are loaded lazily: the CLI registers the ``report`` command on every start, and
importing pandas and matplotlib for that would slow every other command down.
"""

from __future__ import annotations

import importlib
from typing import Any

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


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'robosched.report' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


__all__ = sorted(_EXPORTS)
