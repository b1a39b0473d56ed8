"""The time limit covers the whole ``solve`` call, the method module's import included.

Why: in a fresh process, importing a learned method's module (torch, numba) takes seconds;
with the method's clock started after the import, ``dispatch+lns`` at ``time_limit=30``
ended 3 s past its start on 200 and 500 tasks (33.5 s, allowed 33), as measured around
``solve`` by benchmarks/temporal_warehouse.py. The bounds are generous (a loaded machine):
what is asserted is that the method's own clock holds the time spent before it ran.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from robosched.generators.temporal import sample
from robosched.methods import registry
from robosched.solve import solve

SLOW_IMPORT_S = 0.4


def allowance(limit: float) -> float:
    return 3 * (limit + max(0.1 * limit, 1.0))


def test_the_clock_starts_before_the_method_module_is_imported(monkeypatch: pytest.MonkeyPatch) -> None:
    problem = sample(np.random.default_rng(5), 12, 3, "clock")
    load = registry.MethodSpec.load

    def slow_load(self: registry.MethodSpec) -> registry.Method:
        time.sleep(SLOW_IMPORT_S)
        return load(self)

    monkeypatch.setattr(registry.MethodSpec, "load", slow_load)
    t0 = time.perf_counter()
    res = solve(problem, "edf", time_limit=5.0)
    wall = time.perf_counter() - t0
    assert res.schedule is not None
    assert res.runtime_s >= SLOW_IMPORT_S
    assert wall <= allowance(5.0)


_FRESH = """
import json, sys, time
import numpy as np
from robosched.generators.temporal import sample
from robosched.solve import solve
p = sample(np.random.default_rng(11), 60, 4, "fresh")
t0 = time.perf_counter()
r = solve(p, "dispatch+lns", time_limit=float(sys.argv[1]), threads=1, seed=0)
print(json.dumps({"wall": time.perf_counter() - t0, "runtime": r.runtime_s, "has": r.schedule is not None}))
"""


@pytest.mark.slow
def test_dispatch_lns_in_a_fresh_process_counts_its_imports_and_stops_in_time() -> None:
    limit = 3.0
    out = subprocess.run([sys.executable, "-c", _FRESH, str(limit)], capture_output=True, text=True, timeout=300,
                         check=True)
    row = json.loads(out.stdout.strip().splitlines()[-1])
    assert row["has"]
    assert row["wall"] <= allowance(limit)
    assert row["runtime"] >= row["wall"] - 1.0  # the imports are on the method's clock
    assert row["runtime"] <= limit + max(0.1 * limit, 1.0)
