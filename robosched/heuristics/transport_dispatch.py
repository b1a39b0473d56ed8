"""The one dispatcher shared by the transport heuristics (FIFO and the priority rules).

Why one module: FIFO and the priority rules differ only in which job moves next; the
semantics of :mod:`robosched.problems.transport` (robots, empty and loaded travel,
blocking, set-up, buffers, zones, move conflicts, return to the end station) are handled
here once, and every schedule it builds is the one the validator re-derives.

How it works (serial schedule generation, one *hop* of one job per step):

* A hop takes a job from where it is to an eligible machine of its next operation (then
  runs every consecutive operation on that machine), to a buffer slot, or, after its last
  operation, to its end station. With robots a hop is a :class:`Move`: the chosen robot
  drives empty from its last drop-off, picks the job up no earlier than it is free, and
  drives loaded; the pick-up is delayed past any move of another robot it would overlap in
  a shared zone or in a move-conflict pair, and never takes another job away from a buffer
  or blocking machine at the instant the robot dropped one there (one gripper:
  :func:`~robosched.analysis.transport.handover_gap`, the validator's ``robot_swap``).
  Without robots a hop is instantaneous.
* Every resource is used in time order (robots, machines, buffer slots), so a committed hop
  never invalidates an earlier one. A blocking machine is *held* by its job until the job
  is picked up; a non-blocking machine is busy for set-up + processing only.
* Each step lists the possible hops, keeps those after which the system is still
  deadlock-free (see :func:`_flushable`), keeps those of the generation scheme
  (:data:`SCHEMES`: non-delay, the hops that can start earliest; or active, the
  Giffler-Thompson conflict set), and lets the rule pick among them.
* Stepping API (for learned policies): :meth:`Dispatcher.start` (the initial state),
  :meth:`~Dispatcher.legal_hops` (the decision point's hops under a scheme),
  :meth:`~Dispatcher.apply` (play one), :meth:`~Dispatcher.wait` (the paper's wait
  action: start nothing before the next event), :meth:`~Dispatcher.done`,
  :meth:`~Dispatcher.outcome`. :meth:`Dispatcher.run` (the rules) and the Gymnasium env
  (:mod:`robosched.learning.transport.env`, the DQN) both step through it: one core.
  :meth:`Dispatcher.resume` (from :mod:`.transport_resume`) rebuilds the state an
  executed prefix leaves, for re-planning; the state and hop records are in
  :mod:`.transport_state`.
* Deadlock avoidance (blocking): a hop is allowed only if, from the state it leads to,
  the jobs inside the system could still all leave by a simple abstract plan — advance a
  job to a free machine of its next operation, or park a job in a free buffer slot to free
  a machine another job needs. The empty system is safe and the first step of such a plan
  is always on offer, so the dispatcher cannot deadlock; should it ever find no hop, it
  fails with the reason instead of returning a partial schedule.
"""

from __future__ import annotations

from robosched.analysis.transport import handover_gap
from robosched.heuristics.common import TIME_LIMIT_MESSAGE, past
from robosched.heuristics.transport_resume import ResumeMixin
from robosched.heuristics.transport_state import (
    SCHEMES,
    DispatchOutcome,
    Hop,
    JobState,
    Rule,
    StuckState,
    _State,
)
from robosched.problems import Move, OperationRun, Schedule, TransportProblem
from robosched.validate.violation import overlaps


