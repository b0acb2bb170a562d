"""The verdicts of replication.checks and of the claim declarations on synthetic data
whose answer is known, including data on which a check must fail."""
import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from replication import checks, controls, theory
from replication.claims import _regions as region_maps
from replication.claims import convergence as convergence_study
from replication.claims import errata, fig01, fig02, fig04, fig05, fig06, fig07, fig08, methods

R_, P_, N_ = checks.REPRODUCED, checks.PARTIAL, checks.NOT_REPRODUCED


# --------------------------------------------------------------------------- helpers

def run_from_V(t, V, x_final=None, v_final=None):
    t = np.asarray(t, float)
    return SimpleNamespace(t=t, V=np.asarray(V, float), X=np.ones_like(t), x=None, v=None,
                           x_final=x_final, v_final=v_final)


def exp_runs(rates, t_end=150.0, dt=0.5):
    """label -> run with V = exp(-rate t), floored at 1e-32 like round-off."""
    t = np.arange(0.0, t_end + dt / 2, dt)
    return {f"k{k}": run_from_V(t, np.maximum(np.exp(-r * t), 1e-32)) for k, r in enumerate(rates)}


def sweep_frame(X0, V0, rule, per_point=4, exact=None, reason=None, V_fail=1.0):
    """A sweep frame: run (i, j, k) reaches consensus iff rule(X0_i, V0_j, k)."""
    rows = []
    for i, x in enumerate(X0):
        for j, v in enumerate(V0):
            for k in range(per_point):
                ok = bool(rule(x, v, k))
                rows.append({"ix": i, "iv": j, "rep": k, "X0": x, "V0": v, "consensus": ok,
                             "reason": (reason(x, v, k) if reason else
                                        ("diameter" if ok else "separated")),
                             "t_decided": 100.0, "V_decided": 1e-9 if ok else V_fail,
                             "X_decided": 1.0,
                             "exact": ok if exact is None else bool(exact(x, v, k))})
    return pd.DataFrame(rows)


def grid_values(n, vmax):
    return [vmax * (k + 1) / n for k in range(n)]


def two_bound(X0, R):
    return theory.two_agent_v0_max_worst(X0, R=R)


# --------------------------------------------------------------------------- Verdict

def test_verdict_rejects_unknown_status_and_combine():
    with pytest.raises(ValueError, match="status"):
        checks.Verdict("fine", {}, "rule")
    v = {s: checks.Verdict(s, {}, "") for s in checks.STATUSES}
    assert checks.combine(v[R_], v[R_]) == R_
    assert checks.combine(v[N_], v[N_]) == N_
    assert checks.combine(v[R_], v[N_]) == P_
    assert checks.combine(v[P_]) == P_


def test_every_threshold_is_documented_and_used():
    """Every threshold is read by some verdict function (not only listed in a
    declaration's ``thresholds``) in checks.py, _regions.py or a claim module."""
    import inspect
    from replication import claims
    mods = (checks, region_maps) + claims.modules()
    code = [line for m in mods for line in inspect.getsource(m).splitlines()
            if "thresholds=" not in line]
    defined = inspect.getsource(checks).split("THRESHOLDS = {k: v")[0]
    for key in checks.THRESHOLDS:
        assert f'"{key}"' in defined and checks.REASONS[key], key
        uses = sum(line.count(f'"{key}"') for line in code) - defined.count(f'"{key}"')
        assert uses >= 1, key


# --------------------------------------------------------------------------- leader / perturbed

def test_all_reach_consensus():
    t = np.linspace(0, 10, 11)
    good = {"a": run_from_V(t, np.logspace(0, -8, 11)), "b": run_from_V(t, np.logspace(0, -6, 11))}
    assert checks.all_reach_consensus(good).status == R_
    some = dict(good, c=run_from_V(t, np.logspace(0, -3, 11)))
    v = checks.all_reach_consensus(some)
    assert v.status == P_ and v.measured["runs_in_consensus"] == 2
    none = {"c": run_from_V(t, np.logspace(0, -3, 11))}
    assert checks.all_reach_consensus(none).status == N_


