"""Import toppra without loading the modules it imports for plotting and for spline paths.

toppra 0.6 imports ``matplotlib.pyplot`` (``toppra.algorithm.algorithm``, for a plotting method),
``scipy.interpolate`` (``toppra.interpolator`` and ``toppra.simplepath``, for its spline paths) and
``scipy.sparse`` (its ECOS solver wrapper) when its package is imported, whichever part is used:
about a second of a ``kejia-arm plan --time toppra`` on these machines, where the parameterization
itself takes a few tens of milliseconds. This project's toppra timing uses none of them (its path is
its own :class:`~kejia_arm.planning.trajectory.timed_trajectory.TimedTrajectory`, its solver the seidel
wrapper).

:func:`import_toppra` imports toppra with a *deferred* module in ``sys.modules`` for each of those
that is not imported yet, and takes them out again as soon as toppra is in: no other import ever sees
them. What toppra's modules bound from them (``plt``, ``CubicSpline``, ``PPoly``, ``BPoly``, ...)
are stand-ins that import the real module the first time they are used and then behave as the real
object does (called, or an attribute read), so toppra's plotting and spline paths still work, only
later. Modules already imported are used as they are. Tested: the same timings, bit for bit, as with
toppra imported plainly; toppra's spline path and a later ``import scipy.interpolate`` are the real ones.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any

#: What toppra imports at its import and this project's timing never uses.
DEFERRED = ("matplotlib", "matplotlib.pyplot", "scipy.interpolate", "scipy.sparse")


class _DeferredName:
    """``module.name``, imported the first time it is called or one of its attributes is read."""

    def __init__(self, module: str, name: str) -> None:
        self._where = (module, name)
        self._real: Any = None

    def _load(self) -> Any:
        if self._real is None:
            module, name = self._where
            self._real = getattr(importlib.import_module(module), name)
        return self._real

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self._load()(*args, **kwargs)

    def __getattr__(self, attr: str) -> Any:
        if attr.startswith("__"):
            raise AttributeError(attr)
        return getattr(self._load(), attr)

    def __repr__(self) -> str:
        return f"<deferred {'.'.join(self._where)}>"


class _DeferredModule(types.ModuleType):
    """Stands in for a module while toppra is imported; afterwards reads go to the real module."""

    _importing = True

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        sub = f"{self.__name__}.{name}"
        if self._importing:
            if isinstance(sys.modules.get(sub), _DeferredModule):
                return sys.modules[sub]  # ``import matplotlib.pyplot as plt`` reads pyplot off matplotlib
            return _DeferredName(self.__name__, name)
        real = importlib.import_module(self.__name__)
        return getattr(real, name) if hasattr(real, name) else importlib.import_module(sub)


def import_toppra() -> types.ModuleType:
    """The toppra package, imported with :data:`DEFERRED` deferred (see the module docstring)."""
    if "toppra" in sys.modules:
        return sys.modules["toppra"]
    placed = [n for n in DEFERRED if n not in sys.modules]
    stubs = {n: _DeferredModule(n) for n in placed}
    sys.modules.update(stubs)
    try:
        import toppra
    finally:
        for n, stub in stubs.items():
            stub._importing = False
            if sys.modules.get(n) is stub:
                del sys.modules[n]
    return toppra
