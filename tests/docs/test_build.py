"""The documentation site builds with warnings as errors, as CI builds it (skipped without mkdocs)."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", ROOT / "benchmarks" / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None, reason="mkdocs is not installed (pip install -e '.[docs]')")
def test_mkdocs_build_strict(tmp_path: Path) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert (tmp_path / "site" / "index.html").is_file()


def test_methods_page_keeps_the_generated_marker() -> None:
    """The methods table is generated into the page at this marker."""
    assert "<!-- methods table: generated -->" in (ROOT / "docs" / "methods.md").read_text()


def test_guide_names_no_issue_numbers() -> None:
    """History lives in git: the guide cites no issue numbers."""
    for path in DOCS:
        for line in path.read_text().splitlines():
            assert not re.search(r"issue [0-9]+", line, flags=re.I), f"{path.relative_to(ROOT)}: {line}"


def test_readme_stays_short() -> None:
    assert len((ROOT / "README.md").read_text().splitlines()) <= 150
