"""The package's layers: every import in every module (lazy ones inside functions too)
points down, never up.

Why a test: an upward arrow (a model importing the method registry, a heuristic importing
a model for a horizon) is easy to add and hard to see in review; parsing the imports
keeps the layering a checked fact.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "robosched"

# robosched modules every layer may use: no domain logic of a higher layer inside
FOUNDATION = {"errors", "result", "stn", "stn_sparse", "textsafe", "threads", "identity", "progress"}


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, imported module) of every import in ``path``, relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = _module_name(path).split(".")
    if path.name != "__init__.py":
        package = package[:-1]
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                mod = ".".join([*base, node.module] if node.module else base)
            else:
                mod = node.module or ""
            out.append((node.lineno, mod))
            # ``from robosched import solve`` imports a module too
            out += [(node.lineno, f"{mod}.{alias.name}") for alias in node.names if mod == "robosched"]
    return out


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def _layer(module: str) -> str:
    """The top-level part of ``robosched.<layer>...`` (``""`` for the package itself)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "robosched" else ""


def _violations(source_layers: set[str], allowed: set[str] | None = None, banned: set[str] | None = None) -> list[str]:
    bad = []
    for path in _modules():
        if _layer(_module_name(path)) not in source_layers:
            continue
        for line, mod in _imports(path):
            if not mod.startswith("robosched.") and mod != "robosched":
                continue
            target = _layer(mod)
            if target in source_layers or not target:
                continue
            if (allowed is not None and target not in allowed) or (banned is not None and target in banned):
                bad.append(f"{path.relative_to(PACKAGE.parent)}:{line} imports {mod}")
    return bad


UPPER = {"formulations", "heuristics", "learning", "solve", "report", "execution", "cli"}


def test_the_parser_sees_lazy_and_relative_imports() -> None:
    pkg = PACKAGE / "analysis" / "__init__.py"
    assert _module_name(pkg) == "robosched.analysis"
    assert _layer("robosched.formulations.cpsat.transport") == "formulations"
    assert "robosched.solve" in {m for _, m in _imports(PACKAGE / "adapt.py")}  # a lazy import
    assert _violations({"formulations"}, banned={"analysis"})  # the checker does find arrows


@pytest.mark.parametrize("layer", ["problems", "validate"])
def test_problems_and_validate_import_no_higher_layer(layer: str) -> None:
    assert _violations({layer}, banned=UPPER | {"analysis"}) == []


def test_analysis_imports_only_problems_and_validate() -> None:
    assert _violations({"analysis"}, allowed={"problems", "validate"} | FOUNDATION) == []


def test_heuristics_never_import_formulations_learning_or_solve() -> None:
    assert _violations({"heuristics"}, banned={"formulations", "learning", "solve"}) == []


def test_formulations_never_import_learning_solve_report_execution_or_cli() -> None:
    assert _violations({"formulations"}, banned={"learning", "solve", "report", "execution", "cli"}) == []


# ----------------------------------------------------------------------------- typer
# Only the command-line package imports typer. ALLOWED_TYPER is the one place to widen:
# ``robosched/cli/`` (the package; ``cli*`` also covers a module beside it while the
# command modules are being moved into it).
ALLOWED_TYPER = ("robosched/cli",)


def test_only_the_cli_package_imports_typer() -> None:
    bad = []
    for path in _modules():
        rel = path.relative_to(PACKAGE.parent).as_posix()
        if rel.startswith(ALLOWED_TYPER):
            continue
        bad += [f"{rel}:{line}" for line, mod in _imports(path) if mod == "typer" or mod.startswith("typer.")]
    assert bad == []
