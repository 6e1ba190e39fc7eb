"""The CLI's tables and styled lines without importing rich when rich would print nothing but plain text.

A one-shot command is dominated by start-up, and importing rich and rendering a few small tables with it costs
``powergrasp analyze`` about a tenth of a second. :class:`Table` and :class:`Styled` only record what is to be
printed; :func:`render` writes the text rich would write, byte for byte, for the cases that need no styling and
no wrapping decision of rich's table layout: printable ASCII text (one character, one cell), the default table
box (``HEAVY_HEAD``), a left-justified title, columns justified left or right whose widest cell fits the width.
Anything else (other boxes or options, wide or non-ASCII characters, a word longer than the width, a table
wider than the terminal) returns ``None`` and is printed by rich: :meth:`Table.__rich__` and
:meth:`Styled.__rich__` build the rich objects. The algorithms mirror rich's own (``rich._wrap.divide_line``,
``Text.wrap``, ``Table._calculate_column_widths``); tests/test_cli_plain.py compares both on random input.
"""

from __future__ import annotations

import re
from typing import Any

from powergrasp.errors import escape

__all__ = ["Table", "Styled", "render", "printable", "wrap"]

_PRINTABLE = re.compile(r"[\x20-\x7e]*")
_WORD = re.compile(r"\s*\S+\s*")  # rich._wrap.re_word
_TRAILING_SPACE = re.compile(r"\s+$")  # rich.text._re_whitespace

# rich.box.HEAVY_HEAD, the default box of rich.table.Table: top, header row, line under the header, body, bottom
_TOP = ("┏", "━", "┳", "┓")
_HEAD = ("┃", "┃", "┃")
_HEAD_ROW = ("┡", "━", "╇", "┩")
_BODY = ("│", "│", "│")
_BOTTOM = ("└", "─", "┴", "┘")


def printable(text: str) -> bool:
    """Only printable ASCII (each character one terminal cell, nothing rich would strip, expand or measure wider)."""
    return _PRINTABLE.fullmatch(text) is not None


def wrap(text: str, width: int, justify: str = "default") -> list[str] | None:
    """The lines rich's ``Text.wrap`` makes of one line of printable ASCII ``text`` at ``width`` (word wrap, with
    ``"left"`` each line padded to the width), or ``None`` when rich would fold a word longer than the width."""
    breaks: list[int] = []
    offset = 0
    for m in _WORD.finditer(text):  # rich._wrap.divide_line (the words are contiguous: `match` at each end)
        start, word = m.start(), m.group(0)
        length = len(word.rstrip())
        if width - offset >= length:
            offset += len(word)
        elif length > width:
            return None  # rich folds the word across lines
        elif offset and start:
            breaks.append(start)
            offset = len(word)
    lines = [text[a:b] for a, b in zip([0, *breaks], [*breaks, len(text)])]
    out = []
    for line in lines:
        if len(line) > width:  # Text.rstrip_end: trailing white space beyond the width
            ws = _TRAILING_SPACE.search(line)
            if ws is not None:
                line = line[: len(line) - min(len(ws.group(0)), len(line) - width)]
        if len(line) > width:
            return None
        out.append(line.ljust(width) if justify == "left" else line)
    return out


class Styled:
    """A line of text from plain strings and ``(text, style)`` pairs (see :func:`powergrasp_cli.common.styled`);
    each part is escaped (control characters visible), never read as rich markup."""

    def __init__(self, *parts: str | tuple[str, str]) -> None:
        self.parts = [(escape(p), "") if isinstance(p, str) else (escape(p[0]), p[1]) for p in parts]

    @property
    def plain(self) -> str:
        return "".join(body for body, _ in self.parts)

    def __rich__(self) -> Any:
        from rich.text import Text

        text = Text()
        for body, style in self.parts:
            text.append(body, style=style)
        return text


def _cell(obj: Any) -> Any:
    """A cell or title for rich: a string as terminal-safe text (control characters escaped, never markup)."""
    if isinstance(obj, str):
        from rich.text import Text

        return Text(escape(obj))
    return obj