class Dispatcher(ResumeMixin):
    """Builds one schedule for ``problem``, picking each step's hop with ``rule``."""

    def __init__(self, problem: TransportProblem, buffers: bool = True) -> None:
        """``buffers=False``: plan as if the cell had no buffers (no buffer hops, and the
        deadlock avoidance does without them), so every schedule is one that CP-SAT's
        default transport model, which has no buffer visits, can hold. Never stuck either:
        one job at a time through the empty cell is always a plan."""
        self.p = problem
        self.kind = {s.id: s.kind for s in problem.stations}
        self.setup = {s.id: s.setup for s in problem.stations}
        self.zones = {s.id: {z.id for z in problem.zones if s.id in z.stations} for s in problem.stations}
        self.conflict_pairs: set[tuple[tuple[str, str], tuple[str, str]]] = set()
        for c in problem.move_conflicts:
            self.conflict_pairs.add((tuple(c.first), tuple(c.second)))  # type: ignore[arg-type]
            self.conflict_pairs.add((tuple(c.second), tuple(c.first)))  # type: ignore[arg-type]
        # Slots are interchangeable and always taken first-free, so a slot past the jobs'
        # count is never reached (one per job, plus one so that "every slot held" stays
        # impossible where it is): the work is independent of the capacity (10^9 once
        # built 10^9 slots).
        per_buffer = len(problem.jobs) + 1
        self.slots = (
            {f"{b.id}#{i}": b.id for b in problem.buffers for i in range(min(b.capacity or 0, per_buffer))}
            if problem.has_transport and problem.blocking and buffers
            else {}
        )
        self.fails = {f.robot: f.time for f in problem.failures}  # robot -> failure time
        self._zone_cache: dict[tuple[str, str], frozenset[str]] = {}
        # per job: each operation's eligible machines (the deadlock test reads them in its inner loop)
        self.op_machines = {j.id: [op.machines for op in j.operations] for j in problem.jobs}
        self.work_left = {
            j.id: [sum(op.processing for op in j.operations[k:]) for k in range(len(j.operations) + 1)]
            for j in problem.jobs
        }

    # ------------------------------------------------------------------ state
    def _initial(self) -> _State:
        p = self.p
        return _State(
            jobs={j.id: JobState(j.id, i, j.start) for i, j in enumerate(p.jobs)},
            machine_free={m.id: 0 for m in p.machines},
            machine_holder={m.id: None for m in p.machines},
            slot_free=dict.fromkeys(self.slots, 0),
            slot_holder=dict.fromkeys(self.slots),
            robot_pos={r.id: r.start for r in p.robots},
            robot_free={r.id: 0 for r in p.robots},
        )

    def _finished(self, js: JobState) -> bool:
        n = len(self.p.job(js.id).operations)
        if js.k < n:
            return False
        return not (self.p.has_transport and self.p.return_to_end) or js.loc == self.p.job(js.id).end

    # ------------------------------------------------------------------ deadlock test
    def _served(self, job: str, k: int, machine: str) -> int:
        """The next operation index once ``job`` arrives at ``machine`` before operation ``k``:
        with robots it runs every consecutive operation that may use that machine."""
        ops = self.p.job(job).operations
        k += 1
        while self.p.has_transport and k < len(ops) and machine in ops[k].machines:
            k += 1
        return k

    def _holds_after_last(self) -> bool:
        """Whether a blocking job keeps its machine after its last operation (until it is
        carried to its end station)."""
        return self.p.has_transport and self.p.return_to_end

    def _flushable(self, holds: dict[str, str], ks: dict[str, int]) -> bool:
        """Whether the jobs inside (``holds``: job -> machine or slot; ``ks``: their next
        operation) can all leave.

        A deterministic abstract plan, ignoring time: the first job (in instance order)
        that can, leaves (nothing left) or moves to a free eligible machine of its next
        operation; if none can, the first job on a machine that another job needs next
        parks in the first free buffer slot. Success proves the state deadlock-free. The
        plan uses exactly the dispatcher's own transitions, so its first step is always
        one of the dispatcher's hops and leads to a state the plan also clears: the
        dispatcher can always move.
        """
        holds = dict(holds)
        ks = dict(ks)
        op_machines = self.op_machines
        slots = self.slots
        chained = self.p.has_transport  # with robots a stay runs every consecutive operation on its machine
        keep_last = self._holds_after_last()
        held: dict[str, int] = {}  # machine or slot -> how many jobs of the plan hold it
        for v in holds.values():
            held[v] = held.get(v, 0) + 1
        budget = 4 * sum(len(op_machines[j]) + 1 for j in holds) + 4
        while holds and budget > 0:
            budget -= 1
            moved = False
            for j in holds:
                ops = op_machines[j]
                k = ks[j]
                here = holds[j]
                if k >= len(ops):
                    del holds[j]
                    held[here] -= 1
                    moved = True
                    break
                to = None
                for m in ops[k]:
                    if not held.get(m) or here == m:
                        to = m
                        break
                if to is not None:
                    k += 1
                    while chained and k < len(ops) and to in ops[k]:
                        k += 1
                    ks[j] = k
                    held[here] -= 1
                    if k >= len(ops) and not keep_last:
                        del holds[j]
                    else:
                        holds[j] = to
                        held[to] = held.get(to, 0) + 1
                    moved = True
                    break
            if moved:
                continue
            free_slot = next((x for x in slots if not held.get(x)), None)
            if free_slot is None:
                return False
            needed = {m for o in holds if ks[o] < len(op_machines[o]) for m in op_machines[o][ks[o]]}
            park = next(
                (
                    j
                    for j in holds
                    if holds[j] not in slots
                    and holds[j] in needed
                    and any(holds[j] in op_machines[o][ks[o]] for o in holds if o != j and ks[o] < len(op_machines[o]))
                ),
                None,
            )
            if park is None:
                return False
            held[holds[park]] -= 1
            holds[park] = free_slot
            held[free_slot] = held.get(free_slot, 0) + 1
        return not holds

    def _safe_after(self, st: _State, job: str, dest: str, slot: str | None) -> bool:
        if not self.p.blocking:
            return True
        holds: dict[str, str] = {}
        ks: dict[str, int] = {}
        for j in st.jobs.values():
            if j.id == job:
                if slot is not None:
                    holds[job], ks[job] = slot, j.k
                elif self.kind.get(dest) == "machine":
                    k = self._served(job, j.k, dest)
                    if k < len(self.p.job(job).operations) or self._holds_after_last():
                        holds[job], ks[job] = dest, k
                # else: it leaves for its end station
            elif j.holds is not None:
                holds[j.id], ks[j.id] = j.holds, j.k
        return self._flushable(holds, ks)

    # ------------------------------------------------------------------ hops
    def _live_moves(self, st: _State) -> list[tuple[str, frozenset[str], tuple[str, str], int, int]]:
        """The committed moves a new one could still overlap, with their zones: (robot,
        zones, (origin, destination), start, end). Why pruned: every new pick-up starts
        no earlier than its robot is free and than the clock's floor, so a move that ends
        by then (the earliest robot's free time, or the floor) can never conflict; the
        list is cached until a move is added (keyed by the count and the last move, which
        the cache holds, so a rebuilt list cannot pass for it), so each step scans only the moves in flight,
        not the whole schedule (a 50-job cell has ~500)."""
        last = st.moves[-1] if st.moves else None
        if st.live_count != len(st.moves) or st.live_last is not last:
            floor = max(st.floor, min(st.robot_free.values(), default=0))
            st.live_moves = [
                (m.robot, self._move_zones(m.origin, m.destination), (m.origin, m.destination), m.start, m.end)
                for m in st.moves
                if m.end > floor
            ]
            st.live_count, st.live_last = len(st.moves), last
        return st.live_moves

    def _move_zones(self, origin: str, dest: str) -> frozenset[str]:
        key = (origin, dest)
        zones = self._zone_cache.get(key)
        if zones is None:
            zones = frozenset(self.zones.get(origin, set()) | self.zones.get(dest, set()))
            self._zone_cache[key] = zones
        return zones

    def _slot_start(self, robot: str, origin: str, dest: str, start: int, length: int, st: _State) -> int:
        """Earliest pick-up >= ``start`` whose move overlaps no conflicting move of another robot."""
        zones = self._move_zones(origin, dest)
        pair = (origin, dest)
        blocked = [
            (s, e)
            for r, z, od, s, e in self._live_moves(st)
            if r != robot and ((zones and zones & z) or (pair, od) in self.conflict_pairs)
        ]
        changed = True
        while changed:
            changed = False
            for s, e in blocked:
                if overlaps(start, start + length, s, e):
                    start = e
                    changed = True
        return start

    def _destinations(self, st: _State, js: JobState) -> list[tuple[str, str | None, int]]:
        """(station, slot, processing served) the job may go to next."""
        job = self.p.job(js.id)
        n = len(job.operations)
        if js.k >= n:
            if self.p.has_transport and self.p.return_to_end and js.loc != job.end:
                return [(job.end, None, 0)]  # type: ignore[list-item]
            return []
        op = job.operations[js.k]
        out = [(m, None, op.processing) for m in op.machines if st.machine_holder[m] in (None, js.id)]
        if not out and js.holds is not None and js.holds in st.machine_holder:
            needed = any(
                js.holds in self.p.job(o.id).operations[o.k].machines
                for o in st.jobs.values()
                if o.id != js.id and not o.done and o.k < len(self.p.job(o.id).operations)
            )
            if needed:
                free = [s for s in self.slots if st.slot_holder[s] is None]
                by_buffer: dict[str, str] = {}
                for s in free:
                    by_buffer.setdefault(self.slots[s], s)
                out += [(b, s, 0) for b, s in by_buffer.items()]
        return out

    def _hops(self, st: _State, js: JobState, checked: bool = True) -> list[Hop]:
        """The job's hops; ``checked=False``: deadlock-safe or not (see :meth:`legal_hops`)."""
        hops: list[Hop] = []
        left = self.work_left[js.id][js.k]
        ops_left = len(self.p.job(js.id).operations) - js.k
        done_work = self.work_left[js.id][0] - left
        for dest, slot, work in self._destinations(st, js):
            if checked and not self._safe_after(st, js.id, dest, slot):
                continue
            ready = max(js.ready, st.floor)
            if slot is not None:
                ready_at_dest = st.slot_free[slot]
            elif self.kind.get(dest) == "machine" and (self.p.blocking or not self.p.has_transport):
                ready_at_dest = st.machine_free[dest]
            else:
                ready_at_dest = 0
            if not self.p.has_transport:
                arrival = max(ready, ready_at_dest)
                done = arrival + self.setup[dest] + work
                hops.append(
                    Hop(js.id, dest, slot, None, arrival, arrival, done, work, left, js.waiting_since, js.index,
                        ops_left, done_work)
                )
                continue
            assert js.loc is not None
            length = self.p.loaded_time(js.loc, dest)
            for r in self.p.robots:
                same_job = st.robot_job.get(r.id, js.id) == js.id
                reach = st.robot_free[r.id] + handover_gap(self.p, st.robot_pos[r.id], js.loc, same_job)
                start = max(ready, reach, ready_at_dest - length)
                start = self._slot_start(r.id, js.loc, dest, start, length, st)
                if start >= self.fails.get(r.id, start + 1):
                    continue  # the robot has failed by then
                arrival = start + length
                hops.append(
                    Hop(js.id, dest, slot, r.id, start, arrival, arrival, work, left, js.waiting_since, js.index,
                        ops_left, done_work)
                )
        return hops

    def _commit(self, st: _State, hop: Hop) -> None:
        js = st.jobs[hop.job]
        origin = js.loc
        if hop.robot is not None:
            assert origin is not None
            st.moves.append(Move(hop.robot, hop.job, origin, hop.dest, hop.start, hop.arrival))
            st.robot_pos[hop.robot] = hop.dest
            st.robot_free[hop.robot] = hop.arrival
            st.robot_job[hop.robot] = hop.job
        leave = hop.start  # the job leaves its station at pick-up (or at once without robots)
        if js.holds is not None:
            if js.holds in st.machine_holder:
                st.machine_holder[js.holds] = None
                st.machine_free[js.holds] = max(st.machine_free[js.holds], leave)
            else:
                st.slot_holder[js.holds] = None
                st.slot_free[js.holds] = leave
            js.holds = None
        js.loc = hop.dest
        js.waiting_since = hop.arrival
        if hop.slot is not None:
            st.slot_holder[hop.slot] = js.id
            js.holds = hop.slot
            js.ready = hop.arrival
        elif self.kind.get(hop.dest) == "machine":
            self._process(st, js, hop.dest, hop.arrival)
        else:
            js.ready = hop.arrival
        js.done = self._finished(js)

    def _process(self, st: _State, js: JobState, machine: str, arrival: int) -> None:
        ops = self.p.job(js.id).operations
        t = max(arrival, st.machine_free[machine]) + self.setup[machine]
        last = self._served(js.id, js.k, machine)  # without robots: one operation per hop
        if self.p.breakdowns:  # the stay's operations run back to back, clear of down windows
            work = sum(ops[k].processing for k in range(js.k, last))
            t = self.p.earliest_processing(machine, t, self.setup[machine], work)
        for k in range(js.k, last):
            end = t + ops[k].processing
            st.runs.append(OperationRun(js.id, k, machine, t, end))
            t = end
        js.k = last
        js.ready = t
        js.waiting_since = t
        holds_machine = self.p.blocking and (js.k < len(ops) or self._holds_after_last())
        if holds_machine:
            st.machine_holder[machine] = js.id
            js.holds = machine
        else:
            st.machine_free[machine] = t

    # ------------------------------------------------------------------ stepping API
    # The one core that the rules (:meth:`run`) and the RL environment
    # (:mod:`robosched.learning.transport.env`) step through: a decision point is a state,
    # :meth:`legal_hops` its actions, :meth:`apply` plays one. Nothing else moves time, so
    # a rule and a learned policy differ only in which legal hop they pick.
    def start(self) -> _State:
        """The initial state (every job at its start station, every resource free)."""
        st = self._initial()
        if not self.p.has_transport:
            for js in st.jobs.values():
                js.loc = None
        return st

    def step_limit(self) -> int:
        """The most hops a schedule can need (a guard; deadlock-free dispatching stays far below)."""
        total = sum(len(j.operations) for j in self.p.jobs) + len(self.p.jobs) * 2 + 1
        return 4 * total + 4 * len(self.slots) * total

    def all_hops(self, st: _State) -> list[Hop]:
        """Every deadlock-safe hop of every unfinished job (before the generation scheme)."""
        return [h for js in st.jobs.values() if not js.done for h in self._hops(st, js)]

    def legal_hops(self, st: _State, scheme: str = "active", hops: list[Hop] | None = None) -> list[Hop]:
        """The hops of ``scheme`` at this decision point (empty only if stuck)."""
        if hops is None:
            return self._legal_lazily(st, scheme)
        if not hops:
            return []
        first_start = min(h.start for h in hops)
        if scheme == "non-delay":  # only the hops that can start earliest
            return [h for h in hops if h.start == first_start]
        # Giffler-Thompson conflict set: hops that could start before the earliest finish
        first_finish = min(h.finish for h in hops)
        return [h for h in hops if h.start < first_finish or h.start == first_start]

    def _legal_lazily(self, st: _State, scheme: str) -> list[Hop]:
        """:meth:`legal_hops` of :meth:`all_hops`, the same hops in the same order, with the
        deadlock test run only where it can change the answer. Why: the test is the costly
        part (a 50-job cell spent 85% of its time in it), and the scheme keeps only the
        hops that start before the earliest safe finish, so the test runs on the hops in
        order of start (and of finish) until the first safe one fixes the window, then on
        the hops inside it, not on every hop of every job."""
        if not self.p.blocking:  # nothing can deadlock: every hop is safe
            return self.legal_hops(st, scheme, self.all_hops(st))
        cand = [h for js in st.jobs.values() if not js.done for h in self._hops(st, js, checked=False)]
        verdict: dict[tuple[str, str, str | None], bool] = {}

        def safe(h: Hop) -> bool:
            key = (h.job, h.dest, h.slot)
            ok = verdict.get(key)
            if ok is None:
                ok = verdict[key] = self._safe_after(st, h.job, h.dest, h.slot)
            return ok

        first_start = next((h.start for h in sorted(cand, key=lambda h: h.start) if safe(h)), None)
        if first_start is None:
            return []
        if scheme == "non-delay":
            return [h for h in cand if h.start == first_start and safe(h)]
        first_finish = next(h.finish for h in sorted(cand, key=lambda h: h.finish) if safe(h))
        return [h for h in cand if (h.start < first_finish or h.start == first_start) and safe(h)]

    def apply(self, st: _State, hop: Hop) -> None:
        """Play ``hop`` (one of :meth:`legal_hops`) on ``st`` in place."""
        self._commit(st, hop)

    def next_event(self, st: _State, hops: list[Hop] | None = None) -> int | None:
        """When the cell next changes after the decision point's time (the earliest start
        of a hop): a machine, robot or buffer slot frees, a job finishes an operation, or a
        hop becomes possible. None if nothing is pending, so waiting would change nothing."""
        if hops is None:
            hops = self.all_hops(st)
        if not hops:
            return None
        now = min(h.start for h in hops)
        pending = [h.start for h in hops]
        pending += [js.ready for js in st.jobs.values() if not js.done]
        pending += [*st.machine_free.values(), *st.robot_free.values(), *st.slot_free.values()]
        later = [t for t in pending if t > now]
        return min(later) if later else None

    def wait(self, st: _State, hops: list[Hop] | None = None) -> bool:
        """The paper's wait action on the event clock: start nothing now, and let no hop
        start before :meth:`next_event`. Why until the next event and not the paper's fixed
        5 time steps: the serial core has no clock between events, so a shorter wait would
        change nothing and a longer one would skip a decision. False (nothing done) if no
        event is pending. Waiting never changes who holds what, so it keeps the state
        deadlock-free."""
        t = self.next_event(st, hops)
        if t is None:
            return False
        st.floor = max(st.floor, t)
        return True

    @staticmethod
    def done(st: _State) -> bool:
        return all(js.done for js in st.jobs.values())

    @staticmethod
    def outcome(st: _State) -> DispatchOutcome:
        """The schedule built so far (complete once :meth:`done`)."""
        return DispatchOutcome(Schedule(operations=tuple(st.runs), moves=tuple(st.moves)))

    def stuck(self, st: _State) -> DispatchOutcome:
        """The failure outcome of a state with no hop (should never happen, see the module doc)."""
        jobs = sorted(js.id for js in st.jobs.values() if not js.done)
        held = {m: j for m, j in st.machine_holder.items() if j is not None}
        if self.fails and len(self.fails) == len(self.p.robots):
            return DispatchOutcome(None, f"jobs {jobs} cannot move: every robot has failed")
        return DispatchOutcome(
            None, f"deadlock: jobs {jobs} cannot move (machines held: {held}, buffers all full or none)"
        )

    # ------------------------------------------------------------------ driver
    def run(
        self, rule: Rule, scheme: str = "active", state: _State | None = None, deadline: float | None = None
    ) -> DispatchOutcome:
        """Dispatch with ``rule`` from the initial state (or ``state``, e.g. :meth:`resume`).

        ``deadline`` (a :func:`time.perf_counter` value), checked before every hop: past
        it, no schedule and :data:`~robosched.heuristics.common.TIME_LIMIT_MESSAGE`."""
        if scheme not in SCHEMES:
            raise ValueError(f"unknown generation scheme {scheme!r} (one of {', '.join(SCHEMES)})")
        st = self.start() if state is None else state
        limit = self.step_limit()
        steps = 0
        while not self.done(st):
            if past(deadline):
                return DispatchOutcome(None, TIME_LIMIT_MESSAGE)
            steps += 1
            conflict = self.legal_hops(st, scheme)
            if not conflict or steps > limit:
                return self.stuck(st)
            self.apply(st, min(conflict, key=lambda h: (*rule(h), h.start, h.job_index, h.robot or "")))
        return self.outcome(st)


