"""Where the tests find the repository and their data, so a test module's folder depth
does not decide its paths."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data"
SHARED_BENCHMARKS = REPO.parent / "shared" / "benchmarks"
