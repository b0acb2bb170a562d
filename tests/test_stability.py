"""Issue 29, item 3: no unstable run returned as data.

A control declaring its pull is refused at ``dt (pull + a(0)) > Z_STABLE`` in
``simulate``, sweeps and the command line (one check, ``stability.check_step``); a run
of a control declaring no pull whose V grows past ``GROWTH_LIMIT`` times its start's
mean squared velocity raises ``UnstableRunError``.  Every case of the issue returned
numbers before.

The independent answers: RK4's real stability limit is the real root of
``z^3 - 4 z^2 + 12 z - 24`` (numpy's polynomial roots here), and on a flock whose agents
are 1e8 apart (kernel below 1e-16) total feedback at gain ``g`` multiplies V by exactly
``R(-g dt)^2`` per step, ``R(-z) = 1 - z + z^2/2 - z^3/6 + z^4/24``.
"""
import re
import warnings

import numpy as np
import pytest

from replication import cli, controls as C, kernels as K, simulate
from replication.engine import integrate, labels, stability, sweep
from replication.engine.audit import check_guarantees
from replication.engine.sdre import SDRE

CS = K.CuckerSmale(1.0)
Z = float(max(r.real for r in np.roots([1.0, -4.0, 12.0, -24.0]) if abs(r.imag) < 1e-12))


def R(z):
    return 1.0 - z + z ** 2 / 2.0 - z ** 3 / 6.0 + z ** 4 / 24.0


def flock(N=20, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (N, 2)), rng.uniform(-1, 1, (N, 2))


def far_flock(N=4, seed=0):
    """Agents 1e8 apart, velocities of mean zero: (1/N) sum |v_i|^2 = V."""
    rng = np.random.default_rng(seed)
    x = np.zeros((N, 2))
    x[:, 0] = 1e8 * np.arange(N)
    v = rng.normal(size=(N, 2))
    return x, v - v.mean(axis=0)


def stable_dt(message) -> float:
    return float(re.search(r"the largest stable dt is ([0-9.e+-]+)", message).group(1))


def test_total_at_dt_5_is_refused_naming_dt_the_pull_and_the_largest_stable_dt():
    """The issue: simulate(Total(10), dt=5) took V from 1 to 4.7e107 and returned it."""
    x, v = flock()
    with pytest.raises(ValueError) as err:
        simulate(x, v, C.Total(10.0), dt=5.0, t_end=50.0)
    msg = str(err.value)
    assert "dt = 5" in msg and "pull = 10" in msg and "\n" not in msg, msg
    largest = stable_dt(msg)
    assert Z / 11.0 * (1 - 1e-3) <= largest <= Z / 11.0   # rounded down, 4 digits
    assert labels.Z_STABLE == pytest.approx(Z, rel=1e-14)


def test_the_largest_stable_dt_runs_and_does_not_grow():
    x, v = far_flock()
    with pytest.raises(ValueError) as err:
        simulate(x, v, C.Total(10.0), dt=5.0, t_end=50.0)
    dt = stable_dt(str(err.value))
    run = simulate(x, v, C.Total(10.0), kernel=CS, dt=dt, t_end=40 * dt)
    assert abs(R(dt * 10.0)) < 1 and run.V[-1] < run.V[0]


def test_sdre_local_declares_its_pull_and_is_refused_at_dt_0_5():
    """The issue: SDRE(nu=1e-2, R=1) at dt = 0.5 gave V(50) = 22.2 (0.157 at dt = 0.05)."""
    ctl = SDRE(nu=1e-2, R=1.0)
    assert ctl.guarantees.pull == pytest.approx(10.0)
    x, v = flock()
    with pytest.raises(ValueError, match=r"dt = 0\.5 .*pull = 10") as err:
        simulate(x, v, ctl, dt=0.5, t_end=50.0, store="observables")
    assert Z / 11.0 * (1 - 1e-3) <= stable_dt(str(err.value)) <= Z / 11.0
    assert simulate(x, v, ctl, dt=0.05, t_end=5.0, store="observables").V[-1] < 0.6


def test_sdre_local_pull_gives_no_global_rate_and_holds():
    """Declaring the pull must not make the labels use a decay rate SDRE-local lacks: its
    one label needs the flock inside every ball (``decay_within``)."""
    ctl = SDRE(nu=0.25, R=1.0)
    g = ctl.guarantees
    assert g.decay_rate is None and not g.convex and not g.v_nonincreasing
    assert labels.early_rules(ctl, CS, 0.05) == ("certified",)
    x, v = flock(N=6)
    x = 3.0 * x       # wider than every ball: the inside-every-ball label cannot fire
    status, _ = labels.decide(ctl, CS, x[None], 1e-4 * v[None], 1e3, 1e-5, dt=0.05)
    assert (status == labels.UNDECIDED).all()       # V = 1e-8 < threshold, still undecided
    audit = check_guarantees(ctl, states=40, dt=0.05)
    assert "pull" in audit.checked and audit.ok, audit.violations


