"""The paper's global state, normalised to [0, 1], padded to fixed maxima.

Fixed sizes let one network serve cells of different sizes (the IFAC cell, generated
cells, Bilge-Ulusoy-shaped ones): at most :data:`MAX_JOBS` jobs, :data:`MAX_MACHINES`
machines, :data:`MAX_SLOTS` buffer slots and :data:`MAX_ROBOTS` robots; absent entities
are all-zero rows with a zero "present" flag. Larger instances are refused by the env.

Time scale: ``T`` is the env's time limit (:func:`time_limit`), ``P`` the longest
processing time; "now" is the decision point's earliest legal start. Features:

* per job (:data:`JOB_FEATURES`): present, done, share of operations done, next
  operation's processing / P, work left / (P * max ops), location kind (start station,
  machine, buffer, end station), whether it holds a finished operation's machine
  (blocked), ready time after now / T, its next machine's index, whether that machine is
  free, whether its machine / buffer action is legal, its earliest machine-hop start and
  finish after now / T, its buffer-hop start after now / T, how long it has waited / T,
  operations left / max ops (the quantities the rules rank by);
* per machine: present, remaining busy time after now / P, set-up flag, idle / processing
  / blocked;
* per buffer slot: present, occupied;
* per robot: present, position (station index / stations), time it is busy after now / T,
  moving (busy after now);
* global: now / T, actions taken / action limit.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from robosched.heuristics.transport_dispatch import Dispatcher, Hop
from robosched.problems import TransportProblem

MAX_JOBS = 8
MAX_MACHINES = 8
MAX_SLOTS = 4
MAX_ROBOTS = 4
JOB_FEATURES = 20
MACHINE_FEATURES = 6
SLOT_FEATURES = 2
ROBOT_FEATURES = 4
GLOBAL_FEATURES = 2
OBS_SIZE = (
    MAX_JOBS * JOB_FEATURES + MAX_MACHINES * MACHINE_FEATURES + MAX_SLOTS * SLOT_FEATURES
    + MAX_ROBOTS * ROBOT_FEATURES + GLOBAL_FEATURES
)
N_ACTIONS = 2 * MAX_JOBS + 1


def _c(x: float) -> float:
    return float(min(1.0, max(0.0, x)))


def observe(
    d: Dispatcher, st: Any, table: dict[int, Hop], actions: int, action_limit: int, horizon: float
) -> np.ndarray:
    """The observation of dispatcher ``d`` in state ``st``; ``table``: legal action -> hop."""
    p = d.p
    obs = np.zeros(OBS_SIZE, dtype=np.float32)
    hops = list(table.values())
    now = min((h.start for h in hops), default=0)
    T = max(1.0, horizon)
    P = max(1, max(op.processing for j in p.jobs for op in j.operations))
    max_ops = max(len(j.operations) for j in p.jobs)
    midx = {m.id: i for i, m in enumerate(p.machines)}
    sidx = {s.id: i for i, s in enumerate(p.stations)}
    o = 0
    for i, job in enumerate(p.jobs):
        js = st.jobs[job.id]
        n = len(job.operations)
        row = obs[o + i * JOB_FEATURES: o + (i + 1) * JOB_FEATURES]
        row[0] = 1.0
        row[1] = float(js.done)
        row[2] = js.k / n
        if js.k < n:
            op = job.operations[js.k]
            row[3] = op.processing / P
            m = op.machines[0]
            row[13] = (midx.get(m, 0) + 1) / (MAX_MACHINES + 1)
            row[14] = float(any(st.machine_holder.get(x) in (None, js.id) for x in op.machines))
        row[4] = _c(d.work_left[job.id][js.k] / (P * max_ops))
        kind = d.kind.get(js.loc or "", "")
        if js.loc == job.start:
            row[5] = 1.0
        elif kind == "machine":
            row[6] = 1.0
        elif js.holds is not None and js.holds in d.slots:
            row[7] = 1.0
        elif js.loc == job.end:
            row[8] = 1.0
        row[9] = float(js.holds is not None and js.holds in st.machine_holder and js.ready <= now)
        row[10] = _c((js.ready - now) / T)
        a, b = table.get(i), table.get(MAX_JOBS + i)
        row[11] = float(a is not None)
        row[12] = float(b is not None)
        row[15] = _c((a.start - now) / T) if a is not None else 1.0
        row[16] = _c((a.finish - now) / T) if a is not None else 1.0
        row[17] = _c((b.start - now) / T) if b is not None else 1.0
        row[18] = _c((now - js.waiting_since) / T)
        row[19] = (n - js.k) / max_ops
    o += MAX_JOBS * JOB_FEATURES
    for i, m in enumerate(p.machines):
        row = obs[o + i * MACHINE_FEATURES: o + (i + 1) * MACHINE_FEATURES]
        holder = st.machine_holder[m.id]
        busy_until = st.machine_free[m.id]
        if holder is not None:
            busy_until = max(busy_until, st.jobs[holder].ready)
        row[0] = 1.0
        row[1] = _c((busy_until - now) / P)
        row[2] = float(m.setup > 0)
        processing = busy_until > now
        blocked = holder is not None and not processing
        row[3] = float(not processing and not blocked)
        row[4] = float(processing)
        row[5] = float(blocked)
    o += MAX_MACHINES * MACHINE_FEATURES
    for i, s in enumerate(d.slots):
        obs[o + i * SLOT_FEATURES] = 1.0
        obs[o + i * SLOT_FEATURES + 1] = float(st.slot_holder[s] is not None)
    o += MAX_SLOTS * SLOT_FEATURES
    for i, r in enumerate(p.robots):
        row = obs[o + i * ROBOT_FEATURES: o + (i + 1) * ROBOT_FEATURES]
        row[0] = 1.0
        row[1] = (sidx.get(st.robot_pos[r.id], 0) + 1) / (len(p.stations) + 1)
        row[2] = _c((st.robot_free[r.id] - now) / T)
        row[3] = float(st.robot_free[r.id] > now)
    o += MAX_ROBOTS * ROBOT_FEATURES
    obs[o] = _c(now / T)
    obs[o + 1] = _c(actions / max(1, action_limit))
    return obs


def fits(problem: TransportProblem) -> str | None:
    """Why ``problem`` exceeds the padded sizes, or None."""
    n_slots = sum(b.capacity or 0 for b in problem.buffers) if problem.has_transport and problem.blocking else 0
    for what, have, cap in (
        ("jobs", len(problem.jobs), MAX_JOBS), ("machines", len(problem.machines), MAX_MACHINES),
        ("buffer slots", n_slots, MAX_SLOTS), ("robots", len(problem.robots), MAX_ROBOTS),
    ):
        if have > cap:
            return f"{have} {what} (the DQN's observation holds at most {cap})"
    return None