def test_faster_with_monotone_times():
    runs = exp_runs([0.2, 0.5, 1.0, 2.0])        # faster decay for larger parameter
    q = {"k0": 0.05, "k1": 0.1, "k2": 0.25, "k3": 1.0}
    v = checks.faster_with(runs, q, "q")
    assert v.status == R_
    times = [v.measured["t_consensus", f"q={x:g}"] for x in (0.05, 0.1, 0.25, 1.0)]
    assert times == sorted(times, reverse=True)
    assert times[0] == pytest.approx(math.log(1e5) / 0.2, abs=0.5)


def test_faster_with_fails_when_not_monotone():
    runs = exp_runs([0.2, 1.0, 0.5, 2.0])        # third parameter slower than the second
    q = {"k0": 0.05, "k1": 0.1, "k2": 0.25, "k3": 1.0}
    assert checks.faster_with(runs, q, "q").status == N_
    tied = exp_runs([0.2, 0.5, 0.5, 2.0])
    assert checks.faster_with(tied, q, "q").status == P_
    never = exp_runs([1e-3, 1e-3, 1.0, 2.0])     # two runs never reach 1e-5: no order
    assert checks.faster_with(never, q, "q").status == N_


def test_proven_rate_respected():
    q = {"k0": 0.05, "k1": 0.5}
    ok = exp_runs([2 * 0.05 * 1.1, 2 * 0.5 * 1.3])
    v = fig02.proven_rate_respected(ok, q, "q")
    assert v.status == R_
    assert v.measured["rate_fit", "q=0.05"] == pytest.approx(0.11, rel=1e-9)
    # the floor: the fit stops before V reaches round-off
    assert v.measured["rate_fit", "q=0.5"] == pytest.approx(1.3, rel=1e-9)
    slow = exp_runs([2 * 0.05 * 0.8, 2 * 0.5 * 1.3])
    assert fig02.proven_rate_respected(slow, q, "q").status == N_
    # fast on average but one interval slower than 2q: only the fit respects the bound
    t = np.arange(0.0, 150.5, 0.5)
    logV = -0.2 * t
    logV[t > 20] += 0.05 * np.minimum(t[t > 20] - 20, 1.0)    # V briefly decays at rate 0.15
    kinked = {"k0": run_from_V(t, np.exp(logV))}
    assert fig02.proven_rate_respected(kinked, {"k0": 0.09}, "q").status == P_


def _perturbed_run(rate, N=6, frames=41, dt=0.5, seed=0):
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(-1, 1, (N, 2))
    w = rng.uniform(-1, 1, (N, 2))
    w -= w.mean(0)
    w /= np.sqrt((w * w).sum() / N)
    t = np.arange(frames) * dt
    x = np.broadcast_to(x0, (frames, N, 2)).copy()
    v = np.array([0.3, -0.2]) + w[None] * np.exp(-0.5 * rate * t)[:, None, None]
    V = ((v - v.mean(1, keepdims=True)) ** 2).sum((1, 2)) / N
    return SimpleNamespace(t=t, V=V, x=x, v=v, X=np.ones(frames), x_final=x[-1], v_final=v[-1])


def test_perturbed_rates_against_two_alpha():
    ctl = {"a": controls.Perturbed(alpha=0.5, beta=10.0, eps=1e-5)}
    v = fig04.perturbed_rates({"a": _perturbed_run(rate=1.2)}, ctl)
    assert v.status == R_
    assert v.measured["rate_fit", "alpha=0.5"] == pytest.approx(1.2, rel=1e-9)
    # |Delta_i| / |v_i^perp| at eps = 1e-5: small, of order eps N log(1 + r^2)
    assert 0 < v.measured["ell_max", "alpha=0.5"] < 1e-3
    assert abs(v.measured["phi_max", "alpha=0.5"]) < 1e-3
    bad = fig04.perturbed_rates({"a": _perturbed_run(rate=0.6)}, ctl)
    assert bad.status == N_


