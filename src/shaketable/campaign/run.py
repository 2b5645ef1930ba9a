"""Running a campaign: the plan of runs, the designs once, the runs in chunks, the results saved as they come.

:func:`plan` turns a spec into its runs: every draw × controller × g-level ×
record × bench, each keyed by a hash of everything that decides its result
(:func:`run_key`), so that a resumed campaign recognises the runs it already
made and a changed spec does not reuse runs it no longer describes.

:func:`run_campaign` first reads and checks every input the spec names
(:func:`prepare`: the parameter file, the records, their references), so that
a mistake is one line before any worker or cluster starts, then runs it in two
stages on any :class:`concurrent.futures.Executor` (:func:`shaketable.study.runner.run_all`):
first every distinct design (controller × settings × g-level × the values
marked ``design = true``) once, then the runs in chunks, each chunk saved as
it completes (:mod:`shaketable.campaign.store`). Records are read and processed once, here, and
their references prepared once per g-level; the chunks share them
(:func:`shaketable.campaign.executors.share`). A run's result depends on its inputs only, not
on the workers or the chunking.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import os
import time
from collections.abc import Callable
from concurrent.futures import Executor, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..machine import bench_preset
from ..errors import ShaketableError, SpecError
from ..metrics import reference_target
from ..motion import ProcessedMotion, load_record, paper_record, prepare_reference, process, synthetic_record
from ..motion.processing import trim_quiet
from ..params import ShakerParameters, load_parameters, parameters_as_dict
from ..study.runner import run_all
from .executors import process_executor, share
from .robustness import robustness_tables
from .sampling import draw, noise_seed
from .spec import MAX_CAMPAIGN_SAMPLES, MAX_REFERENCE_SAMPLES, CampaignSpec, RecordSource, model_time_scale
from .spectra import report_spectra
from .store import Store
from .worker import DesignTask, RunTask, Shared, design, design_params, run_chunk


def _digest(data) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=repr).encode()).hexdigest()[:20]


def prepare(spec: CampaignSpec) -> tuple[ShakerParameters, dict[str, ProcessedMotion], dict]:
    """Every input the spec names, read and checked: ``(base parameter set, motions, references)``.

    Raises
    ------
    SpecError
        Naming the spec, its key and the reason: a parameter file or a record that cannot be read, a dither
        beyond the valve's current limit, a reference that cannot be made or is longer than the bounds of
        :mod:`shaketable.campaign.spec`.
    """
    try:
        base = load_parameters(spec.parameters_file)
    except (ShaketableError, OSError) as exc:
        raise SpecError(f"{spec.origin}: campaign.parameters_file: {exc}") from None
    limit = base.valve.current_limit
    if isinstance(spec.dither, float) and spec.dither > limit:
        raise SpecError(f"{spec.origin}: campaign.dither: {spec.dither * 1e3:g} mA is beyond the valve's current "
                        f"limit of {limit * 1e3:g} mA (valve.current_limit): it would be clipped")
    motions = load_motions(spec)
    return base, motions, references(spec, motions)


def load_motions(spec: CampaignSpec) -> dict[str, ProcessedMotion]:
    """Each record of the spec, read and processed once: ``{label: motion}``."""
    out = {}
    for source in spec.records:
        try:
            out[source.label] = process(_record(source))
        except (ShaketableError, OSError) as exc:
            raise SpecError(f"{spec.origin}: records: {source.label}: {exc}") from None
    return out


def _record(source: RecordSource):
    if source.path is not None:
        return load_record(source.path, component=source.component, units=source.units, dt_s=source.dt_s)
    if source.paper is not None:
        return paper_record(source.paper)
    if source.seed is not None:
        return synthetic_record(source.seed, duration_s=source.duration_s)
    raise SpecError("no file, paper earthquake or synthetic seed given for it")


def references(spec: CampaignSpec, motions: dict[str, ProcessedMotion]) -> dict:
    """The model-scale reference of each record at each g-level: ``{(label, g): Reference}``.

    Their lengths are checked before any is made (:func:`_check_lengths`).
    """
    rule = spec.reference
    trimmed = {label: motion if rule.trim is None else trim_quiet(motion, rule.trim)  # as prepare_reference would
               for label, motion in motions.items()}
    _check_lengths(spec, trimmed)
    out = {}
    for label, motion in motions.items():
        amplitude = 1.0 if rule.peak_m is None else rule.peak_m / motion.peak_displacement_m
        for g in spec.g_levels:
            try:
                out[(label, g)] = prepare_reference(
                    trimmed[label], g_level=g, time_scale=rule.time_scale,
                    length_scale=1.0 if rule.peak_m is not None else rule.length_scale, amplitude_scale=amplitude,
                    sample_time_s=rule.sample_time_s)
            except ShaketableError as exc:
                raise SpecError(f"{spec.origin}: reference: {label} at {g:g} g: {exc}") from None
    return out


def _check_lengths(spec: CampaignSpec, trimmed: dict[str, ProcessedMotion]) -> None:
    """Refuse a reference of more than :data:`~shaketable.campaign.spec.MAX_REFERENCE_SAMPLES` samples, or
    references of more than :data:`~shaketable.campaign.spec.MAX_CAMPAIGN_SAMPLES` all together."""
    rule, total = spec.reference, 0.0
    for label, motion in trimmed.items():
        for g in spec.g_levels:
            where = f"{spec.origin}: reference: {label} at {g:g} g"
            samples = motion.duration_s / model_time_scale(rule, g) / rule.sample_time_s
            total += samples
            if samples > MAX_REFERENCE_SAMPLES:
                raise SpecError(f"{where}: {samples:.4g} samples at model scale (reference.time_scale, rate_hz), more "
                                f"than the {MAX_REFERENCE_SAMPLES} a run may have")
            if total > MAX_CAMPAIGN_SAMPLES:
                raise SpecError(f"{where}: the references come to more than the {MAX_CAMPAIGN_SAMPLES} samples a "
                                "campaign may hold (records × g-levels; reference.time_scale, rate_hz): split it")


@dataclass(frozen=True)
class Plan:
    """A campaign's designs and runs, in plan order."""

    designs: dict[str, DesignTask]
    runs: list[RunTask]


