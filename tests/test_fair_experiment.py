"""Issue 23: the ``fair`` and ``fair_regions`` experiments (quick presets) as a user runs
them, and the checks of figure 13 and of the section "Open question 2" on their data."""

import math
import shutil
from dataclasses import replace

import numpy as np
import pytest

from replication.engine import controls as C, sweep
from replication.paper import checks, experiments
from replication.paper.claims import fig13, fig14
from replication.paper.experiments import fair, fair_regions, fronts, learned
from replication.paper.experiments._common import config_hash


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


@pytest.fixture(scope="module")
def quick_fair(tmp_path_factory):
    """The quick ``fair`` logs, recorded once: the region maps and fronts read them."""
    root = tmp_path_factory.mktemp("fair")
    fair.run(fair.QUICK, root, progress=False)
    return root


def _with_fair(quick_fair, tmp_path):
    """``tmp_path`` with the quick logs of ``fair`` and ``learned`` (which the fronts
    and region maps read)."""
    for p in fair.paths(fair.QUICK, quick_fair):
        shutil.copy(p, tmp_path / p.name)
    learned.run(learned.QUICK, tmp_path)
    return tmp_path


def test_quick_region_panels_pair_the_controllers_at_every_gain(quick_fair, tmp_path):
    c = fair_regions.QUICK
    data_dir = _with_fair(quick_fair, tmp_path)
    out = fair_regions.run(c, data_dir, progress=False)
    per_T = len(c.radii) * (len(c.local_forms) * len(c.gains) + 2)   # + SDRE-local, learned
    assert len(out) == per_T * len(c.t_ends) and all(p.exists() for p in out)
    data = fair_regions.load(c, data_dir)
    tuning = fair.load(c.tuning, data_dir)["tuning"]
    for T in c.t_ends:
        for R in c.radii:
            frames = [f for (_, _, Rk, Tk), f in data.panels.items() if Rk == R and Tk == T]
            assert len(frames) == per_T // len(c.radii)
            for f in frames[1:]:  # the same grid and initial conditions for every controller
                assert (f[["ix", "iv", "rep", "X0", "V0"]].to_numpy()
                        == frames[0][["ix", "iv", "rep", "X0", "V0"]].to_numpy()).all()
            assert len(frames[0]) == c.n_X * c.n_V * c.per_point
            for form in c.local_forms:
                # the tuned panel ran at the gain fair chose, the pull panel at 1/sqrt(nu)
                chosen = tuning[(tuning.N == c.tuning_N) & (tuning.family == f"local_{form}")
                                & (tuning.R == R) & tuning.chosen]
                assert data.gain(form, "tuned", R, T) == chosen.gain.iloc[0]
                assert data.gain(form, "pull", R, T) == 1 / math.sqrt(c.nu)
                assert data.gain(form, "paper", R, T) == 1.0
            assert data.gain("learned", "", R, T) == 1.0   # the learned feedback as fitted
    # the SDRE-local runs use only the early label it declares (inside every ball)
    for T in c.t_ends:
        sd = data.panels["sdre", "", c.radii[0], T]
        assert set(sd.reason) <= {"horizon", "certified"}
        assert (sd.t_decided[sd.reason == "horizon"] == T).all()
    # the initial conditions do not depend on the horizon either
    (R,) = c.radii
    a, b = (data.panels["sdre", "", R, T] for T in c.t_ends)
    assert (a[["X0", "V0"]].to_numpy() == b[["X0", "V0"]].to_numpy()).all()
    for T in c.t_ends:
        v = fig13.region_matched(data.panels, 0.8, T)
        assert v.status in (checks.REPRODUCED, checks.PARTIAL, checks.NOT_REPRODUCED)
    stamp = [p.stat().st_mtime_ns for p in out]
    fair_regions.run(c, data_dir)
    assert [p.stat().st_mtime_ns for p in out] == stamp


