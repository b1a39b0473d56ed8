"""The temporal kind's registered methods and their declared options.

Why data here and not introspection: options that a method passes on through
``**options`` (to a second stage, to CP-SAT or HiGHS) are invisible to its signature; a
record per method is the one place that says what each takes.
"""

from __future__ import annotations

from robosched.methods.registry import MethodSpec, Option

CPSAT = "CP-SAT parameters"
HIGHS = "HiGHS options"

HORIZON = Option("horizon", "int", None, "upper bound on the makespan the model uses (default: computed)",
                 minimum=0, nullable=True)
LOG_CALLBACK = Option("log_callback", "callable", None, "receives CP-SAT's log lines (Python API)", nullable=True)
CPSAT_OPTIONS = (
    HORIZON,
    Option("lns_share", "number", 0.5, "share of the time for LNS neighbourhoods alone after the first schedule "
           "(150+ tasks, one worker; 0: none)", minimum=0, maximum=1),
    Option("explain", "bool", True, "on a proven infeasibility, name a small set of deadlines that cannot all be met"),
    LOG_CALLBACK,
)
SOLVER = Option("solver", "str", "highs", "any Pyomo solver name")
MILP_OPTIONS = (
    SOLVER,
    HORIZON,
    Option("start_heuristic", "str", None, "a temporal method run first (a tenth of the limit, 5 s at most) "
           "whose schedule is the MIP start", nullable=True),
)
CHECKPOINT = Option("checkpoint", "path", None, "a shipped network (default, fast) or a checkpoint file "
                    "(default: by the instance's size)", nullable=True)
MAX_BACKTRACKS = Option("max_backtracks", "int", 20, "dead-end recoveries of the rollout (0: greedy)", minimum=0)
REFRESH = Option("refresh", "int", 1, "score the state every N decisions", minimum=1)
SAMPLES = Option("samples", "int", 0, "extra rollouts ranked by Q plus Gumbel noise, the best kept", minimum=0)
NOISE = Option("noise", "number", 1.0, "scale of the sampled rollouts' Gumbel noise", minimum=0, open_minimum=True)
#: the neighbourhood search's own options, of cpsat-lns and of dispatch+lns
LNS_OPTIONS = (
    Option("workers", "int", 1, "neighbourhoods solved at once (more than 1: a process pool)", minimum=1),
    Option("cluster", "str", None, "run the neighbourhoods on a Dask cluster: tcp://HOST:PORT or local:N",
           nullable=True),
    Option("neighbourhood_size", "int", 15, "free tasks per neighbourhood at first (it adapts)", minimum=2),
    Option("sub_time_limit", "number", 0.2, "CP-SAT's seconds per sub-model", minimum=0, open_minimum=True),
)


def _share(name: str, default: object, doc: str) -> Option:
    return Option(name, "number", default, doc, minimum=0, maximum=1, open_minimum=True)


