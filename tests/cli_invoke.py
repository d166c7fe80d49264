"""Run the command line in-process, as a test sees it: exit code, stdout and stderr."""

from __future__ import annotations

from rasec_opt.cli import main


def invoke(argv, capsys, strip: bool = True) -> tuple[int, str, str]:
    """``main(argv)``'s exit code (a ``SystemExit`` counts as one), its stdout and its stderr
    (stripped unless ``strip`` is false)."""
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    out = capsys.readouterr()
    return code, out.out, out.err.strip() if strip else out.err
