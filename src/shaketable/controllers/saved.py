"""A saved design (the JSON of ``shaketable design NAME --json``) loaded for a run: checked, not trusted.

The file says what it is (:meth:`~shaketable.controllers.base.DiscreteController.from_json`
checks its types, shapes and numbers); what it says about itself is then
checked against the run:

* its closed loop on the design model at the run's g-level must be stable
  (:func:`~shaketable.controllers.analysis.analyze`, the delay the file was
  analysed at): an unstable file is refused;
* a file designed at another g-level runs, with a warning naming both (its
  gains were not designed for this plant);
* a file designed for another valve current limit runs with a warning: the
  valve is limited at the machine's own limit
  (:func:`shaketable.simulate.simulate`), never at the file's;
* its self-reported analysis (closed-loop bandwidth, margins) is recomputed
  from its matrices; where it differs from the recomputation a warning says
  so, and the recomputed analysis replaces it: nothing downstream reads the
  file's own.
"""

from __future__ import annotations

import dataclasses
import math

from .. import design_cache
from ..errors import DesignError, NumericalFailure
from ..params import ShakerParameters
from .analysis import Analysis, analyze
from .base import DiscreteController

#: The self-reported analysis entries checked against their recomputation.
CHECKED_ANALYSIS = ("stable", "closed_loop_bandwidth_hz", "gain_margin_db", "phase_margin_deg")

#: Relative difference of a self-reported analysis entry from its recomputation taken as an edit (the
#: recomputation repeats the design's own analysis to round-off: 1e-15 relative, tests/test_machine_per_run.py).
ANALYSIS_RTOL = 1e-6


def analysed(controller: DiscreteController, params: ShakerParameters, delay_samples: int = 0
             ) -> DiscreteController:
    """``controller`` with its ``design["analysis"]`` recomputed on ``params`` (its g-level) at ``delay_samples``.

    Raises
    ------
    DesignError
        When the analysis cannot be computed (one line naming the controller and the g-level).
    """
    analysis = design_cache.cached_analysis(controller, params, delay_samples, lambda: _analysis(
        controller, params, delay_samples, controller.name).as_dict())
    return dataclasses.replace(controller, design={**controller.design, "analysis": analysis})


def at_delay(controller: DiscreteController, params: ShakerParameters, delay_samples: int) -> DiscreteController:
    """``controller`` with the analysis of the loop it runs in, ``delay_samples`` of computation delay (the bench's):
    its own when made at that delay, else :func:`analysed` there (GPC-RST, say, is analysed at the one sample it
    assumes; on the ideal bench the loop has none)."""
    if controller.design.get("analysis", {}).get("delay_samples", 0) == delay_samples:
        return controller
    return analysed(controller, params, delay_samples)


def load_for_run(text: str, source: str, params: ShakerParameters, machine: ShakerParameters
                 ) -> tuple[DiscreteController, list[str]]:
    """The saved design of ``text`` for a run on ``machine`` designed around ``params``, and its warnings.

    Parameters
    ----------
    text : str
        The JSON export.
    source : str
        What it is (e.g. ``"--controller-file design.json"``); every error and warning starts with it.
    params : ShakerParameters
        The design model at the run's g-level.
    machine : ShakerParameters
        The simulated machine (its valve current limit applies).

    Returns
    -------
    controller : DiscreteController
        The design, its ``design["analysis"]`` recomputed on ``params`` (module docstring).
    warnings : list of str
        Another g-level, another current limit, an analysis that is not its matrices'.

    Raises
    ------
    DesignError
        A file that is not a controller export (:meth:`DiscreteController.from_json`) or whose closed loop on
        the design model at the run's g-level is unstable.
    """
    ctrl = DiscreteController.from_json(text, source)
    g = params.centrifuge.g_level
    claimed = ctrl.design.get("analysis")
    claimed = claimed if isinstance(claimed, dict) else {}
    delay = claimed.get("delay_samples", 0)
    delay = delay if isinstance(delay, int) and not isinstance(delay, bool) and 0 <= delay <= 100 else 0
    here = _analysis(ctrl, params, delay, f"{source}: {ctrl.name}")
    if not here.stable:
        raise DesignError(f"{source}: {ctrl.name} gives an unstable closed loop on the design model at {g:g} g "
                          f"(largest pole |z| = {here.max_pole_radius:.6g}): not run")
    warnings = []
    designed_g = ctrl.design.get("g_level")
    if designed_g is not None and designed_g != g:
        warnings.append(f"{source}: {ctrl.name} was designed at {designed_g:g} g and runs at {g:g} g: its gains are "
                        f"not this g-level's (design it at {g:g} g, or run at {designed_g:g} g)")
    limit = machine.valve.current_limit
    if ctrl.current_limit_a != limit:
        warnings.append(f"{source}: {ctrl.name} was designed for a valve current limit of "
                        f"{ctrl.current_limit_a * 1e3:.4g} mA; the machine's valve is limited at {limit * 1e3:.4g} mA, "
                        "which applies")
    if claimed:
        own = here if designed_g in (None, g) else _analysis(ctrl, params.at_g(designed_g), delay,
                                                             f"{source}: {ctrl.name}")
        edited = [key for key in CHECKED_ANALYSIS if not _same(claimed.get(key), getattr(own, key))]
        if edited:
            at = g if designed_g is None else designed_g
            warnings.append(f"{source}: the file's analysis is not its matrices' ("
                            + ", ".join(f"{key} {_shown(claimed.get(key))} against {_shown(getattr(own, key))}"
                                        for key in edited)
                            + f" recomputed on the design model at {at:g} g): the recomputed one is used")
    return dataclasses.replace(ctrl, design={**ctrl.design, "analysis": here.as_dict()}), warnings


def _analysis(ctrl: DiscreteController, params: ShakerParameters, delay_samples: int, what: str) -> Analysis:
    with NumericalFailure(DesignError, f"{what} at {params.centrifuge.g_level:g} g"):
        return analyze(ctrl, params, delay_samples)


def _same(reported, recomputed) -> bool:
    """Whether a self-reported entry (JSON: a non-finite number written as null) is the recomputed one."""
    if isinstance(recomputed, bool) or isinstance(reported, bool):
        return reported is recomputed
    if reported is None:
        return not math.isfinite(recomputed)
    if not isinstance(reported, (int, float)):
        return False
    return math.isclose(float(reported), float(recomputed), rel_tol=ANALYSIS_RTOL, abs_tol=0.0)


def _shown(value) -> str:
    return f"{value:.4g}" if isinstance(value, (int, float)) and not isinstance(value, bool) else repr(value)
