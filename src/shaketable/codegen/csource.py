"""The C99 source of a controller: one header and one source, no allocation, no library beyond ``<math.h>``.

The code does, per controller sample, exactly what the compiled closed loop
(:mod:`shaketable.plants.kernel`) does, in the same order and with the same
sums, so that a double build matches the simulator's controller to round-off:

1. ``u = D v + C x`` then ``x ← A x + B v``, ``v = [r, y]`` (the references,
   then the measurements: :class:`~shaketable.controllers.base.DiscreteController`),
   each sum over ``v`` first, then over ``x``;
2. with a feedforward adaptation (:mod:`~shaketable.controllers.adaptation`),
   ``u += (θ − 1) u_ff`` with the present ``θ``, then the regressor biquad,
   the reference power and ``θ`` advance;
3. with a flow linearisation (:mod:`~shaketable.controllers.flow_linearisation`),
   ``u`` times :func:`~shaketable.hydraulics.flow_linearising_gain` of the tared
   load pressure plus the design model's rest pressure.

That is ``st_command``; ``st_valve_current`` is the valve amplifier's part:
the dither (:class:`~shaketable.controllers.dither.Dither`, cosine phase, its
phase ``frac(f k T_s)`` computed in double whatever the precision, as the
simulator does) added, and the sum limited to ± the design's current limit;
``st_step`` is the two. The computation delay is the bench's, not the
controller's: none is in the code.

With ``precision="single"`` every stored number and every operation is
``float`` (``st_real``), the dither's phase excepted, on another realization
of the same linear map (:func:`single_precision_realization`): balanced
coordinates, and the state update in delta form ``x ← x + ((A − I) x + B v)``.
A controller at 5 kHz has poles within 1e-6 of 1 (an integrator), which a
``float`` ``A`` would move by a fraction of their distance to 1; in delta
form ``A − I`` keeps them, and balancing keeps every state's rounding at the
same weight in the output. On lqg-ltr at 10 g (2000 samples of the golden
run) the command differs from the simulator's by 1.5e-5 of its peak in the
original coordinates, 7.5e-6 in delta form, 1.6e-6 balanced and in delta form.
"""

from __future__ import annotations

import math
import re
import warnings

import numpy as np

from ..controllers.base import DiscreteController
from ..controllers.dither import Dither
from ..errors import DesignError

#: The C type of each precision.
PRECISIONS = {"double": "double", "single": "float"}


def c_identifier(name: str) -> str:
    """``name`` as a C file stem: lower case, every run of other characters than letters and digits as ``_``."""
    stem = re.sub(r"[^0-9a-zA-Z]+", "_", name).strip("_").lower()
    return stem if stem and not stem[0].isdigit() else f"st_{stem}"


def _literal(x: float, precision: str) -> str:
    """A C literal reading back as ``x`` in the precision (17 significant digits for double, 9 for float)."""
    if not math.isfinite(x):
        raise DesignError(f"C export: cannot write the non-finite number {x!r}")
    text = f"{float(x):.17g}" if precision == "double" else f"{float(np.float32(x)):.9g}"
    text = text if any(ch in text for ch in ".e") else text + ".0"
    return text if precision == "double" else text + "f"


def _array(values, precision: str, per_line: int = 4) -> str:
    flat = [_literal(v, precision) for v in np.ravel(values)]
    lines = [", ".join(flat[i:i + per_line]) for i in range(0, len(flat), per_line)]
    return "{\n    " + ",\n    ".join(lines) + "\n}"


def _matrix(values, precision: str) -> str:
    rows = [_array(row, precision).replace("\n", "\n    ") for row in np.atleast_2d(values)]
    return "{\n    " + ",\n    ".join(rows) + "\n}"


def _names(names) -> str:
    return "{" + ", ".join(f'"{n}"' for n in names) + "}"


