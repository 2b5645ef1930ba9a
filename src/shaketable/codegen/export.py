"""One controller's export folder: the C code, its coefficient files, its golden vectors and a manifest.

``DIR/<stem>.h``, ``DIR/<stem>.c``
    The controller (:mod:`~shaketable.codegen.csource`), ``<stem>`` its
    name as a C identifier (``lqg_ltr``).
``DIR/main.c``, ``DIR/golden.csv``
    The replay of a simulated run (:mod:`~shaketable.codegen.golden`).
``DIR/coefficients/``
    State space as CSV and second-order sections (:mod:`~shaketable.codegen.coefficients`).
``DIR/design.json``, ``DIR/export.json``
    The design exported (``shaketable design NAME --json``) and the manifest:
    name, stem, precision, channels, dither, tolerance, the golden run.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from ..controllers.base import DiscreteController
from ..controllers.dither import Dither
from ..errors import DesignError
from ..params import ShakerParameters
from .build import MANIFEST
from .coefficients import write_coefficients
from .csource import PRECISIONS, c_identifier, header, source
from .golden import TOLERANCE, golden_run, write_golden

#: Controller samples of the golden run by default.
GOLDEN_SAMPLES = 2000
#: Peak of the golden run's reference displacement, m.
GOLDEN_PEAK_M = 0.005
#: The golden run's grid: 5 kHz, or the controller's own rate if 5 kHz is not a whole multiple of it.
GOLDEN_GRID_S = 2e-4


def golden_reference(controller: DiscreteController, params: ShakerParameters,
                     samples: int = GOLDEN_SAMPLES) -> tuple[np.ndarray, float]:
    """The golden run's reference: the seeded synthetic motion at the design's g-level (Table 1), 5 mm peak, on
    the grid of :data:`GOLDEN_GRID_S`, ``samples`` controller samples long or the whole record if it is shorter; and
    the grid's step, s."""
    from ..motion import prepare_reference, process, synthetic_record

    ratio = max(1, round(controller.Ts_s / GOLDEN_GRID_S))
    dt = controller.Ts_s / ratio
    motion = process(synthetic_record(seed=0))
    ref = prepare_reference(motion, g_level=params.centrifuge.g_level,
                            amplitude_scale=GOLDEN_PEAK_M / motion.peak_displacement_m, sample_time_s=dt)
    return ref.displacement_m[: samples * ratio], dt


def export_c(controller: DiscreteController, folder: Path, params: ShakerParameters, *, precision: str = "double",
             dither: Dither | None = None, golden_samples: int = GOLDEN_SAMPLES, model: str = "rigid") -> dict:
    """Write the export folder of the module docstring for ``controller`` designed on ``params``.

    The golden run tracks :func:`golden_reference` on the design model (``model``, friction on) with the dither.

    Returns
    -------
    dict
        The manifest written to ``export.json``.
    """
    from ..plants import build_plant

    if precision not in PRECISIONS:
        raise DesignError(f"C export: precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    dither = dither or Dither()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    stem = c_identifier(controller.name)
    (folder / f"{stem}.h").write_text(header(controller, stem, precision), encoding="utf-8")
    (folder / f"{stem}.c").write_text(source(controller, stem, precision, dither), encoding="utf-8")
    write_coefficients(controller, folder / "coefficients")
    reference, dt = golden_reference(controller, params, golden_samples)
    golden = golden_run(controller, build_plant(params, model), reference, sample_time_s=dt, dither=dither)
    write_golden(controller, golden, folder, stem, precision)
    (folder / "design.json").write_text(controller.to_json(), encoding="utf-8")
    manifest = {
        "name": controller.name, "stem": stem, "precision": precision, "sample_time_s": controller.Ts_s,
        "g_level": controller.design.get("g_level"), "current_limit_a": controller.current_limit_a,
        "references": list(controller.references), "measurements": list(controller.measurements),
        "dither": dataclasses.asdict(dither),
        "golden": {"samples": int(golden.command_a.size), "model": model, "grid_s": dt,
                   "peak_reference_m": GOLDEN_PEAK_M, "tolerance": TOLERANCE[precision]},
    }
    (folder / MANIFEST).write_text(json.dumps(manifest, indent=2), encoding="utf-8")
    return manifest