def test_weak_perturbation_is_said_and_the_theorem_check():
    # eps = 1e-5 on a synthetic run: the perturbed-rate verdict says it is too weak
    weak = controls.Perturbed(alpha=0.5, beta=10.0, eps=1e-5)
    v = fig04.perturbed_rates({"a": _perturbed_run(rate=1.2)}, {"a": weak})
    assert v.measured["effect", "alpha=0.5"] < 0.5 and "too weak" in v.note
    assert fig04.perturbed_theorem({"a": _perturbed_run(rate=1.2)}, {"a": weak}).status == P_
    # eps = 1, beta = 1: strong (beta |phi| / alpha ~ 1.9), phi < 0 < alpha / beta, so the
    # theorem's rate is 2 alpha = 1: met by a fast decay, not by a slow one
    strong = controls.Perturbed(alpha=0.5, beta=1.0, eps=1.0)
    ok = fig04.perturbed_theorem({"a": _perturbed_run(rate=3.0, frames=21)}, {"a": strong})
    assert ok.status == R_ and ok.measured["effect", "alpha=0.5"] >= 0.5
    assert ok.measured["rate_theorem", "alpha=0.5"] == pytest.approx(1.0)
    bad = fig04.perturbed_theorem({"a": _perturbed_run(rate=0.01, frames=21)}, {"a": strong})
    assert bad.status == N_


def test_perturbation_stats_match_definition():
    run = _perturbed_run(rate=1.0, frames=3)
    ctl = controls.Perturbed(alpha=1.0, beta=10.0, eps=0.3)
    st = fig04.perturbation_stats(run, ctl, 1e-12)
    from replication.dynamics import distances
    D = ctl.perturbation(run.x, run.v, distances(run.x))
    vp = run.v - run.v.mean(1, keepdims=True)
    ratio = np.linalg.norm(D, axis=-1) / np.linalg.norm(vp, axis=-1)
    assert st["ell"] == pytest.approx(ratio.max())
    assert st["frames"] == 3


# --------------------------------------------------------------------------- local transition

def _cluster_run(centres, per, V_T, spread=0.1, seed=0):
    rng = np.random.default_rng(seed)
    x = np.concatenate([np.asarray(c, float) + spread * rng.uniform(-1, 1, (per, 2))
                        for c in centres])
    v = np.concatenate([np.full((per, 2), k, float) for k in range(len(centres))])
    return run_from_V([0.0, 1.0], [1.0, V_T], x_final=x, v_final=v)


def test_local_transition_reproduced_and_failures():
    far = [(50.0 * k, 0.0) for k in range(6)]
    radii = {"R0": 0.0, "R1": 1.0, "R10": 10.0}
    runs = {"R0": _cluster_run(far, 2, 0.1),                       # 6 flocks
            "R1": _cluster_run(far[:2], 6, 1e-2),                  # 2 flocks: partial
            "R10": _cluster_run(far[:1], 12, 1e-9)}                # one flock, consensus
    v = fig05.local_transition(runs, radii)
    assert v.status == R_
    assert v.measured["flocks", "R=0"] == 6 and v.measured["flocks", "R=1"] == 2
    assert v.measured["flocks", "R=10"] == 1
    # no consensus at the largest R: not reproduced
    bad = dict(runs, R10=_cluster_run(far[:1], 12, 1e-3))
    assert fig05.local_transition(bad, radii).status == N_
    # consensus already at R = 0: not reproduced
    bad = dict(runs, R0=_cluster_run(far[:1], 12, 1e-9))
    assert fig05.local_transition(bad, radii).status == N_
    # both ends right but no partial regime in between: partial
    mid = dict(runs, R1=_cluster_run(far, 2, 0.1))
    assert fig05.local_transition(mid, radii).status == P_


