"""Exceptions raised by shaketable for bad input or an unusable design.

Every error message names what was wrong (a file and line, a parameter key,
a design option) and why, so that the command line can print it as one line.
"""

from __future__ import annotations


class ShaketableError(ValueError):
    """Base class of the errors the command line reports without a traceback."""


class ParameterError(ShaketableError):
    """A parameter file or value that is unknown, missing, mis-united or nonphysical."""


class RecordError(ShaketableError):
    """A strong-motion record that cannot be read as it stands."""


class DesignError(ShaketableError):
    """A controller design that is unstable, has no margin, or cannot be computed."""


class SimulationError(ShaketableError):
    """A closed-loop run that cannot be set up or that left the physical envelope."""
