"""A stress run of the transport executor and its re-planning policies.

Every combination of 3 presets (ifac-random, bilge-ulusoy-random, tiny) x 4 seeds x 3 plans
(FIFO, DQN, CP-SAT 2 s) x 6 policies (none, fifo, priority, dqn, cpsat and milp at 100 ms)
x 3 disturbance sets (30% noise and two breakdowns; 20% noise, a robot failure and a
breakdown; 10% noise with re-plans on delays over 5% of the makespan): 576 runs. A run
must finish and be validator-clean against its realised cell, except where nothing can
finish it (no re-planning after a failure; a one-robot cell whose robot fails). Prints
each bad run and the count (0 at the commits that added and extended this script; the
first version, with FIFO and DQN plans only, missed a bug that CP-SAT's tight handovers
showed).

    .venv/bin/python benchmarks/execution_stress.py        # about 8 minutes
"""

from __future__ import annotations

import itertools

from robosched.execution import Disturbances, simulate_run
from robosched.generators import generate
from robosched.solve import solve

POLICIES = ("none", "fifo", "priority", "dqn", "cpsat", "milp")
DISTURBANCES = (
    Disturbances(0.3, random_breakdowns=2),
    Disturbances(0.2, random_failures=1, random_breakdowns=1),
    Disturbances(0.1, delay_threshold=0.05),
)


def main() -> None:
    bad = runs = 0
    for preset, seed in itertools.product(("ifac-random", "bilge-ulusoy-random", "tiny"), range(4)):
        p = generate("transport", preset, 1, seed=seed)[0]
        for plan_method in ("fifo", "dqn", "cpsat"):
            if preset == "tiny" and plan_method == "dqn":
                continue  # the DQN's observation is sized for two-robot cells
            plan = solve(p, plan_method, time_limit=2.0, threads=1).schedule
            for run, (policy, d) in enumerate(itertools.product(POLICIES, DISTURBANCES)):
                if policy == "dqn" and preset == "tiny":
                    continue
                rec = simulate_run(p, plan, d, run=run, seed=seed, policy=policy, budget=0.1)
                runs += 1
                hopeless = d.random_failures and (policy == "none" or len(p.robots) == 1)
                if not (rec.completed and rec.valid) and not hopeless:
                    bad += 1
                    print(preset, seed, plan_method, policy, d, rec.broken[:200], rec.violations[:2], flush=True)
    print(f"runs {runs}, bad {bad}")


if __name__ == "__main__":
    main()
