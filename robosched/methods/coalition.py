"""The coalition kind's registered methods and their declared options.

Why data here: see :mod:`robosched.methods.temporal`.
"""

from __future__ import annotations

from robosched.methods.registry import MethodSpec, Option, milp_method
from robosched.methods.temporal import CPSAT, HIGHS, LOG_CALLBACK, SOLVER

CHECKPOINT = Option("checkpoint", "path", None, "a DBGM checkpoint file (default: the shipped one)", nullable=True)
DBGM_OPTIONS = (
    Option("matching", "str", "greedy", "how robots are matched to tasks per decision time",
           choices=("greedy", "hungarian")),
    Option("subteams", "str", "always", "when subteams compete (needed: the paper's rule)", choices=("needed", "always")),
    CHECKPOINT,
    Option("portfolio", "bool", False, "run every matching and subteam variant, keep the best"),
    Option("samples", "int", "auto", "noisy rollouts added, the best kept (auto: about 600 task placements)",
           minimum=0, choices=("auto",)),
    Option("noise", "number", 0.1, "scale of the sampled rollouts' Gumbel noise", minimum=0, maximum=100,
           open_minimum=True, open_maximum=True),
)

#: the coalition neighbourhood search's own options, of cpsat-lns and of dbgm+lns
LNS_OPTIONS = (
    Option("start_share", "number", 0.5, "most of the limit the start may take", minimum=0, maximum=1,
           open_minimum=True),
    Option("neighbourhood_size", "int", 24, "free tasks per neighbourhood at first (it adapts)", minimum=2),
    Option("sub_time_limit", "number", 0.5, "CP-SAT's seconds per sub-model", minimum=0, open_minimum=True),
)
LNS_NOTES = ("the whole model is never built: each neighbourhood (a time window, tasks tied by precedence, a few "
             "robots, a costly task and the holders of its cheapest team) is re-optimised with the rest fixed, its "
             "team choices offered by `offer_teams`, kept when it validates and is not worse; the bound is "
             "`objective_lower_bound`'s (optimal only there)")

SPECS: tuple[MethodSpec, ...] = (
    MethodSpec(
        "coalition", "cpsat", "CP-SAT: optional intervals per team, no-overlap per robot",
        "robosched.formulations.cpsat.coalition:solve", (LOG_CALLBACK,), CPSAT,
        notes="a warm start becomes a complete hint; anytime trace from a solution callback",
    ),
    milp_method("coalition", (SOLVER,), HIGHS, "MIP start from the warm start, else a greedy schedule"),
    MethodSpec("coalition", "rand", "DBGM's random baseline, with subteams", "robosched.heuristics.rand:solve"),
    MethodSpec("coalition", "grp", "DBGM's greedy-resource baseline, with subteams", "robosched.heuristics.grp:solve"),
    MethodSpec(
        "coalition", "priority", "list scheduler by a priority rule", "robosched.heuristics.coalition_priority:solve",
        (Option("rule", "str", "cp", "the priority rule", choices=("cp", "spt", "lpt")),),
    ),
    MethodSpec(
        "coalition", "dbgm", "DBGM: GAT task embeddings, robot/subteam MLP and Q-network, matched per decision time",
        "robosched.learning.coalition.policy:solve", DBGM_OPTIONS,
        notes="`samples=0` is the single greedy rollout; trained by imitation of CP-SAT plus DAgger, checkpoint "
        "shipped; `robosched adapt --method dbgm` re-plans after a failure",
    ),
    MethodSpec(
        "coalition", "dbgm+cpsat", "the DBGM schedule as a complete CP-SAT hint",
        "robosched.learning.coalition.pipelines:solve", (*DBGM_OPTIONS, LOG_CALLBACK), CPSAT,
        notes="both stages in the trace",
    ),
    MethodSpec(
        "coalition", "cpsat-lns", "a start method's schedule, then CP-SAT sub-models re-optimise neighbourhoods",
        "robosched.coalition_lns:solve",
        (Option("start", "str", "grp,priority", "the registered coalition method(s) whose best schedule starts the "
                "search (comma-separated)"),
         *LNS_OPTIONS),
        notes=LNS_NOTES + "; where the start has no schedule in its share of the limit, a list schedule on the "
        "earliest-free covering robots (one capability per task, no failures), else up to 200 tasks the full model",
    ),
    MethodSpec(
        "coalition", "dbgm+lns", "the DBGM schedule, then cpsat-lns's neighbourhood search from it",
        "robosched.coalition_lns:solve_dbgm", (*DBGM_OPTIONS, *LNS_OPTIONS),
        notes=LNS_NOTES + "; DBGM may take `start_share` of the limit",
    ),
)
