"""The numba configurations of the package's compiled kernels.

``error_model="numpy"`` lets divisions compile without Python's
zero-division checks (IEEE inf/nan instead of an exception): about ten times
faster in the plant right-hand sides, whose divisors are validated positive
parameters. ``cache=True`` keeps compiled code between runs. :data:`jit_inline`
is for the small scalar laws called in the innermost loops (inlined into
their callers); :data:`jit` for everything else, whose inlining would
multiply the compile time.
"""

from numba import njit

jit = njit(cache=True, error_model="numpy")
jit_inline = njit(cache=True, error_model="numpy", inline="always")
