"""The numba configurations of the package's compiled kernels.

``error_model="numpy"`` lets divisions compile without Python's
zero-division checks (IEEE inf/nan instead of an exception): about ten times
faster in the plant right-hand sides, whose divisors are validated positive
parameters. ``cache=True`` keeps compiled code between runs. ``no_cfunc_wrapper=True``: numba compiles no C-callable
wrapper of a function (one that a C caller, or a function passed as a first-class value, would call), which nothing
here calls: its lowering and LLVM's optimizing of it were 0.2 s of the rigid closed loop's first compiling and 0.3 s
of the laminar box's (issue 27).

Three decorators, by how a function is compiled into its compiled callers (issue 27: a first run's compiling):
:data:`jit` compiles it alone and calls it; :data:`jit_llvm_inline` compiles it alone too, once, and LLVM inlines it
(numba's ``forceinline``); :data:`jit_inline` is numba's own inlining, which types and lowers the function again at
every call site (and its callees at each of theirs): the friction laws inlined so at their call sites in the spool's
sub-cycling, and the laminar box's ETDRK4 stages, made about half of the 13 s and 16 s a fresh process took to
compile the rigid and the laminar closed loop (now 8 s each, numba's loading included).
Numba's inlining is kept where LLVM's measured slower or cannot serve: the rows of the valve and the oil, the spool's
sub-cycle and the valve's flow law (a compiled call counts the references of its arrays, which LLVM's inlining
leaves in part: the rigid loop 2-3 % slower), and the functions given another compiled function (the loop's template
and its substeps, given the plant's right-hand side: a function passed to a compiled call is a run-time value,
whose code numba does not cache). No kernel copies an array into a slice (``a[i:j] = b``): numba compiles the shape
check of that copy with its error message (the shapes formatted as text), 2 s of any first run.

Numba caches next to the package (``__pycache__``), in ``NUMBA_CACHE_DIR``
or in the user's cache folder. When none of them is writable (an installed
package, a read-only home), the cache goes to a folder of the system's
temporary directory, and if even that fails compiled code is not cached;
either way one notice line on stderr says so (:func:`_cache_enabled`).
Numba keys a cached function on its own source file, but the closed loops
hold compiled code of other files (:mod:`shaketable.hydraulics`,
:mod:`shaketable.plants.kernel`, ...): after an edit of one of those alone, a
stale loop would load. So when any of the package's compiled modules has
changed since the package's ``__pycache__`` caches were written, they are
deleted first (:func:`_purge_stale_cache`; a cache elsewhere is left as it is).

With ``SHAKETABLE_INTERPRETED`` set (to anything but ``""`` or ``"0"``)
before the package is imported, :data:`jit` and :data:`jit_inline` leave the
functions as they are and numba is not imported: for a process that
evaluates the model only a few times, where loading numba and its compiled
code costs more than interpreting (a process's few Python-level calls, such as
``shaketable params``' rest state and Jacobian, run plain either way: :func:`plain`).
:func:`python` gives a decorated function's plain Python version either way, :func:`plain` that version calling
the plain Python of the compiled functions it calls too (the few calls a process makes from Python: a fresh process
then compiles its closed loop alone).

Compiled, a decorated function is compiled on first use (:class:`_Lazy`), and numba is imported then, not with the
package: a command's ``--help``, or a design, does not load it (issue 27).
"""

import functools
import hashlib
import os
import sys
import tempfile
import threading
from pathlib import Path

#: Whether the kernels run as plain Python (module docstring).
INTERPRETED = os.environ.get("SHAKETABLE_INTERPRETED", "") not in ("", "0")


def python(fn):
    """The plain Python version of a function decorated by :data:`jit` or :data:`jit_inline`."""
    return getattr(fn, "py_func", fn)


class _Plain(threading.local):
    """How many calls of :func:`plain` functions this thread is inside: then every lazy function it calls is plain
    Python too (:meth:`_Lazy.__call__`)."""

    depth = 0


_PLAIN = _Plain()

#: Held while a :class:`_Lazy` makes its dispatcher (and numba is loaded, the first time).
_MAKING = threading.RLock()


@functools.cache
def plain(fn):
    """``fn`` (a :data:`jit` function) run as plain Python, and so every compiled function it calls (their
    ``py_func``): for the few calls a process makes from Python (a plant's rest state, its Jacobian for a design,
    the outputs a run is tared at), which cost less interpreted than numba's compiling of another entry point
    (issue 27: a plant's right-hand side, Jacobian and outputs compiled apart from the closed loop, which holds its
    own copies, were 1.2-1.6 s of a fresh process's compiling for the rigid model, 1.5-3.4 s for the laminar box).
    Without ``fast-math`` numba computes what Python does, operation by operation; the same numbers bit for bit on
    the tested platform (``tests/plants/test_plant.py``)."""
    py = python(fn)
    if py is fn:
        return fn

    @functools.wraps(py)
    def run(*args):
        _PLAIN.depth += 1
        try:
            return py(*args)
        finally:
            _PLAIN.depth -= 1

    return run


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


