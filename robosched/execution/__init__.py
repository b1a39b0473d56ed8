"""Executing a schedule under disturbances, and re-planning from the executed state.

``simulate(problem, plan, Disturbances(noise=0.1, failures=(RobotDown("R3", 40),)), runs=30,
policies=("none", "cpsat"))`` runs the plan 30 times per re-planning policy on the same
seeds; every run that finishes is checked by the validator against its realised
instance. Modules: :mod:`.disturbances` (what goes wrong, seeded), :mod:`.simulator` (the
SimPy executor), :mod:`.kinds` (per kind: activities, realised instance, residual
re-planning problem), :mod:`.simulate` (runs and their summary), :mod:`.plots`,
:mod:`.transport` (the transport kind's activities, realised cell and re-planning),
:mod:`robosched.cli.simulate` (``robosched simulate``). All three kinds: temporal, coalition, transport.
"""

from robosched.execution.disturbances import Disturbances, MachineDown, RobotDown, parse_breakdowns, parse_failures
from robosched.execution.simulate import NO_REPLAN, RunRecord, simulate, simulate_run, summary

__all__ = [
    "NO_REPLAN", "Disturbances", "MachineDown", "RobotDown", "RunRecord", "parse_breakdowns", "parse_failures", "simulate",
    "simulate_run", "summary",
]
