"""Public names of a package imported from their modules on first use (PEP 562).

A package that lists its names with ``entries`` imports none of their modules
until a name is first read; then the value is bound in the package, so later
reads are plain attribute reads (and a submodule that shares the name, like
``steps.beyond``, does not shadow the function).
"""

import sys
from collections.abc import Callable
from importlib import import_module


def entries(package: str, names: dict[str, str]) -> tuple[Callable, Callable]:
    """``__getattr__`` and ``__dir__`` of ``package``, whose public ``names`` map
    to the (absolute) modules that hold them."""
    namespace = sys.modules[package].__dict__

    def __getattr__(name: str):
        if name not in names:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(import_module(names[name]), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted({*namespace, *names})

    return __getattr__, __dir__
