"""MkDocs hooks of the documentation site.

- The figures under ``benchmarks/results/`` are served as ``results/...``
  (the docs show the committed figures without a second copy in ``docs/``).
- Every public name of ``rasec_opt`` (and each public method of a public
  class) needs a docstring: a missing one is a warning, so ``--strict`` fails.
"""

from __future__ import annotations

import inspect
import logging
from pathlib import Path

from mkdocs.structure.files import File

log = logging.getLogger("mkdocs.plugins.rasec_opt")
ROOT = Path(__file__).resolve().parent.parent
FIGURES = ROOT / "benchmarks" / "results"
CHECK_MEMBERS = True


def on_files(files, config, **kwargs):
    for path in sorted(FIGURES.rglob("*")):
        if path.suffix in (".png", ".svg"):
            uri = "results/" + path.relative_to(FIGURES).as_posix()
            files.append(File.generated(config, uri, abs_src_path=str(path)))
    return files


def on_pre_build(config, **kwargs) -> None:
    import rasec_opt

    for name in rasec_opt.__all__:
        obj = getattr(rasec_opt, name)
        if (inspect.isclass(obj) or inspect.isfunction(obj)) and not inspect.getdoc(obj):
            log.warning(f"rasec_opt.{name} has no docstring (the API reference needs one)")
        if CHECK_MEMBERS and inspect.isclass(obj):
            for mname, member in vars(obj).items():
                if mname.startswith("_") or not (inspect.isfunction(member) or isinstance(member, property)):
                    continue
                if not inspect.getdoc(getattr(obj, mname) if inspect.isfunction(member) else member):
                    log.warning(f"rasec_opt.{name}.{mname} has no docstring (the API reference needs one)")
