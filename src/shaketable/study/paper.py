"""Run the paper's study (Tables 2-4 and the runs behind Figures 5-6) and return its results.

Each table cell is one closed-loop run (:func:`run_case`): a paper
earthquake, processed (:mod:`shaketable.motion`), scaled to the case's time
compression, tracked by one registered controller designed at the case's
g-level, on the nonlinear plant (:mod:`shaketable.simulate`), scored by
eq. 17 and the other metrics of :mod:`shaketable.metrics` (the acceleration-true
scores included: the plant's table acceleration against the reference's
target acceleration). The cases are the data of :mod:`.paper_data`; writing
tables, figures and ``summary.json`` is :mod:`shaketable.report`'s.

Benches. The paper's tables run on the paper's bench: the plant is the
design model, the sensors perfect (:data:`~shaketable.machine.BENCHES`
``ideal``). The same cells are run again on each further bench of
:attr:`StudySettings.benches` (``shaketable paper`` adds ``realistic``: a
machine that is not the model, noisy sensors, one sample of delay), whose
tables stand beside the paper's.

Beyond the paper, drive iteration (:func:`run_iterated`). For each of the
paper's records at :attr:`StudySettings.iteration_g_levels` (Table 1
similitude: time and displacement ÷ N, no normalisation), on the bench
:attr:`StudySettings.iteration_bench` (``realistic``, when the study runs
it), :attr:`StudySettings.iteration_controller` (the three-variable
controller, the best of the study) identifies the machine's closed loop and
plays the record :attr:`StudySettings.iterations` + 1 times, the drive
corrected each time (:func:`shaketable.drive.iteration.iterate_record`, friction on, the
study's dither); every run is scored with the capacity verdict of the
reference (summary key ``iterated``).

Amplitude. The paper plays the record "at the same magnitude in all cases",
compressing time only. Its prototype displacements (tens of cm) exceed any
centrifuge shaker's stroke, so every reference here is normalised to the
same peak displacement (:attr:`StudySettings.peak_displacement_m`, 5 mm by
default) and compressed in time by the case's factor; the Markdown says so.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol, cast

import numpy as np

from .. import design_cache
from .._jit import load_numba
from ..machine import BENCHES, Bench
from ..capacity import CapacityReport, check_capacity, displacement_demand_m_s2, warm_kernels
from ..controllers import DiscreteController, Dither, friction_dither
from ..controllers.registry import CONTROLLERS, controller_type, design, scaled_settings
from ..controllers.saved import at_delay
from ..drive import DRIVES, IterativeDrive, drive_type, iterate_record, play
from ..errors import RecordError, ShaketableError
from ..metrics import TrackingTarget, acceleration_from_displacement, psa_pair, reference_target, score_run
from ..motion import (PAPER_EARTHQUAKES, ProcessedMotion, ProcessingSettings, Reference, paper_record, prepare_reference,
                      process)
from ..motion import response_spectrum, synthetic_record
from ..params import ShakerParameters
from ..settings import Settings, refuse, setting
from ..simulate import SimulationResult, warm_closed_loop
from .paper_data import (FIGURE_CASES, FIGURE_HISTORIES, PAPER_TUNINGS, TABLES, StudyCase, beyond_paper_cases,
                         other_bench_cases, paper_cases)
from .runner import FORKS, process_pool, run_all
from .stored import Entry, Kept, motion_part, task_key


class PlayedSection(Protocol):
    """A section of played runs the study computes in its pool beside its cells, ahead of them (the machine presets:
    :class:`shaketable.study.presets.PresetsPlan`, which imports this module, hence a protocol here)."""

    @property
    def bench(self) -> str:
        """The bench its runs are played on."""

    def cases(self, study: StudySettings) -> list:
        """Its cases, each with a :class:`~.stored.Kept` ``task`` (none when there is nothing to play)."""

    def section(self, cases: list, entries: list[Entry]) -> dict:
        """The summary's section from the entries of ``cases``."""


