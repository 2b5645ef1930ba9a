"""The small campaign the campaign tests share (its TOML spec) and how they run it: a thread pool, in this process."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

from shaketable.campaign import parse_campaign_spec, run_campaign

SPEC = """
[campaign]
name = "small"
samples = 6
seed = 12
g_levels = [20]
metrics = ["nrmse", "acc_nrmse", "psa_within_10pct", "stroke_exceeded"]
histories = ["displacement_m", "desired_m"]

[records]
synthetic_seeds = [3]
synthetic_duration_s = 3.0

[controllers.gpc-rst]

[parameters."actuator.bulk_modulus"]
dist = "uniform"
low = 60000
high = 120000
unit = "psi"

[parameters."sensors.displacement_m"]
dist = "uniform"
low = 0
high = 5
unit = "mm"

[[criteria]]
metric = "nrmse"
op = "<="
threshold = 0.75
"""


def run_small(tmp_path, name, text=SPEC, workers=1, **kwargs):
    spec = parse_campaign_spec(text, "small.toml")
    with ThreadPoolExecutor(workers) as pool:
        return run_campaign(spec, tmp_path / name, executor=pool, workers=workers, **kwargs)