def plan(spec: CampaignSpec, base: ShakerParameters, motions: dict[str, ProcessedMotion]) -> Plan:
    """Every run of the campaign and the designs they need (module docstring)."""
    common = {"base": {s: {k: e["value"] for k, e in entries.items()}
                       for s, entries in parameters_as_dict(base).items()},
              **{k: getattr(spec, k) for k in ("drive", "iterations", "dither", "friction", "metrics", "histories")},
              "reference": dataclasses.asdict(spec.reference),
              "design_keys": sorted(d.key for d in spec.distributions if d.design),
              "ranges": {d.key: d.range for d in spec.distributions if d.range is not None}}
    record_ids = {label: _digest([m.dt_s, hashlib.sha256(m.acceleration_m_s2.tobytes()).hexdigest()])
                  for label, m in motions.items()}
    designs: dict[str, DesignTask] = {}
    runs = []
    draws = [(draw(spec.distributions, spec.seed, i), noise_seed(spec.seed, i)) for i in range(spec.samples)]
    for name, settings in spec.controllers:
        for g in spec.g_levels:
            for label in motions:
                for bench in spec.benches:
                    for i, (values, seed) in enumerate(draws):
                        known = {k: v for k, v in values.items() if k in common["design_keys"]}
                        key = _digest([name, repr(settings), g, known, common["base"], common["ranges"]])
                        if key not in designs:
                            designs[key] = _design_task(key, name, settings, values, spec, base, g)
                        inputs = [common, record_ids[label], label, g, name, repr(settings),
                                  bench_preset(bench).as_dict(), values, seed]
                        runs.append(RunTask(_digest(inputs), i, label, g, name, bench, key,
                                            tuple(values.items()), seed))
    return Plan(designs, runs)


def _design_task(key: str, name: str, settings, values: dict, spec: CampaignSpec, base: ShakerParameters,
                 g: float) -> DesignTask:
    """The design of a run; a design model its drawn values make impossible is the runs' error, not the campaign's."""
    try:
        return DesignTask(key, name, settings, design_params(values, spec, base, g))
    except ShaketableError as exc:
        return DesignTask(key, name, settings, None, f"design model of {name} at {g:g} g: {exc}")