class Table:
    """What a rich ``Table`` gets (same arguments), recorded; printed plainly by :func:`render` when it can be,
    else converted by :meth:`__rich__`. The title and the cells are terminal-safe text (control characters
    escaped, never rich markup)."""

    def __init__(self, *headers: Any, title: str | None = None, **kwargs: Any) -> None:
        self.headers = headers
        self.title = title
        self.kwargs = kwargs
        self.columns: list[tuple[Any, dict[str, Any]]] = []
        self.rows: list[tuple[tuple[Any, ...], dict[str, Any]]] = []

    def add_column(self, header: Any = "", **kwargs: Any) -> None:  # noqa: D102
        self.columns.append((header, kwargs))

    def add_row(self, *cells: Any, **kwargs: Any) -> None:  # noqa: D102
        self.rows.append((cells, kwargs))

    def __rich__(self) -> Any:
        from rich.table import Table as RichTable

        t = RichTable(*self.headers, title=None if self.title is None else _cell(self.title), **self.kwargs)
        for header, kw in self.columns:
            t.add_column(header, **kw)
        for cells, kw in self.rows:
            t.add_row(*(_cell(c) for c in cells), **kw)
        return t

    def _plain_parts(self) -> tuple[list[str], list[list[str]], list[str]] | None:
        """Headers, rows (escaped text) and justifications when the table is one :func:`render` prints; else None."""
        if self.headers or set(self.kwargs) - {"title_justify"} or self.kwargs.get("title_justify", "center") != "left":
            return None
        if not self.columns or any(set(kw) - {"justify", "no_wrap"} or kw.get("justify", "left") not in ("left", "right")
                                   for _, kw in self.columns):
            return None
        if any(kw or len(cells) != len(self.columns) or not all(isinstance(c, str) for c in cells)
               for cells, kw in self.rows):
            return None
        headers = [h for h, _ in self.columns]
        rows = [[escape(c) for c in cells] for cells, _ in self.rows]
        if not all(isinstance(h, str) and printable(h) for h in headers):
            return None
        if not all(printable(c) for row in rows for c in row) or not printable(escape(self.title or "")):
            return None
        return headers, rows, [kw.get("justify", "left") for _, kw in self.columns]

    def natural_width(self) -> int | None:
        """The width rich gives the table when nothing limits it (cells unwrapped), or None when not plain."""
        parts = self._plain_parts()
        if parts is None:
            return None
        headers, rows, _ = parts
        return sum(_column_widths(headers, rows)) + len(headers) + 1

    def render(self, width: int) -> str | None:
        """The table as rich prints it on a console ``width`` cells wide without colours, or None (see module)."""
        parts = self._plain_parts()
        if parts is None:
            return None
        headers, rows, justify = parts
        widths = _column_widths(headers, rows)
        room = width - (len(headers) + 1)  # rich: the width minus the box's edges and dividers
        if room < 3 or max(widths) > room or sum(widths) > room:
            return None  # rich would shrink columns and wrap cells
        lines = []
        if self.title:
            title = wrap(escape(self.title), sum(widths) + len(headers) + 1, "left")
            if title is None:
                return None
            lines += title

        def row(cells: list[str], edge: tuple[str, str, str]) -> str:
            texts = [(c.ljust(w - 2) if j == "left" else c.rstrip().rjust(w - 2)) for c, w, j in zip(cells, widths, justify)]
            return edge[0] + edge[1].join(f" {t} " for t in texts) + edge[2]

        def rule(chars: tuple[str, str, str, str]) -> str:
            return chars[0] + chars[2].join(chars[1] * w for w in widths) + chars[3]

        lines += [rule(_TOP), row(headers, _HEAD), rule(_HEAD_ROW)]
        lines += [row(r, _BODY) for r in rows]
        lines.append(rule(_BOTTOM))
        return "\n".join(lines) + "\n"


def _column_widths(headers: list[str], rows: list[list[str]]) -> list[int]:
    """Each column's width with its padding: the longest line of a cell or the header plus 2 (rich: at least 1)."""
    return [max(len(c) for c in (h, *(r[k] for r in rows))) + 2 for k, h in enumerate(headers)]


def render(obj: Any, width: int) -> str | None:
    """What rich's ``Console.print(obj)`` writes on a console ``width`` cells wide without colours, when ``obj`` is
    a string, a :class:`Styled` or a :class:`Table` that can be printed plainly (see the module); else None."""
    if isinstance(obj, Table):
        return obj.render(width)
    if isinstance(obj, Styled):
        text = obj.plain
    elif isinstance(obj, str):
        text = escape(obj)
    else:
        return None
    if not printable(text):
        return None
    lines = wrap(text, width)
    return None if lines is None else "\n".join(lines) + "\n"
