"""Drive shaping: what turns the desired table motion into the drive the loop is given, and plays it.

A shaking-table test plays a record known in advance, so the drive can be
prepared before the run and corrected between runs, as labs do. Every shaper
is a :class:`DriveShaper` (:mod:`.base`) registered by name in
:data:`DRIVES` (:mod:`.registry`), and :func:`play` is the one way a
reference is played through one:

- ``none`` — :class:`NoShaping`: the reference itself (the paper's);
- ``inverse`` — :class:`InverseDrive` (:mod:`.inverse`): one offline correction by the inverse of the closed
  loop's linear model;
- ``feedforward`` — :class:`IdentifiedInverseDrive` (:mod:`.iteration`): one correction by the inverse of the machine's
  identified closed loop (:mod:`.identification`);
- ``iteration`` — :class:`IterativeDrive` (:mod:`.iteration`): identified, then corrected after every run.

The friction feedforward (:mod:`.friction`) is a valve-current add-on that
follows the drive (:class:`~shaketable.controllers.dither.ValveCurrent`).
"""

from .base import DriveShaper, NoShaping
from .inverse import InverseDrive, InverseSettings, compensate_reference
from .iteration import IdentifiedInverseDrive, IterationRun, IterativeDrive, iterate
from .registry import DRIVES, DriveSetup, DriveType, drive_type, iterate_record, play, register_drive

__all__ = [
    "DRIVES",
    "DriveSetup",
    "DriveShaper",
    "DriveType",
    "IdentifiedInverseDrive",
    "InverseDrive",
    "InverseSettings",
    "IterationRun",
    "IterativeDrive",
    "NoShaping",
    "compensate_reference",
    "drive_type",
    "iterate",
    "iterate_record",
    "play",
    "register_drive",
]
