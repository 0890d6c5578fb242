"""Compiled hot kernels (numba), switchable: ``VSRUN_JIT=0`` runs the numpy references instead.

A kernel is a small function written in plain Python loops beside the numpy function it replaces (its
reference); :func:`kernel` compiles it eagerly for the given signatures with ``cache=True``, so a process
loads the machine code from the on-disk cache instead of compiling it. With explicit signatures numba
disables further compilation: a call with other argument types fails loudly instead of compiling inside
a sweep worker. ``make install`` runs ``python -m vsrun.jit --warm``, which fills the cache once.

The cache lives where numba can write it: ``NUMBA_CACHE_DIR`` if set, else numba's default beside the
sources when the package directory is writable (a checkout), else ``$XDG_CACHE_HOME/vsrun/numba``
(``~/.cache/vsrun/numba``), which is what an installed wheel in a read-only site-packages uses.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

__all__ = ["ENABLED", "KERNEL_MODULES", "cache_dir", "helper", "kernel", "kernels", "plain", "warm"]

F = TypeVar("F", bound=Callable[..., Any])

ENABLED: bool = os.environ.get("VSRUN_JIT", "1").strip().lower() not in ("0", "false", "no", "off")

# Modules defining kernels: importing them compiles (or loads from the cache) every kernel.
KERNEL_MODULES = ("vsrun.vision.camera", "vsrun.vision.features", "vsrun.control.pinv", "vsrun.sim.world")

_KERNELS: list[Any] = []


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


def kernel(*signatures: str) -> Callable[[F], F | None]:
    """Compile the decorated function for ``signatures`` (cached); None when ``VSRUN_JIT=0``, so the
    caller picks its numpy reference. The plain function stays available as ``.py_func``."""

    def wrap(fn: F) -> F | None:
        if not ENABLED:
            return None
        numba = _numba()
        compiled = numba.njit(list(signatures), cache=True, nogil=True, error_model="numpy")(fn)
        _KERNELS.append(compiled)
        return compiled

    return wrap


def helper(fn: F) -> F:
    """A function a kernel calls (compiled into it, lazily); the plain function when ``VSRUN_JIT=0``."""
    if not ENABLED:
        return fn
    return _numba().njit(cache=True, nogil=True, error_model="numpy")(fn)


def plain(*arrays: object) -> bool:
    """True when every argument is a C-contiguous float64 ndarray: what the kernels' signatures take.
    Callers send anything else down the numpy path."""
    for a in arrays:
        if type(a) is not np.ndarray or a.dtype != np.float64 or not a.flags.c_contiguous:
            return False
    return True


def kernels() -> list[Any]:
    """Every kernel compiled (or loaded) in this process so far."""
    return list(_KERNELS)


def warm() -> dict[str, Any]:
    """Import every kernel module (compiling into the cache what is not there yet); timings and the cache
    hits and misses of each kernel (a miss is a compilation)."""
    import importlib
    import time

    t0 = time.perf_counter()
    for name in KERNEL_MODULES:
        importlib.import_module(name)
    elapsed = time.perf_counter() - t0
    stats = {k.py_func.__qualname__: {"hits": sum(k.stats.cache_hits.values()),
                                      "misses": sum(k.stats.cache_misses.values())} for k in _KERNELS}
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
