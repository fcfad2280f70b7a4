r"""Identification of the arm (an *extension* of the paper): the model the observer needs.

The observer reports as contact force whatever the model does not explain, so the model must
be the arm's. The workflow (docs/identification.md):

1. ``atc-sim excite`` (:mod:`.excitation`): a rest-to-rest Fourier trajectory within the
   limits, optimized for the condition number of the base regressor;
2. record it (``atc-sim run --config DIR/config.toml``, or the real arm);
3. ``atc-sim identify`` (:mod:`.identify`): filtering and differentiation
   (:mod:`.filtering`), Pinocchio's joint-torque regressor (:mod:`.regressor`) reduced to the
   base parameters (:mod:`.base_parameters`), weighted least squares with friction and a
   physically consistent fit (:mod:`.estimation`, :mod:`.consistency`), written as a URDF
   (:mod:`.urdf_output`) and ``friction.toml`` (:mod:`.friction`);
4. ``atc-sim run --identified DIR`` (:mod:`.in_loop`): that model for the observer and the
   controller, the friction compensated.

Public API (imported on first use): :func:`identify`, :func:`write_identification`,
:func:`design`, :func:`load_identified`.
"""

from __future__ import annotations

from typing import Any

_API = {"identify": ".identify", "IdentifySettings": ".identify",
        "write_identification": ".outputs", "design": ".excitation",
        "load_identified": ".in_loop", "FilterSettings": ".filtering"}


def __getattr__(name: str) -> Any:
    if name in _API:
        import importlib

        return getattr(importlib.import_module(_API[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
