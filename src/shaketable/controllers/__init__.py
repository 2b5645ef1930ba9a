"""Feedback controllers of the shaking table (paper section "Controllers design").

Every design ends as one :class:`DiscreteController` (inputs its reference
and measured channels, output valve current) that the closed-loop simulator
runs and that exports to JSON for a real-time target, and is registered by
name in :data:`CONTROLLERS` (:mod:`.registry`):

- :func:`design_lqg_ltr` — LQG with loop transfer recovery (eqs. 11-14), 5 kHz;
- :func:`design_gpc_rst` — GPC in RST form (eqs. 15-16) with delay and preview, 200 Hz;
- :func:`design_three_variable` — three-variable control (beyond the paper), 5 kHz;
- :func:`analyze` — closed-loop poles, margins, bandwidth, S and T on the linear model;
- :func:`check_robustness` — worst margins over bulk modulus × mass with a computation delay;
- :class:`Dither` — additive dither against valve friction (Table 4), a :class:`~.dither.ValveCurrent`.

The paper's Figs. 3-4 of these designs are drawn by :mod:`shaketable.figures.lqg_ltr`.
"""

from .analysis import Analysis, analyze, closed_loop
from .base import ControllerType, DiscreteController
from .dither import Dither, breakaway_current_a, friction_dither
from .gpc import GpcSettings, design_gpc_rst
from .lqg_ltr import LqgLtrSettings, design_lqg_ltr
from .registry import CONTROLLERS, controller_type, register_controller
from .robustness import Robustness, check_robustness
from .three_variable import ThreeVariableSettings, design_three_variable
from .registry import design as design_controller

__all__ = [
    "CONTROLLERS",
    "Analysis",
    "ControllerType",
    "DiscreteController",
    "Dither",
    "GpcSettings",
    "LqgLtrSettings",
    "Robustness",
    "ThreeVariableSettings",
    "analyze",
    "breakaway_current_a",
    "check_robustness",
    "closed_loop",
    "controller_type",
    "design_controller",
    "design_gpc_rst",
    "design_lqg_ltr",
    "design_three_variable",
    "friction_dither",
    "register_controller",
]