@dataclass(frozen=True)
class StudySettings(Settings):
    """How the study is run."""

    peak_displacement_m: float = setting(0.005, low=0.0, low_open=True,
                                         doc="Peak of every reference displacement, m (see module docstring).")
    sample_time_s: float = setting(2e-4, low=0.0, low_open=True,
                                   doc="Grid of the reference and of the scored output, s (5 kHz): every controller "
                                       "is judged on it, each running at its own rate (a whole multiple of it).")
    benches: tuple[Bench, ...] = setting(
        (BENCHES["ideal"],),
        doc="The simulated machines (shaketable.machine): the first runs the paper's tables (default ideal: the "
            "design model, rigid, eqs. 2, 5, 7, perfect sensors, as the paper), each further one (e.g. realistic; "
            "shaketable paper adds it) the same cells again, in tables of its own.")
    dither: Dither | Literal["auto"] = setting(
        "auto", doc="The dither of Table 4's last column; 'auto': sized from the valve's break-away current at the "
                    "case's g-level (shaketable.controllers.friction_dither).")
    processing: ProcessingSettings = setting(default_factory=ProcessingSettings,
                                             doc="Record processing before scaling.")
    controllers: tuple[str, ...] | None = setting(None, doc="Registered controllers to run (None: every registered "
                                                            "one).")
    controller_settings: tuple[tuple[str, object], ...] = setting(
        (), doc="Settings of the named controllers, (name, settings) pairs (the others: their defaults).")
    synthetic_duration_s: float = setting(30.0, low=0.0, low_open=True,
                                          doc="Length of the synthetic motion used when no records are found, s.")
    trim: float | None = setting(1e-3, low=0.0, high=1.0,
                                 doc="Cut the quiet ends of the processed record's pads below this fraction of the "
                                     "peak (shaketable.motion.prepare_reference); None keeps them.")
    drive: str = setting("inverse", choices=DRIVES,
                         doc="The drive shaper of the beyond_paper runs, a name of shaketable.drive.DRIVES (inverse: "
                             "offline inverse compensation; one that corrects itself plays `iterations` "
                             "corrections).")
    drive_settings: object = setting(None, doc="That shaper's own settings (e.g. shaketable.drive.InverseSettings); "
                                               "None: its defaults.")
    beyond_paper: bool = setting(True, doc="Also run every cell with the drive shaped by `drive` (summary key "
                                           "beyond_paper).")
    iterations: int = setting(3, low=0,
                              doc="Drive iterations of the iterated runs (module docstring; summary key iterated): "
                                  "run 0 and this many corrections; 0 runs none.")
    iteration_bench: str = setting("realistic", doc="The bench of `benches` the iterated runs are made on; none are "
                                                    "made when the study does not run that bench.")
    iteration_controller: str = setting("three-variable", choices=CONTROLLERS,
                                        doc="Controller of the iterated runs.")
    iteration_g_levels: tuple[float, ...] = setting((10.0, 20.0), doc="g-levels of the iterated runs (each > 0).")

    def check_settings(self) -> None:
        """Each iteration g-level a number > 0."""
        if not all(isinstance(g, (int, float)) and g > 0 for g in self.iteration_g_levels):
            raise refuse(self, "iteration_g_levels", f"must be g-levels > 0, got {self.iteration_g_levels!r}")

    def iterates(self) -> bool:
        """Whether the study makes the iterated runs: iterations asked for, on a bench it runs."""
        return self.iterations > 0 and any(b.name == self.iteration_bench for b in self.benches)

    def controller_names(self) -> tuple[str, ...]:
        """The controllers the study runs."""
        names = tuple(CONTROLLERS) if self.controllers is None else self.controllers
        for name in names:
            controller_type(name)  # an unknown name is an error here, before any run
        return names

    def bench_named(self, name: str) -> Bench:
        """The bench called ``name`` among :attr:`benches`."""
        for bench in self.benches:
            if bench.name == name:
                return bench
        raise ShaketableError(f"no bench {name!r} in the study's settings ({', '.join(b.name for b in self.benches)})")

    def dither_at(self, params: ShakerParameters) -> Dither:
        """The study's dither for ``params`` at its g-level (:attr:`dither`, sized there when ``"auto"``)."""
        return friction_dither(params, self.sample_time_s) if self.dither == "auto" else self.dither

    def settings_of(self, name: str):
        """The design settings of controller ``name`` in this study: given, else the paper's tuning, else its defaults."""
        given = dict(self.controller_settings)
        if name in given:
            return given[name]
        return PAPER_TUNINGS[name] if name in PAPER_TUNINGS else controller_type(name).settings()


def design_at(name: str, g_level: float, params: ShakerParameters, settings: StudySettings,
              factors: tuple = ()) -> DiscreteController:
    """Controller ``name`` designed at ``g_level`` with the study's settings, scaled by ``factors`` (name, factor)."""
    return design(name, params.at_g(g_level), scaled_settings(settings.settings_of(name), dict(factors)))


def case_controller(case: StudyCase, params: ShakerParameters, settings: StudySettings) -> DiscreteController:
    """The cell's controller, designed at its g-level with the study's settings and the cell's factors."""
    return design_at(case.controller, case.g_level, params, settings, case.settings_factors)


def case_reference(case: StudyCase, motion: ProcessedMotion, settings: StudySettings
                   ) -> tuple[Reference, TrackingTarget]:
    """The cell's reference (its record at its time compression and g-level) and its scoring target.

    The target is the reference's side of the metrics
    (:func:`~shaketable.metrics.prepare_target`: over the record's band, the
    target acceleration included), computed once for every run on it.
    """
    ref = prepare_reference(motion, g_level=case.g_level, time_scale=case.time_scale, length_scale=1.0,
                            amplitude_scale=settings.peak_displacement_m / motion.peak_displacement_m,
                            sample_time_s=settings.sample_time_s, trim=settings.trim)
    return ref, reference_target(ref)


