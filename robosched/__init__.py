"""robosched: optimisation-first scheduling for teams of robots.

Three problem kinds (temporal, coalition, transport), exact CP-SAT and MILP models,
heuristic baselines, learned policies, one independent validator per kind, and reports.
"""

from robosched.errors import InputError
from robosched.io import load_problem, save_problem
from robosched.problems import CoalitionProblem, Schedule, TemporalProblem, TransportProblem
from robosched.result import Result, Status

__version__ = "0.1.0"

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
