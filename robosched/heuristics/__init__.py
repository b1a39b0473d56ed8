"""Heuristic baselines, one module per method, on one shared core per kind.

* temporal: :mod:`.edf`, :mod:`.tercio`, :mod:`.temporal_priority` on the STN list
  scheduler :mod:`.temporal_list`;
* coalition: :mod:`.rand`, :mod:`.grp`, :mod:`.coalition_priority` on the event-driven
  list scheduler :mod:`.coalition_list`;
* transport: :mod:`.fifo`, :mod:`.transport_priority` on the deadlock-free dispatcher
  :mod:`.transport_dispatch` (its records in :mod:`.transport_state`, re-planning from an
  executed state in :mod:`.transport_resume`).

Each returns a validated schedule (status ``feasible``) or an explicit failure (status
``unknown``, no schedule, the reason in ``message``), see :mod:`.common`; ``infeasible``
only where a cheap presolve check proves it (e.g. robot failures or releases that leave a
task no robot that can do it in time).
"""