@dataclass(frozen=True)
class CampaignResult:
    """What a campaign leaves: one row per run, timings, the robustness tables, the files, and what was run now.

    Attributes
    ----------
    results, timing : pandas.DataFrame
        :mod:`shaketable.campaign.store`'s ``results`` and ``timing``.
    tables : dict of str to DataFrame
        :func:`shaketable.campaign.robustness.robustness_tables`.
    files : list of Path
        Written in the campaign folder.
    ran, reused : int
        Runs made by this call, and runs found done (``resume``).
    designs : int
        Designs made by this call.
    stages_s : dict of str to float
        Wall time of this call's stages, s: ``designs``, ``runs`` (0 when nothing was to do).
    spectra : list of dict
        :func:`shaketable.campaign.spectra.report_spectra` (empty unless asked for).
    """

    results: object
    timing: object
    tables: dict
    files: list[Path]
    ran: int
    reused: int
    designs: int
    stages_s: dict
    spectra: list


def run_campaign(spec: CampaignSpec, out_dir: str | Path, *, executor: Executor | None = None,
                 cluster: Callable[[], contextlib.AbstractContextManager[Executor]] | None = None,
                 workers: int | None = None, resume: bool = False, chunk_size: int | None = None,
                 progress: Callable[[int, int], None] | None = None, spectra: bool = False) -> CampaignResult:
    """Run a campaign into ``out_dir`` (module docstring).

    Parameters
    ----------
    spec : CampaignSpec
        From :func:`shaketable.campaign.spec.load_campaign_spec`.
    out_dir : path
        The campaign folder (:mod:`shaketable.campaign.store`); the caller holds its lock
        (:func:`shaketable.output.claim_folder`).
    executor : Executor, optional
        Where the designs and runs go (a Dask client's ``get_executor()``,
        ...); default a pool of ``workers`` prepared processes.
    cluster : callable, optional
        Instead of ``executor``: opens one (a context manager giving an Executor, e.g. ``lambda:
        dask_executor(scheduler)``), only once every input is checked (:func:`prepare`) and runs are to be made.
    workers : int, optional
        Processes of the default pool (default: the cores); also sizes the chunks.
    resume : bool
        Make only the runs the folder does not hold yet. Without it, a folder
        holding runs is refused.
    chunk_size : int, optional
        Runs per chunk (default: shrinking chunks, half the remaining runs per worker, 4 to 50 runs).
    progress : callable, optional
        ``progress(done, total)`` in runs, as chunks complete.
    spectra : bool
        Also play each controller's worst and median run again here for their PSA
        (:func:`shaketable.campaign.spectra.report_spectra`, the report's figures).
    """
    store = Store(Path(out_dir))
    if store.has_runs() and not resume:
        raise SpecError(f"{out_dir}: holds runs of a campaign already; pass --resume to finish it, or another --out")
    base, motions, refs = prepare(spec)
    the_plan = plan(spec, base, motions)
    done = store.done_ids() if resume else set()
    todo = [r for r in the_plan.runs if r.run_id not in done]
    needed = sorted({r.design_key for r in todo})
    stages: dict[str, float] = {"designs": 0.0, "runs": 0.0}
    designs: dict[str, Any] = {}  # a DiscreteController, or why it cannot be made (worker.design)
    targets = {key: reference_target(ref) for key, ref in refs.items()}
    if todo:
        opened = (cluster() if cluster is not None else process_executor(workers) if executor is None
                  else contextlib.nullcontext(executor))
        with opened as pool:
            stages, designs = _execute(spec, base, refs, targets, the_plan, todo, needed, store, pool, workers,
                                       chunk_size, progress)
    results, timing = store.collect([r.run_id for r in the_plan.runs])
    tables = robustness_tables(results, list(spec.criteria), list(spec.metrics))
    files = store.write_results(results, timing, tables)
    curves = []
    if spectra:
        shared = Shared(spec, base, refs, targets, designs)
        curves = report_spectra(shared, {r.run_id: r for r in the_plan.runs}, the_plan.designs, results)
    return CampaignResult(results, timing, tables, files, len(todo), len(the_plan.runs) - len(todo), len(needed),
                          stages, curves)


