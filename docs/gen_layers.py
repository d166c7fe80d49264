"""Write the layer table of docs/index.md from rasec_opt/layers.py (the one place the order is written).

Run: ``python docs/gen_layers.py``; ``tests/test_layers.py`` fails when the page is stale.
"""

from __future__ import annotations

from pathlib import Path

PAGE = Path(__file__).resolve().parent / "index.md"
HEAD = "| layer | module | job |"


def render(text: str) -> str:
    from rasec_opt.layers import markdown_table

    start = text.index(HEAD)
    lines = text[start:].split("\n")
    n = next(i for i, line in enumerate(lines) if not line.startswith("|"))
    return text[:start] + markdown_table() + "\n".join(lines[n:])


if __name__ == "__main__":
    PAGE.write_text(render(PAGE.read_text()))
    print(f"wrote {PAGE}")
