"""Instance generators reproducing each paper's distribution, deterministic per seed.

``generate(kind, preset, count, seed)`` returns ``count`` problems named
``<preset>-0000``, ``<preset>-0001``, ... Instance ``i`` is drawn from its own stream
``numpy.random.SeedSequence(seed, spawn_key=(i,))``, so it depends only on (seed, i):
asking for more instances never changes the first ones. ``PRESETS[kind]`` maps preset
names to one-line descriptions; the modules' docstrings give the distributions.
"""

from __future__ import annotations

import numpy as np

from robosched.errors import InputError, require
from robosched.generators import coalition, temporal, transport
from robosched.problems import Problem

_MODULES = {"temporal": temporal, "coalition": coalition, "transport": transport}
PRESETS: dict[str, dict[str, str]] = {kind: mod.presets() for kind, mod in _MODULES.items()}
SINGLE_INSTANCE_PRESETS = {("transport", "ifac-fixed")}


def rng_for(seed: int, index: int) -> np.random.Generator:
    """The random stream of instance ``index`` under ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def generate(kind: str, preset: str, count: int = 1, seed: int = 0) -> list[Problem]:
    """``count`` instances of ``kind`` from ``preset``; unknown names raise InputError."""
    if kind not in PRESETS:
        raise InputError("kind", f"unknown kind {kind!r} (one of {', '.join(PRESETS)})")
    if preset not in PRESETS[kind]:
        raise InputError("preset", f"unknown {kind} preset {preset!r} (one of {', '.join(PRESETS[kind])})")
    require(isinstance(count, int) and count >= 1, "count", f"must be an integer >= 1, got {count!r}")
    require(isinstance(seed, int) and seed >= 0, "seed", f"must be an integer >= 0, got {seed!r}")
    if (kind, preset) in SINGLE_INSTANCE_PRESETS:
        require(count == 1, "count", f"preset {preset!r} is one fixed instance; use --count 1")
        return [_MODULES[kind].generate_one(preset, rng_for(seed, 0), preset)]
    return [_MODULES[kind].generate_one(preset, rng_for(seed, i), f"{preset}-{i:04d}") for i in range(count)]


__all__ = ["PRESETS", "generate", "rng_for"]