def single_precision_realization(controller: DiscreteController) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A − I, B, C)`` of the controller in balanced coordinates (equal, diagonal controllability and
    observability gramians: ``x = T x_b``), or in its own coordinates when it has no balanced realization (a pole on
    the unit circle, a state that is not controllable or observable)."""
    from scipy.linalg import LinAlgError, LinAlgWarning, cholesky, solve_discrete_lyapunov, svd

    A, B, C = controller.A, controller.B, controller.C
    eye = np.eye(A.shape[0])
    try:
        if np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
            raise LinAlgError("a pole on or outside the unit circle")
        with warnings.catch_warnings():  # an ill-conditioned solve is judged by the gramians' singular values
            warnings.simplefilter("ignore", LinAlgWarning)
            lc = cholesky(solve_discrete_lyapunov(A, B @ B.T), lower=True)
            lo = cholesky(solve_discrete_lyapunov(A.T, C.T @ C), lower=True)
        u, sv, vt = svd(lo.T @ lc)
        if not np.all(sv > 1e-12 * sv[0]):
            raise LinAlgError("a state that is not controllable or observable")
        t = lc @ vt.T / np.sqrt(sv)
        ti = (u / np.sqrt(sv)).T @ lo.T
    except (LinAlgError, ValueError):
        return A - eye, B, C
    return ti @ A @ t - eye, ti @ B, C @ t


def header(controller: DiscreteController, stem: str, precision: str = "double") -> str:
    """The header ``<stem>.h``: the API of every exported controller and the complete state."""
    real = PRECISIONS[precision]
    guard = f"ST_{stem.upper()}_H"
    ad = controller.feedforward_adaptation
    power_note = "" if ad is not None else ": no adaptation, ignored"
    extra = ""
    if ad is not None:
        extra += ("    st_real theta;      /* adapted feedforward gain */\n"
                  "    st_real power_m2;   /* running power of the regressor, m^2 */\n"
                  "    st_real s1, s2;     /* the regressor biquad's states (transposed direct form II) */\n")
    return f"""/* {controller.name} at {controller.design.get('g_level', float('nan')):g} g, exported by shaketable.
 * One controller sample: st_step(s, y, r) reads the measurements y and the references r and returns the valve
 * current (A). C99, no allocation, only <math.h>. {precision} precision (st_real = {real}). */
#ifndef {guard}
#define {guard}

#include <stddef.h>

typedef {real} st_real;
#define ST_REAL_IS_DOUBLE {1 if precision == 'double' else 0}

#define ST_N_MEASUREMENTS {len(controller.measurements)}   /* order and names in st_measurement_names[] */
#define ST_N_REFERENCES {len(controller.references)}   /* order and names, preview shifts (+k samples), in st_reference_names[] */
#define ST_N_STATES {controller.n_states}

typedef struct st_state {{
    st_real x[ST_N_STATES];   /* the controller's states */
{extra}    unsigned long k;          /* samples since st_reset (the dither's clock) */
}} st_state;

extern const double st_sample_time_s;     /* s */
extern const double st_current_limit_a;   /* the design's valve current limit, A */
extern const char *const st_measurement_names[ST_N_MEASUREMENTS];
extern const char *const st_reference_names[ST_N_REFERENCES];
extern const size_t st_state_bytes;       /* sizeof(st_state), for a harness that allocates it itself */

/* To the design's rest state (states 0{', theta 1, power of a reference of 1 mm RMS' if ad is not None else ''}). */
void st_reset(st_state *s);
/* The record's mean square displacement (m^2) the adaptation's power starts at{power_note}. */
void st_set_record_power(st_state *s, double mean_square_m2);
/* One sample: the controller's command, A (before dither and limit); advances the controller's states. */
st_real st_command(st_state *s, const st_real y[ST_N_MEASUREMENTS], const st_real r[ST_N_REFERENCES]);
/* The valve amplifier: command plus dither, limited to +/- st_current_limit_a, A; advances the dither's clock. */
st_real st_valve_current(st_state *s, st_real command_a);
/* One sample: st_valve_current(s, st_command(s, y, r)), the valve current in A. */
st_real st_step(st_state *s, const st_real y[ST_N_MEASUREMENTS], const st_real r[ST_N_REFERENCES]);
/* The adapted feedforward gain theta (1 without adaptation). */
st_real st_feedforward_gain(const st_state *s);

