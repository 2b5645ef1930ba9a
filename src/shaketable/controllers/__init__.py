"""Feedback controllers of the shaking table (paper section "Controllers design").

Both designs end as one :class:`DiscreteController` (inputs reference and
measured table displacement, output valve current) that the closed-loop
simulator runs and that exports to JSON for a real-time target:

- :func:`design_lqg_ltr` — LQG with loop transfer recovery (eqs. 11-14), 5 kHz;
- :func:`design_gpc_rst` — GPC in RST form (eqs. 15-16), 250 Hz;
- :func:`analyze` — closed-loop poles, margins, bandwidth, S and T on the linear model;
- :class:`Dither` — additive dither against valve friction (Table 4);
- :func:`compensate_reference` — offline inverse compensation of a known
  record (beyond the paper);
- :func:`figure3`, :func:`figure4` (in :mod:`.figures`) — the paper's Figs. 3-4.
"""

from .analysis import Analysis, analyze, closed_loop
from .base import DiscreteController
from .dither import Dither, breakaway_current_a, friction_dither
from .gpc import GpcSettings, design_gpc_rst
from .inverse import InverseSettings, compensate_reference, reference_response
from .lqg_ltr import LqgLtrSettings, design_lqg_ltr

__all__ = [
    "Analysis",
    "DiscreteController",
    "Dither",
    "GpcSettings",
    "InverseSettings",
    "LqgLtrSettings",
    "analyze",
    "breakaway_current_a",
    "closed_loop",
    "compensate_reference",
    "design_gpc_rst",
    "design_lqg_ltr",
    "figure3",
    "figure4",
    "friction_dither",
    "reference_response",
]


def __getattr__(name):
    # The figures import matplotlib: load them only when asked for.
    if name in ("figure3", "figure4"):
        from . import figures

        return getattr(figures, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