@dataclass(frozen=True, eq=False)
class CaseInputs:
    """What a cell runs with besides its case: its controller, reference and the reference's scoring target.

    Cells with the same controller (g-level, design, factors) or the same
    reference (record, g-level, time compression) share these objects:
    :func:`run_paper_study` makes each once (:func:`case_controller`,
    :func:`case_reference`).
    """

    controller: DiscreteController
    reference: Reference
    target: TrackingTarget


def run_case(case: StudyCase, params: ShakerParameters, motion: ProcessedMotion | None, settings: StudySettings,
             inputs: CaseInputs | None = None, *, verdict: bool = True) -> tuple[dict, SimulationResult]:
    """Simulate one cell and score it; returns the table row and the time histories.

    ``inputs``: the cell's controller and reference made beforehand (then
    ``motion`` is not read); default made here from ``motion``. ``verdict``:
    the row of a cell run without compensation ends with its capacity verdict
    (:func:`capacity_verdicts`); False leaves it out (the study checks each
    reference once for all its cells).
    """
    if inputs is None:
        if motion is None:
            raise ShaketableError(f"cell {' '.join(case.key)}: give its motion or its inputs")
        inputs = CaseInputs(case_controller(case, params, settings), *case_reference(case, motion, settings))
    controller, ref = inputs.controller, inputs.reference
    p = params.at_g(case.g_level)
    bench = _bench(case, settings)
    plant = bench.plant(p, friction=case.friction)
    dither = settings.dither_at(bench.machine(p)) if case.dither else None  # sized for the valve simulated
    drive = settings.drive if case.compensated else "none"
    res = play(plant, controller, ref, drive, design=p, machine=bench.machine(p), sensors=bench.sensors, dither=dither,
               iterations=drive_type(drive).corrections(settings.iterations),
               settings=settings.drive_settings).results[-1]
    # Scored against the desired motion, whatever drive the controller was given.
    row = {**dataclasses.asdict(case), **score_run(inputs.target, res),
           "in_paper": controller_type(case.controller).in_paper, "controller_ts_s": controller.Ts_s,
           "simulated_time_s": res.simulated_time_s, "wall_time_s": res.wall_time_s, "substeps": res.info["substeps"],
           "record_label": PAPER_EARTHQUAKES[case.record].label,
           "dither_amplitude_a": dither.amplitude_a if dither else 0.0,
           "dither_frequency_hz": dither.frequency_hz if dither else None,
           "closed_loop_bandwidth_hz": controller.design.get("analysis", {}).get("closed_loop_bandwidth_hz")}
    if verdict and not case.compensated:
        row.update(capacity_verdicts(([case], params, settings, [inputs]))[0])
    return row, res


def _bench(case: StudyCase, settings: StudySettings) -> Bench:
    """The bench the cell runs on."""
    return settings.bench_named(case.bench) if case.bench else settings.benches[0]


#: Row keys of a cell's capacity verdict (:func:`shaketable.capacity.check_capacity`).
CAPACITY_KEYS = ("capacity_feasible", "capacity_binding", "capacity_utilisation", "friction_limited")


def _verdict(cap: CapacityReport, friction: bool = True) -> dict:
    """The :data:`CAPACITY_KEYS` of a check, friction-limited only where the run has friction."""
    return dict(zip(CAPACITY_KEYS, (cap.feasible, cap.binding, cap.utilisation[cap.binding],
                                    cap.friction_limited and friction)))


def capacity_verdicts(work: tuple) -> list[dict]:
    """The capacity verdicts of cells on one reference and bench, one :data:`CAPACITY_KEYS` dict a cell.

    ``work = (cases, params, settings, inputs)``, ``inputs`` each cell's
    :class:`CaseInputs` or the index of one in the list the study's own
    worker processes inherit. The reference is checked once on the machine
    simulated (its parameters, its model: :func:`~shaketable.capacity.check_capacity`)
    against the bandwidth of every cell's loop as run (its analysis at the
    bench's delay, :func:`~shaketable.controllers.saved.at_delay`); a cell's
    verdict is that check against its loop alone
    (:meth:`~shaketable.capacity.CapacityReport.against`), the one its own
    check finds, friction-limited only where the cell has friction (Table 3
    runs without).
    """
    cases, params, settings, given = work
    inputs = [_given(i) for i in given]
    p = params.at_g(cases[0].g_level)
    bench = _bench(cases[0], settings)
    loops = {str(n): at_delay(i.controller, p, bench.sensors.delay_samples) for n, i in enumerate(inputs)}
    cap = check_capacity(bench.machine(p), inputs[0].reference,
                         controllers={n: functools.partial(_loop, loop) for n, loop in loops.items()},
                         search_g_level=False, search_amplitude=False, model=bench.model)
    return [_verdict(cap.against(str(n)), case.friction) for n, case in enumerate(cases)]


