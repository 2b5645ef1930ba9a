"""Earthquake motions: records in, model-scale references out.

* :mod:`.motion`: :class:`Motion`, the one motion type (time step,
  displacement, velocity, acceleration, their peaks, the channels a
  controller reads) that a record, a processed motion and a reference each are;
* :mod:`.records`: :class:`Record` and :func:`load_record` (AT2 West2/West1,
  whitespace columns);
* :mod:`.catalog`: known column files and the ``SHAKETABLE_RECORDS`` folder
  (:func:`records_dir`);
* :mod:`.paper`: the paper's three earthquakes (:func:`paper_record`);
* :mod:`.synthetic`: a seeded stochastic motion (:func:`synthetic_record`);
* :mod:`.processing`: baseline, taper, pad, zero-phase band-pass,
  integration (:func:`process`);
* :mod:`.scaling`: centrifuge similitude, Table 1 (:func:`prepare_reference`);
* :mod:`.resampling`: band-limited change of time step;
* :mod:`.spectra`: Fourier amplitude and response spectra;
* :mod:`.measures`: intensity measures (PGA, PGV, PGD, Arias, D5-95, ...).
"""

from .catalog import RECORDS_ENV, records_dir
from .motion import Motion
from .paper import PAPER_EARTHQUAKES, PAPER_RECORD_NAMES, paper_record
from .processing import ProcessedMotion, ProcessingSettings, process
from .records import Record, load_record
from .scaling import Reference, prepare_reference
from .spectra import ResponseSpectrum, fourier_amplitude, response_spectrum
from .synthetic import synthetic_record

__all__ = [
    "PAPER_EARTHQUAKES",
    "PAPER_RECORD_NAMES",
    "RECORDS_ENV",
    "Motion",
    "ProcessedMotion",
    "ProcessingSettings",
    "Record",
    "Reference",
    "ResponseSpectrum",
    "fourier_amplitude",
    "load_record",
    "paper_record",
    "prepare_reference",
    "process",
    "records_dir",
    "response_spectrum",
    "synthetic_record",
]
