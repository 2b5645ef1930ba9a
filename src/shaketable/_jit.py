"""The numba configurations of the package's compiled kernels.

``error_model="numpy"`` lets divisions compile without Python's
zero-division checks (IEEE inf/nan instead of an exception): about ten times
faster in the plant right-hand sides, whose divisors are validated positive
parameters. ``cache=True`` keeps compiled code between runs. :data:`jit_inline`
is for the small scalar laws called in the innermost loops (inlined into
their callers); :data:`jit` for everything else, whose inlining would
multiply the compile time.

Numba caches next to the package (``__pycache__``), in ``NUMBA_CACHE_DIR``
or in the user's cache folder. When none of them is writable (an installed
package, a read-only home), the cache goes to a folder of the system's
temporary directory, and if even that fails compiled code is not cached;
either way one notice line on stderr says so (:func:`_cache_enabled`).
Numba keys a cached function on its own source file, but the closed loops
inline code from other files (:mod:`shaketable.hydraulics`,
:mod:`shaketable.plants.kernel`, ...): after an edit of one of those alone, a
stale loop would load. So when any of the package's compiled modules has
changed since the package's ``__pycache__`` caches were written, they are
deleted first (:func:`_purge_stale_cache`; a cache elsewhere is left as it is).

With ``SHAKETABLE_INTERPRETED`` set (to anything but ``""`` or ``"0"``)
before the package is imported, :data:`jit` and :data:`jit_inline` leave the
functions as they are and numba is not imported: for a process that
evaluates the model only a few times, where loading numba and its compiled
code costs more than interpreting. ``shaketable params`` runs so
(:mod:`shaketable.cli`): its rest state and Jacobian are a few dozen calls.
:func:`python` gives a decorated function's plain Python version either way.
"""

import hashlib
import os
import sys
import tempfile
from pathlib import Path

#: Whether the kernels run as plain Python (module docstring).
INTERPRETED = os.environ.get("SHAKETABLE_INTERPRETED", "") not in ("", "0")


def python(fn):
    """The plain Python version of a function decorated by :data:`jit` or :data:`jit_inline`."""
    return getattr(fn, "py_func", fn)


def _probe() -> None:
    """A plain function numba is asked to find a cache folder for."""


def _can_cache() -> bool:
    from numba.core.caching import FunctionCache

    try:
        FunctionCache(_probe)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return False
    return True


def _cache_enabled() -> bool:
    """Whether compiled code can be cached, moving the cache to a writable folder if need be."""
    from numba import config

    if _can_cache():
        return True
    unwritable = config.CACHE_DIR or "the package's __pycache__ and the user cache folder"
    config.CACHE_DIR = os.path.join(tempfile.gettempdir(), f"shaketable-numba-{os.getuid()}")
    if _can_cache():
        print(f"shaketable: notice: cannot write numba's cache in {unwritable}; caching in {config.CACHE_DIR}",
              file=sys.stderr)
        return True
    print(f"shaketable: notice: cannot write numba's cache in {unwritable} nor {config.CACHE_DIR}; "
          "compiled code is not cached (each run compiles again)", file=sys.stderr)
    return False


#: The file in the package's ``__pycache__`` that records which compiled sources its caches were written from.
SOURCES_STAMP = "shaketable-numba-sources.txt"


def _purge_stale_cache(root: Path = Path(__file__).parent) -> None:
    """Delete the package's cached compiled code (``__pycache__/*.nbi, *.nbc`` under ``root``) when a module of it
    that numba compiles (its source has ``@jit``) changed, was added or removed since they were written."""
    sources = []
    for path in sorted(root.rglob("*.py")):
        try:
            if "@jit" in path.read_text(encoding="utf-8"):
                st = path.stat()
                sources.append(f"{path.relative_to(root)} {st.st_mtime_ns} {st.st_size}")
        except (OSError, UnicodeDecodeError):
            continue
    stamp = hashlib.sha256("\n".join(sources).encode()).hexdigest()
    marker = root / "__pycache__" / SOURCES_STAMP
    try:
        if marker.read_text(encoding="ascii") == stamp:
            return
    except OSError:
        pass
    try:
        for cached in [*root.rglob("__pycache__/*.nbi"), *root.rglob("__pycache__/*.nbc")]:
            cached.unlink(missing_ok=True)
        marker.parent.mkdir(exist_ok=True)
        marker.write_text(stamp, encoding="ascii")
    except OSError:  # a read-only install: its sources do not change, and its caches are elsewhere
        pass


if INTERPRETED:
    def jit(fn):
        """Interpreted (module docstring): ``fn`` as it is."""
        return fn

    jit_inline = jit
else:
    from numba import njit

    _purge_stale_cache()
    _CACHE = _cache_enabled()
    jit = njit(cache=_CACHE, error_model="numpy")
    jit_inline = njit(cache=_CACHE, error_model="numpy", inline="always")


_NEVER_CALLED: list = []  # the function of native_step(0), made once and kept alive


def native_step(address: int = 0):
    """A C function ``double f(void *state, const double *y, const double *r)`` at ``address``, as the compiled
    kernels call it (numba's first-class function type: one compiled loop for every such function), or, interpreted,
    as ctypes calls it. ``address`` 0 (the default) stands for a loop without one: a function that returns NaN,
    never called."""
    import ctypes

    kind = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_size_t, ctypes.c_size_t, ctypes.c_size_t)
    if not address:
        if not _NEVER_CALLED:
            _NEVER_CALLED.append(kind(lambda s, y, r: float("nan")))
        address = int(ctypes.cast(_NEVER_CALLED[0], ctypes.c_void_p).value or 0)
    if INTERPRETED:
        return kind(address)
    from numba import types

    signature = types.float64(types.uintp, types.uintp, types.uintp)

    class _Address(types.WrapperAddressProtocol):
        def __wrapper_address__(self):
            return address

        def signature(self):
            return signature

    return _Address()
