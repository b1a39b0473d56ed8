"""hopnet's sampling temperature on generated shops and cells (not the benchmark sets).

Why: softmax sampling over hundreds of steps drifts from the greedy path; a lower
temperature keeps the samples nearer it, which helps where the greedy path is good and
costs diversity where it is not. Greedy, then 4 seeded samples at temperature 1, 0.5 and
0.25: the mean makespan per set (three generated job shops of 20x20 and of 30x20, three
``cell-20j`` cells, twenty ``ifac-random`` cells; seeds far from training's).

    nice .venv/bin/python benchmarks/transport_hopnet_temperature.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from robosched.generators import generate
from robosched.learning.transport.hop_policy import rollouts
from robosched.learning.transport.hop_train import random_jobshop

TEMPERATURES = (1.0, 0.5, 0.25)


def main() -> None:
    sets = {
        "jobshop 20x20": [random_jobshop(20, 20, np.random.default_rng(100 + i), f"js20-{i}") for i in range(3)],
        "jobshop 30x20": [random_jobshop(30, 20, np.random.default_rng(200 + i), f"js30-{i}") for i in range(3)],
        "cell-20j": generate("transport", "cell-20j", 3, seed=4321),
        "ifac-random": generate("transport", "ifac-random", 20, seed=4321),
    }
    print("| set | greedy | " + " | ".join(f"4 samples, T={t:g}" for t in TEMPERATURES) + " |")
    print("|---" * (len(TEMPERATURES) + 2) + "|")
    for name, problems in sets.items():
        greedy = float(np.mean([rollouts(p)[0].makespan for p in problems]))
        sampled = [float(np.mean([rollouts(p, samples=4, temperature=t, seed=3)[0].makespan for p in problems]))
                   for t in TEMPERATURES]
        print(f"| {name} | {greedy:.1f} | " + " | ".join(f"{m:.1f}" for m in sampled) + " |", flush=True)


if __name__ == "__main__":
    main()
