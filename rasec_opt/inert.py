"""Text from files, made inert before a terminal shows it.

A problem's ``description``, a preset's file name, a key or a path come from
files that labs share. Printed raw, an ESC sequence in them can move the
cursor, retitle the window or hide the rest of a line, and rich markup
(``[bold red]``, ``[link=...]``) would be obeyed by a rich table. Every string
from a file that the command line prints goes through :func:`inert` (plain
prints, and rich columns that read no markup) or :func:`inert_text` (rich
table cells): control
characters (C0, DEL, C1), bidirectional overrides and line separators are
shown as visible escapes (``\\x1b``, ``\\u202e``), and rich never reads
markup in them. :func:`inert_markdown` does the same for a Markdown table cell
(``results.md``): a ``|`` cannot split the cell, and raw HTML, a link or code
in a name is shown as written, not rendered. :func:`shown` is the ``repr`` an error
message quotes a value from a file or a call with: bounded, so a 1 MB string or a
100,000-item list in a file gives a short line, and never raising (``repr`` of an
integer of 5000 digits raises ``ValueError``).
"""

from __future__ import annotations

import itertools
import re
import reprlib
from typing import Any

__all__ = ["inert", "inert_markdown", "inert_text", "shown"]

#: C0 controls (tab and newline too: a field is one line), DEL, C1 controls,
#: the bidirectional marks, embeddings, overrides and isolates, and the
#: Unicode line and paragraph separators
_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f\u061c\u200e\u200f\u2028-\u202e\u2066-\u2069]")


def _escape(m: re.Match) -> str:
    c = ord(m.group())
    return f"\\x{c:02x}" if c < 0x100 else f"\\u{c:04x}"


def inert(value: Any) -> str:
    """``str(value)`` with every control character shown as a visible escape (``\\x1b``)."""
    return _CONTROL.sub(_escape, str(value))


def inert_text(value: Any) -> Any:
    """A :class:`rich.text.Text` of :func:`inert` ``(value)``: rich shows it as it is, markup unread."""
    from rich.text import Text

    return Text(inert(value))


#: Markdown's inline punctuation (backslash-escaped), HTML's specials (as entities), and an
#: underscore that could open or close emphasis (one inside a word, ``paper_two_rings``, cannot)
_MARKDOWN = re.compile(r"[\\`*\[\]|~!#]|[<>&]|(?<![A-Za-z0-9])_|_(?![A-Za-z0-9])")
_ENTITY = {"<": "&lt;", ">": "&gt;", "&": "&amp;"}


def inert_markdown(value: Any) -> str:
    """:func:`inert` ``(value)`` for a Markdown table cell: nothing in it is read as Markdown or HTML."""
    return _MARKDOWN.sub(lambda m: _ENTITY.get(m.group(), "\\" + m.group()), inert(value))


class _Bounded(reprlib.Repr):
    """``reprlib`` with room for the values error messages quote, and huge integers named by size."""

    def __init__(self) -> None:
        super().__init__()
        self.maxlevel, self.maxstring, self.maxother, self.maxlong = 4, 100, 100, 60
        self.maxtuple = self.maxlist = self.maxarray = self.maxset = self.maxfrozenset = self.maxdeque = 12
        self.maxdict = 8

    def repr_int(self, x: int, level: int) -> str:
        if x.bit_length() > 1024:   # repr() refuses past 4300 digits; the size says what it was
            return f"<an integer of about {int(x.bit_length() * 0.30103) + 1} digits>"
        return super().repr_int(x, level)

    def repr_dict(self, x: dict, level: int) -> str:  # in the table's own order (reprlib sorts the keys)
        if not x:
            return "{}"
        if level <= 0:
            return "{...}"
        items = [f"{self.repr1(k, level - 1)}: {self.repr1(v, level - 1)}" for k, v in itertools.islice(x.items(), self.maxdict)]
        return "{" + ", ".join(items + ["..."] * (len(x) > self.maxdict)) + "}"


_BOUNDED = _Bounded()


def shown(value: Any, limit: int = 200) -> str:
    """``repr(value)`` for an error message: the same for short values, cut to about ``limit``
    characters (long strings, lists and tables elided with ``...``), and never raising."""
    try:
        text = _BOUNDED.repr(value)
    except (ValueError, TypeError, OverflowError, RecursionError):  # a repr that fails still gets a message
        text = f"<a {type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 1] + "…"