def _loop(loop: DiscreteController, _params: ShakerParameters) -> DiscreteController:
    """A design function of :func:`~shaketable.capacity.check_capacity` that returns ``loop``, designed already."""
    return loop


def run_iterated(work: tuple, *, label: str | None = None, final: tuple[str, ...] = ()) -> list[dict]:
    """The iterated runs of one record at one g-level (module docstring): one row per run.

    ``work = (record, g_level, params, motion, settings[, controller])``, ``controller`` the design of
    :attr:`StudySettings.iteration_controller` at ``g_level`` when the study already made it (default designed
    here); ``label`` the record's (default the paper earthquake's); ``final``: scores of
    :func:`~shaketable.metrics.score_run` the last row also holds, of the final run as ``simulate`` scores it (e.g.
    ``pga_ratio``; :mod:`shaketable.study.presets`). Each row has the
    record, g-level, controller, bench, ``iteration`` (0: the record itself),
    the scores of :func:`shaketable.drive.iteration.iteration_scores`, whether the correction went back to
    the best run (``reverted``), the run's wall time (``wall_time_s``, its
    compiled loop), model time and substeps, the correction's wall time,
    and the reference's capacity verdict (:data:`CAPACITY_KEYS`). A case that
    cannot be run (no rest state at that g-level, ...) is one row with its
    ``note``.
    """
    record, g, params, motion, settings, *given = work
    p = params.at_g(g)
    dt = settings.sample_time_s
    bench = settings.bench_named(settings.iteration_bench)
    base = {"record": record, "record_label": PAPER_EARTHQUAKES[record].label if label is None else label,
            "g_level": float(g),
            "controller": settings.iteration_controller, "bench": bench.name}
    try:
        ref = prepare_reference(motion, g_level=g, sample_time_s=dt, trim=settings.trim)
        machine = bench.machine(p)  # every check and limit is the simulated machine's; p designs
        cap = check_capacity(machine, ref, controllers={}, search_g_level=False, search_amplitude=False,
                             model=bench.model)
        verdict = _verdict(cap)
    except ShaketableError as exc:
        return [{**base, "iteration": None, "note": str(exc)}]
    try:
        ctrl = given[0] if given else design_at(settings.iteration_controller, g, params, settings)
        plant = bench.plant(p, friction=True)
        run, shaper = iterate_record(plant, ctrl, machine, ref, settings.iterations, sensors=bench.sensors,
                                     dither=settings.dither_at(machine))
    except ShaketableError as exc:
        return [{**base, **verdict, "iteration": None, "note": str(exc)}]
    rows = [{**base, **verdict, "iteration": k, **scores,
             "reverted": bool(shaper.reverted_[k - 1]) if k and isinstance(shaper, IterativeDrive) else False,
             "wall_time_s": res.wall_time_s,
             "correction_time_s": run.correction_time_s[k] if k else 0.0, "simulated_time_s": res.simulated_time_s,
             "substeps": res.info["substeps"]}
            for k, (scores, res) in enumerate(zip(run.scores, run.results))]
    if final:
        scored = score_run(reference_target(ref, run.band_hz), run.results[-1])
        rows[-1].update({key: scored[key] for key in final})
    return rows


@dataclass(frozen=True)
class CaseResult:
    """A cell's table row, the histories kept for the figures (None when not needed) and the report's spectra of
    them (:func:`cell_spectra`, computed with the run in the study's pool; None without histories)."""

    case: StudyCase
    row: dict
    histories: dict[str, np.ndarray] | None
    spectra: dict[str, np.ndarray] | None = None


#: The inputs of the cells by their index, inherited by the worker processes the study forks (:func:`run_paper_study`).
_INHERITED: dict[int, CaseInputs] = {}


def _given(inputs: CaseInputs | int) -> CaseInputs:
    """A cell's inputs, given or by their index in :data:`_INHERITED`."""
    return _INHERITED[inputs] if isinstance(inputs, int) else inputs


def run_and_keep(work: tuple) -> CaseResult:
    """One run for :func:`~.runner.run_all`: ``work = (case, params, motion, settings, keep_histories[, inputs])``.

    ``inputs`` (:func:`run_case`) is a :class:`CaseInputs`, or the index of
    one in the list the study's own worker processes inherit. The row has no
    capacity verdict (:func:`run_paper_study` adds it from :func:`capacity_verdicts`).
    """
    case, params, motion, settings, keep, *given = work
    row, res = run_case(case, params, motion, settings, _given(given[0]) if given else None, verdict=False)
    cols = res.columns()
    return CaseResult(case, row, {k: cols[k] for k in FIGURE_HISTORIES} if keep else None)


