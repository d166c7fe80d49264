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
in a name is shown as written, not rendered.
"""

from __future__ import annotations

import re
from typing import Any

__all__ = ["inert", "inert_markdown", "inert_text"]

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