def test_region_maps_need_the_recorded_gains_and_follow_their_inputs(quick_fair, tmp_path):
    with pytest.raises(FileNotFoundError,
                       match="fair-tuning.mcap, which is missing.*replication run fair"):
        fair_regions.run(fair_regions.QUICK, tmp_path)
    for p in fair.paths(fair.QUICK, quick_fair):
        shutil.copy(p, tmp_path / p.name)
    with pytest.raises(FileNotFoundError,
                       match="learned.mcap, which is missing.*replication run learned"):
        fair_regions.run(fair_regions.QUICK, tmp_path)
    assert experiments.FAIR_REGIONS.after == ("fair", "learned")
    assert experiments.FRONTS.after == ("fair", "learned")
    # an edit of fair's config (here its gain search) changes the maps' numbers key
    other = replace(fair_regions.QUICK, tuning=replace(fair.QUICK, scan=5))
    assert config_hash(other) != config_hash(fair_regions.QUICK)
    other = replace(fronts.QUICK, fair=replace(fair.QUICK, mpc_iterations=6))
    assert config_hash(other) != config_hash(fronts.QUICK)
    with pytest.raises(ValueError, match="gains"):
        replace(fair_regions.QUICK, gains=("paper", "best"))
    with pytest.raises(ValueError, match="t_ends"):
        replace(fair_regions.QUICK, t_ends=())
    with pytest.raises(ValueError, match="tuning_N"):
        replace(fair_regions.QUICK, tuning_N=7)
    seeded = fair_regions.CONFIG.with_seed(5)
    assert seeded.tuning == fair.CONFIG.with_seed(5)


def test_quick_fronts_copy_fairs_receding_rows_and_run_every_family(quick_fair, tmp_path):
    c = fronts.QUICK
    data_dir = _with_fair(quick_fair, tmp_path)
    (out,) = fronts.run(c, data_dir, progress=False)
    runs = fronts.load(c, data_dir)
    cohort = c.cohort()
    for f in c.families:
        rows = runs[runs.family == f.name]
        assert sorted(rows.value.unique()) == sorted(f.values)
        assert set(rows.role) == {f.role} and set(rows.R) == set(c.radii)
        size = getattr(cohort, f.subset) if f.subset else cohort.size
        assert (rows.groupby(["R", "value"]).member.nunique() == size).all()
    np.testing.assert_allclose(runs.J, runs.JV + c.fair.nu * runs.u2, rtol=1e-14)
    # at fair's own horizon the receding-horizon rows are fair's, bit for bit ...
    mpc = runs[runs.family == "mpc_local"]
    copied = mpc[mpc.source == "fair"]
    assert set(copied.value) == {c.fair.H} and set(mpc[mpc.source == "fronts"].value)
    recorded = fair.load(c.fair, data_dir)["runs"]
    recorded = recorded[recorded.family == "mpc_local"].sort_values(["R", "member"])
    for col in ("J", "V_T", "t_consensus"):
        assert copied.sort_values(["R", "member"])[col].to_numpy().tobytes() == \
            recorded[col].to_numpy().tobytes()
    # ... and what a fresh run of that controller gives
    b = int(copied.member.iloc[0])
    x0, v0, *_ = fair._members(cohort)
    ctl = fronts.mpc_local(c, float(copied.R.iloc[0]), c.fair.H, data_dir)
    V, JV, u2 = fair._mpc_member((ctl, x0[b], v0[b], c.fair.t_end))
    assert float(JV + c.fair.nu * u2) == copied.J.iloc[0]
    # the SDRE prices are the isolated-ball pulls of the local gains' range
    sd = runs[runs.family == "sdre_local"]
    assert set(1 / np.sqrt(sd.value.unique())) <= {0.25, 0.5, 1.0, 2.0, 4.0, 8.0}
    v = fig14.fronts_dominate(runs, 1e-5)
    assert v.status in (checks.REPRODUCED, checks.PARTIAL, checks.NOT_REPRODUCED)
    # a rerun reuses the log, a forced one gives the same bytes
    first = out.read_bytes()
    stamp = out.stat().st_mtime_ns
    fronts.run(c, data_dir)
    assert out.stat().st_mtime_ns == stamp
    fronts.run(c, data_dir, force=True, progress=False)
    assert out.read_bytes() == first