def _study_cell(work: tuple) -> CaseResult:
    """A cell of :func:`run_paper_study`: :func:`run_and_keep`, and the report's spectra of the histories it keeps
    (:func:`cell_spectra`), in the pool beside the runs, not after them in the outputs' processes."""
    result = run_and_keep(work)
    return result if result.histories is None else dataclasses.replace(
        result, spectra=cell_spectra(result.row, result.histories))


def _cell_key(case: StudyCase, keep: bool, params: ShakerParameters, motion: dict, settings: StudySettings
              ) -> str | None:
    """The key of a cell's row and kept histories (:func:`~.stored.task_key`; ``motion``: its record's
    :func:`~.stored.motion_part`)."""
    return task_key("study cell", controllers=[case.controller], bench=_bench(case, settings), params=params,
                    motion=motion, settings=settings, drives=(settings.drive if case.compensated else "none",),
                    case=case, histories=keep)


def _cell_entry(result: CaseResult) -> Entry:
    """A cell's :data:`~.stored.Entry`: its row, and the histories kept of it and their spectra as its arrays."""
    return result.row, {**(result.histories or {}), **(result.spectra or {})}


def _rows_entry(rows: list[dict]) -> Entry:
    """The :data:`~.stored.Entry` of a task's rows (the iterated runs', the capacity verdicts')."""
    return {"rows": rows}, {}


def _curve_entry(curve: np.ndarray) -> Entry:
    """The :data:`~.stored.Entry` of an envelope (:func:`sine_envelope`)."""
    return {}, {"sine_m_s2": curve}


def _call(task: Callable[[], object]) -> object:
    """``task()``, for :func:`~.runner.run_all`."""
    return task()


def warm_spectra() -> None:
    """Compile (or load from numba's cache) the response spectrum's kernel that every run's scores call
    (:func:`shaketable.motion.response_spectrum`), on a 4-sample record."""
    response_spectrum(np.zeros(4), 1e-3, np.array([0.1]))


def _make_inputs(cases: list[StudyCase], params: ShakerParameters, motions: dict[str, ProcessedMotion],
                 settings: StudySettings, models: set[str], executor: Executor | None, jobs: int | None
                 ) -> list[CaseInputs]:
    """Each cell's inputs, every distinct controller designed and every distinct reference prepared once, and the
    compiled code of the runs to come loaded: the closed loop of each plant model of ``models`` and, with any, the
    scores' response spectrum and the capacity check's loops (every verdict's), each by one worker, the longest first
    (a cold cache: not by every worker at once, nor the workers idle while one compiles). The CSV files are Python's
    text (:data:`shaketable.textformat.COMPILED_NUMBERS`): no compiled writer to load."""
    to_design = {(c.g_level, c.controller, c.settings_factors): functools.partial(case_controller, c, params, settings)
                 for c in cases}
    to_prepare = {(c.record, c.g_level, c.time_scale): functools.partial(case_reference, c, motions[c.record], settings)
                  for c in cases}
    warm: list[Callable[[], object]] = [functools.partial(warm_closed_loop, params, m)
                                        for m in sorted(models, key=lambda m: m == "rigid")]
    warm += [warm_spectra, functools.partial(warm_kernels, sorted(models))] if models else []
    made = iter(run_all(_call, [*warm, *to_design.values(), *to_prepare.values()], executor=executor,
                        jobs=jobs)[len(warm):])
    designs = {key: next(made) for key in to_design}
    references = {key: next(made) for key in to_prepare}
    return [CaseInputs(designs[(c.g_level, c.controller, c.settings_factors)],
                       *references[(c.record, c.g_level, c.time_scale)]) for c in cases]


#: The note of a record replaced by the seeded synthetic motion (:func:`load_motions`, :mod:`shaketable.study.presets`).
SYNTHETIC_NOTE = "synthetic motion (no records folder found; set SHAKETABLE_RECORDS or --records)"


def load_motions(records: Path | None, umbria: Path | None,
                 settings: StudySettings) -> tuple[dict[str, ProcessedMotion], dict[str, str]]:
    """Processed prototype motions of the paper's earthquakes, and a note per missing one.

    With no records folder at all, every earthquake is replaced by the
    seeded synthetic motion, and the note says so. A file the user names
    (``umbria``) must be read: its error is raised, never noted. The filtered
    records are kept in the design cache (:func:`~shaketable.motion.process`, ``cached``).
    """
    motions, notes = {}, {}
    for name in PAPER_EARTHQUAKES:
        if name == "umbria" and umbria is not None:
            motions[name] = process(paper_record(name, records, path=umbria), settings.processing, cached=True)
            continue
        try:
            if records is None:
                raise RecordError("no records folder")
            rec = paper_record(name, records)
        except RecordError as exc:
            if records is None:
                rec = synthetic_record(seed=list(PAPER_EARTHQUAKES).index(name), duration_s=settings.synthetic_duration_s)
                notes[name] = SYNTHETIC_NOTE
            else:
                notes[name] = f"not available: {exc}"
                continue
        motions[name] = process(rec, settings.processing, cached=True)
    return motions, notes


