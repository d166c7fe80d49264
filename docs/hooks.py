"""MkDocs hook: every public name of ``rasec_opt`` has a docstring (a warning, so ``--strict`` fails)."""

from __future__ import annotations

import inspect
import logging

log = logging.getLogger("mkdocs.plugins.rasec_opt")
CHECK_MEMBERS = False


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