#endif
"""


def source(controller: DiscreteController, stem: str, precision: str = "double", dither: Dither | None = None) -> str:
    """The source ``<stem>.c`` (module docstring)."""
    if precision not in PRECISIONS:
        raise DesignError(f"C export: precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    lit = lambda x: _literal(x, precision)  # noqa: E731
    suffix = "" if precision == "double" else "f"
    fl, ad = controller.flow_linearisation, controller.feedforward_adaptation
    p = len(controller.references)
    dither = dither or Dither()
    if dither.amplitude_a > 0.0:
        dither.check_sampling(controller.Ts_s)  # evaluated at every controller sample
    delta = precision == "single"
    a, b, c = single_precision_realization(controller) if delta else (controller.A, controller.B, controller.C)
    parts = [f"""/* {controller.name}: generated by shaketable (codegen), do not edit. */
#include "{stem}.h"
#include <math.h>

const double st_sample_time_s = {controller.Ts_s!r};
const double st_current_limit_a = {controller.current_limit_a!r};
const char *const st_measurement_names[ST_N_MEASUREMENTS] = {_names(controller.measurements)};
const char *const st_reference_names[ST_N_REFERENCES] = {_names(controller.references)};
const size_t st_state_bytes = sizeof(st_state);

#define ST_N_INPUTS (ST_N_REFERENCES + ST_N_MEASUREMENTS)
static const st_real ST_A[ST_N_STATES][ST_N_STATES] = {_matrix(a, precision)};{"  /* A - I (delta form) */" if delta else ""}
static const st_real ST_B[ST_N_STATES][ST_N_INPUTS] = {_matrix(b, precision)};
static const st_real ST_C[ST_N_STATES] = {_array(c, precision)};
static const st_real ST_D[ST_N_INPUTS] = {_array(controller.D, precision)};
"""]
    reset = ["    for (int i = 0; i < ST_N_STATES; i++) {\n        s->x[i] = 0;\n    }\n", "    s->k = 0;\n"]
    power = "    (void)s;\n    (void)mean_square_m2;\n"
    adapt = ""
    if ad is not None:
        lo, hi = ad.feedforward_inputs
        b0, b1, b2, a1, a2 = (lit(c) for c in ad.regressor)
        rate = lit(controller.Ts_s / ad.time_constant_s)
        from ..controllers.adaptation import POWER_FLOOR_M2

        reset.append(f"    s->theta = 1;\n    s->power_m2 = {lit(1e-6)};\n    s->s1 = 0;\n    s->s2 = 0;\n")
        power = "    s->power_m2 = (st_real)mean_square_m2;\n"
        adapt = f"""    {{   /* feedforward adaptation (controllers/adaptation.py) */
        st_real ff = 0;
        for (int j = {lo}; j < {hi}; j++) {{
            ff += ST_D[j] * v[j];
        }}
        u += (s->theta - 1) * ff;
        const st_real ref = v[{ad.reference_input}];
        const st_real phi = {b0} * ref + s->s1;
        s->s1 = {b1} * ref - {a1} * phi + s->s2;
        s->s2 = {b2} * ref - {a2} * phi;
        s->power_m2 += {rate} * (phi * phi - s->power_m2);
        s->theta += {rate} * (ref - v[{ad.measured_input}]) * phi / (s->power_m2 + {lit(POWER_FLOOR_M2)});
        s->theta = s->theta < {lit(ad.theta_min)} ? {lit(ad.theta_min)} : s->theta;
        s->theta = s->theta > {lit(ad.theta_max)} ? {lit(ad.theta_max)} : s->theta;
    }}