@dataclass(frozen=True)
class StudyResult:
    """What the study found: ``summary`` (JSON-ready rows per table, notes, settings), the figures' histories and
    ``envelopes``: g-level -> the machine's sine envelope there (:func:`sine_envelope`) at each g-level of the
    paper's tables, for the report (computed in the study's pool, beside the runs)."""

    summary: dict
    histories: dict[tuple[str, str, str], dict[str, np.ndarray]]
    envelopes: dict[float, np.ndarray] = dataclasses.field(default_factory=dict)
    #: The report's spectra of the cells whose histories are kept (:func:`cell_spectra`), by the same keys.
    spectra: dict[tuple[str, str, str], dict[str, np.ndarray]] = dataclasses.field(default_factory=dict)

    def demands(self) -> dict[tuple[str, str, str], tuple[np.ndarray, np.ndarray]]:
        """Each kept cell's reference's demand as equivalent sines, band centres (Hz) and amplitudes (m/s²), as
        :func:`shaketable.figures.capacity.study_envelope_figure` takes them."""
        return {key: (s["demand_hz"], s["demand_m_s2"]) for key, s in self.spectra.items()}


def sine_envelope(params: ShakerParameters, g_level: float) -> np.ndarray:
    """The machine's sine performance curve at ``g_level`` (:func:`shaketable.capacity.sine_capacity_m_s2`, m/s²) at
    the frequencies the figures draw it at (:data:`shaketable.capacity.CURVE_FREQUENCIES_HZ`)."""
    from ..capacity import CURVE_FREQUENCIES_HZ, sine_capacity_m_s2

    return sine_capacity_m_s2(params.at_g(g_level), CURVE_FREQUENCIES_HZ)


