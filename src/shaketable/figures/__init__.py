"""Every plot of the package, one module per family; the paper's figures, each a function
``figure(out_dir, params, **options) -> list[Path]``.

Every paper figure writes a PNG and the CSV of the data it plots.
:data:`FIGURES` maps the paper's figure number to its function (imported
when asked for). The modules: :mod:`.plant` (Fig. 2), :mod:`.lqg_ltr`
(Figs. 3-4), :mod:`.study` (Figs. 5-6, from the study's histories),
:mod:`.record` (a strong-motion record), :mod:`.run` (one closed-loop run),
:mod:`.capacity` (the machine's envelope against a demand), :mod:`.spectra`
and :mod:`.campaign` (the HTML reports' figures); :mod:`.style` holds the
PNG and CSV conventions. Nothing outside this package imports matplotlib.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path

from ..errors import ParameterError

#: Paper figure number -> "module:function" that draws it.
FIGURES: dict[int, str] = {
    2: "shaketable.figures.plant:figure2",
    3: "shaketable.figures.lqg_ltr:figure3",
    4: "shaketable.figures.lqg_ltr:figure4",
    5: "shaketable.figures.study:figure5",
    6: "shaketable.figures.study:figure6",
}


def figure_function(number: int) -> Callable[..., list[Path]]:
    """The function that draws the paper's figure ``number``."""
    if number not in FIGURES:
        raise ParameterError(f"no figure {number}; the paper's figures are {sorted(FIGURES)}")
    module, name = FIGURES[number].split(":")
    return getattr(importlib.import_module(module), name)
