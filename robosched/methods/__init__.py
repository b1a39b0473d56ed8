"""The method registry: one record per method, its options declared (see :mod:`.registry`)."""

from __future__ import annotations

from robosched.methods.registry import (
    Method,
    MethodSpec,
    Option,
    SolveSettings,
    methods_for,
    register,
    spec,
    specs,
    unregister,
)

__all__ = ["Method", "MethodSpec", "Option", "SolveSettings", "methods_for", "register", "spec", "specs", "unregister"]
