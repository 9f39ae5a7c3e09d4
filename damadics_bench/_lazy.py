"""Lazy re-exports for package faces (PEP 562): a name is imported from its module on first access, so importing
a package costs only what its user touches."""

from __future__ import annotations

import importlib


def lazy_exports(package: str, names: dict[str, tuple[str, str]]):
    """(``__getattr__``, ``__dir__``) for ``package``, whose public ``names`` map to (module, attribute); a
    relative module is relative to ``package``."""
    namespace = importlib.import_module(package).__dict__

    def __getattr__(name: str):
        try:
            module, attribute = names[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(module, package), attribute)
        namespace[name] = value
        return value

    def __dir__():
        return sorted(set(namespace) | set(names))

    return __getattr__, __dir__
