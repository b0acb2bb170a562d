"""Issue 28: the verdicts at matched effort (figure 13 against the cost-optimal gain and
SDRE-local's pull, at two horizons), the cost-consensus fronts (figure 14) and the
opening paragraph of "Open question 2", on constructed tables with known answers; each
verdict is flipped by a doctored table."""

import numpy as np
import pandas as pd
import pytest

from replication.paper import checks
from replication.paper.claims import fig13, fig14
from replication.paper.claims._fair import dominated, front

R_, P_, N_ = checks.REPRODUCED, checks.PARTIAL, checks.NOT_REPRODUCED


def _map(height, n=6, per=10, X0_max=1.0, V0_max=1.0, gain=np.nan):
    """A sweep frame with probability 1 below V0 = ``height`` and 0 above."""
    rows = []
    X0 = np.linspace(X0_max / n, X0_max, n)
    V0 = np.linspace(V0_max / n, V0_max, n)
    for i, x in enumerate(X0):
        for j, v in enumerate(V0):
            rows += [{"ix": i, "iv": j, "rep": r, "X0": x, "V0": v, "consensus": v < height,
                      "gain": gain} for r in range(per)]
    return pd.DataFrame(rows)


GAINS = {"paper": 1.0, "tuned": 1.5, "pull": 2.0}


def _panels(sdre=0.6, local=None, T=10.0, R=1.0, forms=("mean", "symmetric")):
    """Panels of one radius and horizon: SDRE-local's region below ``sdre``, every local
    feedback's below 0.3 unless ``local[(form, kind)]`` says otherwise."""
    out = {("sdre", "", R, T): _map(sdre)}
    for form in forms:
        for kind, g in GAINS.items():
            out[form, kind, R, T] = _map((local or {}).get((form, kind), 0.3), gain=g)
    return out


def test_matched_region_verdict_ignores_the_paper_gain_and_needs_both_matched_gains():
    v = fig13.region_matched(_panels(), 0.8, 10.0)
    assert v.status == R_ and v.measured["T"] == 10.0
    # grid V0 = k/6: the 80 % crossings interpolate to 1/6 + 0.2/6 = 0.2 and 0.5333
    assert v.measured["area ratio", "sdre/mean tuned,R=1"] == pytest.approx(0.5333333 / 0.2)
    assert v.measured["gain", "sdre/mean pull,R=1"] == 2.0
    # the paper's gain beating SDRE-local is context: the verdict stands
    v = fig13.region_matched(_panels(local={("mean", "paper"): 0.9}), 0.8, 10.0)
    assert v.status == R_ and v.measured["verdict", "sdre/mean paper,R=1"] == "decrease"
    # the local feedback at SDRE-local's own pull as large: that form is not enlarged
    v = fig13.region_matched(_panels(local={("mean", "pull"): 0.6}), 0.8, 10.0)
    assert v.status == P_
    assert not v.measured["enlarged at matched gains", "mean,R=1"]
    assert v.measured["enlarged at matched gains", "symmetric,R=1"]
    # both forms beaten at the cost-optimal gain: not reproduced
    v = fig13.region_matched(_panels(local={("mean", "tuned"): 0.9,
                                            ("symmetric", "tuned"): 0.9}), 0.8, 10.0)
    assert v.status == N_
    # the other horizon's panels are not read
    both = {**_panels(T=10.0), **_panels(sdre=0.1, T=50.0)}
    assert fig13.region_matched(both, 0.8, 10.0).status == R_
    assert fig13.region_matched(both, 0.8, 50.0).status == N_


def test_horizon_agreement_flips_when_one_horizon_changes_its_verdict():
    short = fig13.region_matched(_panels(T=10.0), 0.8, 10.0)
    long = fig13.region_matched(_panels(T=50.0), 0.8, 50.0)
    v = fig13.horizons_agree({10.0: short, 50.0: long})
    assert v.status == R_ and v.measured["same at every horizon", "mean,R=1"]
    long = fig13.region_matched(_panels(T=50.0, local={("mean", "tuned"): 0.9}), 0.8, 50.0)
    v = fig13.horizons_agree({10.0: short, 50.0: long})
    assert v.status == P_
    assert v.measured["enlarged at T = 10", "mean,R=1"] and \
        not v.measured["enlarged at T = 50", "mean,R=1"]
    assert not v.measured["same at every horizon", "mean,R=1"]


def _fronts(points, members=4, threshold=1e-5):
    """A fronts table: ``points`` = {(family, role, value): (hits, J)} with ``hits`` the
    number of members reaching consensus (of ``members``, or of the given member list)."""
    rows = []
    for (family, role, value), (hits, J, *who) in points.items():
        mem = who[0] if who else list(range(members))
        for k, b in enumerate(mem):
            rows.append({"N": 20, "R": 1.0, "family": family, "role": role,
                         "parameter": "gain", "value": value, "member": b,
                         "J": J, "V_T": threshold / 10 if k < hits else 1.0})
    return pd.DataFrame(rows)


LOCAL = {("local_mean", "rival", 1.0): (2, 3.0), ("local_mean", "rival", 2.0): (3, 2.5),
         ("local_symmetric", "rival", 1.0): (1, 3.5)}


