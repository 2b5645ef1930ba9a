"""Play a record on the shaker at 10 g (Table 1 similitude) with LQG-LTR, and score it.

Uses the Mexico City 1985 record when ``SHAKETABLE_RECORDS`` (or ../shared/records) has it,
otherwise the seeded synthetic motion. Run: ``python examples/run_record.py``.
"""

import shaketable as st
from shaketable.errors import RecordError

G_LEVEL = 10.0

params = st.default_parameters().at_g(G_LEVEL)
try:
    record = st.paper_record("mexico")
except RecordError:
    record = st.synthetic_record(seed=0, duration_s=20.0)
motion = st.process(record)
controller = st.design_controller("lqg-ltr", params)
# Prototype time / 10 as Table 1 says; the displacement normalised to a 5 mm peak to stay in stroke.
reference = st.prepare_reference(motion, g_level=G_LEVEL, length_scale=1.0, amplitude_scale=0.005 / motion.peak_displacement_m,
                                 sample_time_s=controller.Ts_s)
result = st.simulate(st.build_plant(params, "rigid"), controller, reference.displacement_m)
metrics = result.metrics(reference.band_hz)
print(f"{record.label()}: {result.simulated_time_s:.2f} s simulated in {result.wall_time_s:.2f} s")
for key in ("nrmse", "index_eq17", "rs_ratio", "delay_s"):
    print(f"  {key:12s} {metrics[key]:.4g}")
