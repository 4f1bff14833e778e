"""Public names imported from their modules on first use (PEP 562), for a package or
module whose import must stay light (plain Python)."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_attributes"]


def lazy_attributes(module_name: str, namespace: dict[str, Any],
                    table: Mapping[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` that imports ``table[name]`` (a module path) on first use
    of ``name``, keeps the value in ``namespace`` (the module's ``globals()``, so the next
    use is a plain look-up) and raises :class:`AttributeError` for any other name."""

    def __getattr__(name: str) -> Any:
        module = table.get(name)
        if module is None:
            raise AttributeError(f"module {module_name!r} has no attribute {name!r}")
        value = namespace[name] = getattr(importlib.import_module(module), name)
        return value

    return __getattr__
