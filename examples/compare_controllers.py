"""Compare every registered controller on the same motion at several g-levels, on a bench with sensor noise.

Run: ``python examples/compare_controllers.py``.
"""

import shaketable as st

motion = st.process(st.synthetic_record(seed=1, duration_s=10.0))
sensors = st.Sensors(displacement_m=1e-6, seed=1)  # a 1 µm RMS displacement transducer
print(f"{'controller':10s} {'g':>4s} {'NRMSE':>8s} {'PSA ratio':>9s} {'u TV (A)':>9s} {'bandwidth (Hz)':>14s}")
for g in (1.0, 10.0):
    params = st.default_parameters().at_g(g)
    ref = st.prepare_reference(motion, g_level=g, length_scale=1.0, amplitude_scale=0.004 / motion.peak_displacement_m,
                               sample_time_s=2e-4)
    for name in st.CONTROLLERS:
        ctrl = st.design_controller(name, params)
        res = st.simulate(st.build_plant(params), ctrl, ref.displacement_m, sample_time_s=2e-4, sensors=sensors)
        m = {**res.metrics(ref.band_hz), **st.control_effort(res.command_a, 2e-4)}
        bw = ctrl.design["analysis"]["closed_loop_bandwidth_hz"]
        print(f"{name:10s} {g:4g} {m['nrmse']:8.4f} {m['rs_ratio']:9.3f} {m['command_tv_a']:9.3g} {bw:14.1f}")