def dispatch(
    problem: TransportProblem, rule: Rule, scheme: str = "active", deadline: float | None = None
) -> DispatchOutcome:
    """Build a schedule for ``problem``, choosing each hop by ``rule`` (smaller key first)
    among the hops of ``scheme`` (see :data:`SCHEMES`), stopping at ``deadline``."""
    return Dispatcher(problem).run(rule, scheme, deadline=deadline)


def lower_bound(problem: TransportProblem) -> int:
    """A valid makespan lower bound: the longest job (processing, set-ups that are certain
    and, with robots, the shortest loaded hops) or the busiest machine's certain work."""
    best = 0
    machine_load: dict[str, int] = {}
    for j in problem.jobs:
        total = 0
        loc = j.start
        for op in j.operations:
            # a certain new stay on a machine: set-up (and, with robots, a loaded hop)
            stays = not problem.has_transport or (loc is not None and loc not in op.machines)
            if stays:
                total += min(problem.station(m).setup for m in op.machines)
                if problem.has_transport and loc is not None:
                    total += min(problem.loaded_time(loc, m) for m in op.machines)
            total += op.processing
            if len(op.machines) == 1:
                m = op.machines[0]
                machine_load[m] = machine_load.get(m, 0) + op.processing + (problem.station(m).setup if stays else 0)
            loc = op.machines[0] if len(op.machines) == 1 else None
        if problem.has_transport and problem.return_to_end and j.end is not None and loc is not None:
            total += problem.loaded_time(loc, j.end)
        best = max(best, total)
    return max([best, *machine_load.values()])


__all__ = ["SCHEMES", "DispatchOutcome", "Dispatcher", "Hop", "StuckState", "dispatch", "lower_bound"]
