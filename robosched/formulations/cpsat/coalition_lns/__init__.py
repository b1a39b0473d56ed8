"""Large-neighbourhood search on coalition sub-models: the exact path that scales to
fleets of 100-200 robots with teams of 3-4.

A complete, valid schedule is improved by re-optimising one neighbourhood at a time (a
time window, tasks tied by precedence, a few robots, a costly task and the holders of its
cheapest team) with a CP-SAT sub-model in which every other task is fixed and the free
tasks' team choices are offered, never enumerated; the whole model is never built.
:mod:`.view` indexes the instance and the incumbent, :mod:`.teams` offers the team
choices, :mod:`.neighbourhoods` proposes what to free, :mod:`.submodel` builds and solves
a sub-model, :mod:`.engine` is the anytime loop. The methods that run a start by name and
then this search (``cpsat-lns``, ``dbgm+lns``) live above the formulations, in
:mod:`robosched.coalition_lns`.
"""

from robosched.formulations.cpsat.coalition_lns.engine import DEFAULT_SIZE, KINDS, SUB_LIMIT_S, LnsOutcome, improve

__all__ = ["DEFAULT_SIZE", "KINDS", "SUB_LIMIT_S", "LnsOutcome", "improve"]
