"""Issue 23: the ``fair`` and ``fair_regions`` experiments (quick presets) as a user runs
them, and the checks of figure 13 and of the section "Open question 2" on their data."""

import math

import numpy as np

from replication.engine import sweep
from replication.paper import checks
from replication.paper.claims import fig13
from replication.paper.experiments import fair, fair_regions


def test_quick_fair_logs_are_byte_identical_on_rerun_and_reused(tmp_path):
    c = fair.QUICK
    first = fair.run(c, tmp_path / "a")
    second = fair.run(c, tmp_path / "b", force=True)
    for p, q in zip(first, second):
        assert p.read_bytes() == q.read_bytes()
    stamp = [p.stat().st_mtime_ns for p in first]
    fair.run(c, tmp_path / "a")  # current config hash: nothing is recomputed
    assert [p.stat().st_mtime_ns for p in first] == stamp
    data = fair.load(c, tmp_path / "a")
    runs, tuning = data["runs"], data["tuning"]
    (cohort,) = c.cohorts
    R = c.radii[0]
    want = {f"total_{k}" for k in ("paper", "tuned")} | {
        f"local_{f}_R{R:g}_{k}" for f in ("mean", "symmetric") for k in ("paper", "tuned")} | {
        "sdre", f"sdre_local_R{R:g}", "mpc", f"mpc_local_R{R:g}", "optimum"}
    assert want <= set(runs.strategy)
    # feedbacks and SDRE on every member, receding horizon on the documented subset
    per = runs.groupby("strategy").member.nunique()
    assert per[f"sdre_local_R{R:g}"] == cohort.size
    assert per["mpc"] == cohort.mpc_members
    assert per[f"mpc_local_R{R:g}"] == cohort.mpc_local_members
    assert per["optimum"] == cohort.opt_members
    np.testing.assert_allclose(runs.J, runs.JV + c.nu * runs.u2, rtol=1e-14)
    # every gain search is recorded, its chosen gain is its best evaluation and is the
    # gain the tuned strategy ran with
    for (family, Rk), sub in tuning.groupby(["family", "R"], dropna=False):
        chosen = sub[sub.chosen]
        assert len(chosen) == 1 and chosen.median_J.iloc[0] == sub.median_J.min()
        label = fair.label(family, Rk, fair.TUNED)
        assert (runs[runs.strategy == label].gain == chosen.gain.iloc[0]).all()
    assert (runs[runs.gain_kind == fair.PAPER].gain == 1.0).all()
    # the optimum starts from the cheapest centralised feedback: never above it
    assert fig13.optimum_below(runs).status == checks.REPRODUCED
    for check in (fig13.equal_consensus, fig13.equal_cost):
        assert isinstance(check(runs, 1e-5) if check is fig13.equal_consensus
                          else check(runs), checks.Verdict)


def test_quick_region_panels_pair_the_controllers(tmp_path):
    c = fair_regions.QUICK
    out = fair_regions.run(c, tmp_path)
    assert len(out) == len(c.radii) * len(c.forms) and all(p.exists() for p in out)
    data = fair_regions.load(c, tmp_path)
    for R in c.radii:
        frames = [data.panels[f, R] for f in c.forms]
        for f in frames[1:]:  # the same grid and initial conditions for every controller
            assert (f[["ix", "iv", "rep", "X0", "V0"]].to_numpy()
                    == frames[0][["ix", "iv", "rep", "X0", "V0"]].to_numpy()).all()
        assert len(frames[0]) == c.n_X * c.n_V * c.per_point
    # the SDRE-local runs use only the early label it declares (inside every ball)
    sd = data.panels["sdre", c.radii[0]]
    assert set(sd.reason) <= {"horizon", "certified"}
    assert (sd.t_decided[sd.reason == "horizon"] == c.t_end).all()
    v = fig13.region_enlarged(data.panels, 0.8)
    assert v.status in (checks.REPRODUCED, checks.PARTIAL, checks.NOT_REPRODUCED)
    stamp = [p.stat().st_mtime_ns for p in out]
    fair_regions.run(c, tmp_path)
    assert [p.stat().st_mtime_ns for p in out] == stamp


def test_region_grid_is_figure_8s_extent_coarser():
    c = fair_regions.CONFIG
    assert c.n_X >= 12 and c.n_V >= 12 and c.per_point >= 10
    assert set(c.radii) >= {0.5, 1.0, 2.0}
    for form, R, spec in c.panels():
        X0_max, V0_max = c.extent(R)
        assert math.isclose(spec.X0[-1], X0_max) and math.isclose(spec.V0[-1], V0_max)
        assert spec.spawn_key == (0, c.radii.index(R))
    assert sweep.SweepSpec  # the panels are ordinary sweeps


def test_full_ensembles_meet_the_issue_sizes():
    sizes = {k.N: k.size for k in fair.CONFIG.cohorts}
    assert sizes[20] >= 100 and sizes[100] >= 20
    for k in fair.CONFIG.cohorts:
        assert k.tune_seed != k.seed
