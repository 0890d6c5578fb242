"""Compiled hot kernels (numba), switchable: ``VSRUN_JIT=0`` runs the numpy references instead.

A kernel is a small function written in plain Python loops beside the numpy function it replaces (its
reference). :func:`kernel` pairs the two and returns the one function callers call:

    def joint_bounds_numpy(q, ..., lb, ub): ...          # the reference, any arrays

    @jit.kernel("void(float64[::1], ...)", reference=joint_bounds_numpy)
    def joint_bounds(q, ..., lb, ub): ...                 # the loops; callers call joint_bounds

``joint_bounds`` then runs the compiled kernel, or the reference when none of the kernel's signatures takes
the arguments (another dtype, a non-contiguous or read-only array where the signature wants a C-contiguous
writable one, a list): numba's dispatcher raises :class:`Mismatch` before running anything, and this is the
one place that catches it. With ``VSRUN_JIT=0`` (and inside :func:`disabled`) it is the reference itself.
The compiled function is ``joint_bounds.kernel``, the plain loops ``joint_bounds.py_func``: the kernel
equality tests compare those with the reference. The check is numba's own type dispatch, which every call
pays anyway (a ``try`` is free in Python 3.11). An error raised inside a kernel keeps its own type (a
TypeError included) and is never taken for a mismatch. Shapes are not part of a signature: a caller whose
arrays may have the wrong shape still checks them (kernels do not check bounds).

Kernels compile eagerly for the given signatures with ``cache=True`` on their first call, so a process
loads the machine code from the on-disk cache instead of compiling it. With explicit signatures numba
disables further compilation: a call with other argument types never compiles inside a sweep worker.
Every module of the package that defines a kernel is found by :func:`kernel_modules` (no list to keep);
``make install`` runs ``python -m vsrun.jit --warm``, which imports them and fills the cache once.

The cache lives where numba can write it: ``NUMBA_CACHE_DIR`` if set, else numba's default beside the
sources when the package directory is writable (a checkout), else ``$XDG_CACHE_HOME/vsrun/numba``
(``~/.cache/vsrun/numba``), which is what an installed wheel in a read-only site-packages uses.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

__all__ = ["ENABLED", "Mismatch", "cache_dir", "disabled", "helper", "kernel", "kernel_modules", "kernel_of", "kernels",
           "mismatches", "plain", "warm"]

F = TypeVar("F", bound=Callable[..., Any])

ENABLED: bool = os.environ.get("VSRUN_JIT", "1").strip().lower() not in ("0", "false", "no", "off")

_KERNELS: list[Any] = []


class Mismatch(TypeError):
    """A kernel was called with arguments that none of its signatures takes: raised by numba's dispatcher
    before the call (so nothing was written), never from inside a kernel. The pair of :func:`kernel` then
    runs the reference.

    It is not cheap: before giving up, numba's dispatcher searches the signatures for conversions of the
    arguments' types (numba's message is built only when the exception is printed). So a call site must
    not mismatch at every step: :func:`mismatches` counts them per kernel, and tests/test_jit.py runs the
    case studies with none."""

    def __init__(self, dispatcher: Any, args: tuple[Any, ...]) -> None:
        super().__init__(dispatcher.py_func.__qualname__)
        self.dispatcher, self.args_given = dispatcher, args

    def __str__(self) -> str:
        try:
            type(self.dispatcher)._explain_matching_error(self.dispatcher, *self.args_given)
        except TypeError as e:  # numba's "No matching definition for argument type(s) ..."
            return f"{self.dispatcher.py_func.__qualname__}: {e}"
        return self.dispatcher.py_func.__qualname__


_MISMATCHES: dict[str, int] = {}


def _raise_mismatch(dispatcher: Any) -> Callable[..., None]:
    """The dispatcher's hook for "no signature matches" (numba's C dispatcher calls
    ``_explain_matching_error`` only then, and only when compilation is disabled, as explicit signatures
    do): raise :class:`Mismatch` instead of numba's TypeError. Were the hook ever renamed, numba's plain
    TypeError would propagate: loud, not wrong."""
    name = dispatcher.py_func.__qualname__

    def mismatch(*args: Any, **kws: Any) -> None:
        _MISMATCHES[name] = _MISMATCHES.get(name, 0) + 1
        raise Mismatch(dispatcher, args)

    return mismatch


def mismatches(reset: bool = False) -> dict[str, int]:
    """How many calls of each kernel raised :class:`Mismatch` in this process (since the last reset)."""
    counts = dict(_MISMATCHES)
    if reset:
        _MISMATCHES.clear()
    return counts


def cache_dir() -> Path | None:
    """The directory numba's cache goes to when the package directory is not writable (else None:
    numba's default ``__pycache__`` beside the sources)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    if os.access(Path(__file__).parent, os.W_OK):
        return None
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "vsrun" / "numba"