def test_front_points_and_pareto_domination():
    runs = _fronts({**LOCAL, ("sdre_local", "optimal", 0.25): (4, 2.4)})
    pts = front(runs, 1e-5)
    assert list(pts.family) == ["local_mean", "local_mean", "local_symmetric", "sdre_local"]
    np.testing.assert_allclose(pts.share, [0.5, 0.75, 0.25, 1.0])
    np.testing.assert_allclose(pts.median_J, [3.0, 2.5, 3.5, 2.4])
    cand, riv = pts[pts.role == "optimal"], pts[pts.role == "rival"]
    assert dominated(cand, riv).all()
    # an equal point does not dominate; equal share at lower cost does
    same = pd.DataFrame({"share": [0.75], "median_J": [2.5]})
    assert not dominated(same, riv.iloc[[1]]).any()
    cheaper = pd.DataFrame({"share": [0.75], "median_J": [2.4]})
    assert dominated(cheaper, riv.iloc[[1]]).all()
    # a higher share at a higher cost does not
    dear = pd.DataFrame({"share": [1.0], "median_J": [2.6]})
    assert not dominated(dear, riv.iloc[[1]]).any()


def test_front_verdict_flips_on_a_doctored_local_point():
    good = {**LOCAL, ("sdre_local", "optimal", 0.25): (4, 2.4),
            ("sdre_local", "optimal", 1.0): (2, 2.0)}
    v = fig14.fronts_dominate(_fronts(good), 1e-5)
    assert v.status == R_ and v.measured["front dominates", "sdre_local,R=1"]
    assert v.measured["undominated local points", "sdre_local,R=1"] == "none"
    # doctored: one local gain reaches every member more cheaply than any SDRE point
    bad = {**good, ("local_mean", "rival", 4.0): (4, 2.3)}
    v = fig14.fronts_dominate(_fronts(bad), 1e-5)
    assert v.status == N_
    assert v.measured["of them dominated", "sdre_local,R=1"] == 3
    assert v.measured["undominated local points", "sdre_local,R=1"] == "local_mean gain 4"
    # a learned family is judged only when asked for
    with_learned = {**bad, ("learned", "learned", 1.0): (4, 2.0)}
    assert fig14.fronts_dominate(_fronts(with_learned), 1e-5).status == N_
    v = fig14.fronts_dominate(_fronts(with_learned), 1e-5, roles=("learned",))
    assert v.status == R_ and fig14.learned_present(_fronts(with_learned))
    assert not fig14.learned_present(_fronts(bad))


def test_a_subset_family_is_judged_against_local_points_on_its_members():
    # MPC-local on members 0, 1; the local feedback reaches consensus on 2, 3 only
    local = {("local_mean", "rival", 1.0): (2, 3.0, [2, 3, 0, 1])}
    runs = _fronts({**local, ("mpc_local", "optimal", 1.0): (1, 2.9, [0, 1])})
    v = fig14.fronts_dominate(runs, 1e-5)
    # on all members the local share (50 %) equals MPC's; on MPC's members it is 0 %
    assert v.measured["members", "mpc_local,R=1"] == 2 and v.status == R_
    runs = _fronts({**local, ("mpc_local", "optimal", 1.0): (0, 2.9, [0, 1])})
    v = fig14.fronts_dominate(runs, 1e-5)
    assert v.status == R_   # same share 0 %, cheaper
    runs = _fronts({**local, ("mpc_local", "optimal", 1.0): (0, 3.1, [0, 1])})
    assert fig14.fronts_dominate(runs, 1e-5).status == N_


def test_opening_paragraph_follows_the_verdicts():
    short = fig13.region_matched(_panels(T=10.0), 0.8, 10.0)
    long = fig13.region_matched(_panels(T=50.0, local={("symmetric", "pull"): 0.9}), 0.8,
                                50.0)
    good = {**LOCAL, ("sdre_local", "optimal", 0.25): (4, 2.4)}
    text = fig13.answer(short, long, fig14.fronts_dominate(_fronts(good), 1e-5))
    assert text.startswith("**Answer.**")
    assert "at T = 10 for the mean form at R = 1 and the symmetric form at R = 1," in text
    assert "at T = 50 for the mean form at R = 1." in text
    assert "at T = 50 for the symmetric form at R = 1 (pull gain)" in text
    assert "dominates every local-feedback point at R = 1 (sdre_local)." in text
    assert "learned" not in text
    bad = {**good, ("local_mean", "rival", 4.0): (4, 2.3)}
    learned = fig14.fronts_dominate(_fronts({**bad, ("learned", "learned", 1.0): (4, 2.0)}),
                                    1e-5, roles=("learned",))
    text = fig13.answer(short, long, fig14.fronts_dominate(_fronts(bad), 1e-5), learned)
    assert "at no radius; at R = 1 none does (sdre_local at R = 1 leaves local_mean gain 4 " \
           "undominated)" in text
    assert text.endswith("The feedback learned from the optimum has a front dominating every "
                         "local-feedback point at R = 1.")


def test_ratio_table_gives_every_gain_at_every_horizon():
    by_T = {T: fig13.region_matched(_panels(T=T), 0.8, T) for T in (10.0, 50.0)}
    tab = fig13.ratio_table(by_T)
    assert tab.count("| 1 | mean |") == 2 and "2.667 (1.5)" in tab and "2.667 (2)" in tab


def test_front_table_lists_each_family_per_radius():
    bad = {**LOCAL, ("sdre_local", "optimal", 0.25): (4, 2.4),
           ("local_mean", "rival", 4.0): (4, 2.3)}
    tab = fig13.front_table(fig14.fronts_dominate(_fronts(bad), 1e-5))
    assert "| 1 | `sdre_local` | 4 | 100.00 % | 2.4 | 3/4 | no | local_mean gain 4 |" in tab
