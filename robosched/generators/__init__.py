"""Instance generators reproducing each paper's distribution, deterministic per seed.

``generate(kind, preset, count, seed)`` returns ``count`` problems named
``<preset>-0000``, ``<preset>-0001``, ...; :func:`iter_generate` yields them one at a time
(the CLI writes each as it is drawn, so memory stays that of one instance), and ``count``
is at most :data:`MAX_GENERATE`. Instance ``i`` is drawn from its own stream
``numpy.random.SeedSequence(seed, spawn_key=(i,))``, so it depends only on (seed, i):
asking for more instances never changes the first ones. ``PRESETS[kind]`` maps preset
names to one-line descriptions; the modules' docstrings give the distributions.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from robosched.errors import InputError, require
from robosched.kinds import KINDS
from robosched.problems import Problem

_MODULES = {name: kind.load("generator") for name, kind in KINDS.items()}  # each kind's generator module
PRESETS: dict[str, dict[str, str]] = {kind: mod.presets() for kind, mod in _MODULES.items()}
SINGLE_INSTANCE_PRESETS = {("transport", "ifac-fixed")}
# The most instances one call draws: a folder of 100000 files is already more than a file
# browser or a report lists usefully; more comes from several seeds or folders.
MAX_GENERATE = 100_000


def rng_for(seed: int, index: int) -> np.random.Generator:
    """The random stream of instance ``index`` under ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def generate(kind: str, preset: str, count: int = 1, seed: int = 0) -> list[Problem]:
    """``count`` instances of ``kind`` from ``preset``; unknown names raise InputError."""
    return list(iter_generate(kind, preset, count, seed))


def iter_generate(kind: str, preset: str, count: int = 1, seed: int = 0) -> Iterator[Problem]:
    """The instances of :func:`generate`, drawn one at a time. The arguments are checked
    here, before the first instance is drawn, so bad ones raise before anything is written."""
    if kind not in PRESETS:
        raise InputError("kind", f"unknown kind {kind!r} (one of {', '.join(PRESETS)})")
    if preset not in PRESETS[kind]:
        raise InputError("preset", f"unknown {kind} preset {preset!r} (one of {', '.join(PRESETS[kind])})")
    require(isinstance(count, int) and count >= 1, "count", f"must be an integer >= 1, got {count!r}")
    require(
        count <= MAX_GENERATE,
        "count",
        f"must be at most {MAX_GENERATE} instances per call, got {count} (draw more with other --seed values into other folders)",
    )
    require(isinstance(seed, int) and seed >= 0, "seed", f"must be an integer >= 0, got {seed!r}")
    if (kind, preset) in SINGLE_INSTANCE_PRESETS:
        require(count == 1, "count", f"preset {preset!r} is one fixed instance; use --count 1")
        return iter([_MODULES[kind].generate_one(preset, rng_for(seed, 0), preset)])
    module = _MODULES[kind]
    return (module.generate_one(preset, rng_for(seed, i), f"{preset}-{i:04d}") for i in range(count))


__all__ = ["MAX_GENERATE", "PRESETS", "generate", "iter_generate", "rng_for"]
