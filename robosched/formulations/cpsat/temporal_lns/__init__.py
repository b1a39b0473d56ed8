"""Large-neighbourhood search on the temporal CP-SAT model, by sub-models: an exact-model
path that scales.

A complete, valid schedule is improved by re-optimising one neighbourhood at a time (a
time window, a few robots, a region of the map, tasks tied by waits) with a CP-SAT
sub-model in which every other task is fixed; the whole model is never built.
:mod:`.view` indexes the instance and the incumbent, :mod:`.neighbourhoods` proposes
what to free, :mod:`.submodel` builds and solves a sub-model (a job an executor can run
elsewhere), :mod:`.engine` is the anytime loop. The method that runs a start heuristic by
name and then this search (``cpsat-lns``) lives above the formulations, in
:mod:`robosched.seeded_lns`.
"""

from robosched.formulations.cpsat.temporal_lns.engine import DEFAULT_SIZE, SUB_LIMIT_S, LnsOutcome, improve
from robosched.formulations.cpsat.temporal_lns.neighbourhoods import KINDS, AdaptiveChooser, Neighbourhood
from robosched.formulations.cpsat.temporal_lns.view import ProblemIndex, ScheduleView

__all__ = [
    "DEFAULT_SIZE", "KINDS", "SUB_LIMIT_S", "AdaptiveChooser", "LnsOutcome", "Neighbourhood", "ProblemIndex",
    "ScheduleView", "improve",
]
