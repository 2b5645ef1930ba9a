"""Coefficient files, for targets that take coefficients rather than code.

``state_space_{A,B,C,D}.csv``
    The matrices of :class:`~shaketable.controllers.base.DiscreteController`
    (``x[k+1] = A x[k] + B v[k]``, ``u[k] = C x[k] + D v[k]``), one row per
    line, a header naming the columns (the states ``x0…``, or the inputs
    ``reference_*``/``measured_*`` of ``v``), 17 significant digits.
``sos_scipy.csv`` and ``sos_cmsis.csv``
    The controller as a sum of single-input paths, ``u = Σ_j H_j(z) v_j``
    (it is linear in each input), every ``H_j`` that has dynamics (its
    column of ``B`` is not zero) as a cascade of second-order sections; the
    inputs that only pass through ``D`` are the rest of the sum, gain
    ``D_j`` each (``state_space_D.csv``), and the nonlinear steps
    (adaptation, flow linearisation) are not in these files. scipy's order
    and signs (:func:`scipy.signal.sosfilt`): ``b0, b1, b2, a0, a1, a2``
    with ``a0 = 1``, ``y = b0 x + b1 x₁ + b2 x₂ − a1 y₁ − a2 y₂``, the path's
    gain in the first section. CMSIS-DSP's ``arm_biquad_cascade_df1_f32`` /
    ``_f64`` order and signs: ``b0, b1, b2, a1', a2'`` with the feedback
    terms negated (``a1' = −a1``, ``a2' = −a2``: CMSIS adds them,
    ``y = b0 x + b1 x₁ + b2 x₂ + a1' y₁ + a2' y₂``), five per stage, stages
    in order: the ``pCoeffs`` array of ``arm_biquad_cascade_df1_init``.
    A path whose transfer function is of odd order has a first-order last
    section (``b2 = a2 = 0``).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..controllers.base import DiscreteController


def paths(controller: DiscreteController) -> dict[str, np.ndarray]:
    """Each input with dynamics (its column of B not zero) and its path to the output as second-order sections
    (scipy's layout, :func:`scipy.signal.ss2tf` then :func:`scipy.signal.tf2sos`)."""
    from scipy.signal import ss2tf, tf2sos

    out = {}
    for j, name in enumerate(controller.input_names):
        if not np.any(controller.B[:, j]):
            continue
        num, den = ss2tf(controller.A, controller.B[:, j:j + 1], controller.C, controller.D[:, j:j + 1])
        out[name] = tf2sos(num[0], den)
    return out


def cmsis(sos: np.ndarray) -> np.ndarray:
    """scipy's sections (``b0 b1 b2 a0 a1 a2``, a0 = 1) as CMSIS-DSP's ``b0 b1 b2 -a1 -a2`` (one row a stage)."""
    sos = np.asarray(sos, dtype=float)
    return np.column_stack([sos[:, :3] / sos[:, 3:4], -sos[:, 4:6] / sos[:, 3:4]])


def write_coefficients(controller: DiscreteController, folder: Path) -> list[Path]:
    """Write the files of the module docstring into ``folder``; their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    states = [f"x{i}" for i in range(controller.n_states)]
    for key, columns in (("A", states), ("B", controller.input_names), ("C", states), ("D", controller.input_names)):
        written.append(_write(folder / f"state_space_{key}.csv", columns, getattr(controller, key)))
    sections = paths(controller)
    scipy_rows = [[name, k, *row] for name, sos in sections.items() for k, row in enumerate(sos)]
    cmsis_rows = [[name, k, *row] for name, sos in sections.items() for k, row in enumerate(cmsis(sos))]
    written.append(_write(folder / "sos_scipy.csv", ["input", "section", "b0", "b1", "b2", "a0", "a1", "a2"],
                          scipy_rows))
    written.append(_write(folder / "sos_cmsis.csv", ["input", "stage", "b0", "b1", "b2", "a1_negated", "a2_negated"],
                          cmsis_rows))
    return written


def _write(path: Path, header: list[str], rows) -> Path:
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(header)
        for row in rows:
            w.writerow([x if isinstance(x, str) else (str(x) if isinstance(x, int) else f"{float(x):.17g}")
                        for x in row])
    return path


def read_sections(path: Path) -> dict[str, np.ndarray]:
    """The sections of a ``sos_*.csv`` file by input name (rows in file order)."""
    out: dict[str, list[list[float]]] = {}
    with Path(path).open(newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            name = row.pop("input")
            row.pop("section", None)
            row.pop("stage", None)
            out.setdefault(name, []).append([float(v) for v in row.values()])
    return {k: np.array(v) for k, v in out.items()}
