"""Pinocchio imported on first use: ``atc-sim list`` and ``--help`` never load it.

``from .lazy_import import pin`` gives the ``pinocchio`` module; its body runs the first time
an attribute is read (:class:`importlib.util.LazyLoader`), which saves about 60 ms at every
start of the command line. Once loaded it is the ordinary module.
"""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType


def lazy_module(name: str) -> ModuleType:
    """The module ``name``, executed on first attribute access (already imported: as is)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None or spec.loader is None:
        return importlib.import_module(name)  # raises the usual ModuleNotFoundError
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)
    return module


pin = lazy_module("pinocchio")
