"""The built-in methods, every kind's in registration order.

Why a module of its own: the registry reads it on first use, so importing the registry
records stays free of the catalogue and a kind's list stays in that kind's module.
"""

from __future__ import annotations

from robosched.methods import coalition, temporal, transport
from robosched.methods.registry import MethodSpec

BUILTIN: tuple[MethodSpec, ...] = (*temporal.SPECS, *coalition.SPECS, *transport.SPECS)