"""
    flow = ""
    if fl is not None:
        flow = f"""    if (u != 0) {{   /* flow linearisation (hydraulics.flow_linearising_gain, eq. 3 inverted) */
        const st_real p_l = v[{p + fl.channel}] + {lit(fl.rest_pressure_pa)};
        const st_real d = u > 0 ? {lit(fl.drop_pa)} - p_l : {lit(fl.drop_pa)} + p_l;
        const st_real root = d / sqrt{suffix}(sqrt{suffix}(d * d + {lit(fl.laminar_pa)} * {lit(fl.laminar_pa)}));
        u *= root * {lit(fl.max_gain)} <= {lit(fl.mean_root_pa05)} ? {lit(fl.max_gain)} : {lit(fl.mean_root_pa05)} / root;
    }}
"""
    shape = {"sine": f"cos{suffix}((st_real)(6.283185307179586 * phase))",
             "square": "(phase < 0.5 - 1e-9 || phase > 1.0 - 1e-9) ? (st_real)1 : (st_real)-1",
             "triangle": "(st_real)(4.0 * fabs(phase - 0.5) - 1.0)"}[dither.waveform]
    what = f"{dither.waveform} {dither.amplitude_a * 1e3:g} mA at {dither.frequency_hz:g} Hz"
    dither_code = "    (void)s;\n" if dither.amplitude_a == 0.0 else f"""    {{   /* dither (controllers/dither.py), {what} */
        const double cycles = {dither.frequency_hz!r} * ((double)s->k * st_sample_time_s);
        const double phase = cycles - floor(cycles);
        i += {lit(dither.amplitude_a)} * ({shape});
    }}
"""
    parts.append(f"""
void st_reset(st_state *s)
{{
{''.join(reset)}}}

void st_set_record_power(st_state *s, double mean_square_m2)
{{
{power}}}

st_real st_command(st_state *s, const st_real y[ST_N_MEASUREMENTS], const st_real r[ST_N_REFERENCES])
{{
    st_real v[ST_N_INPUTS];
    st_real x_new[ST_N_STATES];
    for (int j = 0; j < ST_N_REFERENCES; j++) {{
        v[j] = r[j];
    }}
    for (int j = 0; j < ST_N_MEASUREMENTS; j++) {{
        v[ST_N_REFERENCES + j] = y[j];
    }}
    st_real u = 0;
    for (int j = 0; j < ST_N_INPUTS; j++) {{
        u += ST_D[j] * v[j];
    }}
    for (int j = 0; j < ST_N_STATES; j++) {{
        u += ST_C[j] * s->x[j];
    }}
    for (int i = 0; i < ST_N_STATES; i++) {{
        st_real acc = 0;
        for (int j = 0; j < ST_N_INPUTS; j++) {{
            acc += ST_B[i][j] * v[j];
        }}
        for (int j = 0; j < ST_N_STATES; j++) {{
            acc += ST_A[i][j] * s->x[j];
        }}
        x_new[i] = {"s->x[i] + acc" if delta else "acc"};
    }}
    for (int i = 0; i < ST_N_STATES; i++) {{
        s->x[i] = x_new[i];
    }}
{adapt}{flow}    return u;
}}

st_real st_valve_current(st_state *s, st_real command_a)
{{
    st_real i = command_a;
{dither_code}    s->k++;
    if (i > (st_real)st_current_limit_a) {{
        i = (st_real)st_current_limit_a;
    }} else if (i < -(st_real)st_current_limit_a) {{
        i = -(st_real)st_current_limit_a;
    }}
    return i;
}}

st_real st_step(st_state *s, const st_real y[ST_N_MEASUREMENTS], const st_real r[ST_N_REFERENCES])
{{
    return st_valve_current(s, st_command(s, y, r));
}}

st_real st_feedforward_gain(const st_state *s)
{{
{'    return s->theta;' if ad is not None else '    (void)s;' + chr(10) + '    return 1;'}
}}
""")
    return "".join(parts)
