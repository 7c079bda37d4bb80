"""calib: calibrate rate-and-state friction laws against laboratory friction data.

The package is layered, each layer importing only those below it; ``calib/README.md``
draws the layers and says where a new law, observable or data format goes.

The Python interface: :func:`load`, :func:`fit`, :func:`simulate`, :func:`report`, the
typed result :class:`FitResult` (``FitResult.read(results_dir)`` reads a saved run), the
settings :class:`FitSettings`, and the laws (:func:`get_law`, :mod:`calib.laws`). SI units
are used everywhere inside; user units are parsed at the edges (:mod:`calib.units`).
Submodules load on first use, so ``import calib`` stays fast.
"""

from __future__ import annotations

import importlib
import logging
from typing import TYPE_CHECKING, Any

__version__ = "0.2.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())

from calib.api import fit, load, report, simulate  # noqa: E402

if TYPE_CHECKING:
    from calib import laws as laws
    from calib.fitting import FitSettings as FitSettings
    from calib.laws import get_law as get_law
    from calib.results import FitResult as FitResult

__all__ = [
    "FitResult",
    "FitSettings",
    "__version__",
    "fit",
    "get_law",
    "laws",
    "load",
    "report",
    "simulate",
]

#: names imported on first use (module, attribute or None for the module itself)
_LAZY = {
    "FitResult": ("calib.results", "FitResult"),
    "FitSettings": ("calib.fitting", "FitSettings"),
    "get_law": ("calib.laws", "get_law"),
}


def __getattr__(name: str) -> Any:
    """``calib.laws``, ``calib.FitResult``, ``calib.FitSettings``, ``calib.get_law`` and
    every other submodule (``calib.units``, ``calib.io``...), imported when first asked for."""
    if name in _LAZY:
        module, attribute = _LAZY[name]
        value = getattr(importlib.import_module(module), attribute)
    elif not name.startswith("_"):
        try:
            value = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
