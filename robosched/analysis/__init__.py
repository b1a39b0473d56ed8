"""What each problem kind implies before any method runs: horizons, bounds, presolve
proofs and always-feasible serial plans.

Why a layer of its own: formulations, heuristics, learning, execution and ``solve`` all
need these facts, so they sit right above the problem kinds and import nothing but
``problems/`` and ``validate/`` (tests/test_layers.py holds that).
"""
