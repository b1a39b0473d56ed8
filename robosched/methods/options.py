"""Checking a method's options against its declarations, and the backends' own checkers
for the names a method passes on.

Why here and not in each method: a misspelt or mistyped option must be refused before
any work and in the same words for every method (the MILPs used to hand any name to
HiGHS, which ignored a misspelt one); the methods keep their own checks as a second line.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from robosched.errors import InputError, closest

if TYPE_CHECKING:
    from robosched.methods.registry import MethodSpec, Option

#: passthrough name -> "module:function" of its checker, called as
#: ``checker(undeclared_options, declared_names, all_options)``
PASSTHROUGHS: dict[str, str] = {
    "CP-SAT parameters": "robosched.methods.options:check_cpsat_parameters",
    "HiGHS options": "robosched.methods.options:check_highs_options",
}


def domain(option: Option) -> str:
    """What ``option`` takes, in words: ``"an integer >= 1"``, ``"one of edd, est"``."""
    if option.type == "str" and option.choices:
        text = f"one of {', '.join(map(str, option.choices))}"
    else:
        text = {"int": "an integer", "number": "a number", "bool": "true or false", "str": "text",
                "path": "a file path or name", "callable": "a function (Python API)", "any": "any value"}[option.type]
        if option.minimum is not None and option.maximum is not None:
            lo = "(" if option.open_minimum else "["
            hi = ")" if option.open_maximum else "]"
            text += f" in {lo}{_num(option.minimum)}, {_num(option.maximum)}{hi}"
        elif option.minimum is not None:
            text += f" {'>' if option.open_minimum else '>='} {_num(option.minimum)}"
        elif option.maximum is not None:
            text += f" {'<' if option.open_maximum else '<='} {_num(option.maximum)}"
        if option.choices:
            text += f" or {' or '.join(repr(c) for c in option.choices)}"
    if option.nullable:
        text += " or null"
    return text


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else str(x)


def _fits(option: Option, value: Any) -> bool:
    if value is None:
        return option.nullable
    if any(value == c and type(value) is type(c) for c in option.choices):
        return True
    if option.type == "str" and option.choices:
        return False
    number = isinstance(value, int | float) and not isinstance(value, bool)
    typed = {
        "int": isinstance(value, int) and not isinstance(value, bool),
        "number": number,
        "bool": isinstance(value, bool),
        "str": isinstance(value, str),
        "path": isinstance(value, str | os.PathLike),
        "callable": callable(value),
        "any": True,
    }[option.type]
    if not typed:
        return False
    if option.type in ("int", "number"):
        if option.minimum is not None and (value <= option.minimum if option.open_minimum else value < option.minimum):
            return False
        if option.maximum is not None and (value >= option.maximum if option.open_maximum else value > option.maximum):
            return False
    return True


def check_value(option: Option, value: Any) -> None:
    """Refuse ``value`` for ``option`` in one line naming the option (its field)."""
    if not _fits(option, value):
        raise InputError(option.name, f"must be {domain(option)}, got {value!r}")


def check(spec: MethodSpec, options: Mapping[str, Any]) -> None:
    """Refuse what ``spec`` does not declare (undeclared names go to its passthrough's
    checker where it has one, else are refused naming the closest declared name), then
    each declared option's value."""
    declared = {o.name: o for o in spec.options}
    undeclared = {k: v for k, v in options.items() if k not in declared}
    if undeclared:
        if spec.passthrough is None:
            unknown = sorted(undeclared)
            accepted = sorted(declared)
            raise InputError(
                "option",
                f"method {spec.name!r} has no option {', '.join(unknown)} (its options: {', '.join(accepted) or 'none'}"
                f"{closest(unknown[0], accepted)})",
            )
        checker(spec.passthrough)(undeclared, tuple(declared), options)
    for name, value in options.items():
        if name in declared:
            check_value(declared[name], value)


def checker(passthrough: str) -> Callable[[Mapping[str, Any], tuple[str, ...], Mapping[str, Any]], None]:
    """The checker function of ``passthrough`` (imported now)."""
    module_name, func_name = PASSTHROUGHS[passthrough].split(":")
    fn: Callable[[Mapping[str, Any], tuple[str, ...], Mapping[str, Any]], None] = getattr(
        importlib.import_module(module_name), func_name
    )
    return fn


def check_cpsat_parameters(undeclared: Mapping[str, Any], declared: tuple[str, ...], options: Mapping[str, Any]) -> None:
    """Refuse a name that is no CP-SAT parameter (the values are CP-SAT's own to check,
    when the run layer sets them)."""
    from ortools.sat import sat_parameters_pb2

    from robosched.formulations.cpsat.run import TEXT_FORMAT_OPTIONS

    names = [*sat_parameters_pb2.SatParameters.DESCRIPTOR.fields_by_name, *TEXT_FORMAT_OPTIONS]
    known = set(names)
    for key in undeclared:
        if key not in known:
            raise InputError(
                key,
                f"unknown option {key!r} (not one of this method's options nor a CP-SAT parameter"
                f"{closest(key, [*declared, *names])})",
            )


def check_highs_options(undeclared: Mapping[str, Any], declared: tuple[str, ...], options: Mapping[str, Any]) -> None:
    """Refuse a name that is no HiGHS option when the solver is HiGHS (another Pyomo
    solver's names are its own)."""
    from robosched.formulations.milp.common import check_highs_options as highs

    highs(undeclared, declared, options.get("solver", "highs"))


__all__ = ["PASSTHROUGHS", "check", "check_cpsat_parameters", "check_highs_options", "check_value", "checker", "domain"]
