"""Numba kernels compiled on demand: plain Python until the work ahead repays numba's start-up.

Every kernel of the project (the controllers' per-step kernels) is written once, in numba's
nopython subset, and registered with :func:`kernel` (or :func:`entry_kernel` for the ones
the controllers call once per step). Until :func:`compile_kernels` runs, a kernel is the
plain Python function and runs interpreted; :func:`compile_kernels` imports numba and puts a
cached ``numba.njit(cache=True)`` dispatcher of each kernel in its module's namespace, so
callers that look kernels up as module attributes (``K.adaptive_step``) and kernels calling
each other get the compiled ones from then on. Interpreted and compiled kernels give the
same floats, bit for bit (IEEE double arithmetic in a fixed order, the same libm functions,
numba never given ``fastmath``; tested), so which one runs is a speed choice only.

When to compile (the policy)
----------------------------
Compiling costs a fixed start-up, interpreting costs per step. Measured on the shared 2-core
development machine (``python benchmarks/bench_controllers.py``: CPU us per step, numba's
on-disk cache warm; break-even = start-up / (interpreted - compiled)):

============================================  ===========  ========  ==========
step                                          interpreted  compiled  break-even
============================================  ===========  ========  ==========
``PDController.step``                         51 us        2.9 us    8 500 steps
``AdaptiveFNNController.step``, 0 rules       69 us        3.9 us    6 300 steps
... 10 rules                                  168 us       4.0 us    2 500 steps
... 50 rules                                  659 us       5.1 us    630 steps
... 200 rules                                 1 835 us     7.6 us    230 steps
============================================  ===========  ========  ==========

The start-up is 0.41 s (0.37-0.45 s over the day's runs): importing numba 0.17 s and the
first calls, which initialize numba's compiler target and load the machine code from the
cache, 0.25 s. With an empty cache (a fresh installation) the first calls compile, about
3 s, once.

The interpreted step grows by ~9 us per rule, so no fixed step count is right for every
controller. The policy therefore counts time, not steps (the ski-rental rule: never pay
more than twice the cheaper choice):

* every interpreted call of an entry kernel is timed; when the interpreted time of the
  process reaches :data:`AUTO_BUDGET_S` (the start-up above), the kernels are compiled. A
  user's own loop (a test, a notebook, a benchmark) thus runs compiled after at most
  ~0.4 s of interpreted steps: ~8 000 PD steps, ~200 steps of a 200-rule network;
* :func:`prepare` tells the policy how many steps a run is about to take (a master loop
  calls it with the run length before its first step). The kernels are then compiled as
  soon as the remaining steps at the measured per-step cost would take longer interpreted
  than :data:`AUTO_BUDGET_S`: a long run compiles at its first steps, a 1 s run (100
  steps) stays interpreted and never imports numba.

Nothing is compiled before an entry kernel is called: a run with another controller (or the
numpy reference backend, ``backend="numpy"``) never imports numba.

The environment variable ``AUV_COSIM_JIT`` forces either way:

* ``auto`` (or unset, or empty): the policy above;
* ``always``: compile at the first kernel call (and whenever :func:`prepare` or
  :func:`compile_kernels` is called);
* ``never``: never compile, not even on :func:`compile_kernels`; numba is not imported.

Any other value raises :class:`controllers.errors.ConfigError` naming the variable, at the
first kernel call or :func:`prepare` (``auv-cosim`` refuses it at start, exit status 2).
Without an importable numba the ``auto`` policy stays interpreted (same results, slower);
``always`` and :func:`compile_kernels` raise ``ImportError`` instead.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import operator
import os
import threading
import time
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from controllers.errors import ConfigError

__all__ = [
    "AUTO_BUDGET_S",
    "ENV_VAR",
    "MODES",
    "bind",
    "compile_kernels",
    "entry_kernel",
    "interpreted_seconds",
    "is_compiled",
    "kernel",
    "mode",
    "prepare",
]

F = TypeVar("F", bound=Callable[..., Any])

#: The environment variable that forces the policy.
ENV_VAR = "AUV_COSIM_JIT"
#: Its values (``auto`` also when unset or empty).
MODES = ("auto", "always", "never")
#: Interpreted seconds that pay for compiling: numba's import and first (cached) calls,
#: measured at 0.37-0.45 s (median of 5 fresh processes; see the module docstring).
AUTO_BUDGET_S = 0.4

#: (module namespace, name, plain function) of every registered kernel, in import order.
_KERNELS: list[tuple[dict[str, Any], str, Callable[..., Any]]] = []
_compiled = False
_lock = threading.Lock()
_clock = time.perf_counter
#: Interpreted time of the entry kernels so far [s] (the whole process).
_spent = 0.0
#: Entry-kernel calls still expected by the run announced with :func:`prepare`.
_horizon = 0
#: Cost of the previous interpreted entry call [s] (a decision needs two slow calls in a
#: row, so one preempted call on a busy machine does not trigger it).
_last_dt = 0.0
#: The first entry call checks the mode (``always`` compiles before running it).
_first_call = True
#: numba could not be imported in ``auto`` mode: stay interpreted without retrying.
_unavailable = False


def mode() -> str:
    """Return the policy ``AUV_COSIM_JIT`` asks for: ``"auto"``, ``"always"`` or ``"never"``.

    Raises
    ------
    ConfigError
        If the variable holds anything else (case and surrounding blanks are ignored).
    """
    raw = os.environ.get(ENV_VAR, "")
    value = raw.strip().lower() or "auto"
    if value not in MODES:
        raise ConfigError(
            f"{ENV_VAR}={raw!r} is not a JIT mode: use always, never or auto (or leave it unset)"
        )
    return value


def _njit(fn: Callable[..., Any], nogil: bool = False) -> Any:
    from numba import njit

    return njit(cache=True, nogil=nogil)(fn)


def kernel(fn: F) -> F:
    """Register ``fn`` as a kernel; return it (compiled already if :func:`compile_kernels` ran)."""
    _KERNELS.append((fn.__globals__, fn.__name__, fn))
    if _compiled:
        return _njit(fn)
    return fn


def entry_kernel(fn: F) -> F:
    """Register ``fn`` as a kernel that Python calls once per controller step.

    Until the kernels are compiled the module holds a timing wrapper of ``fn`` that feeds
    the policy (the module docstring); :func:`compile_kernels` replaces it by the compiled
    dispatcher, so the compiled path carries no policy cost. Kernels must not call an entry
    kernel (its interpreted time would be counted twice).
    """
    plain = kernel(fn)
    if _compiled:
        return plain
    namespace, name = fn.__globals__, fn.__name__

    @functools.wraps(fn)
    def timed(*args: Any) -> Any:
        global _spent, _horizon, _last_dt
        # compiled meanwhile (a caller holding this wrapper), or compiled now under "always"
        if _compiled or (_first_call and _first_use()):
            return namespace[name](*args)
        t = _clock()
        result = fn(*args)
        dt = _clock() - t
        _spent += dt
        if _horizon > 0:
            _horizon -= 1
        # compile when the time already spent, or the run's remaining steps at the cost of
        # the last two calls, reach the start-up of the compiled kernels
        if _spent >= AUTO_BUDGET_S or _horizon * min(dt, _last_dt) >= AUTO_BUDGET_S:
            _auto_compile()
        _last_dt = dt
        return result

    return timed  # type: ignore[return-value]


def _first_use() -> bool:
    """Check the mode at the first entry call; compile now under ``always``."""
    global _first_call
    m = mode()
    _first_call = False
    if m == "always":
        compile_kernels()
        return True
    return False


def _auto_compile() -> None:
    """Compile because the policy says so, unless ``never`` forbids it or numba is missing."""
    global _unavailable
    if _unavailable or mode() == "never":
        return
    try:
        compile_kernels()
    except ImportError:
        _unavailable = True


def prepare(n_steps: int) -> None:
    """Announce a run of ``n_steps`` controller steps (a master calls it before the run).

    Under ``auto`` the kernels are compiled during the run's first steps if its remaining
    steps, at the measured cost per interpreted step, would take longer than
    :data:`AUTO_BUDGET_S`; a short run stays interpreted. ``prepare(0)`` withdraws an
    announcement. Under ``always`` it compiles now, under ``never`` it does nothing.

    Raises
    ------
    ConfigError
        If ``AUV_COSIM_JIT`` holds an unknown value, or ``n_steps`` is not an integer >= 0.
    """
    global _horizon, _last_dt
    try:
        n = operator.index(n_steps)
    except TypeError:
        n = -1
    if isinstance(n_steps, bool) or n < 0:
        raise ConfigError(f"n_steps must be an integer >= 0, got {n_steps!r}")
    if mode() == "always":
        compile_kernels()
    _horizon = n
    _last_dt = 0.0


def compile_kernels() -> bool:
    """Import numba and replace every registered kernel by its compiled dispatcher (once).

    The machine code comes from numba's cache (``__pycache__`` next to each module) when it
    is there; otherwise each kernel is compiled at its first call (a few seconds, once per
    installation). Returns whether the kernels are compiled: ``False`` under
    ``AUV_COSIM_JIT=never``, which this function obeys too.

    Raises
    ------
    ConfigError
        If ``AUV_COSIM_JIT`` holds an unknown value.
    ImportError
        If numba cannot be imported.
    """
    global _compiled
    m = mode()
    if _compiled:
        return True
    if m == "never":
        return False
    with _lock:
        if not _compiled:
            try:
                compiled = [(namespace, name, _njit(fn)) for namespace, name, fn in _KERNELS]
            except ImportError as exc:
                raise ImportError(
                    f"compiling the controllers' kernels needs numba ({exc}); install it, or "
                    f"set {ENV_VAR}=never to run them interpreted"
                ) from exc
            for namespace, name, dispatcher in compiled:
                namespace[name] = dispatcher
            _compiled = True
    return True


def is_compiled() -> bool:
    """Return whether the kernels are compiled (:func:`compile_kernels` has run)."""
    return _compiled


def interpreted_seconds() -> float:
    """Return the time the entry kernels have run interpreted in this process [s]."""
    return _spent


#: The compiled copies :func:`bind` made in this process, by template and bound kernels.
_BOUND: dict[tuple[Any, ...], Any] = {}


def _kernel_tag(dispatcher: Any) -> str:
    """Return a cache name for a compiled kernel: its module, name and a source digest."""
    fn = dispatcher.py_func
    try:
        source = Path(inspect.getsourcefile(fn) or "").read_bytes()
    except (OSError, TypeError):  # no source file (defined interactively)
        source = fn.__code__.co_code
    digest = hashlib.sha256(source).hexdigest()[:10]
    name = f"{fn.__module__}.{fn.__qualname__}"
    return "".join(c if c.isalnum() else "_" for c in name) + "_" + digest


def bind(template: Callable[..., Any], /, *, release_gil: bool = False, **kernels: Any) -> Any:
    """Return a compiled copy of ``template`` in which the global names ``kernels`` are bound.

    ``template`` is a plain function in numba's nopython subset that calls kernels it does
    not define (``controller_step(...)``); each keyword names one and gives its compiled
    dispatcher (a kernel of :func:`kernel`, or any ``numba.njit`` function). The copy is
    compiled like every kernel (``numba.njit(cache=True)``), once per process and
    combination.

    Why a copy: numba can pass a compiled function as an argument, but it specializes on
    the function object's identity, which its on-disk cache cannot key, so that
    specialization compiles again in every process (seconds); a first-class function type
    instead costs 20-50 us per call to unbox the argument (measured with numba 0.68). The
    copy's name carries each bound kernel's module, name and a digest of its source file,
    so it has its own cache entry, and a changed kernel gets a new one.

    With ``release_gil`` the copy runs without Python's GIL (``nogil``): for a template
    that runs for milliseconds per call, so that the process's other threads (a recorder's
    chunk writer, a Dask worker's event loop) run Python meanwhile instead of waiting for
    the call to return. The template must touch no Python object.

    Raises
    ------
    RuntimeError
        If the kernels are not compiled (:func:`compile_kernels`).
    TypeError
        If a bound kernel is not a compiled numba function.
    """
    if not _compiled:
        raise RuntimeError("bind needs the compiled kernels (compile_kernels())")
    for name, k in kernels.items():
        if not hasattr(k, "py_func"):
            raise TypeError(f"{name}: a compiled numba function is needed, got {k!r}")
    key = (template, release_gil, *sorted(kernels.items(), key=lambda item: item[0]))
    with _lock:
        bound = _BOUND.get(key)
        if bound is None:
            namespace = dict(template.__globals__)
            namespace.update(kernels)
            copy = types.FunctionType(template.__code__, namespace, template.__name__,
                                      template.__defaults__, template.__closure__)
            tags = "__".join(_kernel_tag(kernels[n]) for n in sorted(kernels))
            # numba's on-disk cache keys a function by its name and signature, not by its
            # flags: the GIL-releasing copy needs a name of its own
            copy.__qualname__ = (f"{template.__qualname__}__{tags}"
                                 + ("__nogil" if release_gil else ""))
            copy.__module__ = template.__module__
            copy.__doc__ = template.__doc__
            bound = _BOUND[key] = _njit(copy, nogil=release_gil)
    return bound
