"""Compiled hot kernels (numba), switchable: ``VSRUN_JIT=0`` runs the numpy references instead.

A kernel is a small function written in plain Python loops beside the numpy function it replaces (its
reference, of the same arguments and results). :func:`kernel` pairs the two and returns the one function
callers call:

    def joint_bounds_numpy(q, ..., lb, ub): ...          # the reference, any arrays

    @jit.kernel("void(float64[::1], ...)", reference=joint_bounds_numpy)
    def joint_bounds(q, ..., lb, ub): ...                 # the loops; callers call joint_bounds

``joint_bounds`` then runs the compiled kernel, or the reference when none of the kernel's signatures takes
the arguments (another dtype, a non-contiguous or read-only array where the signature wants a C-contiguous
writable one, a list): numba's dispatcher refuses them before running anything, with a TypeError that
:func:`kernel`'s function, the one place that does, tells from an error of the kernel's own code by
checking the arguments against the signatures (only then, off the fast path) and turns into
:class:`Mismatch`. No module writes that ``try`` itself. With ``VSRUN_JIT=0`` (and inside :func:`disabled`)
the function is the reference itself. A reference that needs an object the kernel cannot take (the Pinocchio
model whose calls the kernel replaces) gets it as a first argument (``context=True``). The compiled function
is ``joint_bounds.kernel``, the plain loops ``joint_bounds.py_func``. Every call of a kernel costs numba's
own type dispatch and one Python call; a ``try`` is free in Python 3.11. A call site whose arguments keep
their types (buffers allocated once) saves the Python call: ``jit.bind(joint_bounds)`` at construction, then
``.call(...)`` every step runs what the first call ran, numba's dispatcher itself or the reference
(:class:`Bound`). Shapes are not part of a signature: a caller whose arrays may have the wrong shape still
checks them (kernels do not check bounds).
A kernel may decline a call by returning False or an empty array (a case its loops leave to numpy or to
another solver); its caller then takes that path.

The kernel equality tests iterate the registry (:func:`kernels`): inside :func:`checking` every call also
runs the reference on copies of its arguments and compares the two, so the case studies compare every
kernel at its real call sites.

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
from functools import partial
from pathlib import Path
from typing import Any, TypeVar
from weakref import WeakSet

import numpy as np

__all__ = ["CHECK_ATOL", "CHECK_RTOL", "ENABLED", "Bound", "Mismatch", "bind", "cache_dir", "checking", "disabled",
           "helper", "kernel", "kernel_modules", "kernel_of", "kernels", "mismatches", "plain", "warm"]

F = TypeVar("F", bound=Callable[..., Any])

ENABLED: bool = os.environ.get("VSRUN_JIT", "1").strip().lower() not in ("0", "false", "no", "off")

_KERNELS: list[Any] = []


class Mismatch(TypeError):
    """A kernel was called with arguments that none of its signatures takes: numba's dispatcher refused
    them before the call (so nothing was written), never an error raised from inside a kernel. The function
    of :func:`kernel` then runs the reference; a kernel called by itself (``fn.kernel``) raises this, in one
    line: the kernel's name and numba's "No matching definition for argument type(s) ...".

    It is not cheap: before giving up, numba's dispatcher searches the signatures for conversions of the
    arguments' types. So a call site must not mismatch at every step: :func:`mismatches` counts them per
    kernel, and tests/test_jit.py runs the case studies with none."""

    def __init__(self, name: str, error: TypeError) -> None:
        super().__init__(f"{name}: {error}")  # numba's "No matching definition for argument type(s) ..."


_MISMATCHES: dict[str, int] = {}


def _takes(param: Any, arg: object) -> bool:
    """Whether numba's dispatcher passes ``arg`` for a parameter of type ``param`` without a conversion that
    could fail: an array of its dtype and rank, of its layout (any for ``A``), writable unless the parameter is
    read-only; a scalar of a numeric type for a numeric parameter."""
    numba = _numba()
    if isinstance(param, numba.types.Array):
        return (type(arg) is np.ndarray and arg.ndim == param.ndim
                and numba.from_dtype(arg.dtype) == param.dtype
                and (param.layout == "A" or numba.typeof(arg).layout == param.layout)
                and (arg.flags.writeable or not param.mutable))
    try:
        given = numba.typeof(arg)
    except ValueError:  # not a type numba knows
        return False
    return given == param or (isinstance(param, numba.types.Number) and isinstance(given, numba.types.Number))


def _refused(dispatcher: Any, args: tuple[Any, ...]) -> bool:
    """Whether the TypeError of calling ``dispatcher`` on ``args`` is the dispatcher refusing the arguments
    (none of its signatures takes them) rather than an error raised by the kernel's own code."""
    return not any(len(sig) == len(args) and all(_takes(t, a) for t, a in zip(sig, args, strict=True))
                   for sig in dispatcher.signatures)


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
    runs a kernel pays numba's start-up. ``active`` is what the function of :func:`kernel` runs: this
    stand-in, then the compiled dispatcher, None inside :func:`disabled`. Called itself, it raises
    :class:`Mismatch` for arguments that its signatures do not take."""

    def __init__(self, fn: Callable[..., Any], signatures: tuple[str, ...], reference: Callable[..., Any] | None = None,
                 context: bool = False, scratch: tuple[str, ...] = ()) -> None:
        self.py_func = fn
        self.signatures = signatures
        self.reference = reference
        self.fallback = reference  # what its function runs when ``active`` is None or refuses the arguments
        self.context = context
        names = fn.__code__.co_varnames[: fn.__code__.co_argcount]
        self.scratch = tuple(names.index(name) for name in scratch)  # positions among the kernel's arguments
        self.dispatcher: Any = None
        self.active: Any = self

    def __call__(self, *args: Any) -> Any:
        try:
            return self.load()(*args)
        except TypeError as e:
            mismatch = self.mismatch(e, args)
            if mismatch is None:
                raise
            raise mismatch from None

    def refused(self, error: TypeError, args: tuple[Any, ...]) -> None:
        """Return when ``error`` of a call on ``args`` is the kernel refusing them (counted), else raise it:
        the kernel's own code raised it."""
        if self.mismatch(error, args) is None:
            raise error

    def mismatch(self, error: TypeError, args: tuple[Any, ...]) -> Mismatch | None:
        """``error`` of a call on ``args`` as a :class:`Mismatch` (counted), or None when the kernel's own
        code raised it."""
        if isinstance(error, Mismatch):
            return error
        if not _refused(self.dispatcher, args):
            return None
        name = self.py_func.__qualname__
        _MISMATCHES[name] = _MISMATCHES.get(name, 0) + 1
        return Mismatch(name, error)

    def load(self) -> Any:
        if self.dispatcher is None:
            module = vars(sys.modules[self.py_func.__module__])
            for name, value in list(module.items()):  # the helpers it calls, compiled first
                if isinstance(value, _Helper):
                    module[name] = value.compiled()
            self.dispatcher = _numba().njit(list(self.signatures), cache=True, nogil=True,
                                            error_model="numpy")(self.py_func)
            self.active = self.dispatcher
        return self.dispatcher


