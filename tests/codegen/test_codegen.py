"""The C export of every registered controller, back to back against the simulator (issue 26).

Each controller is designed once at 10 g and exported in double and single precision (a short golden run); the
compiled code replays the simulator's controller inputs on the realistic bench and must give its command and
valve current to 1e-12 (double) and 1e-5 (single) of their peak, sample by sample. The whole study record at 1,
10 and 20 g and the closed loop on Mexico City are behind SHAKETABLE_SLOW.
"""

from __future__ import annotations

import os
import subprocess

import numpy as np
import pytest
from scipy.signal import sosfilt

from compiler_helper import compiler, compilers
from shaketable import CONTROLLERS, default_parameters, design_controller
from shaketable.codegen import NativeController, compile_c, export_c
from shaketable.codegen.coefficients import read_sections
from shaketable.codegen.golden import TOLERANCE, golden_run
from shaketable.controllers import friction_dither
from shaketable.machine import bench_preset

HERE = os.path.dirname(__file__)
SLOW = pytest.mark.skipif(not os.environ.get("SHAKETABLE_SLOW"), reason="the whole study records: set SHAKETABLE_SLOW")


@pytest.fixture(scope="module")
def params10():
    return default_parameters().at_g(10)


@pytest.fixture(scope="module")
def designs(params10):
    return {name: design_controller(name, params10) for name in CONTROLLERS}


@pytest.fixture(scope="module")
def exports(designs, params10, tmp_path_factory):
    """Every design exported (double and single, the auto dither, 300 golden samples) and built."""
    cc = compiler()
    out = {}
    for name, ctrl in designs.items():
        for precision in ("double", "single"):
            folder = tmp_path_factory.mktemp(f"{name}-{precision}")
            export_c(ctrl, folder, params10, precision=precision, dither=friction_dither(params10, ctrl.Ts_s),
                     golden_samples=300)
            out[name, precision] = (folder, NativeController(folder, cc))
    return out


def _realistic_run(ctrl, params, samples):
    """The controller's inputs and outputs over ``samples`` of its samples of a run on the realistic bench."""
    bench = bench_preset("realistic")
    ratio = max(1, round(ctrl.Ts_s / 2e-4))
    dt = ctrl.Ts_s / ratio
    t = np.arange(samples * ratio) * dt
    reference = 2e-3 * np.sin(2 * np.pi * 3.0 * t) * np.minimum(1.0, t / 0.1)
    return golden_run(ctrl, bench.plant(params), reference, sample_time_s=dt, sensors=bench.sensors,
                      dither=friction_dither(params, ctrl.Ts_s))


def _worst(code, expected):
    return float(np.max(np.abs(code - expected)) / np.max(np.abs(expected)))


@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_the_compiled_code_gives_the_simulators_command_sample_by_sample(designs, params10, exports, name,
                                                                          precision):
    """A run on the realistic bench (noise, one sample of delay, another machine): the code fed what the
    simulator's controller read answers what it answered, its nonlinear steps, dither and limit included."""
    ctrl = designs[name]
    run = _realistic_run(ctrl, params10, 600)
    native = exports[name, precision][1]
    out = native.replay(run.inputs, run.record_power_m2)
    assert _worst(out["command_a"], run.command_a) <= TOLERANCE[precision]
    assert _worst(out["valve_current_a"], run.valve_current_a) <= TOLERANCE[precision]
    assert _worst(out["feedforward_gain"], run.feedforward_gain) <= TOLERANCE[precision]
    if precision == "double" and ctrl.feedforward_adaptation is not None:
        assert np.ptp(run.feedforward_gain) > 1e-4  # the adaptation moved: its steps are checked


