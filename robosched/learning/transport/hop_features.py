"""Per-hop features for the size-agnostic transport policy (method ``hopnet``).

Why per hop and not a padded global vector (the paper's DQN, :mod:`.state`): a decision
point's candidates are the dispatcher's legal hops, (job, destination, robot) triples,
however many jobs, machines, buffers and robots the instance has. Each hop gets one row
of :data:`N_FEATURES` numbers, every one relative (times over the instance's mean
processing time, counts over the instance's counts, ranks among the candidates), so the
same weights read a 15x15 Taillard shop, the IFAC cell and a 50-job robot cell alike. The
network (:mod:`.hop_network`) scores every row and lets rows attend to each other.

Features of hop ``h`` of job ``j`` (``P``: mean processing time; ``now``: the earliest
start among the candidates):

0-2. start, finish and loaded travel of the hop, after ``now``, over ``P``;
3. the processing of the operation it serves over ``P`` (0 to a buffer or the end);
4-5. the job's work left over the mean job's total work, and over the most work left of
     any unfinished job (MWKR's key, relative);
6-7. operations left over the most operations of a job, and over the most left of any
     unfinished job (MOR's key, relative);
8. share of the job's work done;
9-10. whether the hop goes to a buffer, to the end station;
11. how long the hop waits after the job is ready (for a robot, the machine or the
    clock), over ``P``;
12. the machine's idle gap the hop leaves (arrival after the machine frees), over ``P``;
13. the destination machine's work still to come (every unfinished operation that may
    use it) over the mean machine's (the bottleneck signal);
14. share of unfinished jobs whose next operation may use the destination;
15-16. the job's following operation: its processing over ``P`` and its machine's work to
       come over the mean machine's (a look-ahead);
17. how long the job has waited in its queue, over ``P``;
18-19. the hop's rank among the candidates by start and by work left (0 first);
20. whether the job holds a blocking machine (moving it frees one);
21-22. with robots: the robot's idle time before the pick-up and its empty travel, over
       ``P`` (0 without robots);
23. share of all operations done;
24. whether the instance has robots;
25. log-size of the instance (jobs) and 26. (machines), over log 100.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from robosched.analysis.transport import handover_gap
from robosched.heuristics.transport_dispatch import Dispatcher, Hop

N_FEATURES = 27


class HopFeatures:
    """The feature rows of one instance's decision points; keeps the per-machine work to
    come up to date from the jobs' progress (O(jobs) per call, not O(operations))."""

    def __init__(self, core: Dispatcher) -> None:
        self.core = core
        p = core.p
        self.p = p
        procs = [op.processing for j in p.jobs for op in j.operations]
        self.P = max(1.0, float(np.mean(procs))) if procs else 1.0
        self.total_ops = max(1, len(procs))
        self.max_ops = max((len(j.operations) for j in p.jobs), default=1)
        self.job_work = {j.id: float(sum(op.processing for op in j.operations)) for j in p.jobs}
        self.mean_job_work = max(1.0, float(np.mean(list(self.job_work.values())))) if p.jobs else 1.0
        self.midx = {m.id: i for i, m in enumerate(p.machines)}
        n_m = max(1, len(self.midx))
        # per job, per operation index: the work it adds to each machine (split over its options)
        self.op_share: dict[str, list[list[tuple[int, float]]]] = {}
        load = np.zeros(n_m)
        for j in p.jobs:
            rows = []
            for op in j.operations:
                ms = [self.midx[m] for m in op.machines if m in self.midx]
                share = [(i, op.processing / len(ms)) for i in ms] if ms else []
                rows.append(share)
                for i, w in share:
                    load[i] += w
            self.op_share[j.id] = rows
        self.load = load
        self.k = {j.id: 0 for j in p.jobs}
        self.log_jobs = math.log(1 + len(p.jobs)) / math.log(100)
        self.log_machines = math.log(1 + n_m) / math.log(100)
        self.has_robots = float(bool(p.robots))

    def _sync(self, st: Any) -> None:
        for jid, js in st.jobs.items():
            k0 = self.k[jid]
            if js.k != k0:
                for k in range(k0, js.k):
                    for i, w in self.op_share[jid][k]:
                        self.load[i] -= w
                self.k[jid] = js.k

    def rows(self, st: Any, hops: list[Hop]) -> np.ndarray:
        """One feature row per hop (same order), float32."""
        self._sync(st)
        p, core, P = self.p, self.core, self.P
        n = len(hops)
        x = np.zeros((n, N_FEATURES), dtype=np.float32)
        if n == 0:
            return x
        now = min(h.start for h in hops)
        open_jobs = [js for js in st.jobs.values() if not js.done]
        n_open = max(1, len(open_jobs))
        most_left = max((core.work_left[js.id][js.k] for js in open_jobs), default=1) or 1
        most_ops = max((len(p.job(js.id).operations) - js.k for js in open_jobs), default=1) or 1
        mean_load = max(1e-9, float(self.load.mean())) if len(self.load) else 1.0
        # how many unfinished jobs' next operation may use each machine
        queue = np.zeros(len(self.load) or 1)
        for js in open_jobs:
            ops = p.job(js.id).operations
            if js.k < len(ops):
                for i, _w in self.op_share[js.id][js.k]:
                    queue[i] += 1
        done_ops = sum(self.k.values()) / self.total_ops
        starts = np.array([h.start for h in hops], dtype=np.float64)
        lefts = np.array([-h.remaining_work for h in hops], dtype=np.float64)
        rank_start = starts.argsort(kind="stable").argsort() / max(1, n - 1)
        rank_left = lefts.argsort(kind="stable").argsort() / max(1, n - 1)
        kind = core.kind
        for r, h in enumerate(hops):
            js = st.jobs[h.job]
            job = p.job(h.job)
            row = x[r]
            row[0] = (h.start - now) / P
            row[1] = (h.finish - now) / P
            row[2] = (h.arrival - h.start) / P if h.robot is not None else 0.0
            row[3] = h.next_work / P
            row[4] = h.remaining_work / self.mean_job_work
            row[5] = h.remaining_work / most_left
            row[6] = h.ops_left / self.max_ops
            row[7] = h.ops_left / most_ops
            row[8] = h.done_work / max(1.0, self.job_work[h.job])
            row[9] = float(h.slot is not None)
            to_machine = h.slot is None and kind.get(h.dest) == "machine"
            row[10] = float(h.slot is None and not to_machine)
            row[11] = max(0, h.start - max(js.ready, st.floor)) / P
            if to_machine:
                mi = self.midx[h.dest]
                row[12] = max(0, h.arrival - st.machine_free[h.dest]) / P
                row[13] = self.load[mi] / mean_load
                row[14] = queue[mi] / n_open
            k_next = js.k + 1
            if to_machine and k_next < len(job.operations):
                nxt = job.operations[k_next]
                row[15] = nxt.processing / P
                share = self.op_share[h.job][k_next]
                row[16] = max((self.load[i] for i, _ in share), default=0.0) / mean_load
            row[17] = max(0, now - js.waiting_since) / P
            row[18] = rank_start[r]
            row[19] = rank_left[r]
            row[20] = float(js.holds is not None and js.holds in st.machine_holder)
            if h.robot is not None:
                free = st.robot_free[h.robot]
                same = st.robot_job.get(h.robot, h.job) == h.job
                reach = free + handover_gap(p, st.robot_pos[h.robot], js.loc, same)
                row[21] = max(0, h.start - reach) / P
                row[22] = max(0, reach - free) / P
            row[23] = done_ops
            row[24] = self.has_robots
            row[25] = self.log_jobs
            row[26] = self.log_machines
        np.clip(x, -10.0, 10.0, out=x)
        return x


__all__ = ["N_FEATURES", "HopFeatures"]
