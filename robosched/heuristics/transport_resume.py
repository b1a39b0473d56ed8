"""Re-planning from an executed state: the dispatcher's state at a time ``now`` after
part of a schedule ran, kept apart from the forward dispatching it then continues with.

:class:`ResumeMixin` holds :meth:`~ResumeMixin.resume` and its helpers for
:class:`~robosched.heuristics.transport_dispatch.Dispatcher`, which supplies the
problem, the station kinds, the buffer slots and the forward steps it calls.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from robosched.heuristics.transport_state import Hop, JobState, StuckState, _State
from robosched.problems import Move, OperationRun, TransportProblem


class ResumeMixin:
    """The resume side of the transport dispatcher (mixed into its class)."""

    p: TransportProblem
    kind: dict[str, str]
    slots: dict[str, str]

    if TYPE_CHECKING:  # supplied by the dispatcher
        def _initial(self) -> _State: ...
        def _finished(self, js: JobState) -> bool: ...
        def _holds_after_last(self) -> bool: ...
        def _hops(self, st: _State, js: JobState) -> list[Hop]: ...
        def _commit(self, st: _State, hop: Hop) -> None: ...
        def _process(self, st: _State, js: JobState, machine: str, arrival: int) -> None: ...

    def resume(self, operations: list[OperationRun], moves: list[Move], now: int) -> _State:
        """The state in which a partial schedule leaves the cell at ``now``, for re-planning
        the rest from an executed state (re-planning during execution).

        ``operations`` / ``moves``: what ran or is running (running ones with their
        expected ends), a valid prefix of a schedule. Every job is where its last move
        took it; a job delivered to a machine whose operations there have not started has
        them scheduled at once, as the dispatcher always does on arrival (the job is on
        that machine: nowhere else could process it), clear of breakdowns; each robot is
        where its last move ended, free then; nothing new starts before ``now``."""
        st = self._initial()
        if not self.p.has_transport:
            for js in st.jobs.values():
                js.loc = None
        st.runs = sorted(operations, key=lambda o: (o.start, o.job, o.operation))
        st.moves = sorted(moves, key=lambda m: (m.start, m.robot))
        st.floor = now
        for o in st.runs:
            st.machine_free[o.machine] = max(st.machine_free[o.machine], o.end)
        for m in st.moves:
            if self.p.blocking and m.origin in st.machine_free:  # a blocking machine frees at the pick-up
                st.machine_free[m.origin] = max(st.machine_free[m.origin], m.start)
            if m.end >= st.robot_free[m.robot]:
                st.robot_free[m.robot], st.robot_pos[m.robot] = m.end, m.destination
                st.robot_job[m.robot] = m.job
        ran: dict[str, dict[int, OperationRun]] = {}
        for o in st.runs:
            ran.setdefault(o.job, {})[o.operation] = o
        last_moves = {js.id: max((m for m in st.moves if m.job == js.id), key=lambda m: m.start, default=None)
                      for js in st.jobs.values()}
        door: list[tuple[JobState, Move]] = []
        # in arrival order: the first job at a station holds it, a later one waits at its door
        for js in sorted(st.jobs.values(), key=lambda j: (last_moves[j.id].end if last_moves[j.id] else -1, j.index)):
            done = ran.get(js.id, {})
            js.k = len(done)
            last_op = max(done.values(), key=lambda o: o.end, default=None)
            last_move = last_moves[js.id]
            if not self.p.has_transport:
                js.ready = last_op.end if last_op else 0
                js.loc = last_op.machine if last_op else None
            elif last_move is not None:
                js.loc = last_move.destination
                js.ready = last_move.end
                if last_op is not None and last_op.start >= last_move.end:
                    js.ready = last_op.end
                elif self._full(st, js.loc):
                    door.append((js, last_move))
                    continue
            self._arrive(st, js, last_op, last_move, now)
        for i, (js, mv) in enumerate(door):
            self._clear_door(st, js, mv, now, {m.robot for _, m in door[i:]})
        for js in st.jobs.values():
            js.done = self._finished(js)
        return st

    def _full(self, st: _State, station: str) -> bool:
        """Whether a blocking machine or a buffer has no room now (resumed states only)."""
        if not self.p.blocking:
            return False
        if self.kind.get(station) == "machine":
            return st.machine_holder[station] is not None
        if self.kind.get(station) == "buffer":
            return all(st.slot_holder[s] is not None for s, b in self.slots.items() if b == station)
        return False

    def _arrive(self, st: _State, js: JobState, last_op: OperationRun | None, last_move: Move | None, now: int) -> None:
        """A resumed job settles where its last move took it (processed at once on a machine)."""
        js.waiting_since = js.ready
        self._resume_holding(st, js)
        delivered = (last_move is not None and self.kind.get(js.loc or "") == "machine"
                     and js.k < len(self.p.job(js.id).operations)
                     and (last_op is None or last_op.start < last_move.end))
        if delivered:
            assert js.loc is not None and last_move is not None
            self._process(st, js, js.loc, max(last_move.end, now))

    def _clear_door(self, st: _State, js: JobState, mv: Move, now: int, holding: set[str]) -> None:
        """``js`` is carried to a full station (its robot holds it at the door, as an executed
        plan's handover can leave it): the job there leaves first, by its earliest hop with
        another robot (not one holding a job at a door: ``holding``), and ``js`` is delivered as
        it leaves."""
        station = mv.destination
        holder = st.machine_holder.get(station) if self.kind.get(station) == "machine" else next(
            (st.slot_holder[s] for s, b in self.slots.items() if b == station and st.slot_holder[s] is not None), None)
        arrival = mv.end
        if holder is not None:
            keep = {r: st.robot_free[r] for r in holding}
            st.robot_free.update(dict.fromkeys(holding, 10**12))  # busy: each holds a job
            hops = [h for h in self._hops(st, st.jobs[holder]) if h.robot not in holding]
            st.robot_free.update(keep)
            if hops:
                hop = min(hops, key=lambda h: (h.finish, h.start))
                self._commit(st, hop)
                arrival = max(arrival, hop.start)
            elif self._redirect(st, js, mv, now):
                return
            else:
                raise StuckState(
                    f"robot {mv.robot} holds job {js.id} at full {station}, whose job {holder} no other robot can "
                    "move, and no buffer is free: no continuation exists"
                )
        if arrival != mv.end:  # the robot held the job until the station freed
            st.moves = [replace(m, end=arrival) if m is mv else m for m in st.moves]
            st.robot_free[mv.robot] = max(st.robot_free[mv.robot], arrival)
        js.ready = arrival
        self._arrive(st, js, None, replace(mv, end=arrival), now)

    def _redirect(self, st: _State, js: JobState, mv: Move, now: int) -> bool:
        """No other robot can clear the full station (the one holding ``js`` is the last one
        able to): it takes ``js`` to a free buffer slot instead. False if there is none
        (then the state is a deadlock, which the caller's schedule will show)."""
        free = [s for s in self.slots if st.slot_holder[s] is None]
        if not free:
            return False
        slot = min(free, key=lambda s: self.p.loaded_time(mv.origin, self.slots[s]))
        buffer = self.slots[slot]
        end = max(now, mv.start + self.p.loaded_time(mv.origin, buffer))
        st.moves = [replace(m, destination=buffer, end=end) if m is mv else m for m in st.moves]
        st.robot_free[mv.robot], st.robot_pos[mv.robot] = end, buffer
        st.slot_holder[slot] = js.id
        js.loc, js.holds, js.ready, js.waiting_since = buffer, slot, end, end
        return True

    def _resume_holding(self, st: _State, js: JobState) -> None:
        """What a resumed job holds: its blocking machine, or a buffer slot it rests in."""
        if not (self.p.has_transport and self.p.blocking) or js.loc is None:
            return
        kind = self.kind.get(js.loc)
        n = len(self.p.job(js.id).operations)
        if kind == "machine" and (js.k < n or self._holds_after_last()):
            st.machine_holder[js.loc] = js.id
            js.holds = js.loc
        elif kind == "buffer":
            slot = next((s for s, b in self.slots.items() if b == js.loc and st.slot_holder[s] is None), None)
            if slot is not None:
                st.slot_holder[slot] = js.id
                js.holds = slot


__all__ = ["ResumeMixin"]
