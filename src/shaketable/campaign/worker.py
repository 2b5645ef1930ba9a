"""What a worker does: design a controller, and play a chunk of runs, each ending as one row.

Everything here is a module-level function of picklable arguments, so that it
runs on any :class:`concurrent.futures.Executor` (a process pool, a Dask
client's executor, a thread pool). A run's machine is the spec's base
parameter set with the run's drawn values (:func:`with_values`, checked as a
parameter file is), on the run's bench (:mod:`shaketable.machine`, its factors
on top), with the drawn sensor noise. Its controller is designed on the base
set with the drawn values marked ``design = true`` only.

A run never raises for what its inputs do: a closed loop that diverges (a
non-finite state) or runs away (the table beyond twice its half stroke) is a
row of status ``unstable``; a design or a run that cannot be computed for its
parameters (a :class:`~shaketable.errors.ShaketableError`, a singular
matrix, ...) a row of status ``error`` with the reason in ``message``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import DivergedError, ShaketableError, SimulationError
from ..params import ShakerParameters, replace_parameters
from ..sensors import Sensors
from .spec import CampaignSpec, Distribution

#: A closed loop whose table goes beyond this many half strokes has run away (an unstable loop held by the
#: valve's flow limit stays finite).
RUNAWAY_HALF_STROKES = 2.0

#: What every row says of its run besides the metrics: the model time simulated (s, every run of an iterated
#: drive) and the RK4 substeps per sample of the run scored. Its wall and CPU times are the timing's (``kernel_s``: the
#: compiled loop's, ``run_s``: the whole run's, ``kernel_cpu_s`` and ``cpu_s`` the same in CPU time of the worker's
#: thread), kept apart so that the results do not depend on the machine.
RUN_COLUMNS = ("simulated_time_s", "substeps")


@dataclass(frozen=True)
class DesignTask:
    """One controller design: ``key`` names it for the runs that use it; ``error`` why its model cannot be made."""

    key: str
    controller: str
    settings: Any
    params: ShakerParameters | None
    error: str = ""


@dataclass(frozen=True)
class RunTask:
    """One run of the campaign (case keys, drawn values in SI, the noise seed, the design it uses)."""

    run_id: str
    sample: int
    record: str
    g_level: float
    controller: str
    bench: str
    design_key: str
    values: tuple[tuple[str, float], ...]
    noise_seed: int


@dataclass(frozen=True)
class Shared:
    """What every run of a chunk reads: the spec, the base parameter set, the references, their scoring targets
    (:func:`shaketable.metrics.reference_target`, by the same keys), the designs, and the runs to make (a chunk
    names a slice of them, so that what is sent with each chunk is two numbers and the designs its runs use)."""

    spec: CampaignSpec
    base: ShakerParameters
    references: dict
    targets: dict
    designs: dict
    runs: tuple[RunTask, ...] = ()


def with_values(base: ShakerParameters, values: dict[str, float], distributions: tuple[Distribution, ...],
                origin: str) -> ShakerParameters:
    """``base`` with the dotted keys of ``values`` (SI) replaced, checked as a parameter file is
    (:func:`shaketable.params.replace_parameters`).

    A drawn value must lie in its key's physical range (or the range its
    distribution widens); the base set's own values are kept as accepted.
    """
    if not values:
        return base
    widened = {d.key: d.range for d in distributions if d.range is not None}
    return replace_parameters(base, values, origin, {k: widened[k] for k in values if k in widened})


def design_params(task_values: dict[str, float], spec: CampaignSpec, base: ShakerParameters,
                  g_level: float) -> ShakerParameters:
    """The design model of a run: the base set at its g-level with its ``design = true`` values."""
    known = {d.key for d in spec.distributions if d.design}
    return with_values(base.at_g(g_level), {k: v for k, v in task_values.items() if k in known},
                       spec.distributions, f"{spec.origin} (design values)")


def design(task: DesignTask):
    """A controller design, or the one-line reason it cannot be made (a string)."""
    from ..controllers.registry import design as design_controller

    params = task.params
    if task.error or params is None:  # no design model (params is None exactly when error says why)
        return task.error
    _prepare()
    try:
        return design_controller(task.controller, params, task.settings)
    except (ShaketableError, ArithmeticError, np.linalg.LinAlgError) as exc:
        return f"design of {task.controller} at {params.centrifuge.g_level:g} g: {exc}"


def run_chunk(work: tuple[Shared, dict, int, int]) -> list[dict]:
    """Play each run of a chunk, ``shared.runs[start:stop]`` for ``work = (shared, designs, start, stop)``, with the
    designs it uses by key (:func:`run_one`)."""
    shared, designs, start, stop = work
    _prepare()
    shared = dataclasses.replace(shared, designs=designs)
    return [run_one(shared, task) for task in shared.runs[start:stop]]


def run_one(shared: Shared, task: RunTask) -> dict:
    """One run: ``{"row": case keys, drawn values and metrics, "histories": {...} or None, its wall times
    "kernel_s" (the compiled loop), "metrics_s" (the scoring), "run_s" (the whole run), and its CPU times (of this
    thread, s: what other processes on its core do not count, what sharing the cache does) "kernel_cpu_s", "cpu_s"}``.
    """
    start, start_cpu = time.perf_counter(), time.thread_time()
    spec = shared.spec
    values = dict(task.values)
    row: dict[str, Any] = {"run_id": task.run_id, "sample": task.sample, "controller": task.controller,
                           "g_level": task.g_level, "record": task.record, "bench": task.bench,
                           "drive": spec.drive, "status": "ok", "message": "",
                           **{f"param.{k}": v for k, v in task.values}}
    metrics: dict[str, float] = {}
    histories, kernel, kernel_cpu, scoring = None, 0.0, 0.0, 0.0
    controller = shared.designs[task.design_key]
    try:
        if isinstance(controller, str):
            raise _Failed(controller)
        metrics, histories, (kernel, kernel_cpu), scoring, runaway = _play(shared, task, values, controller)
        if runaway:
            row.update(status="unstable", message=runaway)
    except DivergedError as exc:  # before ShaketableError, which it is
        row.update(status="unstable", message=str(exc))
    except (_Failed, ShaketableError, ArithmeticError, np.linalg.LinAlgError) as exc:
        row.update(status="error", message=str(exc))
    row.update({m: float(metrics.get(m, np.nan)) for m in (*spec.metrics, *RUN_COLUMNS)})
    return {"row": row, "histories": histories, "kernel_s": kernel, "metrics_s": scoring,
            "run_s": time.perf_counter() - start, "kernel_cpu_s": kernel_cpu, "cpu_s": time.thread_time() - start_cpu}


class _Failed(Exception):
    """A run that cannot be made (its design failed)."""


def replay(shared: Shared, task: RunTask, controller):
    """Play a run again (it gives the same histories): ``(reference, plant, simulation results)``, the last
    result the one scored."""
    return _simulate(shared, task, dict(task.values), controller)


def _simulate(shared: Shared, task: RunTask, values: dict[str, float], controller):
    from ..machine import bench_preset
    from ..controllers import Dither, friction_dither
    from ..drive import drive_type, play

    spec = shared.spec
    ref = shared.references[(task.record, task.g_level)]
    dt = ref.dt_s
    design = design_params(values, spec, shared.base, task.g_level)
    machine = with_values(shared.base.at_g(task.g_level), {k: v for k, v in values.items()
                                                           if not k.startswith("sensors.")},
                          spec.distributions, f"{spec.origin} (run {task.run_id})")
    preset = bench_preset(task.bench)
    sensors = _sensors(preset.sensors, values, task.noise_seed)
    bench = dataclasses.replace(preset, params=machine, sensors=sensors)
    plant = bench.plant(design, friction=spec.friction)
    simulated = bench.machine(design)  # the dither and the drive's limits are the machine's; design only designs
    dither = None
    if spec.dither == "auto" and spec.friction:
        dither = friction_dither(simulated, dt)
    elif isinstance(spec.dither, float) and spec.dither > 0.0:
        dither = Dither("sine", spec.dither, Dither.frequency_hz)
    results = play(plant, controller, ref, spec.drive, design=design, machine=simulated, sensors=sensors,
                   dither=dither, iterations=drive_type(spec.drive).corrections(spec.iterations)).results
    return ref, plant, results


def _play(shared: Shared, task: RunTask, values: dict[str, float], controller):
    from ..metrics import score_run

    ref, plant, results = _simulate(shared, task, values, controller)
    spec = shared.spec
    res = results[-1]
    start = time.perf_counter()
    target = shared.targets[(task.record, task.g_level)]
    metrics = score_run(target, res, spec.metrics)
    scoring = time.perf_counter() - start
    peak, half = float(np.max(np.abs(res.displacement_m))), plant.limits.half_stroke_m
    runaway = (f"the table ran away to {peak * 1e3:.4g} mm, beyond {RUNAWAY_HALF_STROKES:g} half strokes"
               if peak > RUNAWAY_HALF_STROKES * half else "")
    histories = None
    if spec.histories:
        cols = {**res.columns(), "desired_m": ref.displacement_m, "desired_acceleration_m_s2": ref.acceleration_m_s2}
        histories = {h: np.asarray(cols[h]) for h in spec.histories}
    metrics.update(simulated_time_s=sum(r.simulated_time_s for r in results), substeps=float(res.info["substeps"]))
    kernel = (sum(r.wall_time_s for r in results), sum(r.info["kernel_cpu_time_s"] for r in results))
    return metrics, histories, kernel, scoring, runaway


def _sensors(base: Sensors, values: dict[str, float], seed: int) -> Sensors:
    """``base`` with the drawn ``sensors.<field>`` values (noise RMS in SI, the delay in samples) and the run's
    noise seed."""
    given: dict[str, Any] = {k.partition(".")[2]: v for k, v in values.items() if k.startswith("sensors.")}
    if "delay_samples" in given:
        delay = given["delay_samples"]
        if delay != int(delay):
            raise SimulationError(f"sensors.delay_samples: must be a whole number of samples, got {delay!r}")
        given["delay_samples"] = int(delay)
    return dataclasses.replace(base, seed=seed, **given)


_PREPARED = False


def _prepare() -> None:
    """Once per process: a worker's settings (:func:`shaketable.study.runner.worker_setup`: one BLAS thread, freed
    memory kept), the rigid closed loop loaded (:func:`shaketable.simulate.warm_closed_loop`)."""
    global _PREPARED
    if _PREPARED:
        return
    from ..params import default_parameters
    from ..simulate import warm_closed_loop
    from ..study.runner import worker_setup

    worker_setup()
    warm_closed_loop(default_parameters())
    _PREPARED = True


def prepare_worker() -> None:
    """Initializer of a worker process (a process pool's ``initializer``, a Dask ``client.run``)."""
    _prepare()