@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_the_golden_replay_builds_warning_free_and_passes(exports, name, precision, tmp_path):
    """main.c and the controller build with -std=c99 -Wall -Wextra -Werror on gcc and clang where present."""
    folder, native = exports[name, precision]
    for cc in compilers():
        program = compile_c([folder / "main.c", folder / f"{native.manifest['stem']}.c"],
                            tmp_path / f"replay-{os.path.basename(cc[0])}", shared=False, compiler=cc)
        proc = subprocess.run([str(program), str(folder / "golden.csv")], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "300 samples" in proc.stdout


def test_the_golden_replay_fails_on_a_mismatch(exports, tmp_path):
    """A command in golden.csv off by 1e-9 of its peak makes main.c exit 1; an unreadable row, 2."""
    folder, native = exports["lqg-ltr", "double"]
    program = compile_c([folder / "main.c", folder / f"{native.manifest['stem']}.c"], tmp_path / "replay",
                        shared=False, compiler=compiler())
    rows = (folder / "golden.csv").read_text().splitlines()
    values = np.loadtxt(folder / "golden.csv", delimiter=",", skiprows=1)
    k = int(np.argmax(np.abs(values[:, -2])))
    cells = rows[k + 1].split(",")
    cells[-2] = f"{float(cells[-2]) * (1 + 1e-9):.17g}"
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(rows[:k + 1] + [",".join(cells)] + rows[k + 2:]) + "\n")
    assert subprocess.run([str(program), str(bad)], capture_output=True).returncode == 1
    bad.write_text("\n".join(rows[:3] + ["1,2"]) + "\n")
    proc = subprocess.run([str(program), str(bad)], capture_output=True, text=True)
    assert proc.returncode == 2 and "line 4" in proc.stderr


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_a_harness_knowing_only_the_header_drives_the_code(exports, name, tmp_path):
    """tests/codegen/harness.c (st_reset, st_step, the channel names) gives the valve currents the code gives
    through ctypes for the same inputs."""
    folder, native = exports[name, "double"]
    stem = native.manifest["stem"]
    program = compile_c([os.path.join(HERE, "harness.c"), folder / f"{stem}.c"], tmp_path / "harness", shared=False,
                        compiler=compiler(), flags=("-I", str(folder), f'-DCONTROLLER_HEADER="{stem}.h"'))
    printed = np.array(subprocess.run([str(program)], capture_output=True, text=True, check=True).stdout.split(),
                       dtype=float)
    w = 2 * np.pi * 5.0
    waves = {"displacement_m": lambda t: 2e-3 * np.sin(w * t), "velocity_m_s": lambda t: 2e-3 * w * np.cos(w * t),
             "acceleration_m_s2": lambda t: -2e-3 * w * w * np.sin(w * t)}

    def channel(name, t):
        base, _, ahead = name.partition("+")
        return waves[base](t + int(ahead or 0) * native.sample_time_s) if base in waves else 0.0

    native.reset()
    ts = native.sample_time_s
    expected = [native.step([channel(m, k * ts - ts) for m in native.manifest["measurements"]],
                            [channel(r, k * ts) for r in native.manifest["references"]]) for k in range(200)]
    assert printed.size == 200
    assert _worst(printed, np.array(expected)) <= 1e-12
    assert np.max(np.abs(expected)) > 0.0


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_the_coefficient_files_are_the_controller(designs, exports, name):
    """state_space_*.csv read back are the matrices; each second-order-section path, filtered by scipy's sosfilt
    (sos_scipy.csv) and by CMSIS-DSP's df1 recurrence with its negated feedback terms (sos_cmsis.csv), plus the
    pure feedthrough inputs, is the state-space response to the same inputs."""
    ctrl = designs[name]
    folder = exports[name, "double"][0] / "coefficients"
    for key in "ABCD":
        matrix = np.loadtxt(folder / f"state_space_{key}.csv", delimiter=",", skiprows=1, ndmin=2)
        np.testing.assert_array_equal(matrix, np.atleast_2d(getattr(ctrl, key)))
    scipy_sos, cmsis_sos = read_sections(folder / "sos_scipy.csv"), read_sections(folder / "sos_cmsis.csv")
    assert list(scipy_sos) == list(cmsis_sos) and scipy_sos
    rng = np.random.default_rng(0)
    v = rng.normal(size=(400, ctrl.n_inputs)) * np.where(np.arange(ctrl.n_inputs) < len(ctrl.references), 1e-3, 1e-3)
    x = np.zeros(ctrl.n_states)
    u = np.empty(400)
    for k in range(400):
        u[k] = (ctrl.C @ x + ctrl.D @ v[k])[0]
        x = ctrl.A @ x + ctrl.B @ v[k]
    names = ctrl.input_names
    via_scipy = sum(sosfilt(scipy_sos[n], v[:, j]) if n in scipy_sos else ctrl.D[0, j] * v[:, j]
                    for j, n in enumerate(names))
    via_cmsis = sum(_cmsis_df1(cmsis_sos[n], v[:, j]) if n in cmsis_sos else ctrl.D[0, j] * v[:, j]
                    for j, n in enumerate(names))
    assert _worst(via_scipy, u) <= 1e-8
    assert _worst(via_cmsis, u) <= 1e-8