def _execute(spec, base, refs, targets, the_plan: Plan, todo: list[RunTask], needed: list[str], store: Store,
             executor: Executor, workers: int | None, chunk_size: int | None, progress) -> tuple[dict, dict]:
    """Stage 1, the designs; stage 2, the runs in chunks, each saved as it completes.

    What every chunk reads but the designs is placed on the workers (:func:`~shaketable.campaign.executors.share`)
    during stage 1, while they design, and each chunk carries the designs its runs use: on 2 local Dask workers the
    placing took 30-70 ms of stage 2 (Dask's broadcast: to one worker, then copied to the other), every worker
    waiting. Returns the stages' wall times and the designs by key.
    """
    start = time.perf_counter()
    chunks = _chunks(todo, chunk_size, workers or _workers(executor))
    whole = Shared(spec, base, refs, targets, {}, tuple(todo))
    with ThreadPoolExecutor(1) as background:  # what every chunk reads goes to the workers while they design
        shipped = background.submit(share, executor, whole)
        made = run_all(design, [the_plan.designs[k] for k in needed], executor=executor)
        shared = shipped.result()
    designed = time.perf_counter()
    designs = dict(zip(needed, made))

    def used(chunk: list[RunTask]) -> dict:
        return {r.design_key: designs[r.design_key] for r in chunk}

    if shared is whole:  # not scattered: send each chunk only what it reads
        def reads(chunk: list[RunTask]) -> tuple[Shared, dict, int, int]:
            cases = {(r.record, r.g_level) for r in chunk}
            return (Shared(spec, base, {k: refs[k] for k in cases}, {k: targets[k] for k in cases}, {}, tuple(chunk)),
                    used(chunk), 0, len(chunk))

        items = [reads(todo[c.start:c.stop]) for c in chunks]
    else:  # every worker holds every run: a chunk is where its runs start and stop, and the designs they use
        items = [(shared, used(todo[c.start:c.stop]), c.start, c.stop) for c in chunks]
    count = [0]

    def save(index: int, outputs: list[dict]) -> None:
        store.write_chunk(outputs)
        count[0] += len(outputs)
        if progress is not None:
            progress(count[0], len(todo))

    run_all(run_chunk, items, executor=executor, on_result=save)
    return {"designs": designed - start, "runs": time.perf_counter() - designed}, designs


def _chunks(todo: list[RunTask], size: int | None, workers: int) -> list[range]:
    """The runs in chunks of ``size``, or by default in shrinking chunks (factoring): each half the remaining runs
    per worker, at most 50 and at least 4 (fewer when the runs left do not give every worker 4), so that the last
    chunks are short and no worker waits long for the others at the end. Each chunk is the range of its runs'
    places in ``todo``.

    Half, not a quarter (guided scheduling's finer steps): a chunk costs this process about 7 ms of CPU (the
    scheduler's round trip, the result's transfer, the saving), taken from the workers' cores when there are as
    many workers as cores; measured on the campaign benchmark (200 runs, 2 workers), 23 chunks -> 14, this
    process's CPU 0.96-1.09 -> 0.76-0.89 ms a run, the end as short (the last chunks of 4 runs or fewer)."""
    if size is not None and size < 1:
        raise SpecError(f"chunk_size: must be at least 1 run, got {size!r}")
    chunks, i = [], 0
    while i < len(todo):
        left = len(todo) - i
        step = size or min(50, max(math.ceil(left / (2 * workers)), min(4, math.ceil(left / workers))))
        chunks.append(range(i, min(i + step, len(todo))))
        i += step
    return chunks


def _workers(executor: Executor) -> int:
    """Workers of an executor, as far as it says (else the cores)."""
    client = getattr(executor, "_client", None)
    if client is not None and hasattr(client, "nthreads"):
        return max(1, sum(client.nthreads().values()))
    return getattr(executor, "_max_workers", None) or os.cpu_count() or 1