def _numba():
    """numba, imported once the cache directory is decided (numba reads NUMBA_CACHE_DIR at import)."""
    path = cache_dir()
    if path is not None and "numba" not in sys.modules:
        os.environ["NUMBA_CACHE_DIR"] = str(path)
    import numba

    if path is not None:
        numba.config.CACHE_DIR = str(path)
    return numba


class _Helper:
    """A function kernels call: plain Python until a kernel of its module loads, which compiles it."""

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.py_func = fn
        self.dispatcher: Any = None

    def __call__(self, *args: Any) -> Any:
        return self.py_func(*args)

    def compiled(self) -> Any:
        if self.dispatcher is None:
            self.dispatcher = _numba().njit(cache=True, nogil=True, error_model="numpy")(self.py_func)
        return self.dispatcher


class _Kernel:
    """Stands in for a kernel until its first call (or :func:`warm`), which loads it from the cache
    (compiling it when the cache lacks it). Importing vsrun thus never imports numba; only a process that
    runs a kernel pays numba's start-up. ``active`` is what its callers run: this stand-in, then the compiled
    dispatcher, None inside :func:`disabled`. A kernel without a reference is also its module's global of
    the same name, rebound to the dispatcher once loaded (or None) so that its callers reach it directly."""

    def __init__(self, fn: Callable[..., Any], signatures: tuple[str, ...], bind: bool = True) -> None:
        self.py_func = fn
        self.signatures = signatures
        self.bind = bind
        self.dispatcher: Any = None
        self.active: Any = self

    def __call__(self, *args: Any) -> Any:
        return self.load()(*args)

    def load(self) -> Any:
        if self.dispatcher is None:
            module = vars(sys.modules[self.py_func.__module__])
            for name, value in list(module.items()):  # the helpers it calls, compiled first
                if isinstance(value, _Helper):
                    module[name] = value.compiled()
            self.dispatcher = _numba().njit(list(self.signatures), cache=True, nogil=True,
                                            error_model="numpy")(self.py_func)
            self.dispatcher._explain_matching_error = _raise_mismatch(self.dispatcher)
            self.active = self.dispatcher
            if self.bind:
                module[self.py_func.__name__] = self.dispatcher
        return self.dispatcher

    def set_active(self, value: Any) -> None:
        self.active = value
        if self.bind:
            vars(sys.modules[self.py_func.__module__])[self.py_func.__name__] = value


def _paired(k: _Kernel, reference: Callable[..., Any]) -> Callable[..., Any]:
    """The function callers call: ``k`` when it takes the arguments, else ``reference`` (the one policy)."""

    def call(*args: Any) -> Any:
        fn = k.active
        if fn is not None:
            try:
                return fn(*args)
            except Mismatch:  # not the arrays the signature takes: the reference takes any
                pass
        return reference(*args)

    call.__name__, call.__qualname__, call.__doc__ = k.py_func.__name__, k.py_func.__qualname__, k.py_func.__doc__
    call.__module__ = k.py_func.__module__
    call.kernel, call.py_func, call.reference = k, k.py_func, reference  # type: ignore[attr-defined]
    return call


