"""The experiments added for issue 8: seeded ensembles, the covering radius, the
convergence sample (independent reasons: the proven bounds they rely on)."""
import math

import numpy as np

from replication import theory
from replication.experiments import convergence, cover, ensembles


def test_ensemble_members_are_seeded_and_hit_their_targets():
    cfg = ensembles.LEADER_QUICK
    x, v, X0, V0 = ensembles.members(cfg)
    x2, v2, _, _ = ensembles.members(cfg)
    assert np.array_equal(x, x2) and np.array_equal(v, v2)
    lo, hi = cfg.X0_range
    assert np.all((X0 >= lo) & (X0 <= hi)) and len(set(X0)) == cfg.size
    xp = x - x.mean(1, keepdims=True)
    np.testing.assert_allclose((xp ** 2).sum((1, 2)) / cfg.N, X0, rtol=1e-12)
    other = ensembles.members(cfg.with_seed(cfg.seed + 1))[0]
    assert not np.array_equal(other, x)


def test_leader_horizon_is_where_the_bound_forces_consensus():
    for q in (0.05, 0.25, 1.0):
        T = ensembles.leader_horizon(q, 10.0)
        assert 10.0 * math.exp(-2 * q * T) <= 1e-5 < 10.0 * math.exp(-2 * q * (T - 1.0))


def test_covering_radius_is_the_first_certifying_radius():
    R = cover.covering_radius(2.0, 6.0, 20)
    assert theory.local_v0_max(2.0, 20, R) >= 6.0 > theory.local_v0_max(2.0, 20, R - 0.5)
    assert cover.COVER.R_cover == R
    # the corner is the hardest grid point: the bound decreases in X0
    assert all(theory.local_v0_max(x, 20, R) >= 6.0 for x in np.linspace(0.2, 2.0, 10))


def test_convergence_sample_picks_mixed_points_reproducibly():
    import pandas as pd
    rows = [{"ix": i, "iv": j, "rep": k, "consensus": (i + j + k) % 3 == 0 if i else True}
            for i in range(4) for j in range(3) for k in range(3)]
    frame = pd.DataFrame(rows).assign(X0=1.0, V0=1.0)
    cfg = convergence.ConvergenceConfig("c", (None,), (2,), seed=5)
    pts = convergence.sample(cfg, 0, 0, frame)
    assert pts == convergence.sample(cfg, 0, 0, frame) and len(pts) == 2
    assert all(ix > 0 for ix, _ in pts)            # column 0 is all consensus: never mixed


def test_a_seeded_convergence_study_reads_the_seeded_region_panels():
    seeded = convergence.CONVERGENCE.with_seed(7)
    assert seeded.seed == 7 and all(s.seed == 7 for s in seeded.studies)
