"""CP-SAT's full-problem subsolvers, and the options that leave only its LNS neighbourhoods.

Why a module of its own: the temporal and the transport models both run CP-SAT's
neighbourhoods alone on one worker from a complete schedule (see
:mod:`robosched.formulations.cpsat.temporal` and
:mod:`robosched.formulations.cpsat.transport.lns_stages`); the list of what to ignore is
CP-SAT's, one copy for both.
"""

from __future__ import annotations

from typing import Any

#: CP-SAT's full-problem subsolvers: what ``ignore_subsolvers`` leaves out while LNS runs
#: alone (names CP-SAT does not run on one worker are ignored by it)
FULL_SUBSOLVERS = (
    "default_lp", "fixed", "max_lp", "no_lp", "pseudo_costs", "quick_restart", "quick_restart_no_lp",
    "reduced_costs", "core", "lb_tree_search", "probing", "probing_max_lp", "probing_no_lp",
    "objective_lb_search", "objective_lb_search_no_lp", "objective_lb_search_max_lp", "objective_shaving",
    "objective_shaving_no_lp", "objective_shaving_max_lp", "less_encoding", "max_hs",
)


def lns_alone_options() -> dict[str, Any]:
    """CP-SAT options that leave only the LNS neighbourhoods (and the first-solution
    heuristics) to run: every full-problem subsolver ignored."""
    return {"ignore_subsolvers": list(FULL_SUBSOLVERS)}


__all__ = ["FULL_SUBSOLVERS", "lns_alone_options"]