def _paired(k: _Kernel) -> Callable[..., Any]:
    """The function callers call: ``k`` when it takes the arguments, else ``k.fallback``, the reference (the one
    policy). Only the kernel's own argument check is on the way: no per-call test of a mode."""
    if k.context:
        def call(context: Any, *args: Any) -> Any:
            if (fn := k.active) is not None:
                try:
                    return fn(*args)
                except TypeError as e:
                    k.refused(e, args)
            return k.fallback(context, *args)  # not the arrays the signature takes: the reference takes any
    else:
        def call(*args: Any) -> Any:
            if (fn := k.active) is not None:
                try:
                    return fn(*args)
                except TypeError as e:
                    k.refused(e, args)
            return k.fallback(*args)  # not the arrays the signature takes: the reference takes any

    call.__name__, call.__qualname__, call.__doc__ = k.py_func.__name__, k.py_func.__qualname__, k.py_func.__doc__
    call.__module__ = k.py_func.__module__
    call.kernel, call.py_func, call.reference = k, k.py_func, k.reference  # type: ignore[attr-defined]
    return call


class Bound:
    """One call site of a kernel whose arguments keep their types from call to call (buffers allocated once,
    the same scalars): its first call goes through the function of :func:`kernel`, and ``call`` is from then on
    what that ran, the compiled dispatcher itself or the reference, without a Python frame of vsrun's between.
    Arguments of other types after the first call are numba's TypeError, not the reference. :func:`checking`
    and :func:`disabled` make every binding decide again at its next call, so its calls inside either are
    compared or take the reference like those of the function of :func:`kernel`."""

    __slots__ = ("call", "fn", "context", "__weakref__")

    def __init__(self, fn: Callable[..., Any], context: Any = None) -> None:
        self.fn, self.context = fn, context
        self.call: Callable[..., Any] = self._first

    def _first(self, *args: Any) -> Any:
        result = self.fn(*args) if self.context is None else self.fn(self.context, *args)
        k = getattr(self.fn, "kernel", None)  # None: VSRUN_JIT=0, ``fn`` is the reference
        if k is not None and k.active is not None and not _refused(k.dispatcher, args):
            self.call = k.dispatcher  # what ran: the kernel took the arguments
        else:
            fallback = self.fn if k is None else k.fallback
            self.call = fallback if self.context is None else partial(fallback, self.context)
        return result

    def __reduce__(self) -> tuple[Any, ...]:
        return bind, (self.fn, self.context)  # a copy decides again (its process may not have loaded the kernel)


