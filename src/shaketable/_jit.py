"""The one numba configuration of the package's compiled kernels.

``error_model="numpy"`` lets divisions compile without Python's
zero-division checks (IEEE inf/nan instead of an exception): about ten times
faster in the plant right-hand sides, whose divisors are validated positive
parameters. ``cache=True`` keeps compiled code between runs.
"""

from numba import njit

jit = njit(cache=True, error_model="numpy", inline="always")