def test_position_bound_passes_inside_and_fails_outside():
    t = np.linspace(0.0, 50.0, 101)
    k = 0.5
    # X(t) exactly on the bound's shape, shrunk a little: passes; X growing linearly: fails
    inside = (1.0 + (1 - np.exp(-k * t)) / k * 0.99) ** 2
    good = SimpleNamespace(t=t, X=inside, V=np.exp(-2 * k * t))
    bad = SimpleNamespace(t=t, X=(1.0 + 0.5 * t) ** 2, V=np.exp(-2 * k * t))
    v = checks.position_bound({"a": good}, {"a": k}, {"a": "a"})
    assert v.status == R_ and v.measured["max_sqrtX_over_bound", "a"] < 1
    assert v.measured["X_T_over_limit", "a"] == pytest.approx(inside[-1] / 9.0)
    w = checks.position_bound({"a": good, "b": bad}, {"a": k, "b": k}, {"a": "a", "b": "b"})
    assert w.status == N_ and w.measured["max_sqrtX_over_bound", "b"] > 1


def _batch(t, V, x_final=None):
    return SimpleNamespace(t=np.asarray(t, float), V=np.asarray(V, float), x_final=x_final)


def test_ensemble_consensus_and_ordering():
    t = np.arange(0.0, 60.5, 0.5)
    V0 = np.array([0.5, 1.0, 4.0])[:, None]
    runs = {f"q{q:g}": _batch(t, np.maximum(V0 * np.exp(-2.2 * q * t), 1e-32)) for q in (0.1, 0.5)}
    qs = {"q0.1": 0.1, "q0.5": 0.5}
    v = fig01.ensemble_consensus(runs, qs, "q")
    assert v.status == R_ and v.measured["in_consensus", "q=0.1"] == 3
    assert v.measured["max_V_over_bound", "q=0.5"] < 1
    o = fig01.ensemble_ordering(runs, qs, "q")
    assert o.status == R_ and o.measured["members_strictly_ordered"] == 3
    # decay slower than the proven rate: the bound fails although consensus is reached
    slow = dict(runs, **{"q0.5": _batch(t, np.maximum(V0 * np.exp(-0.9 * t), 1e-32))})
    assert fig01.ensemble_consensus(slow, qs, "q").status == P_
    # one member never converges: not reproduced; it also breaks the member ordering
    stuck = np.maximum(V0 * np.exp(-2.2 * 0.5 * t), 1e-32)
    stuck[2] = 0.1
    bad = dict(runs, **{"q0.5": _batch(t, stuck)})
    assert fig01.ensemble_consensus(bad, qs, "q").status == N_
    assert fig01.ensemble_ordering(bad, qs, "q").status == P_       # medians still ordered
    swap = {"q0.1": runs["q0.5"], "q0.5": runs["q0.1"]}
    assert fig01.ensemble_ordering(swap, qs, "q").status == N_