def run_paper_study(params: ShakerParameters, motions: dict[str, ProcessedMotion], notes: dict[str, str], *,
                    settings: StudySettings = StudySettings(), records: Path | None = None,
                    executor: Executor | None = None, jobs: int | None = None,
                    progress: Callable[[int, int], None] | None = None, envelopes: bool = False,
                    presets: PlayedSection | None = None) -> StudyResult:
    """Run every cell of Tables 2-4 for every controller of ``settings`` (no I/O).

    Parameters
    ----------
    params : ShakerParameters
        The shaker (each cell sets its own g-level).
    motions, notes : dict
        From :func:`load_motions`: processed motion per earthquake, a note per
        missing or synthetic one.
    settings : StudySettings
        How the cells are run.
    records : Path, optional
        The records folder used, for the summary.
    executor, jobs, progress
        As :func:`~.runner.run_all`.
    envelopes : bool
        Also compute the machine's sine envelope at each g-level of the paper's tables
        (:attr:`StudyResult.envelopes`, the report's), beside the runs.
    presets : PlayedSection, optional
        Also play its record on the machine presets (:mod:`shaketable.study.presets`: summary key ``presets``), beside the runs.
    """
    names = settings.controller_names()
    extra = beyond_paper_cases(names) if settings.beyond_paper else []
    extra += [c for bench in settings.benches[1:] for c in other_bench_cases(names, bench.name)]
    wanted = paper_cases(names) + extra
    cases = [c for c in wanted if c.record in motions]
    if not cases:
        raise RecordError(f"{records}: none of the paper's records could be read ("
                          + "; ".join(f"{name}: {note}" for name, note in notes.items()) + ")")
    # The longest runs first (the further benches' models are the slower), so that no worker finishes last alone.
    cases.sort(key=lambda c: (-motions[c.record].duration_s / max(c.time_scale, 1.0), not c.bench))
    keep = [not (c.compensated or c.bench) and c.key in FIGURE_CASES for c in cases]
    tvc = settings.iteration_controller
    runs = [(record, g) for record in PAPER_EARTHQUAKES if record in motions
            for g in settings.iteration_g_levels] if settings.iterates() else []
    g_levels = sorted({c.g_level for c in wanted if not (c.compensated or c.bench)}) if envelopes else []
    sharing: dict[tuple, list[int]] = {}  # each reference's capacity checked once for its cells on a bench
    for i, c in enumerate(cases):
        if not c.compensated:
            sharing.setdefault((c.bench, c.record, c.g_level, c.time_scale), []).append(i)
    # What a study run before kept (stored) is read; only the rest is computed, its inputs made for it alone.
    parts = {name: motion_part(motion) for name, motion in motions.items()}
    cell_keys = [_cell_key(c, k, params, parts[c.record], settings) for c, k in zip(cases, keep)]
    run_keys = [task_key("study iterated runs", controllers=[tvc], bench=settings.bench_named(settings.iteration_bench),
                         params=params, motion=parts[record], settings=settings, record=record, g_level=g)
                for record, g in runs]
    curve_keys = [task_key("study envelope", controllers=[], bench=None, params=params, motion=None,
                           settings=settings, g_level=g) for g in g_levels]
    verdict_keys = [task_key("study capacity verdicts", controllers=[cases[i].controller for i in cells],
                             bench=_bench(cases[cells[0]], settings), params=params,
                             motion=parts[cases[cells[0]].record], settings=settings,
                             cases=[cases[i] for i in cells]) for cells in sharing.values()]
    played = [] if presets is None else presets.cases(settings)
    keys = {"presets": [c.task.key for c in played], "runs": run_keys, "cells": cell_keys, "curves": curve_keys,
            "checks": verdict_keys}
    entries: dict[str, list[Entry | None]] = {kind: [None if key is None else design_cache.stored_arrays(key) for key in of_kind]
               for kind, of_kind in keys.items()}
    missing = {kind: [n for n, entry in enumerate(of_kind) if entry is None] for kind, of_kind in entries.items()}
    groups = list(sharing.values())
    needed = sorted({*missing["cells"], *(i for n in missing["checks"] for i in groups[n])})
    models = {_bench(cases[i], settings).model for i in missing["cells"]}
    models |= {settings.bench_named(settings.iteration_bench).model} if missing["runs"] else set()
    models |= {BENCHES[presets.bench].model} if presets is not None and missing["presets"] else set()
    if models and executor is None and FORKS:  # numba set up once here, not in each worker forked below
        load_numba()
    inputs = dict(zip(needed, _make_inputs([cases[i] for i in needed], params, motions, settings, models, executor,
                                           jobs)))
    # The iterated cases (each several runs long) first, on the cells' design of their controller where there is one.
    designed = {(cases[i].g_level, cases[i].controller): inputs[i].controller for i in needed
                if not cases[i].settings_factors}
    forked = executor is None and FORKS  # the study's own workers then inherit the inputs at fork: none is pickled
    shipped: dict[int, CaseInputs | int] = {i: i for i in needed} if forked else dict(inputs)
    tasks: dict[str, Callable[[int], Callable[[], object]]] = {
        "presets": lambda n: played[n].task.compute,  # each the longest: several runs on a heavy machine
        "runs": lambda n: functools.partial(run_iterated, (*runs[n], params, motions[runs[n][0]], settings)
                                            + ((designed[(runs[n][1], tvc)],) if (runs[n][1], tvc) in designed else ())),
        "cells": lambda n: functools.partial(_study_cell, (cases[n], params, None, settings, keep[n], shipped[n])),
        # the report's envelopes, then the capacity checks: the short tasks last, they fill the end
        "curves": lambda n: functools.partial(sine_envelope, params, g_levels[n]),
        "checks": lambda n: functools.partial(capacity_verdicts, ([cases[i] for i in groups[n]], params, settings,
                                                                  [shipped[i] for i in groups[n]]))}
    packs: dict[str, Callable[[Any], Entry]] = {"presets": _rows_entry, "runs": _rows_entry, "cells": _cell_entry,
                                                "curves": _curve_entry, "checks": _rows_entry}
    slots = [(kind, n) for kind in tasks for n in missing[kind]]
    work = [Kept(keys[kind][n], f"study {kind}", tasks[kind](n), packs[kind]) for kind, n in slots]
    if forked and work:
        _INHERITED.update(inputs)
        try:
            with process_pool(jobs, len(work)) as pool:
                computed = run_all(_call, work, executor=pool, progress=progress)
        finally:
            _INHERITED.clear()
    else:
        computed = run_all(_call, work, executor=executor, jobs=jobs, progress=progress)
    for (kind, n), entry in zip(slots, computed):
        entries[kind][n] = entry
    done = {kind: cast(list[Entry], of_kind) for kind, of_kind in entries.items()}  # every one read or computed now
    iterated_rows = [row for meta, _ in done["runs"] for row in meta["rows"]]
    results = [CaseResult(c, dict(meta), {h: arrays[h] for h in FIGURE_HISTORIES} if k else None,
                          {name: a for name, a in arrays.items() if name not in FIGURE_HISTORIES} if k else None)
               for c, k, (meta, arrays) in zip(cases, keep, done["cells"])]
    curves = {g: arrays["sine_m_s2"] for g, (_, arrays) in zip(g_levels, done["curves"])}
    for cells, (meta, _) in zip(groups, done["checks"]):
        for i, verdict in zip(cells, meta["rows"]):
            results[i].row.update(verdict)
    order = {c: n for n, c in enumerate(wanted)}
    results.sort(key=lambda r: order[r.case])
    rows = [r.row for r in results]
    rows += [{**dataclasses.asdict(c), "index_eq17": None, "nrmse": None, "note": notes[c.record]}
             for c in wanted if c.record not in motions]
    paper = [r for r in rows if not r["bench"]]
    summary: dict = {t: [r for r in paper if r["table"] == t and not r["compensated"]] for t in TABLES}
    summary["beyond_paper"] = [r for r in paper if r["compensated"]]
    summary["benches"] = {b.name: {t: [r for r in rows if r["bench"] == b.name and r["table"] == t] for t in TABLES}
                          for b in settings.benches[1:]}
    summary["notes"] = notes
    summary["iterated"] = iterated_rows
    first = settings.benches[0]
    summary["settings"] = {"peak_displacement_m": settings.peak_displacement_m, "model": first.model,
                           "dither": ("friction_dither" if settings.dither == "auto"
                                      else dataclasses.asdict(settings.dither)),
                           "sensors": first.sensors.as_dict(), "benches": [b.as_dict() for b in settings.benches],
                           "controllers": list(names), "records": str(records) if records else None,
                           "iterations": settings.iterations if settings.iterates() else 0}
    if presets is not None:
        summary["presets"] = presets.section(played, done["presets"])
    return StudyResult(summary, {r.case.key: r.histories for r in results if r.histories is not None}, curves,
                       {r.case.key: r.spectra for r in results if r.spectra is not None})


