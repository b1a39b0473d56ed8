"""The transport kind's registered methods and their declared options.

Why data here: see :mod:`robosched.methods.temporal`.
"""

from __future__ import annotations

from robosched.methods.registry import MethodSpec, Option, milp_method
from robosched.methods.temporal import CPSAT, HIGHS, LOG_CALLBACK, SOLVER

CPSAT_OPTIONS = (
    Option("relaxation", "bool", True, "a robot-free relaxation's bound first (with robots)"),
    Option("return_bound", "bool", False, "the tails model's bound first (with the return trip only)"),
    Option("buffers", "bool", False, "model buffer visits"),
    Option("hint_visits", "bool", False, "with buffers and a warm start: only the buffer visits the warm start makes"),
    Option("robot_workload", "bool", False, "add the redundant per-robot workload constraint"),
    Option("robot_symmetry", "bool", True, "break the symmetry of identical robots"),
    LOG_CALLBACK,
)
SCHEME = Option("scheme", "str", None, "the hops a rule picks among (default: non-delay without robots, active "
                "with them)", choices=("active", "non-delay"), nullable=True)
CHECKPOINT = Option("checkpoint", "path", None, "a DQN checkpoint file (default: the shipped one)", nullable=True)
HOP_CHECKPOINT = Option("checkpoint", "path", None, "a hopnet checkpoint file (default: the shipped one)",
                        nullable=True)
HOP_BUFFERS = Option("buffers", "any", "hint", "buffer visits in the model: hint (exactly the policy's), true (all), "
                     "false (none: the policy re-plans without buffers for the hint)")
SAMPLES = Option("samples", "int", 0, "sampled rollouts after the greedy one (best kept; stops at the limit)")

SPECS: tuple[MethodSpec, ...] = (
    MethodSpec(
        "transport", "cpsat", "CP-SAT: intervals per machine and robot, circuit constraints for robot travel",
        "robosched.formulations.cpsat.transport:solve", CPSAT_OPTIONS, CPSAT,
        notes="hinted by the warm start or the serial plan, which is also the fallback schedule; a robot-free "
        "shop of 400 operations or more on one worker (limit 10 s or more): the first schedule (or the complete "
        "warm start), then CP-SAT's LNS neighbourhoods alone for 80% of the time left, then interleaved rounds "
        "(`metrics.cpsat_search`; `-O interleave_search=false` keeps the tree search)",
    ),
    milp_method("transport", (SOLVER,), HIGHS, "a complete MIP start from the warm start, else the serial plan"),
    MethodSpec(
        "transport", "cpsat-lns", "the best rule schedule, then CP-SAT re-optimises a few jobs at a time, the rest fixed",
        "robosched.formulations.cpsat.transport_lns:solve",
        (Option("neighbourhood_size", "int", 4, "free jobs per neighbourhood at first (it adapts)", minimum=2),
         Option("sub_time_limit", "number", 2.0, "CP-SAT's seconds per neighbourhood at first (doubled, to 8, "
                "after one that found no schedule)", minimum=0, open_minimum=True),
         Option("start_share", "number", 0.2, "most of the limit the rule schedules may take", minimum=0, maximum=1,
                open_minimum=True)),
        notes="start: fifo and the priority rules, with and without buffers (or a better valid warm start); the "
        "full model is built once with the start's buffer visits, then each round fixes every other job's times, "
        "machines and robots by domains; kept when it validates and lowers (makespan, sum of starts); bound: "
        "cpsat's instance bound; where the full model would take most of the limit to build (cell-50j at 60 s), "
        "the start schedule ([large cells](studies/transport-cells.md))",
    ),
    MethodSpec(
        "transport", "fifo", "first in, first out, respecting robots, travel, blocking and zones",
        "robosched.heuristics.fifo:solve", (SCHEME,), notes="the paper's FIFO did not respect them",
    ),
    MethodSpec(
        "transport", "priority", "the same dispatcher with a priority rule", "robosched.heuristics.transport_priority:solve",
        (Option("rule", "str", "mwkr", "the priority rule", choices=("mwkr", "spt", "lwkr", "mor", "fdd_mwkr")), SCHEME),
    ),
    MethodSpec(
        "transport", "dqn", "deep Q-network, greedy over the legal actions of the Gymnasium env",
        "robosched.learning.transport.policy:solve", (CHECKPOINT,),
        notes="the env `robosched/Transport-v0` is the rule dispatcher's own core (the paper's 2n+1 actions: job j "
        "to its next machine, to a buffer, or wait until the cell's next event); trained by imitation of a "
        "rule-rollout expert, DAgger and Double DQN, checkpoint shipped",
    ),
    MethodSpec(
        "transport", "dqn+cpsat", "the DQN schedule, then CP-SAT hinted with it, never worse than dqn",
        "robosched.learning.transport.pipelines:solve", (CHECKPOINT, *CPSAT_OPTIONS), CPSAT,
        notes="a DQN schedule that parks jobs in buffers is a complete hint only with `-O buffers=true` (much "
        "slower), else CP-SAT starts from its serial plan; both stages in the trace",
    ),
    MethodSpec(
        "transport", "hopnet", "size-agnostic learned dispatcher: attention over the legal hops, any cell or shop",
        "robosched.learning.transport.hop_policy:solve",
        (HOP_CHECKPOINT, SAMPLES,
         Option("temperature", "number", 1.0, "softmax temperature of the sampled rollouts")),
        notes="scores every legal (job, destination, robot) hop of the dispatcher's core with shared weights, "
        "no padding or size cap; trained by imitation of the best rule or CP-SAT schedule, then "
        "self-labelling, checkpoint shipped; the paper's padded DQN stays method `dqn`",
    ),
    MethodSpec(
        "transport", "hopnet+cpsat", "the hopnet schedule, then CP-SAT hinted with it, never worse than hopnet",
        "robosched.learning.transport.hop_pipelines:solve",
        (HOP_CHECKPOINT, SAMPLES, HOP_BUFFERS, *(o for o in CPSAT_OPTIONS if o.name != "buffers")), CPSAT,
        notes="a schedule that parks jobs in buffers is hinted whole: the model offers exactly its buffer "
        "visits (`-O buffers=hint`, the default); both stages in the trace",
    ),
)
