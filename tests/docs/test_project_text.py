"""The project speaks of itself as it is now: history lives in git, not in its text.

Why a test: issue numbers and "this/last/twelfth session" phrases crept into docstrings,
benchmark scripts and pages before; this grep keeps them out of the library, the
benchmarks, the docs and the README. "Session" as a technical term (a process session,
``start_new_session``) is fine; only history phrases are refused.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCANNED = ("robosched", "benchmarks", "docs")
SUFFIXES = {".py", ".md", ".yml", ".yaml", ".toml", ".txt"}
ISSUE = re.compile(r"\bissues? ?#?[0-9]+", re.IGNORECASE)
SESSION = re.compile(
    r"\b(first|second|third|[a-z]+teenth|[a-z]+tieth|ninth|tenth|eleventh|twelfth|this|last|previous|next|earlier)"
    r" session",
    re.IGNORECASE,
)


def project_text_files() -> list[Path]:
    """Every text file of the library, the benchmarks and the docs, and the README."""
    files = [ROOT / "README.md"]
    for top in SCANNED:
        files += sorted(p for p in (ROOT / top).rglob("*") if p.is_file() and p.suffix in SUFFIXES)
    return files


def history_lines(pattern: re.Pattern[str]) -> list[str]:
    found = []
    for path in project_text_files():
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if pattern.search(line):
                found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    return found


@pytest.mark.parametrize("pattern", [ISSUE, SESSION], ids=["issue numbers", "session phrases"])
def test_project_text_names_no_history(pattern: re.Pattern[str]) -> None:
    found = history_lines(pattern)
    assert not found, "history belongs in git, not in the project's text:\n" + "\n".join(found[:30])


def test_the_patterns_catch_what_they_are_for() -> None:
    """The regexes refuse history and leave the technical term alone."""
    assert ISSUE.search("measured in issue 12") and ISSUE.search("see Issue #7")
    assert SESSION.search("in the twelfth session") and SESSION.search("This session adds")
    assert not SESSION.search("a session of their own (os.setsid)")
    assert not SESSION.search("start_new_session=True")
