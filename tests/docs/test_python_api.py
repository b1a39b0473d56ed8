"""The guide's Python examples (docs/python-api.md) run as written from the repository root."""

from __future__ import annotations

import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_readme_python_blocks_run(monkeypatch) -> None:
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "python-api.md").read_text(), flags=re.S)
    assert len(blocks) >= 3
    monkeypatch.chdir(ROOT)
    namespace: dict[str, object] = {}
    for block in blocks:
        exec(compile(block, "docs/python-api.md", "exec"), namespace)  # our own documentation
    assert namespace["result"].objective == 34  # type: ignore[attr-defined]
    assert namespace["custom"].schedule is not None  # type: ignore[attr-defined]
    assert os.getcwd() == str(ROOT)
