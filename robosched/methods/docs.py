"""The methods page's generated part, from the registry: ``python -m robosched.methods.docs``
prints it, ``--write`` puts it into docs/methods.md between the markers.

Why generated: the table and the option lists are the registry's declarations, so the
page cannot drift from what ``check_options`` accepts; a test regenerates and compares.
"""

from __future__ import annotations

import sys
from pathlib import Path

from robosched.methods.registry import MethodSpec, Option, specs

BEGIN = "<!-- methods table: generated -->"
END = "<!-- end of generated methods table -->"
PAGE = Path(__file__).resolve().parents[2] / "docs" / "methods.md"


def default_text(option: Option) -> str:
    """The default as the docs and ``robosched methods`` show it."""
    d = option.default
    if d is None:
        return "none"
    if isinstance(d, bool):
        return "true" if d else "false"
    return str(d)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _what(spec: MethodSpec) -> str:
    return _cell(f"{spec.doc}; {spec.notes}" if spec.notes else spec.doc)


def _options(spec: MethodSpec) -> list[str]:
    lines = [f"### `{spec.kind}` `{spec.name}`", ""]
    if spec.options:
        lines += ["| option | takes | default | what |", "|---|---|---|---|"]
        lines += [f"| `{o.name}` | {_cell(o.domain())} | `{_cell(default_text(o))}` | {_cell(o.doc)} |" for o in spec.options]
    else:
        lines.append("No options.")
    if spec.passthrough is not None:
        lines += ["", f"Any other name is one of the {spec.passthrough}, checked as such."]
    return [*lines, ""]


def generated() -> str:
    """The text between :data:`BEGIN` and :data:`END` (markers included)."""
    lines = [BEGIN, "", "| kind | method | what |", "|---|---|---|"]
    lines += [f"| {s.kind} | `{s.name}` | {_what(s)} |" for s in specs()]
    lines += ["", "## Options per method", ""]
    for s in specs():
        lines += _options(s)
    return "\n".join([*lines, END])


def render(page: str) -> str:
    """``page`` with its generated part replaced (everything from :data:`BEGIN` to :data:`END`)."""
    head, sep, rest = page.partition(BEGIN)
    if not sep:
        raise ValueError(f"no {BEGIN!r} marker in the page")
    _, sep, tail = rest.partition(END)
    return head + generated() + (tail if sep else "\n")


def main(argv: list[str]) -> int:
    """Print the generated part, or with ``--write`` update the page in place."""
    if "--write" in argv:
        PAGE.write_text(render(PAGE.read_text(encoding="utf-8")), encoding="utf-8")
    else:
        print(generated())
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
