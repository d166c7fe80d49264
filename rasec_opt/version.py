"""The package's version, written once: ``pyproject.toml``."""

from __future__ import annotations

__all__ = ["VERSION"]


def _version() -> str:
    """The version, written once in ``pyproject.toml``.

    A source checkout (``pyproject.toml`` beside the package) reads it there, so an
    older editable install's metadata cannot go stale; an installed wheel reads its
    metadata; a copy of the package with neither says ``0+unknown``.
    """
    from pathlib import Path

    here = Path(__file__).resolve().parent.parent / "pyproject.toml"
    try:
        import tomllib

        project = tomllib.loads(here.read_text(encoding="utf-8")).get("project", {})
        if project.get("name") == "rasec-opt" and isinstance(project.get("version"), str):
            return project["version"]
    except (OSError, ValueError):
        pass
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("rasec-opt")
    except PackageNotFoundError:
        return "0+unknown"


#: the version, e.g. "0.2.0" (also `rasec_opt.__version__`)
VERSION: str = _version()
