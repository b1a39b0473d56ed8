"""The variables of the transport CP-SAT model: the :class:`TransportCpModel` record that
every constraint family fills in, and the robot moves (:class:`Slot`) it is keyed by.

Why a module of its own: the families, the symmetry rows, the solution side and the
bounds all read these variables, so they live below all of them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ortools.sat.python import cp_model

from robosched.analysis.transport import MoveSpec, station_choice
from robosched.formulations.cpsat.run import model_fingerprint
from robosched.formulations.deadline import Deadline
from robosched.problems.transport import TransportProblem

OpKey = tuple[int, int]  # (job index, operation index)
MoveKey = tuple[int, int]  # (job index, move index)

DEPOT = 0
SlotKey = tuple[int, int, int, str]  # (job, transition, leg, buffer or "")


@dataclass(frozen=True, slots=True)
class Slot:
    """One move a robot may make for a job's transition: the direct move (leg 0), or the
    legs to (1) and from (2) a buffer. Same attributes as :class:`MoveSpec`, so station
    literals and travel rules treat both alike."""

    job: int
    index: int
    leg: int
    buffer: str | None
    origin_op: int | None
    dest_op: int | None
    origins: tuple[str, ...]
    destinations: tuple[str, ...]

    @property
    def key(self) -> SlotKey:
        return (self.job, self.index, self.leg, self.buffer or "")


def follows(s1: Slot, s2: Slot) -> bool:
    """Whether a robot may make ``s2`` right after ``s1`` (a job's moves happen in order)."""
    if s1.job != s2.job:
        return True
    if (s2.index, s2.leg) <= (s1.index, s1.leg):
        return False
    if s1.index == s2.index:  # the same transition: only to-buffer then from the same buffer
        return s1.leg == 1 and s2.leg == 2 and s1.buffer == s2.buffer
    return True


@dataclass
class TransportCpModel:
    """The CP-SAT model and every variable, keyed by job / operation / move / robot index."""

    problem: TransportProblem
    model: cp_model.CpModel
    horizon: int
    start: dict[OpKey, cp_model.IntVar] = field(default_factory=dict)  # processing start
    assign: dict[OpKey, dict[str, cp_model.IntVar]] = field(default_factory=dict)  # machine literals
    op_interval: dict[OpKey, cp_model.IntervalVar] = field(default_factory=dict)
    occupancy: dict[OpKey, dict[str, cp_model.IntervalVar]] = field(default_factory=dict)
    departure: dict[OpKey, cp_model.IntVar] = field(default_factory=dict)  # blocking without robots
    moves: list[list[MoveSpec]] = field(default_factory=list)
    pickup: dict[MoveKey, cp_model.IntVar] = field(default_factory=dict)
    dropoff: dict[MoveKey, cp_model.IntVar] = field(default_factory=dict)
    move_interval: dict[MoveKey, cp_model.IntervalVar] = field(default_factory=dict)
    # the moves robots make: one direct slot per transition, plus buffer legs where allowed
    slots: list[Slot] = field(default_factory=list)
    slot_pickup: dict[SlotKey, cp_model.IntVar] = field(default_factory=dict)
    slot_dropoff: dict[SlotKey, cp_model.IntVar] = field(default_factory=dict)
    slot_interval: dict[SlotKey, cp_model.IntervalVar] = field(default_factory=dict)
    present: dict[SlotKey, cp_model.IntVar] = field(default_factory=dict)  # optional slots only
    visit: dict[tuple[int, int, str], cp_model.IntVar] = field(default_factory=dict)  # (job, transition, buffer)
    carrier: dict[SlotKey, dict[int, cp_model.IntVar]] = field(default_factory=dict)  # robot literals
    robot_interval: dict[SlotKey, dict[int, cp_model.IntervalVar]] = field(default_factory=dict)
    # per robot: node index of each slot (depot = 0), arcs (tail, head) -> literal, "unused" literal
    node: dict[SlotKey, int] = field(default_factory=dict)
    arcs: dict[int, dict[tuple[int, int], cp_model.IntVar]] = field(default_factory=dict)
    unused: dict[int, cp_model.IntVar] = field(default_factory=dict)
    # (same robot, first before second, first slot, second slot): the literals of robot_pairs
    pair_orders: list[tuple[cp_model.IntVar, cp_model.IntVar, SlotKey, SlotKey]] = field(default_factory=list)
    # derived booleans: a move touches a zone / matches a conflict pattern (only where not fixed)
    zone_touch: dict[tuple[str, SlotKey], cp_model.IntVar] = field(default_factory=dict)
    pattern_match: dict[tuple[tuple[str, str], SlotKey], cp_model.IntVar] = field(default_factory=dict)
    # how derived booleans are defined, in creation order: (var, "and"|"or", literals)
    derived: list[tuple[cp_model.IntVar, str, list[Any]]] = field(default_factory=list)
    # size variables of variable-length intervals: (size, start expression, end expression)
    sizes: list[tuple[cp_model.IntVar, Any, Any]] = field(default_factory=list)
    makespan: cp_model.IntVar | None = None
    buffer_visits: bool = False  # built with optional buffer visits
    # with buffer visits: only these (job index, operation index after the visit, buffer), or all when None
    visits_only: frozenset[tuple[int, int, str]] | None = None
    # what build() left: the objective (text, floating-point?) and the constraint count,
    # so that a solve can tell a user-replaced objective and added constraints
    built_objective: tuple[str, bool] | None = None
    built_constraints: int = 0
    # build()'s model (run.model_fingerprint): rows, variables or domains added after it
    # make an infeasibility proof one within the internal horizon only
    built_fingerprint: str = ""
    # the build's deadline while build() runs (its families tick it); none afterwards
    deadline: Deadline = field(default_factory=lambda: Deadline(None))

    def keep_as_built(self) -> None:
        """Count the model as it is now as build()'s (for rows robosched itself adds)."""
        self.built_constraints = len(self.model.proto.constraints)
        self.built_fingerprint = model_fingerprint(self.model)

    def changed(self) -> bool:
        """Whether the model has rows, variables or domains build() did not make."""
        return bool(self.built_fingerprint) and model_fingerprint(self.model) != self.built_fingerprint

    def objective_replaced(self) -> bool:
        """Whether the model's objective is no longer the makespan build() set."""
        return self.built_objective is None or objective_signature(self.model) != self.built_objective

    # ------------------------------------------------------------------ helpers
    def station_literals(self, spec: MoveSpec | Slot, end: str, station: str) -> list[cp_model.IntVar] | None:
        """Literals meaning "the move's origin (end='origin') / destination is ``station``":
        ``[]`` when that is certain, ``None`` when impossible."""
        choice = station_choice(spec, end, station)
        return None if choice is None else [self.assign[key][station] for key in choice]


def objective_signature(model: cp_model.CpModel) -> tuple[str, bool]:
    proto = model.proto
    fp = proto.has_floating_point_objective()
    return (str(proto.floating_point_objective) if fp else str(proto.objective)), fp


def sized_interval(cm: TransportCpModel, lo: Any, hi: Any, presence: Any, name: str) -> cp_model.IntervalVar:
    """An interval [lo, hi] of variable length (CP-SAT wants the size as one variable)."""
    size = cm.model.new_int_var(0, cm.horizon, f"{name}_size")
    cm.sizes.append((size, lo, hi))
    if presence is None:
        return cm.model.new_interval_var(lo, size, hi, name)
    return cm.model.new_optional_interval_var(lo, size, hi, presence, name)
