"""Numba kernels compiled on demand: plain Python until a run is long enough to need them.

Every kernel of the project (the controllers' per-step kernels, the master's compiled
closed loop) is written once, in numba's nopython subset, and registered with
:func:`kernel`. Until :func:`compile_kernels` is called it stays the plain Python function
and runs interpreted; :func:`compile_kernels` imports numba and puts a cached
``numba.njit(cache=True)`` dispatcher of each kernel in its module's namespace, so callers
that look kernels up as module attributes (``K.adaptive_step``) and kernels calling each
other get the compiled ones from then on.

Why: importing numba and initializing its compiler costs about 0.5 s of wall time, more
than a short run needs in total. Interpreted and compiled kernels give the same floats
(the kernels use IEEE double arithmetic in a fixed order, the same libm functions, and
numba is never given ``fastmath``), so which one runs is a speed choice only.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["compile_kernels", "is_compiled", "kernel"]

F = TypeVar("F", bound=Callable[..., Any])

#: (module namespace, name, plain function) of every registered kernel, in import order.
_KERNELS: list[tuple[dict[str, Any], str, Callable[..., Any]]] = []
_compiled = False


def _njit(fn: Callable[..., Any]) -> Any:
    from numba import njit

    return njit(cache=True)(fn)


def kernel(fn: F) -> F:
    """Register ``fn`` as a kernel; return it (compiled already if :func:`compile_kernels` ran)."""
    _KERNELS.append((fn.__globals__, fn.__name__, fn))
    if _compiled:
        return _njit(fn)
    return fn


def compile_kernels() -> None:
    """Import numba and replace every registered kernel by its compiled dispatcher (once).

    The machine code comes from numba's cache (``__pycache__`` next to each module) when it
    is there; otherwise each kernel is compiled at its first call.
    """
    global _compiled
    if _compiled:
        return
    for namespace, name, fn in _KERNELS:
        namespace[name] = _njit(fn)
    _compiled = True


def is_compiled() -> bool:
    """Return whether the kernels are compiled (:func:`compile_kernels` has run)."""
    return _compiled
