"""Campaigns: robustness Monte Carlo and sweeps of closed-loop runs, on a process pool or Dask, resumable.

A TOML spec (:mod:`shaketable.campaign.spec`) says which parameters vary and how
(:mod:`shaketable.campaign.sampling`), on which records, g-levels, controllers, benches and
drive methods; :func:`run_campaign` (:mod:`shaketable.campaign.run`) designs each controller
once, plays the runs in chunks on any :class:`concurrent.futures.Executor`
(:mod:`shaketable.campaign.executors`: a local process pool, a Dask cluster) through
:mod:`shaketable.campaign.worker`, saves them as they come (:mod:`shaketable.campaign.store`: Parquet, CSV, NPZ
histories, resume) and sums them up (:mod:`shaketable.campaign.robustness`: probability of
meeting each criterion, worst case, rank sensitivity, instabilities).
"""

from .robustness import robustness_tables
from .run import CampaignResult, run_campaign
from ..errors import SpecError
from .spec import CampaignSpec, load_campaign_spec, parse_campaign_spec

__all__ = ["CampaignResult", "CampaignSpec", "SpecError", "load_campaign_spec", "parse_campaign_spec",
           "robustness_tables",
           "run_campaign"]
