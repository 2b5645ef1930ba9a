"""Exceptions raised by shaketable for bad input or an unusable design.

Every error message names what was wrong (a file and line, a parameter key,
a design option) and why, so that the command line can print it as one line.
"""

from __future__ import annotations

import warnings
from types import TracebackType
from typing import Literal


class ShaketableError(ValueError):
    """Base class of the errors the command line reports without a traceback."""


class ParameterError(ShaketableError):
    """A parameter file or value that is unknown, missing, mis-united or nonphysical."""


class SettingsError(ParameterError):
    """A setting (of a controller, a drive shaper, the sensors, a bench, the study, ...) of the wrong type or
    outside its documented bounds (:mod:`shaketable.settings`): one class wherever the settings class lives."""


class UnitError(ShaketableError):
    """A unit that is unknown or that does not fit the quantity."""


class RecordError(ShaketableError):
    """A strong-motion record that cannot be read as it stands."""


class LabDataError(ShaketableError):
    """A lab's test file (a recorded run of its machine) that cannot be read as it stands."""


class DesignError(ShaketableError):
    """A controller design that is unstable, has no margin, or cannot be computed."""


class SimulationError(ShaketableError):
    """A closed-loop run that cannot be set up or that left the physical envelope."""


class DivergedError(SimulationError):
    """A closed loop whose state became non-finite: the design is unstable on that plant."""


class CapacityError(ShaketableError):
    """A capacity check that cannot be made as asked (a motion without displacement, a peak beyond the
    stroke at every scale, a g-level that is not a number)."""


class SpecError(ShaketableError):
    """A campaign spec that cannot be run as written."""


class OutputError(ShaketableError):
    """An output folder that cannot be written, or that another run is writing."""


class ReportError(ShaketableError):
    """Input an HTML report cannot be made from (a missing column, an unknown status, a malformed criterion)."""


class NumericalFailure:
    """Context in which a numerical failure becomes a one-line :class:`ShaketableError`.

    ``with NumericalFailure(DesignError, "gpc-rst at 10 g"): ...`` turns a
    singular matrix, a non-finite array handed to a solver, a division by
    zero or a floating-point overflow (numpy's overflow, division and
    invalid-operation warnings are raised as errors inside) into
    ``DesignError("gpc-rst at 10 g: cannot be computed for these parameters
    (...)")``. Errors of the package pass through unchanged. Warnings issued
    inside (e.g. scipy's ill-conditioning warnings) are held back and issued
    at the end only when no error is raised, so that an error stays one line.
    """

    def __init__(self, error: type[ShaketableError], what: str) -> None:
        self.error, self.what = error, what

    def __enter__(self) -> NumericalFailure:
        import numpy as np

        self._errstate = np.errstate(over="raise", divide="raise", invalid="raise")
        self._errstate.__enter__()
        self._warnings = warnings.catch_warnings(record=True)
        self._held = self._warnings.__enter__()
        warnings.simplefilter("always")
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> Literal[False]:
        self._warnings.__exit__(kind, exc, traceback)
        self._errstate.__exit__(kind, exc, traceback)
        if exc is None:
            for w in self._held:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            return False
        if isinstance(exc, ShaketableError) or not isinstance(exc, (ArithmeticError, ValueError)):
            return False
        raise self.error(f"{self.what}: cannot be computed for these parameters ({str(exc)[:120]})") from exc