def test_sweep_spec_refuses_gamma_60_before_running(monkeypatch):
    """The issue: a sweep at --gamma 60 (dt = 0.05) recorded 0 % consensus, V(T) ~ 1e54."""
    monkeypatch.setattr(sweep, "run_points", lambda *a: pytest.fail("a run was computed"))
    with pytest.raises(ValueError, match="largest stable dt is 0.0456"):
        sweep.SweepSpec(C.Total(60.0), N=5, X0=[0.5], V0=[0.5], dt=0.05)
    sweep.SweepSpec(C.Total(54.0), N=5, X0=[0.5], V0=[0.5], dt=0.05)   # z = 2.75


@pytest.mark.parametrize("argv, words", [
    (["--control", "total", "--gamma", "60"], ("dt = 0.05", "pull = 60")),
    (["--control", "sdre", "--param", "nu=3e-4"], ("dt = 0.05", "pull = 57.7")),
    (["--control", "sdre", "--param", "nu=3e-4", "--param", "R=1"], ("pull = 57.7",)),
])
def test_command_line_refuses_an_unstable_step_in_one_line(tmp_path, capsys, monkeypatch,
                                                            argv, words):
    monkeypatch.setattr(sweep, "run_points", lambda *a: pytest.fail("a run was computed"))
    out = tmp_path / "s.mcap"
    code = cli.main(["sweep", *argv, "--N", "5", "--X0", "0.5", "--V0", "0.5",
                     "--per-point", "2", "--t-end", "20", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "largest stable dt" in err[0], err
    assert all(w in err[0] for w in words), err
    assert not out.exists() and not (tmp_path / ".partial").exists()


def test_one_shared_check(monkeypatch):
    """simulate and SweepSpec (so run_sweep and the CLI) call the same function."""
    seen = []
    monkeypatch.setattr(stability, "check_step", lambda c, k, dt: seen.append(dt))
    x, v = flock(N=3)
    simulate(x, v, C.Total(1.0), dt=0.1, t_end=0.1)
    sweep.SweepSpec(C.Total(1.0), N=3, X0=[0.5], V0=[0.5], dt=0.2, t_end=2.0)
    assert seen == [0.1, 0.2]


# --- a control that declares no pull: the growth guard ---------------------------

def unpulled(gain):
    """Total feedback written as Perturbed with beta = 0: the same u, no declared pull."""
    ctl = C.Perturbed(alpha=gain, beta=0.0)
    assert C.Guarantees.of(ctl).pull is None
    return ctl


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_growth_past_the_stated_factor_is_refused_at_its_closed_form_step(backend):
    """Per step V is multiplied by R(-5)^2 = 187.9: 5 steps stay below 1e12, 6 do not."""
    x, v = far_flock()
    factor = R(10.0 * 0.5) ** 2
    assert factor ** 5 < stability.GROWTH_LIMIT < factor ** 6
    run = simulate(x, v, unpulled(10.0), dt=0.5, t_end=2.5, backend=backend)
    assert run.V[-1] / run.V[0] == pytest.approx(factor ** 5, rel=1e-9)
    with pytest.raises(integrate.UnstableRunError) as err:
        simulate(x, v, unpulled(10.0), dt=0.5, t_end=10.0, backend=backend)
    msg = str(err.value)
    assert isinstance(err.value, integrate.NonFiniteStateError)
    assert "t = 3" in msg and "dt = 0.5" in msg and "no pull" in msg and "1e+12" in msg, msg


def test_growth_guard_leaves_stable_and_resting_runs_alone():
    x, v = flock(N=6)
    assert simulate(x, v, C.Perturbed(alpha=1.0), dt=0.05, t_end=5.0).V[-1] < 1.0
    rest = simulate(x, np.zeros_like(v), unpulled(10.0), dt=0.5, t_end=5.0)
    assert (rest.V == 0).all()


@pytest.mark.parametrize("early_stop", [True, False])
def test_sweep_of_an_unpulled_unstable_control_raises_instead_of_labelling(early_stop):
    """Before: every run labelled no-consensus at V(T) ~ 1e45, and recorded."""
    spec = sweep.SweepSpec(unpulled(10.0), N=4, X0=[1e-3], V0=[0.5], per_point=2, dt=0.5,
                           t_end=10.0, early_stop=early_stop)
    with pytest.raises(integrate.UnstableRunError, match="dt = 0.5"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sweep.NoEarlyLabels)
            sweep.run_sweep(spec, progress=False)


def test_sweep_guard_measures_growth_from_the_sweep_start_not_the_segment():
    """Each segment's own growth (at most 20 time units, 40 steps) stays below the limit;
    the sweep's, over 100 time units, does not."""
    x, v = far_flock()
    spec = sweep.SweepSpec(unpulled(5.9), N=4, X0=[1.0], V0=[1.0], per_point=1, dt=0.5,
                           t_end=100.0)
    per_step = R(5.9 * 0.5) ** 2
    assert per_step ** 40 < stability.GROWTH_LIMIT < per_step ** 200 < 1e300
    assert max(np.diff(sweep._check_times(0.5, 100.0))) == 40
    with pytest.raises(integrate.UnstableRunError, match="run 0"):
        sweep.label_states(spec, x[None], v[None])