def figure_histories(params: ShakerParameters, figure: str, records: Path | None,
                     settings: StudySettings = StudySettings()) -> dict[tuple[str, str, str], dict[str, np.ndarray]]:
    """The histories of only the cells ``figure`` draws (``"figure5"`` or ``"figure6"``, :data:`FIGURE_CASES`).

    The cells are run as :func:`run_paper_study` runs them, on the records
    of the folder ``records`` (:func:`load_motions`: with none, the synthetic
    motions); keyed as :attr:`StudyResult.histories`.
    """
    motions, _ = load_motions(records, None, settings)
    cases = [c for c in paper_cases() if FIGURE_CASES.get(c.key) == figure and c.record in motions]
    results = run_all(run_and_keep, [(c, params, motions[c.record], settings, True) for c in cases])
    return {r.case.key: r.histories for r in results}


def cell_spectra(row: dict, histories: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The report's spectra of a cell whose histories the study keeps, from its displacement histories (second
    differences, :func:`shaketable.metrics.acceleration_from_displacement`), computed with its run in the study's
    pool: its reference's demand as equivalent sines (:func:`shaketable.capacity.displacement_demand_m_s2`:
    ``demand_hz``, ``demand_m_s2``) and, for a scored cell, the 5 %-damped PSA of its target and achieved motion over
    its scored PSA band (:func:`shaketable.metrics.psa_pair`: ``psa_period_s``, ``psa_target_m_s2``,
    ``psa_achieved_m_s2``)."""
    dt = float(histories["t_s"][1] - histories["t_s"][0])
    demand_hz, demand = displacement_demand_m_s2(histories["reference_m"], dt)
    spectra = {"demand_hz": demand_hz, "demand_m_s2": demand}
    if row.get("index_eq17") is not None:
        band = (row.get("psa_band_lo_hz", row["band_lo_hz"]), row.get("psa_band_hi_hz", row["band_hi_hz"]))
        spectra.update(zip(("psa_period_s", "psa_target_m_s2", "psa_achieved_m_s2"),
                           psa_pair(acceleration_from_displacement(histories["reference_m"], dt),
                                    acceleration_from_displacement(histories["displacement_m"], dt), dt, band)))
    return spectra


def psa_spectra(result: StudyResult) -> list[dict]:
    """The 5 %-damped PSA of the target and of the achieved motion of each scored cell whose histories the study kept
    (:func:`cell_spectra`, as the study's pool computed them, else computed here); one
    ``dict(label=, period_s=, target=, achieved=)`` a cell (PSA in m/s²)."""
    rows = {(t, r["column"], r["controller"]): r for t in TABLES for r in result.summary[t]}
    spectra = []
    for key, h in result.histories.items():
        row = rows.get(key)
        if row is None or row.get("index_eq17") is None:
            continue
        s = result.spectra.get(key) or cell_spectra(row, h)
        spectra.append({"label": f"{key[0]}, {key[1]}, {key[2].upper()}", "period_s": s["psa_period_s"],
                        "target": s["psa_target_m_s2"], "achieved": s["psa_achieved_m_s2"]})
    return spectra