def _cmsis_df1(stages, x):
    """arm_biquad_cascade_df1's recurrence: y = b0 x + b1 x1 + b2 x2 + a1 y1 + a2 y2 (a1, a2 as stored)."""
    for b0, b1, b2, a1, a2 in stages:
        y = np.zeros_like(x)
        x1 = x2 = y1 = y2 = 0.0
        for k, xk in enumerate(x):
            y[k] = b0 * xk + b1 * x1 + b2 * x2 + a1 * y1 + a2 * y2
            x2, x1, y2, y1 = x1, xk, y1, y[k]
        x = y
    return x


def test_the_closed_loop_on_the_compiled_code_scores_as_the_python_one(designs, params10, exports):
    """simulate(native=...) on the realistic bench: the same histories, hence the same metrics (to 1e-9)."""
    from shaketable.simulate import simulate

    bench = bench_preset("realistic")
    ctrl = designs["three-variable"]
    t = np.arange(5000) * ctrl.Ts_s
    reference = 2e-3 * np.sin(2 * np.pi * 3.0 * t) * np.minimum(1.0, t / 0.1)
    kwargs = {"sensors": bench.sensors, "dither": friction_dither(params10, ctrl.Ts_s)}
    python = simulate(bench.plant(params10), ctrl, reference, **kwargs)
    native = simulate(bench.plant(params10), ctrl, reference, native=exports["three-variable", "double"][1], **kwargs)
    assert native.feedforward_gain is None and "controller_c" in native.info
    np.testing.assert_allclose(native.displacement_m, python.displacement_m, rtol=0, atol=1e-12 * 2e-3)
    band = (0.5, 50.0)
    a, b = native.metrics(band), python.metrics(band)
    for key, value in b.items():
        if isinstance(value, float) and np.isfinite(value):
            assert a[key] == pytest.approx(value, rel=1e-9, abs=1e-300), key


@SLOW
@pytest.mark.parametrize("g", [1.0, 10.0, 20.0])
def test_every_controller_matches_over_the_whole_study_record(g, tmp_path):
    """The issue's check: Mexico City at 1, 10 and 20 g on the realistic bench (Table 1 similitude, 5 mm peak),
    every controller, the whole record: double to 1e-12, single to 1e-5 of the peak command."""
    from records_helper import real_records

    from shaketable.motion import paper_record, prepare_reference, process

    real_records()
    params = default_parameters().at_g(g)
    motion = process(paper_record("mexico"))
    bench = bench_preset("realistic")
    for name in CONTROLLERS:
        ctrl = design_controller(name, params)
        ratio = max(1, round(ctrl.Ts_s / 2e-4))
        dt = ctrl.Ts_s / ratio
        ref = prepare_reference(motion, g_level=g, amplitude_scale=5e-3 / motion.peak_displacement_m,
                                sample_time_s=dt)
        dither = friction_dither(params, ctrl.Ts_s)
        run = golden_run(ctrl, bench.plant(params), ref.displacement_m, sample_time_s=dt, sensors=bench.sensors,
                         dither=dither)
        for precision in ("double", "single"):
            folder = tmp_path / f"{name}-{precision}-{g:g}"
            export_c(ctrl, folder, params, precision=precision, dither=dither, golden_samples=50)
            out = NativeController(folder, compiler()).replay(run.inputs, run.record_power_m2)
            worst = _worst(out["command_a"], run.command_a)
            print(f"{name} {g:g} g {precision}: {run.command_a.size} samples, worst {worst:.3g} of the peak command")
            assert worst <= TOLERANCE[precision]
            assert _worst(out["valve_current_a"], run.valve_current_a) <= TOLERANCE[precision]
