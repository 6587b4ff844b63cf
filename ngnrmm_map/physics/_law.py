"""A physical law written once, for one cell, and used by every caller.

:class:`Law` wraps a scalar Python function: ``law.scalar`` is its numba-compiled form, which the
model kernels call per cell; calling the law itself broadcasts it over numpy arrays (a numba ufunc
compiled from the same function on first use), which is what the table tools, the identification
code and the tests use. So a law has one source: the kernels and the array callers cannot drift.

The compilation flags are those of every kernel: ``nogil`` (dask's threads run kernels in
parallel), ``cache`` (compiled once per install), ``error_model="numpy"`` (a division by zero
gives inf/NaN, as in numpy, instead of raising).
"""

from __future__ import annotations

import functools
import hashlib
import types
from pathlib import Path
from typing import Any

from numba import njit, vectorize

#: the packages whose compiled code numba caches (their sources are hashed together)
_KERNEL_PACKAGES = ("physics", "models", "soil", "routes")


def _refresh_cache() -> None:
    """Drop numba's cached kernels when any kernel source changed since they were compiled.

    numba keys a cached function by its own file's timestamp only, so a kernel that calls a
    changed function in another module would load stale machine code (wrong results, silently).
    One stamp of all kernel sources, kept beside the package's caches (or in NUMBA_CACHE_DIR),
    catches every such change.
    A folder that cannot be written (an installed, read-only package) is left alone: numba then
    caches elsewhere or not at all.
    """
    from numba.core import config as numba_config

    root = Path(__file__).resolve().parents[1]
    files = sorted(f for pkg in _KERNEL_PACKAGES for f in (root / pkg).rglob("*.py"))
    digest = hashlib.sha256(b"".join(f.read_bytes() for f in files)).hexdigest()
    # numba caches beside the sources, or under NUMBA_CACHE_DIR in folders named after them
    custom = getattr(numba_config, "CACHE_DIR", "") or ""
    where = Path(custom) if custom else root
    stamp = (where if custom else root / "__pycache__") / "ngnrmm_map-kernels.sha256"
    try:
        if stamp.is_file() and stamp.read_text() == digest:
            return
        if custom:
            # numba's folders there are <package folder name>_<hash of its path>
            stale = (f for f in where.rglob("*.nb[ic]") if f.parent.name.rsplit("_", 1)[0] in _KERNEL_PACKAGES)
        else:
            stale = (f for pkg in _KERNEL_PACKAGES for f in (root / pkg).rglob("__pycache__/*.nb[ic]"))
        for f in stale:
            f.unlink(missing_ok=True)
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        pass


_refresh_cache()

#: numba options of every compiled law and kernel
JIT: dict[str, Any] = dict(nogil=True, cache=True, error_model="numpy")

#: ``njit`` with the project's options (for kernels and solver helpers that are not laws)
jit = njit(**JIT)
#: ``jit`` for a small function that a SIMD loop calls: numba inlines its body where it is called
#: (LLVM inlines a compiled callee only after the loop vectoriser has run, so a loop calling a
#: function that itself calls functions would stay scalar)
jit_inline = njit(**JIT, inline="always")


class Law:
    """A scalar law: ``law.scalar(...)`` compiled for kernels, ``law(...)`` over arrays."""

    __name__: str

    def __init__(self, fn):
        functools.update_wrapper(self, fn)
        self.scalar = njit(**JIT)(fn)
        self._ufunc = None

    def __call__(self, *args):
        if self._ufunc is None:
            # the ufunc is compiled from a copy of the function under its own qualified name:
            # numba files cached code by qualified name and line, and the ufunc's kernels under the
            # scalar's name would overwrite the scalar's cache index (a crash on the next load)
            fn = self.__wrapped__
            twin = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__)
            twin.__qualname__ = fn.__qualname__ + "__ufunc"
            self._ufunc = vectorize(nopython=True, cache=True)(twin)
        return self._ufunc(*args)

    def __repr__(self) -> str:
        return f"<law {self.__module__}.{self.__name__}>"
