"""robosched: optimisation-first scheduling for teams of robots.

Three problem kinds (temporal, coalition, transport), exact CP-SAT and MILP models,
heuristic baselines, learned policies, one independent validator per kind, and reports.

The names below are loaded on first use (PEP 562), not when the package is imported: the
command line imports ``robosched`` before it can catch a Ctrl-C, so the package root
stays free of work (pydantic models, NumPy) and an early Ctrl-C gets one line and exit
130 rather than a traceback (:mod:`robosched.launch`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from robosched.lazy import lazy_attributes

if TYPE_CHECKING:
    from robosched.errors import InputError
    from robosched.io import load_problem, save_problem
    from robosched.problems import CoalitionProblem, Schedule, TemporalProblem, TransportProblem
    from robosched.result import Result, Status

__version__ = "0.1.0"

_HOME = {
    "InputError": "robosched.errors",
    "load_problem": "robosched.io",
    "save_problem": "robosched.io",
    "CoalitionProblem": "robosched.problems",
    "Schedule": "robosched.problems",
    "TemporalProblem": "robosched.problems",
    "TransportProblem": "robosched.problems",
    "Result": "robosched.result",
    "Status": "robosched.result",
}


__getattr__, __dir__ = lazy_attributes(__name__, _HOME, globals())

__all__ = [
    "CoalitionProblem",
    "InputError",
    "Result",
    "Schedule",
    "Status",
    "TemporalProblem",
    "TransportProblem",
    "__version__",
    "load_problem",
    "save_problem",
]