def kernel(*signatures: str, reference: Callable[..., Any] | None = None) -> Callable[[F], Any]:
    """Compile the decorated loops for ``signatures`` (cached, on first use).

    With ``reference`` (the numpy function of the same arguments): the function callers call, which runs
    the kernel or, on :class:`Mismatch`, the reference; the reference itself when ``VSRUN_JIT=0``.
    Without: the kernel alone (None when ``VSRUN_JIT=0``), for a caller that picks between the kernel and
    its reference itself. The plain loops are ``.py_func`` either way."""

    def wrap(fn: F) -> Any:
        if not ENABLED:
            return reference
        k = _Kernel(fn, signatures, bind=reference is None)
        _KERNELS.append(k)
        return k if reference is None else _paired(k, reference)

    return wrap


def kernel_of(fn: Callable[..., Any]) -> Any:
    """The kernel of a function :func:`kernel` paired with its reference (it loads on first call); None
    when the kernels are off (``VSRUN_JIT=0``: ``fn`` is the reference itself, or inside :func:`disabled`)."""
    k = getattr(fn, "kernel", None)
    return None if k is None or k.active is None else k


def helper(fn: F) -> F:
    """Mark a function that kernels of the same module call (compiled when they load)."""
    return _Helper(fn) if ENABLED else fn  # type: ignore[return-value]


def plain(*arrays: object) -> bool:
    """True when every argument is a C-contiguous float64 ndarray: for checking once a buffer that a caller
    hands over for kernels to write into (:func:`vsrun.robot.model.copy_target`). Whether a kernel takes
    the arguments of a call is :class:`Mismatch`'s business, not this test's."""
    for a in arrays:
        if type(a) is not np.ndarray or a.dtype != np.float64 or not a.flags.c_contiguous:
            return False
    return True


def kernel_modules() -> list[str]:
    """The modules of the package that define a kernel: those whose source holds a ``jit.kernel(``
    decorator (so a new kernel module needs no list to be added to)."""
    root = Path(__file__).parent
    names = []
    for path in sorted(root.rglob("*.py")):
        if path != Path(__file__) and "@jit.kernel(" in path.read_text(encoding="utf-8"):
            parts = path.relative_to(root.parent).with_suffix("").parts
            names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def _import_kernel_modules() -> None:
    import importlib

    for name in kernel_modules():
        importlib.import_module(name)


@contextmanager
def disabled() -> Iterator[None]:
    """Within the block every kernel is off, so each call takes its numpy reference: the VSRUN_JIT=0 path in
    this process (the golden test of the case studies runs there)."""
    _import_kernel_modules()  # kernels defined inside the block would otherwise stay on
    saved = [(k, k.active) for k in _KERNELS]
    for k, _ in saved:
        k.set_active(None)
    try:
        yield
    finally:
        for k, active in saved:
            k.set_active(active)


def kernels() -> list[Any]:
    """Every kernel defined in this process so far (loaded or not)."""
    return list(_KERNELS)


def warm() -> dict[str, Any]:
    """Import every kernel module (compiling into the cache what is not there yet); timings and the cache
    hits and misses of each kernel (a miss is a compilation)."""
    import time

    t0 = time.perf_counter()
    _import_kernel_modules()
    loaded = [k.load() for k in _KERNELS]
    elapsed = time.perf_counter() - t0
    stats = {d.py_func.__qualname__: {"hits": sum(d.stats.cache_hits.values()),
                                      "misses": sum(d.stats.cache_misses.values())} for d in loaded}
    return {"enabled": ENABLED, "seconds": elapsed, "cache_dir": str(cache_dir() or "beside the sources"),
            "kernels": stats}


def _main(argv: list[str]) -> int:
    if argv != ["--warm"]:
        print("usage: python -m vsrun.jit --warm", file=sys.stderr)
        return 2
    report = warm()
    if not report["enabled"]:
        print("vsrun.jit: VSRUN_JIT=0, nothing to compile")
        return 0
    misses = sum(k["misses"] for k in report["kernels"].values())
    print(f"vsrun.jit: {len(report['kernels'])} kernels ready in {report['seconds']:.2f} s "
          f"({misses} compiled, cache {report['cache_dir']})")
    return 0


if __name__ == "__main__":
    # the kernel modules register with the importable vsrun.jit, not with this __main__ copy
    from vsrun.jit import _main as main

    raise SystemExit(main(sys.argv[1:]))