def test_ensemble_transition():
    rng = np.random.default_rng(3)
    far = np.array([[0.0, 0.0], [50.0, 0.0], [0.0, 50.0], [50.0, 50.0], [100.0, 0.0], [0.0, 100.0]])

    def members(n_flocks, VT, m=5):
        xs = np.stack([_cluster_run(far[:n_flocks], 12 // n_flocks, VT).x_final
                       + rng.normal(0, 0.01, (12, 2))
                       for _ in range(m)])
        return _batch([0.0, 10.0], np.tile([1.0, VT], (m, 1)), xs)

    radii = {"R0": 0.0, "R1": 1.0, "R10": 10.0}
    runs = {"R0": members(6, 0.1), "R1": members(3, 0.05), "R10": members(1, 1e-9)}
    v = fig05.ensemble_transition(runs, radii)
    assert v.status == R_ and v.measured["flocks_median", "R=0"] == 6
    # no partial regime: both ends only
    assert fig05.ensemble_transition(dict(runs, R1=members(6, 0.1)), radii).status == P_
    # the largest radius does not reach consensus: not reproduced
    assert fig05.ensemble_transition(dict(runs, R10=members(2, 0.05)), radii).status == N_


def test_clusters_single_linkage():
    x = np.array([[0.0, 0.0], [1.5, 0.0], [3.0, 0.0], [10.0, 0.0]])
    n, lab = fig05.clusters(x, 2.0)
    assert n == 2 and len(set(lab[:3])) == 1 and lab[3] != lab[0]
    assert fig05.clusters(x, 1.0)[0] == 4


# --------------------------------------------------------------------------- two agents

X0s = grid_values(10, 1.0)


def _two_frames(rule, R=0.5, vmax=1.5, **kw):
    V0 = grid_values(10, vmax)
    return {("mean", R): sweep_frame(X0s, V0, rule, **kw)}


def test_inside_share_and_sharpness_on_an_exactly_sharp_map():
    R = 0.5
    frames = _two_frames(lambda x, v, k: v <= two_bound(x, R) or k > 0, R)
    assert region_maps.inside_share(frames, two_bound, use_exact=True).status == R_
    s = region_maps.sharpness(frames, two_bound)
    assert s.status == R_
    assert 0 < s.measured["max_gap_steps"] <= 1
    assert fig06.exact_agreement(frames).status == R_


def test_inside_failure_is_not_reproduced_or_partial_if_only_the_horizon():
    R = 0.5
    inside_fail = lambda x, v, k: (v <= two_bound(x, R) and not (k == 0 and x == X0s[0])) or k > 0
    frames = _two_frames(inside_fail, R)
    v = region_maps.inside_share(frames, two_bound, use_exact=True)
    assert v.status == N_ and v.measured["inside_share"] < 1
    # the same failure, but undecided until T and convergent by the exact criterion
    frames = _two_frames(inside_fail, R, exact=lambda x, v, k: v <= two_bound(x, R) or k > 0,
                         reason=lambda x, v, k: "horizon")
    v = region_maps.inside_share(frames, two_bound, use_exact=True)
    assert v.status == P_
    assert v.measured["inside_failures_horizon", "mean,R=0.5"] == v.measured[
        "inside_failures", "mean,R=0.5"] > 0
    # proven early to miss the threshold at T (finite-horizon separation bound), but
    # convergent by the exact criterion: still only the horizon
    frames = _two_frames(inside_fail, R, exact=lambda x, v, k: v <= two_bound(x, R) or k > 0,
                         reason=lambda x, v, k: "separated")
    assert region_maps.inside_share(frames, two_bound, use_exact=True).status == P_
    # without an exact criterion (N > 2) only a run integrated to T is explained
    assert region_maps.inside_share(frames, two_bound).status == N_
    # no run inside the region at all: untested
    empty = _two_frames(lambda x, v, k: True, R, vmax=50.0)
    far = {k: f[f.V0 > 5.0] for k, f in empty.items()}
    u = region_maps.inside_share(far, two_bound)
    assert u.status == P_ and u.measured["inside_runs"] == 0 and u.note


def test_sharpness_fails_when_failures_start_far_above_the_boundary():
    R = 0.5
    dV = 1.5 / 10
    late = _two_frames(lambda x, v, k: v <= two_bound(x, R) + 3 * dV or k > 0, R)
    s = region_maps.sharpness(late, two_bound)
    assert s.status == N_ and s.measured["max_gap_steps"] > 2
    # half the columns late: still a majority of sharp columns -> partial
    mixed = _two_frames(lambda x, v, k: v <= two_bound(x, R) + (3 * dV if x > 0.55 else 0)
                        or k > 0, R)
    assert region_maps.sharpness(mixed, two_bound).status == P_


def test_sharpness_fails_when_failures_start_below_the_boundary():
    R, vmax = 0.5, 0.3
    dV = vmax / 10
    # the first p < 1 cell lies two steps below the boundary in every column: the old
    # one-sided check (gap <= 1 step) passed this map
    early = _two_frames(lambda x, v, k: v <= two_bound(x, R) - 2 * dV or k > 0, R, vmax)
    s = region_maps.sharpness(early, two_bound)
    assert s.status == N_ and s.measured["failing_below"] == s.measured["columns"] > 0
    assert s.measured["min_gap_steps"] < 0
    # below in a minority of columns: partial
    some = _two_frames(lambda x, v, k: v <= two_bound(x, R) - (2 * dV if x > 0.8 else 0)
                       or k > 0, R, vmax)
    s = region_maps.sharpness(some, two_bound)
    assert s.status == P_ and 0 < s.measured["failing_below"] < s.measured["columns"] / 2


def test_exact_agreement_fails_below_99_percent():
    R = 0.5
    rule = lambda x, v, k: v <= two_bound(x, R) or k > 0
    frames = _two_frames(rule, R, exact=lambda x, v, k: rule(x, v, k) != (k == 3 and v > 1.0))
    v = fig06.exact_agreement(frames)
    assert v.status == N_ and v.measured["agreement"] < 0.99


# --------------------------------------------------------------------------- N = 20 maps

def bound20(X0, R):
    return theory.local_v0_max(X0, 20, R)


def _many_frames(h_of_R, radii=(0.0, 1.0, 2.0), X0_max=(1.0, 1.0, 2.0), V0_max=(0.3, 1.2, 3.0),
                 form="mean", per_point=5):
    """p = 1 below h(R, X0), p = 0.6 up to 2 h, then 0 (so the 80 % contour is at h)."""
    frames = {}
    for R, xm, vm in zip(radii, X0_max, V0_max):
        def rule(x, v, k, R=R):
            h = h_of_R(R, x)
            return v <= h or (v <= 2 * h and k < 3)
        frames[(form, R)] = sweep_frame(grid_values(10, xm), grid_values(10, vm), rule,
                                        per_point=per_point)
    return frames


def test_conservative_and_growth():
    frames = _many_frames(lambda R, x: (0.1 + 0.2 * R) * (1.2 - x / 2))
    kink = lambda R: (R * R / 40,)
    v = region_maps.conservative(frames, bound20, "mean", kink=kink)
    assert v.status == R_
    assert all(v.measured["ratio_100", f"mean,R={R:g}"] > 1 for R in (0, 1, 2))
    assert all(v.measured["contained", f"mean,R={R:g}"] for R in (0, 1, 2))
    g = fig07.theory_grows((0.0, 1.0, 2.0), bound20, 1.0, kink)
    assert g.status == R_
    a = [g.measured["area_theory", f"R={R:g}"] for R in (0, 1, 2)]
    assert a == sorted(a) and a[0] == pytest.approx(
        region_maps.theory_area(bound20, 0.0, 1.0), rel=1e-12)
    # a decreasing "bound" is not growth
    shrink = lambda X0, R: np.exp(-R) * np.ones_like(np.asarray(X0, float))
    assert fig07.theory_grows((0.0, 1.0, 2.0), shrink, 1.0).status == N_


def test_conservative_fails_when_runs_fail_below_the_boundary():
    # a generous "theory" that certifies more than the empirical region: not contained
    generous = lambda X0, R: 0.9 * np.ones_like(np.asarray(X0, float)) * (1 + R)
    frames = _many_frames(lambda R, x: 0.05 * (1 + R))
    v = region_maps.conservative(frames, generous, "mean")
    assert v.status == N_
    assert not any(v.measured["contained", f"mean,R={R:g}"] for R in (0, 1, 2))
    # one panel fails: partial
    mixed = lambda X0, R: (0.9 if R == 2.0 else 1e-3) * np.ones_like(np.asarray(X0, float))
    assert region_maps.conservative(frames, mixed, "mean").status == P_


def test_conservative_containment_untested_when_the_bound_is_below_the_grid():
    # a bound below the lowest grid row cannot be tested by the grid: the verdict rests on
    # the areas (and says so); a bound reaching rows with failures is tested and fails
    frames = _many_frames(lambda R, x: 0.5)
    tiny = lambda X0, R: 1e-4 * np.ones_like(np.asarray(X0, float))
    v = region_maps.conservative(frames, tiny, "mean")
    assert v.status == R_ and v.measured["containment_untested_panels"] == 3 and v.note
    assert all(v.measured["contained", f"mean,R={R:g}"] == "untested" for R in (0, 1, 2))
    # the area part can fail: an empty empirical region is not larger than the theory's
    none = _many_frames(lambda R, x: 0.0)
    assert region_maps.conservative(none, tiny, "mean").status == N_


def test_covers_needs_an_unbounded_bound():
    X0, V0 = grid_values(5, 2.0), grid_values(5, 6.0)
    radii = (0.0, 3.0, 30.0)
    v = fig07.covers(lambda x, R: (0.1 + R / 4) * np.ones_like(np.asarray(x, float)), X0, V0, radii)
    assert v.status == R_ and v.measured["certified_share", "R=30"] == 1
    saturating = lambda x, R: np.minimum(0.1 + R, 3.0) * np.ones_like(np.asarray(x, float))
    assert fig07.covers(saturating, X0, V0, radii).status == P_
    shrinking = lambda x, R: np.exp(-R) * 7 * np.ones_like(np.asarray(x, float))
    assert fig07.covers(shrinking, X0, V0, radii).status == N_


def test_all_converge():
    ok = sweep_frame([1.0], [1.0, 2.0], lambda x, v, k: True)
    one_bad = sweep_frame([1.0], [1.0, 2.0], lambda x, v, k: k > 0)
    assert fig07.all_converge({"a": ok, "b": ok}).status == R_
    assert fig07.all_converge({"a": ok, "b": one_bad}).status == P_
    assert fig07.all_converge({"b": one_bad}).status == N_


def test_theory_area_is_the_clipped_integral():
    area = region_maps.theory_area(lambda X0, R: np.asarray(X0, float) * 2, 0.0, 1.0, V0_max=1.0)
    assert area == pytest.approx(0.75, rel=1e-10)   # int_0^1 min(2x, 1) dx


def test_contour_heights_interpolate_and_censor():
    V0 = np.array([0.1, 0.2, 0.3, 0.4])
    P = np.array([[1.0, 1.0, 0.6, 0.0],      # crossing of 0.8 halfway between 0.2 and 0.3
                  [0.5, 0.0, 0.0, 0.0],      # below 0.8 at the first point: from (0, 1)
                  [1.0, 1.0, 1.0, 0.9]])     # never below: censored at V0 max
    g = region_maps.Grid(np.array([0.1, 0.2, 0.3]), V0, P, np.ones_like(P, int), 0.1, 0.1)
    h, cens = fig08.contour_heights(g, 0.8)
    np.testing.assert_allclose(h, [0.25, 0.04, 0.4])
    assert cens.tolist() == [False, False, True]
    area, n_cens = fig08.contour_area(g, 0.8, 0.25)
    assert area == pytest.approx(0.1 * 0.25 + 0.1 * 0.04 + 0.05 * 0.4)
    assert n_cens == 1


def test_contour_outward():
    up = _many_frames(lambda R, x: (0.05 + 0.1 * R) * (1.5 - x / 2))
    v = fig08.contour_outward(up, "mean")
    assert v.status == R_ and v.measured["conclusive_increases"] == 2
    a = [v.measured["area_80", f"mean,R={R:g}"] for R in (0, 1, 2)]
    assert a == sorted(a)
    # the contour moves inward for the largest R: not reproduced
    down = _many_frames(lambda R, x: (0.05 + 0.1 * min(R, 1.0) - (0.08 if R == 2 else 0))
                        * (1.5 - x / 2))
    assert fig08.contour_outward(down, "mean").status == N_


def test_contour_outward_is_inconclusive_where_the_smaller_R_is_censored():
    # R = 0 panel: p = 1 everywhere (contour above the panel), R = 1 lower than that panel's top
    frames = {("mean", 0.0): sweep_frame(grid_values(5, 1.0), grid_values(5, 1.0),
                                         lambda x, v, k: True),
              ("mean", 1.0): sweep_frame(grid_values(5, 1.0), grid_values(5, 3.0),
                                         lambda x, v, k: v <= 0.5)}
    v = fig08.contour_outward(frames, "mean")
    assert v.status == P_
    assert v.measured["compared_X0_length", "mean,R=0->1"] == 0


# --------------------------------------------------------------------------- validation

def _val(agree, n):
    return pd.DataFrame({"consensus_plain": [True] * n,
                         "consensus_early": [True] * agree + [False] * (n - agree)})


def test_validation():
    assert methods.validation({"a": _val(100, 100), "b": _val(10, 10)}).status == R_
    v = methods.validation({"a": _val(100, 100), "b": _val(8, 10)})
    assert v.status == N_ and v.measured["agreement", "b"] == pytest.approx(0.8)
    assert methods.validation({"a": _val(0, 0)}).status == P_


def test_thresholds_can_be_overridden():
    t = np.linspace(0, 10, 11)
    runs = {"a": run_from_V(t, np.logspace(0, -4, 11))}
    assert checks.all_reach_consensus(runs).status == N_
    assert checks.all_reach_consensus(runs, dict(checks.THRESHOLDS, consensus_V=1e-3)).status == R_


def test_convergence_flip_rates_and_surviving_verdicts():
    study = pd.DataFrame({"experiment": "e", "form": "mean", "R": [0.0] * 4 + [1.0] * 4,
                          "consensus": [True, False] * 4,
                          "consensus_half_dt": [True, False] * 4,
                          "consensus_double_T": [True, True] + [True, False] * 3})
    same = {("dt/2", "a"): (R_, R_), ("2T", "a"): (P_, P_)}
    v = convergence_study.convergence(study, same, {"e:mean,R=0": 40})
    assert v.status == R_ and v.measured["flips_double_T"] == 1
    assert v.measured["flip_rate_double_T", "e:mean,R=0"] == 0.25
    assert v.measured["expected_flips_double_T", "e:mean,R=0"] == 10
    moved = {**same, ("2T", "a"): (R_, P_)}
    w = convergence_study.convergence(study, moved)
    assert w.status == N_ and "a (2T" in w.note


# --------------------------------------------------------------------------- errata

def test_errata_evidence():
    err = {e.key: e for e in (fn() for fn in errata.ERRATA)}
    err["leader_q"] = errata.leader_q(leader_min_rate={0.05: 0.108, 1.0: 2.36})
    err["perturbed_sign"] = errata.perturbed_sign(perturbation_ell=3e-3)
    assert all(e.confirmed for e in err.values()), [k for k, e in err.items() if not e.confirmed]
    c = math.sqrt(40)
    psi = err["psi_R_theta"].evidence
    assert psi["paper[R=2]"] == pytest.approx(1.0)
    assert psi["corrected[R=2]"] == pytest.approx(1 / c)
    assert psi["quadrature[R=5]"] == pytest.approx(5 / c - math.sqrt(0.1) + 1 / c, rel=1e-9)
    assert err["not_modified_by_R"].evidence["integral_ratio_R6_over_R0"] == pytest.approx(
        (c + 1) / (c - 5), rel=1e-12)
    d = err["HaHaDecay"].evidence
    assert d["-(d sqrtV/dt) / ((a + gamma) sqrtV)"] == pytest.approx(1.0, abs=1e-12)
    assert d["(d sqrtX/dt) / sqrtV"] == pytest.approx(1.0, abs=1e-12)
    # eq. distance_est as printed fails both ways; with squares it is the identity for N = 2
    e = err["distance_est"].evidence
    assert e["printed sqrt(2 sum|x_k|)[s=10]"] < e["r_12[s=10]"]
    assert e["printed sqrt(2 sum|x_k|)[s=0.1]"] > e["sqrt(2 N X)[s=0.1]"]
    assert e["corrected sqrt(2 sum|x_k|^2)[s=10]"] == pytest.approx(e["sqrt(2 N X)[s=10]"])
    # Corollary phi_consensus: row sums <= 1, mean Delta != 0
    rows = err["phi_rowsums"].evidence
    assert rows["min row sum"] < 1 and rows["max row sum"] == pytest.approx(1.0)
    assert rows["|mean Delta| = |d vbar/dt| / beta"] > 1e-3
    lm = err["local_mean"].evidence
    assert lm["dV/dt true local mean"] > 0 > lm["dV/dt symmetrised"]
    # a measured leader rate at or above 2/q would contradict the section 6 reading of q
    assert not errata.leader_q(leader_min_rate={0.05: 41.0}).confirmed
