"""Every controller exported as C99 for a real-time target, and checked back to back against the simulator.

:func:`export_c` writes a design's folder (:mod:`.export`): the C code
(:mod:`.csource`), coefficient files (:mod:`.coefficients`), the golden
vectors of a simulated run with the ``main.c`` that replays them
(:mod:`.golden`). :class:`NativeController` builds and loads the code
(:mod:`.build`), to replay a record or to run in the simulator's closed loop
(``shaketable simulate --controller-c DIR``).
"""

from .build import NativeController, compile_c, find_compiler
from .export import export_c

__all__ = ["NativeController", "compile_c", "export_c", "find_compiler"]
