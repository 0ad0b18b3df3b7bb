"""Lazy public names of a subpackage: ``from jamflow.core import Box`` imports
jamflow.core.geometry only when the name is first used, so that importing one
module of a subpackage (the workflow's DAG imports jamflow.pipeline.scenes)
does not import the others."""
from __future__ import annotations

import importlib


def lazy_exports(package: str, modules: dict[str, list[str]]):
    """(__getattr__, __dir__, __all__) for ``package`` whose submodules (relative names)
    define the public names listed for each. A name may not be that of a submodule
    (``from package import module`` would return the attribute instead)."""
    names = {name: module for module, public in modules.items() for name in public}
    clash = set(names) & set(modules)
    if clash:
        raise ValueError(f"{package}: public names shadow submodules: {sorted(clash)}")

    def __getattr__(name: str):
        if name not in names:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{names[name]}"), name)

    def __dir__():
        return sorted(names)

    return __getattr__, __dir__, sorted(names)