SPECS: tuple[MethodSpec, ...] = (
    MethodSpec(
        "temporal", "cpsat", "CP-SAT: interval variables, optional intervals per robot, no-overlap",
        "robosched.formulations.cpsat.temporal:solve", CPSAT_OPTIONS, CPSAT,
        notes="anytime trace from a solution callback; from 150 tasks, or with a limit of 1 s or less, CP-SAT's "
        "probing is off (`metrics.cp_model_probing_level`; `-O cp_model_probing_level=2` restores it); from 150 "
        "tasks on one worker (limit 10 s or more) the first schedule, then LNS rounds from it, the neighbourhoods "
        "alone for `lns_share` of that time (`metrics.cpsat_search`; `-O interleave_search=false` keeps the tree "
        "search)",
    ),
    MethodSpec(
        "temporal", "milp", "Pyomo MILP (big-M disjunctions), HiGHS through highspy by default",
        "robosched.seeded:temporal_milp", MILP_OPTIONS, HIGHS,
        notes="`-O solver=NAME` for any Pyomo solver; `start_heuristic` seeds it with another method's schedule",
    ),
    MethodSpec(
        "temporal", "cpsat-lns", "a start method's schedule, then CP-SAT sub-models re-optimise neighbourhoods",
        "robosched.seeded_lns:solve",
        (Option("start", "str", "priority", "the registered temporal method whose schedule starts the search"),
         _share("start_share", 0.5, "most of the limit the start may take"),
         *LNS_OPTIONS,
         Option("choose", "callable", None, "proposes the next neighbourhood (Python API)", nullable=True)),
        notes="the whole model is never built: each neighbourhood (a time window, a few robots, a region, tasks "
        "tied by waits) is re-optimised with the rest fixed, kept when it validates and is not worse; the bound is "
        "`makespan_lower_bound`'s (optimal only there); where the start has no schedule, up to 200 tasks the full "
        "model runs ([neighbourhood search](studies/temporal-lns.md))",
    ),
    MethodSpec(
        "temporal", "edf", "earliest deadline first over the STN, as ScheduleNet's benchmark runs it",
        "robosched.heuristics.edf:solve",
        (Option("key", "str", "deadline", "order tasks by deadline or by earliest finish",
                choices=("deadline", "finish")),),
    ),
    MethodSpec(
        "temporal", "tercio", "Tercio (Gombolay et al. 2013): allocation MILP, STN sequencer, retries",
        "robosched.heuristics.tercio:solve",
        (Option("max_iterations", "int", 20, "allocations tried at most", minimum=1),
         Option("tolerance", "number", 0.0, "stop within (1 + tolerance) of the allocation's bound", minimum=0)),
        notes="retries with the next-best allocation",
    ),
    MethodSpec(
        "temporal", "priority", "priority-rule list scheduler", "robosched.heuristics.temporal_priority:solve",
        (Option("rule", "str", "edd", "the priority rule", choices=("est", "spt", "mwkr", "edd")),),
    ),
    MethodSpec(
        "temporal", "gnn", "RoboGNN: graph attention on the STN, greedy rollout with bounded backtracking",
        "robosched.learning.temporal.policy:solve",
        (CHECKPOINT, MAX_BACKTRACKS, REFRESH, SAMPLES, NOISE,
         Option("stop_at_first", "bool", False, "stop sampling at the first complete schedule")),
        notes="`-O refresh=2` scores every second decision (faster, sometimes worse: "
        "[rollout speed](studies/temporal-rollout-speed.md)); two trained checkpoints ship in the package: "
        "`default` (width 64) and `fast`, a narrower network distilled from it "
        "([distilled policy](studies/temporal-distilled.md)); with no `-O checkpoint=...` the instance's size "
        "picks, `fast` from 60 tasks on, `default` below (`metrics.checkpoint` says which ran)",
    ),
    MethodSpec(
        "temporal", "dispatch", "learned dispatcher: a shared-weight network scores the list core's candidate pairs",
        "robosched.learning.temporal.dispatch_policy:solve",
        (Option("checkpoint", "path", None, "a checkpoint file (default: the shipped one)", nullable=True),
         Option("samples", "int", 0, "extra rollouts ranked by score plus Gumbel noise, the best kept", minimum=0),
         NOISE,
         Option("window", "int", 24, "ready tasks scored per decision (the most urgent)", minimum=1),
         Option("per_task", "int", 6, "robots scored per task (those that finish it first)", minimum=1),
         Option("max_backtracks", "int", 32, "backtracks after a dead end, undoing at most 16 n decisions in all "
                "(0: greedy, then the noisy retries)", minimum=0)),
        notes="per-decision cost grows with the window, not with n^2; trained by imitation of CP-SAT on ScheduleNet "
        "small to large, then a round of self-improvement ([learned dispatcher](studies/temporal-dispatch.md))",
    ),
    MethodSpec(
        "temporal", "dispatch+lns", "the learned dispatcher's schedule, then cpsat-lns's search from it",
        "robosched.learning.temporal.pipelines.lns:solve",
        (Option("checkpoint", "path", None, "the dispatcher's checkpoint (default: the shipped one)", nullable=True),
         Option("steer", "bool", False, "neighbourhoods grown from the decisions the dispatcher was least sure of, "
                "sharing the rounds with the engine's own choice (off: not measured to pay)"),
         _share("dispatch_share", 0.5, "most of the limit the dispatcher may take"),
         *LNS_OPTIONS),
        notes="where the dispatcher has no schedule the search starts from `priority` (`metrics.start`); "
        "`metrics.steered` counts the neighbourhoods the dispatcher proposed "
        "([learned start and steering](studies/temporal-lns-learned.md))",
    ),
    MethodSpec(
        "temporal", "gnn+cpsat", "the GNN schedule at once, then CP-SAT from it",
        "robosched.learning.temporal.pipelines.cpsat:solve",
        (CHECKPOINT, MAX_BACKTRACKS,
         Option("refresh", "int", "by size", "the GNN stage scores every N decisions", minimum=1),
         _share("gnn_share", 0.5, "most of the limit the GNN stage may take"),
         Option("polish", "bool", "by size", "polish the GNN schedule by gnn+ls's local search", nullable=True),
         _share("polish_share", "0.1 (bound: 0.02)", "most of the limit the polish may take"),
         Option("handoff", "str", "by size", "how the schedule reaches CP-SAT",
                choices=("hint", "bound", "cut", "hint-cut")),
         *CPSAT_OPTIONS),
        CPSAT,
        notes="the schedule is a complete hint; from 150 tasks on one worker it is polished by `gnn+ls`'s local "
        "search first, then CP-SAT's LNS (`metrics.cpsat_search`); there, with 15 or more tasks per robot, the "
        "rollout scores every fourth decision, the polish takes 2% of the limit, and CP-SAT runs its own search "
        "with the polished makespan as the horizon instead of the hint (`metrics.handoff`); the trace shows every "
        "stage",
    ),
    MethodSpec(
        "temporal", "gnn+milp", "the GNN schedule as the MILP's MIP start, then a neighbourhood search",
        "robosched.learning.temporal.pipelines.milp:solve",
        (CHECKPOINT, MAX_BACKTRACKS,
         Option("lns", "bool", True, "run the large-neighbourhood search on the MILP after its own solve"),
         _share("bound_share", 0.25, "share of the time after the rollout for HiGHS's own solve and its bound"),
         *MILP_OPTIONS),
        HIGHS,
        notes="HiGHS has an incumbent at once (plain `milp` stays the formulation alone); the search re-optimises "
        "a few tasks at a time from the incumbent and stops at the bound; where the GNN's rollout dead-ends, "
        "sampled rollouts (up to half the time) look for a start; all stages in the trace",
    ),
    MethodSpec(
        "temporal", "gnn+ls", "the GNN's schedule, then a critical-path local search on it (no solver)",
        "robosched.learning.temporal.pipelines.ls:solve",
        (CHECKPOINT, Option("patience", "int", 100, "stop after this many fruitless kicks", minimum=1),
         MAX_BACKTRACKS, REFRESH, SAMPLES, NOISE),
        notes="tasks on the critical chain go to other robots or swap with what bound their start, decoded to "
        "earliest times; random kicks restart it from the best; where the rollout dead-ends, the policy's sampled "
        "rollouts give the start, and where none completes the search repairs a greedy list schedule "
        "(`metrics.start`); robot failures are honoured; general STN edges are outside the search",
    ),
)
