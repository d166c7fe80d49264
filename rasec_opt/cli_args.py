"""Argument types of the command line: one-line messages for argparse ("expected ..., got ...")."""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

from .inert import shown

__all__ = ["MAX_PROBES", "Parser", "int_at_least", "output_path", "positive_float", "positive_int", "solver_name"]

#: what a number given with a leading '-' looks like: -3, -.5, -1e3, -inf, -nan, -Infinity
_SIGNED_NUMBER = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


class Parser(argparse.ArgumentParser):
    """argparse, where a value that starts with '-' and reads as a number is a value, not a flag.

    argparse takes only plain negatives (-3, -0.5) as values; ``--seed -inf`` or
    ``--max-step-mm -1e3`` were "expected one argument". Taken as values, they
    reach the flag's own check, whose message names the flag and what it expects.
    The subcommands' parsers are of this class too (``add_subparsers`` uses the
    parent's class).
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if not hasattr(self, "_negative_number_matcher"):  # argparse's internal: fail loudly if it is gone
            raise RuntimeError("rasec-opt: this Python's argparse has no _negative_number_matcher; "
                               "signed numbers such as -inf would not parse as values")
        self._negative_number_matcher = _SIGNED_NUMBER

    def add_argument(self, *args, **kwargs):
        # a flag -i... or -n... would take -inf or -nan as itself plus a value
        for a in args:
            if isinstance(a, str) and a[:1] == "-" and a[1:2] in ("i", "n", "I", "N"):
                raise ValueError(f"flag {a!r}: a single-dash flag may not start with 'i' or 'n' "
                                 "(it would take -inf or -nan as a flag)")
        return super().add_argument(*args, **kwargs)


def positive_float(name: str):
    # argparse prefixes the message with "argument NAME: "
    def conv(s: str) -> float:
        try:
            v = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {shown(s)}") from None
        if not (v > 0 and not math.isnan(v)):
            raise argparse.ArgumentTypeError(f"expected a positive number, got {shown(s)}")
        return v
    return conv


#: the most probes of one episode (``rasec_opt.problem_model.MAX_PROBES``; not imported, so --help stays light)
MAX_PROBES = 10_000


def int_at_least(lo: int, hi: int | None = None):
    def conv(s: str) -> int:
        try:
            v = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {shown(s)}") from None
        if v < lo:
            kind = "a positive integer" if lo == 1 else f"an integer >= {lo}"
            raise argparse.ArgumentTypeError(f"expected {kind}, got {shown(s)}")
        if hi is not None and v > hi:
            raise argparse.ArgumentTypeError(f"expected an integer in {lo}..{hi}, got {shown(s)}")
        return v
    return conv


def solver_name(s: str) -> str:
    from .solvers import solver_names  # imported only when --solver is given: --help stays light

    if s not in solver_names():
        raise argparse.ArgumentTypeError(f"invalid choice: {s!r} (choose from {', '.join(solver_names())})")
    return s


def output_path(kind: str):
    """An output file path: not a folder; for figures, a suffix matplotlib can write (or none)."""
    def conv(s: str) -> str:
        p = Path(s)
        try:
            is_dir = p.is_dir()
        except (OSError, ValueError) as exc:  # a name too long for the file system, a NUL byte
            what = exc.strerror if isinstance(exc, OSError) and exc.strerror else " ".join(str(exc).split())
            raise argparse.ArgumentTypeError(f"cannot be a file: {what} ({_shown(s)})") from None
        if not s or is_dir:
            raise argparse.ArgumentTypeError(f"expected a file path, got the folder {s!r}" if s else "expected a file path")
        if kind == "figure" and p.suffix:
            from matplotlib.figure import Figure

            formats = sorted(Figure().canvas.get_supported_filetypes())
            if p.suffix[1:].lower() not in formats:
                raise argparse.ArgumentTypeError(
                    f"expected a figure path ending in one of .{', .'.join(formats)} (or no suffix: .png), got {shown(s)}"
                )
        return s
    return conv


def _shown(s: str, most: int = 60) -> str:
    """``s`` quoted for an error line, cut to ``most`` characters."""
    return repr(s) if len(s) <= most else repr(s[:most]) + f"… ({len(s)} characters)"


def positive_int(name: str):
    def conv(s: str) -> int:
        try:
            v = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive integer, got {shown(s)}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"expected a positive integer, got {shown(s)}")
        return v
    return conv
