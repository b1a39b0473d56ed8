"""Text from input files made safe to show: on a terminal, in Markdown, in a figure.

Names, ids and messages come from instance and result files that anyone may have
written. Printed raw, ``\\x1b]0;...\\x07`` retitles the terminal and ``\\x1b[2J`` clears it;
written raw into Markdown, ``[f](javascript:...)`` becomes a link; drawn raw, a 1 MB name
makes matplotlib lay out a 1 MB title. Each function here is the one place its medium
is made safe, so every caller escapes the same way.
"""

from __future__ import annotations

import re

# C0 controls (tab and newline included: a name is one line), DEL, C1 controls (0x9b is a
# one-byte CSI), and Unicode's bidirectional overrides and isolates, which reorder what is shown
_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")
# What can turn Markdown text into something else: links and images ([...](...)), raw HTML
# and autolinks (<...>), code spans (`), table cells (|) and escapes (\); emphasis is left
# alone (it changes only how the text looks, and names such as small_r2 stay readable)
_MARKDOWN = re.compile(r"([\\`\[\]<>|])")
_TICKS = re.compile("`+")
TITLE_CHARS = 80


def terminal(text: object) -> str:
    """``text`` with every control character shown as a visible escape (``\\x1b``,
    ``\\u202e``), so text from a file cannot drive or rewrite the terminal."""
    return _CONTROL.sub(_visible, str(text))


def _visible(match: re.Match[str]) -> str:
    code = ord(match.group())
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


def markdown(text: object) -> str:
    """``text`` as literal Markdown: control characters made visible (:func:`terminal`) and
    link, HTML, code and table syntax backslash-escaped, so a file name such as
    ``[f](javascript:alert(2))`` stays text, never a link."""
    return _MARKDOWN.sub(r"\\\1", terminal(text))


def markdown_code(text: object) -> str:
    """``text`` as one Markdown code span whose fence is longer than any run of backticks
    inside it (CommonMark's rule), so the text cannot close the span and go on as markup."""
    s = terminal(text)
    fence = "`" * (max((len(m) for m in _TICKS.findall(s)), default=0) + 1)
    pad = " " if s[:1] == "`" or s[-1:] == "`" else ""
    return f"{fence}{pad}{s}{pad}{fence}"


def short(text: object, limit: int = TITLE_CHARS) -> str:
    """``text`` cut to at most ``limit`` characters, an ellipsis marking the cut, and its
    control characters made visible: titles and labels stay one readable line, and a
    1 MB name costs no more to draw than an 80-character one."""
    s = str(text)
    shown = terminal(s[:limit])  # bounded work, whatever the length
    if len(s) > limit or len(shown) > limit:
        shown = shown[: max(limit - 1, 0)] + "\u2026"
    return shown


def figure(text: object, limit: int = TITLE_CHARS) -> str:
    """:func:`short`, with ``$`` escaped: matplotlib reads ``$...$`` as mathematics, and a
    name holding an unbalanced or invalid formula would fail when the figure is drawn."""
    return short(text, limit).replace("$", r"\$")