def test_a_family_is_one_entry(quick_fair, tmp_path):
    """A learned family (here a stand-in Local control) is one more Family; the fronts
    and the learned verdict pick it up."""
    data_dir = _with_fair(quick_fair, tmp_path)
    extra = fronts.Family("learned", fronts.LEARNED, "gain", (1.0, 2.0),
                          lambda c, R, g, data_dir: C.Local(R=R, gamma=g, form="mean"))
    c = replace(fronts.QUICK, families=fronts.QUICK.families[:2] + (extra,))
    fronts.run(c, data_dir, progress=False)
    runs = fronts.load(c, data_dir)
    assert fig14.learned_present(runs) and set(runs.family) == {
        "local_mean", "local_symmetric", "learned"}
    v = fig14.fronts_dominate(runs, 1e-5, roles=(fronts.LEARNED,))
    assert v.measured["local-feedback points", f"learned,R={c.radii[0]:g}"] == 6
    with pytest.raises(ValueError, match="role"):
        fronts.Family("x", "best", "gain", (1.0,), extra.make)
    with pytest.raises(ValueError, match="values"):
        fronts.Family("x", fronts.RIVAL, "gain", (1.0, 1.0), extra.make)
    with pytest.raises(ValueError, match="subset"):
        fronts.Family("x", fronts.RIVAL, "gain", (1.0,), extra.make, subset="size")
    with pytest.raises(ValueError, match="distinct names"):
        replace(c, families=(extra, extra))
    with pytest.raises(ValueError, match="radii"):
        replace(c, radii=(3.0,))


def test_fronts_meet_the_issue_sizes():
    c = fronts.CONFIG
    fams = {f.name: f for f in c.families}
    assert set(c.radii) == {0.5, 1.0, 2.0} and c.N == 20 and c.cohort().size >= 100
    for form in ("local_mean", "local_symmetric"):
        g = fams[form].values
        assert len(g) >= 8 and min(g) == 0.25 and max(g) == 8.0
    assert len(fams["sdre_local"].values) >= 6 and len(fams["mpc_local"].values) >= 2
    assert fams["mpc_local"].subset == "mpc_local_members"
    assert {f.role for f in c.families} >= {fronts.RIVAL, fronts.OPTIMAL}


def test_region_grid_is_figure_8s_extent_coarser():
    c = fair_regions.CONFIG
    assert c.n_X >= 12 and c.n_V >= 12 and c.per_point >= 10
    assert set(c.radii) >= {0.5, 1.0, 2.0} and max(c.t_ends) >= 50
    assert set(c.gains) == {"paper", "tuned", "pull"}
    tuned = {(f, R): 1.5 for f in c.local_forms for R in c.radii}
    tuned.update({("learned", R): C.PairwiseLocal(R, (1.0,), normalise="ball")
                  for R in c.radii})
    for (form, kind, R, T), spec in c.panels(tuned):
        X0_max, V0_max = c.extent(R)
        assert math.isclose(spec.X0[-1], X0_max) and math.isclose(spec.V0[-1], V0_max)
        assert spec.spawn_key == (0, c.radii.index(R)) and spec.t_end == T
        if form == "learned":
            assert spec.control is tuned["learned", R]
        elif form != "sdre":
            assert spec.control.gamma == {"paper": 1.0, "tuned": 1.5, "pull": 2.0}[kind]
    assert sweep.SweepSpec  # the panels are ordinary sweeps


def test_full_ensembles_meet_the_issue_sizes():
    sizes = {k.N: k.size for k in fair.CONFIG.cohorts}
    assert sizes[20] >= 100 and sizes[100] >= 20
    big = next(k for k in fair.CONFIG.cohorts if k.N == 100)
    assert big.sdre_local_members >= 20 and big.mpc_local_members >= 4   # issue 28 item 5
    for k in fair.CONFIG.cohorts:
        assert k.tune_seed != k.seed