_BOUND: WeakSet[Bound] = WeakSet()


def bind(fn: Callable[..., Any], context: Any = None) -> Bound:
    """A :class:`Bound` call site of ``fn`` (the function of :func:`kernel`, or the reference it is when the
    kernels are off), for arguments that keep their types: the caller calls ``.call(*args)``, without the
    ``context`` (given here once, for a kernel of ``context=True``)."""
    bound = Bound(fn, context)
    _BOUND.add(bound)
    return bound


def _rebind() -> None:
    """Every binding decides again at its next call (the mode of the kernels changed)."""
    for bound in _BOUND:
        bound.call = bound._first


def kernel(*signatures: str, reference: Callable[..., Any], context: bool = False,
           scratch: tuple[str, ...] = ()) -> Callable[[F], Any]:
    """Compile the decorated loops for ``signatures`` (cached, on first use) and return the function callers
    call: it runs the kernel or, when the kernel does not take the arguments (:class:`Mismatch`),
    ``reference`` (the numpy function of the same arguments and results); the reference itself when
    ``VSRUN_JIT=0``. With ``context``, callers pass one more argument first, which only the reference takes
    (the object whose library calls the kernel replaces, e.g. a Pinocchio model). ``scratch`` names the
    arguments that are work space, not results (:func:`checking` does not compare them). The plain loops are
    ``.py_func``, the kernel ``.kernel``, the reference ``.reference``."""

    def wrap(fn: F) -> Any:
        if not ENABLED:
            return reference
        k = _Kernel(fn, signatures, reference, context, scratch)
        _KERNELS.append(k)
        return _paired(k)

    return wrap


_CHECKS: dict[str, dict[str, Any]] | None = None  # inside checking(): per kernel, its calls and disagreements
_CHECK_LIMIT = 0  # inside checking(): the calls of each kernel to compare


def _outputs(result: Any, args: tuple[Any, ...], scratch: tuple[int, ...]) -> list[Any]:
    """What a call gives: its result (a tuple unpacked) and every array it was handed but its work space."""
    values = list(result) if isinstance(result, tuple) else [result]
    return values + [a for i, a in enumerate(args) if isinstance(a, np.ndarray) and i not in scratch]


def _same(got: Any, want: Any) -> bool:
    return got is want or (got is not None and want is not None
                           and bool(np.allclose(got, want, rtol=CHECK_RTOL, atol=CHECK_ATOL, equal_nan=True)))