class _Lazy:
    """A function numba compiles on first use (module docstring): importing numba costs a third of a second
    and its checks of the caches more, which a command's ``--help`` or a design alone need not pay.

    The first call, or the first read of a numba dispatcher's attribute (``overloads``, ``compile``, ...), imports
    numba and makes the dispatcher; numba itself sees a lazy function (a global, closure variable or argument of
    another compiled function) as that dispatcher (:func:`_register`). ``py_func`` is the plain function, which a call
    runs within a :func:`plain` function."""

    def __init__(self, fn, options: dict):
        functools.update_wrapper(self, fn)
        self.py_func = fn
        self._options = options
        self._dispatcher = None

    def dispatcher(self):
        """The numba dispatcher of the function, made on first use (once, whichever threads ask at once)."""
        if self._dispatcher is None:
            with _MAKING:
                if self._dispatcher is None:
                    self._dispatcher = _numba_jit(**self._options)(self.py_func)
        return self._dispatcher

    def __call__(self, *args, **kwargs):
        if _PLAIN.depth:  # called by the plain Python of another (:func:`plain`)
            return self.py_func(*args, **kwargs)
        return self.dispatcher()(*args, **kwargs)

    def __getattr__(self, name: str):
        if name.startswith("__") or name in ("py_func", "_options", "_dispatcher"):  # copy, pickle, half-built
            raise AttributeError(name)
        return getattr(self.dispatcher(), name)

    def __reduce__(self):  # a module-level function: by reference, as numba's own dispatchers of such functions
        return self.__qualname__


_NJIT: list = []  # numba's njit once numba is loaded, the caches checked and lazy functions typed (_numba_jit)
_CACHE = False  # whether compiled code is cached: known once numba is loaded (_cache_enabled)


def _njit():
    """numba's ``njit``, numba loaded on first use: the package's stale caches purged (:func:`_purge_stale_cache`),
    the cache folder chosen (:func:`_cache_enabled`) and lazy functions typed as their dispatchers
    (:func:`_register`)."""
    global _CACHE
    if not _NJIT:
        from numba import njit

        _purge_stale_cache()
        _CACHE = _cache_enabled()
        _register()
        _NJIT.append(njit)
    return _NJIT[0]


def _numba_jit(**options):
    """numba's ``njit(cache=..., error_model="numpy", no_cfunc_wrapper=True, **options)`` (:func:`_njit`)."""
    return _njit()(cache=_CACHE, error_model="numpy", no_cfunc_wrapper=True, **options)


def load_numba() -> None:
    """Import numba and set up its CPU target (its typing and target contexts with every registered function and
    type, LLVM's code generator) in this process, as a first compiled call would (nothing when the kernels run
    interpreted).

    For a process about to fork workers that will compile or load kernels (:func:`shaketable.run_paper_study`'s):
    they inherit it set up, each spared 0.3-0.5 s of doing it again (issue 27).
    """
    if INTERPRETED:
        return
    _njit()
    try:
        from numba.core.registry import cpu_target

        cpu_target.typing_context.refresh()  # numba's registered functions and types, loaded by a first compile
        cpu_target.target_context.refresh()
    except (ImportError, AttributeError):  # another numba layout: each worker sets it up itself, as it would
        pass


def _register() -> None:
    """Teach numba that a :class:`_Lazy` is its dispatcher, wherever numba meets one."""
    from numba.core import types
    from numba.extending import typeof_impl

    @typeof_impl.register(_Lazy)
    def _typeof_lazy(val, c):
        return types.Dispatcher(val.dispatcher())


if INTERPRETED:
    def jit(fn):
        """Interpreted (module docstring): ``fn`` as it is."""
        return fn

    jit_inline = jit_llvm_inline = jit_nogil = jit
else:
    def jit(fn):
        """Compiled on first use (:class:`_Lazy`), with the package's numba options (module docstring)."""
        return _Lazy(fn, {})

    def jit_inline(fn):
        """As :func:`jit`, inlined by numba into its compiled callers, at each call site (module docstring)."""
        return _Lazy(fn, {"inline": "always"})

    def jit_llvm_inline(fn):
        """As :func:`jit`, compiled once and inlined by LLVM into its compiled callers (module docstring)."""
        return _Lazy(fn, {"forceinline": True})

    def jit_nogil(fn):
        """As :func:`jit`, releasing Python's global lock while it runs: threads run it side by side."""
        return _Lazy(fn, {"nogil": True})


def ready(kernel, args: tuple, what: str) -> None:
    """Load the compiled code of ``kernel`` (a :data:`jit` function) for the arguments ``args`` from numba's cache, or
    compile it, saying so in one line on stderr when the cache holds none of it (a first run: ``what`` compiled
    once); nothing for code already loaded, nor for a plain Python function (``SHAKETABLE_INTERPRETED``)."""
    if not hasattr(kernel, "typeof_pyval"):  # plain Python
        return
    sig = tuple(kernel.typeof_pyval(a) for a in args)
    if sig in kernel.overloads:
        return
    try:  # numba's own index of the cached signatures of this function
        cached = os.path.exists(kernel._cache._cache_file._index_path)
    except AttributeError:  # no cache (an unwritable folder) or another numba layout: nothing to tell apart
        cached = True
    if not cached:
        print(f"shaketable: compiling {what} once (a few seconds; later runs load it from numba's cache)",
              file=sys.stderr, flush=True)
    kernel.compile(sig)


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
    import numba.experimental.function_type  # noqa: F401  (numba's type of an _Address: loaded by its first compile)
    from numba import types

    signature = types.float64(types.uintp, types.uintp, types.uintp)

    class _Address(types.WrapperAddressProtocol):
        def __wrapper_address__(self):
            return address

        def signature(self):
            return signature

    return _Address()
