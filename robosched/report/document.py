"""A tiny document model rendered both as Markdown and as self-contained HTML.

The report is built once as a list of blocks (headings, paragraphs, tables, images,
lists); :func:`to_markdown` links the PNG files next to it and :func:`to_html` embeds them
as base64, with inline CSS only, so the HTML opens offline from anywhere.
"""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd


@dataclass(frozen=True)
class Heading:
    text: str
    level: int = 2


@dataclass(frozen=True)
class Para:
    text: str


@dataclass(frozen=True)
class Table:
    df: pd.DataFrame
    caption: str = ""
    index: bool = True


@dataclass(frozen=True)
class Image:
    file: str  # relative to the report folder
    alt: str


@dataclass(frozen=True)
class Bullets:
    items: list[str] = field(default_factory=list)


Block = Heading | Para | Table | Image | Bullets


def _cell(v: object) -> str:
    if v is None or (isinstance(v, float) and v != v):
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _md_escape(s: str) -> str:
    """Text from the runs (instance and file names, messages) as literal Markdown: no link,
    HTML, code span or table cell can come out of it (:func:`robosched.textsafe.markdown`)."""
    from robosched.textsafe import markdown

    return markdown(s.replace("\n", " "))


def _md_inline(text: str) -> str:
    """A paragraph's Markdown: its `code` spans (the only inline markup the report uses, as
    in :func:`_inline`) fenced safely, everything between them escaped, so a name inside or
    outside a span stays text."""
    from robosched.textsafe import markdown_code

    parts = text.split("`")
    return "".join(markdown_code(p) if i % 2 else _md_escape(p) for i, p in enumerate(parts))


def md_table(df: pd.DataFrame, index: bool = True) -> str:
    """A pipe table; MultiIndex column labels are joined with a space."""
    cols = [" ".join(map(str, c)) if isinstance(c, tuple) else str(c) for c in df.columns]
    head = ([str(df.index.name or "")] if index else []) + cols
    lines = ["| " + " | ".join(_md_escape(h) for h in head) + " |", "|" + "---|" * len(head)]
    for idx, row in df.iterrows():
        cells = ([_cell(idx)] if index else []) + [_cell(v) for v in row.tolist()]
        lines.append("| " + " | ".join(_md_escape(c) for c in cells) + " |")
    return "\n".join(lines)


def to_markdown(blocks: list[Block]) -> str:
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append("#" * b.level + " " + _md_inline(b.text))
        elif isinstance(b, Para):
            out.append(_md_inline(b.text))
        elif isinstance(b, Table):
            if b.caption:
                out.append(f"*{_md_escape(b.caption)}*")
            out.append(md_table(b.df, b.index))
        elif isinstance(b, Image):
            out.append(f"![{_md_escape(b.alt)}]({b.file})")  # the file is the report's own PNG
        elif isinstance(b, Bullets):
            out.append("\n".join(f"- {_md_escape(i)}" for i in b.items) if b.items else "- (none)")
    return "\n\n".join(out) + "\n"


CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1200px;margin:2em auto;
padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0 1.2em;font-size:13px}
th,td{border:1px solid #ccc;padding:3px 7px;text-align:right}
th{background:#f3f3f3} td:first-child,th:first-child{text-align:left}
img{max-width:100%;height:auto;border:1px solid #eee} .caption{font-style:italic;margin-bottom:0}
code{background:#f5f5f5;padding:0 3px}
"""


def _inline(text: str) -> str:
    """Escape, then turn `code` spans into <code> (the only inline markup we use)."""
    parts = html.escape(text).split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def html_table(df: pd.DataFrame, index: bool = True) -> str:
    """``df`` as an HTML table with one header row (two for MultiIndex columns).

    pandas gives a named columns index (``crosstab``'s "status") and a named row index
    ("method") a header row each; here the index becomes the first column, headed by its
    name, and the columns' name is dropped, as in :func:`md_table`.
    """
    if isinstance(df.columns, pd.MultiIndex):  # else pandas adds a row just for the index name
        return df.rename_axis(index=None).to_html(index=index, na_rep="", border=0, escape=True)
    df = df.rename_axis(columns=None)
    if index:
        df = df.rename_axis(index=df.index.name or "").reset_index()
    return df.to_html(index=False, na_rep="", border=0, escape=True)


def to_html(blocks: list[Block], folder: Path, title: str) -> str:
    body: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            body.append(f"<h{b.level}>{_inline(b.text)}</h{b.level}>")
        elif isinstance(b, Para):
            body.append(f"<p>{_inline(b.text)}</p>")
        elif isinstance(b, Table):
            if b.caption:
                body.append(f'<p class="caption">{_inline(b.caption)}</p>')
            body.append(html_table(b.df, b.index))
        elif isinstance(b, Image):
            data = base64.b64encode((folder / b.file).read_bytes()).decode("ascii")
            body.append(f'<p><img alt="{html.escape(b.alt)}" src="data:image/png;base64,{data}"></p>')
        elif isinstance(b, Bullets):
            items = b.items or ["(none)"]
            body.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in items) + "</ul>")
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>\n"
        + "\n".join(body)
        + "\n</body></html>\n"
    )
