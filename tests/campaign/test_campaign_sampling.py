"""Campaign draws: each distribution's moments and law against scipy.stats; a draw depends on its index only."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from shaketable.campaign.sampling import draw, draw_value, noise_seed
from shaketable.campaign.spec import Distribution

N = 20_000


def _draws(dist: Distribution, seed: int = 11) -> np.ndarray:
    return np.array([draw_value(dist, seed, i) for i in range(N)])


@pytest.mark.parametrize("dist, law", [
    (Distribution("actuator.bulk_modulus", "uniform", (4e8, 8e8)), stats.uniform(loc=4e8, scale=4e8)),
    (Distribution("table.table_mass", "normal", (15.0, 2.0)), stats.norm(loc=15.0, scale=2.0)),
    (Distribution("valve.friction_per_acceleration", "lognormal", (5e-4, 0.5)), stats.lognorm(s=0.5, scale=5e-4)),
], ids=["uniform", "normal", "lognormal"])
def test_moments_and_law_match_scipy(dist, law):
    x = _draws(dist)
    mean, var, skew = law.stats(moments="mvs")
    se = np.sqrt(var / N)
    assert abs(x.mean() - mean) < 4 * se
    assert x.var() == pytest.approx(var, rel=0.05)
    assert stats.skew(x) == pytest.approx(float(skew), abs=0.15)
    assert stats.kstest(x, law.cdf).pvalue > 1e-3


def test_a_list_is_each_value_equally_likely_and_fixed_is_its_value():
    x = _draws(Distribution("sensors.displacement_m", "list", (0.0, 2e-6, 4e-6)))
    counts = np.array([np.sum(x == v) for v in (0.0, 2e-6, 4e-6)])
    assert counts.sum() == N
    assert stats.chisquare(counts).pvalue > 1e-3
    assert set(_draws(Distribution("actuator.stroke", "fixed", (0.1,)))[:50]) == {0.1}


def test_a_draw_depends_on_its_index_and_key_only():
    a = Distribution("actuator.bulk_modulus", "uniform", (4e8, 8e8))
    b = Distribution("table.table_mass", "normal", (15.0, 2.0))
    alone = [draw((a,), 5, i) for i in range(20)]
    both = [draw((b, a), 5, i) for i in reversed(range(20))][::-1]
    assert [d["actuator.bulk_modulus"] for d in alone] == [d["actuator.bulk_modulus"] for d in both]
    assert len({d["actuator.bulk_modulus"] for d in alone}) == 20
    assert draw((a,), 6, 0) != draw((a,), 5, 0)
    x, y = _draws(a)[:2000], _draws(b)[:2000]
    assert abs(stats.spearmanr(x, y).statistic) < 0.1  # the parameters' streams are independent


def test_noise_seeds_are_reproducible_and_distinct():
    seeds = [noise_seed(3, i) for i in range(200)]
    assert seeds == [noise_seed(3, i) for i in range(200)] and len(set(seeds)) == 200
    assert all(0 <= s < 2**32 for s in seeds)