_REFUSED = object()  # what _kernel_call gives for arguments the kernel does not take


def _kernel_call(k: _Kernel, kernel_args: tuple[Any, ...]) -> Any:
    try:
        return k.load()(*kernel_args)
    except TypeError as e:
        if k.mismatch(e, kernel_args) is None:
            raise
        return _REFUSED


def _checked(k: _Kernel, args: tuple[Any, ...]) -> Any:
    """A call inside :func:`checking`: the reference on copies of the arrays, then the kernel on the caller's;
    the two compared (results and written arrays, or the type of the error both raise). Past the first
    ``limit`` calls of a kernel, the kernel alone."""
    kernel_args = args[1:] if k.context else args
    entry = _CHECKS.setdefault(k.py_func.__qualname__, {"calls": 0, "problems": []})  # type: ignore[union-attr]
    if entry["calls"] >= _CHECK_LIMIT:
        got = _kernel_call(k, kernel_args)
        return k.reference(*args) if got is _REFUSED else got  # type: ignore[misc]
    copies = tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args)
    try:
        want, want_error = k.reference(*copies), None  # type: ignore[misc]
    except Exception as e:  # the kernel must raise the same
        want, want_error = None, e
    try:
        got = _kernel_call(k, kernel_args)
    except Exception as e:
        _record(entry, None if type(e) is type(want_error) else f"raised {e!r}, the reference {want_error!r}")
        raise
    if got is _REFUSED:
        return k.reference(*args)  # type: ignore[misc]
    if want_error is not None:
        _record(entry, f"the reference raised {want_error!r}, the kernel did not")
    elif _declined(got) or _declined(want):  # outputs not meaningful: the caller takes another path
        _record(entry, None)
    else:
        ref_args = copies[1:] if k.context else copies
        pairs = zip(_outputs(got, kernel_args, k.scratch), _outputs(want, ref_args, k.scratch), strict=True)
        _record(entry, "; ".join(f"output {i}: {g!r} != {w!r}" for i, (g, w) in enumerate(pairs) if not _same(g, w))
                or None)
    return got


def _declined(result: Any) -> bool:
    """A kernel or reference that returns False or an empty array has declined the call (the caller then
    takes another path: numpy that words the errors, or the general solver)."""
    return result is False or (isinstance(result, np.ndarray) and result.size == 0)


CHECK_RTOL, CHECK_ATOL = 1e-9, 1e-12  # kernels sum in loops where numpy may use pairwise sums or BLAS


def _record(entry: dict[str, Any], problem: str | None) -> None:
    entry["calls"] += 1
    if problem is not None and len(entry["problems"]) < 3:
        entry["problems"].append(problem)


@contextmanager
def checking(limit: int = 1 << 62) -> Iterator[dict[str, dict[str, Any]]]:
    """Within the block the first ``limit`` calls of every kernel also run its reference (on copies of the
    arrays) and compare the two: the yielded dict gives, per kernel called, the ``calls`` compared and the
    first ``problems`` (none when they agree within CHECK_RTOL, CHECK_ATOL). For the kernel equality tests:
    slow, never in production."""
    global _CHECKS, _CHECK_LIMIT
    _import_kernel_modules()
    saved, _CHECKS, _CHECK_LIMIT = (_CHECKS, _CHECK_LIMIT), {}, limit
    modes = [(k, k.active, k.fallback) for k in _KERNELS]
    for k, active, _ in modes:
        if active is not None:  # not inside disabled()
            k.active, k.fallback = None, (lambda *args, k=k: _checked(k, args))
    _rebind()
    try:
        yield _CHECKS
    finally:
        _CHECKS, _CHECK_LIMIT = saved
        for k, active, fallback in modes:
            k.active, k.fallback = active, fallback
        _rebind()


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
    saved = [(k, k.active, k.fallback) for k in _KERNELS]
    for k, _, _ in saved:
        k.active, k.fallback = None, k.reference
    _rebind()
    try:
        yield
    finally:
        for k, active, fallback in saved:
            k.active, k.fallback = active, fallback
        _rebind()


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
