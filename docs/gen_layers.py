"""Write the layer table of docs/index.md from rasec_opt/layers.py (the one place the order is written).

Run: ``python docs/gen_layers.py`` (``--check``: exit 1 if stale); ``tests/test_layers.py``
fails when the page is stale. The table comes from this checkout's ``rasec_opt``
(never from another installed copy).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path[:1]:
    sys.path.insert(0, str(ROOT))  # this checkout's package, whatever else is installed

PAGE = Path(__file__).resolve().parent / "index.md"
HEAD = "| layer | module | job |"


def render(text: str) -> str:
    from rasec_opt.layers import markdown_table

    start = text.index(HEAD)
    lines = text[start:].split("\n")
    n = next(i for i, line in enumerate(lines) if not line.startswith("|"))
    return text[:start] + markdown_table() + "\n".join(lines[n:])


if __name__ == "__main__":
    new = render(PAGE.read_text())
    if "--check" in sys.argv[1:]:
        sys.exit(0 if new == PAGE.read_text() else 1)
    PAGE.write_text(new)
    print(f"wrote {PAGE}")
