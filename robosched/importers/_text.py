"""Line-oriented reading shared by the text importers.

Peer formats are whitespace-separated integers; every error must name the file and the
line so the CLI can print one useful line (``file: line 7: ...``).
"""

from __future__ import annotations

import os
from pathlib import Path

from robosched.errors import InputError


def read_lines(path: str | os.PathLike[str]) -> list[tuple[int, str]]:
    """(1-based line number, stripped text) of every non-blank line; errors name the file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")  # a byte-order mark (some editors write one) is not text
    except FileNotFoundError:
        raise InputError("", "no such file", file=str(p)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("", f"cannot read: {exc}", file=str(p)) from None
    return [(n, line.strip()) for n, line in enumerate(text.splitlines(), start=1) if line.strip()]


def ints(text: str, lineno: int, file: str) -> list[int]:
    """The integers on one line, or an error naming the line."""
    try:
        return [int(tok) for tok in text.split()]
    except ValueError:
        raise InputError(f"line {lineno}", f"expected integers, got {text!r}", file=file) from None
