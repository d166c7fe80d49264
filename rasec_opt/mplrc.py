"""matplotlib imported without the working folder's ``matplotlibrc``.

matplotlib reads ``./matplotlibrc`` before any other configuration. In a folder shared
between labs (where ``bench`` also finds ``./solvers/``) that file is someone else's data:
``text.usetex`` in it makes every figure run LaTeX, and a FIFO of that name blocks the
import forever (in ``bench -j``'s workers too, which import matplotlib for the phantoms'
paths).
"""

from __future__ import annotations

import os
import sys

__all__ = ["matplotlib_without_working_dir_rc"]


def matplotlib_without_working_dir_rc() -> None:
    """Import matplotlib from outside the working folder if that folder holds a ``matplotlibrc``.

    Called at start-up, in one thread (the command line, ``bench``'s worker processes): the
    working folder is changed for the import, so no other thread may be opening files. The
    user's own configuration (``MATPLOTLIBRC``, the config folder) still applies. A library
    user's working folder is their own and is left alone.
    """
    if "matplotlib" in sys.modules or not os.path.lexists("matplotlibrc"):
        return
    try:
        here = os.getcwd()
    except OSError:
        return
    os.chdir(os.path.dirname(os.path.abspath(__file__)))  # rasec_opt/ holds no matplotlibrc
    try:
        import matplotlib  # noqa: F401
    finally:
        os.chdir(here)
