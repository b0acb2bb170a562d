"""The learned decentralised feedback (experiments/learned.py, issue 28 item 4): the
fixed-order least squares against numpy's, exact recovery of coefficients from targets
the model itself generates, the log of the quick preset, and the command line."""
from __future__ import annotations

import hashlib
from dataclasses import replace

import numpy as np
import pytest

from replication import cli, controls as C, kernels as K, logs
from replication.engine import model
from replication.paper.experiments import learned as L

CS = K.CuckerSmale(1.0)


def test_lstsq_matches_numpy_and_is_exact_on_consistent_data():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(300, 7)) * np.array([1, 10, 0.1, 1, 3, 1, 0.5])
    y = rng.normal(size=300)
    c, res, cond = L.lstsq(A, y)
    want, *_ = np.linalg.lstsq(A, y, rcond=None)
    np.testing.assert_allclose(c, want, rtol=1e-10, atol=1e-12)
    assert res == pytest.approx(np.linalg.norm(A @ want - y), rel=1e-10)
    assert cond >= 1.0
    exact, res0, _ = L.lstsq(A, A @ np.arange(7.0))
    np.testing.assert_allclose(exact, np.arange(7.0), rtol=0, atol=1e-11)
    assert res0 < 1e-10


def test_lstsq_refuses_an_undetermined_coefficient():
    A = np.ones((10, 2))
    A[:, 1] = 0.0
    with pytest.raises(ValueError, match="coefficient 1 is not determined"):
        L.lstsq(A, np.ones(10))
    with pytest.raises(ValueError, match="at least as many equations"):
        L.lstsq(np.ones((1, 2)), np.ones(1))


def test_features_times_coefficients_is_the_control():
    """The design matrix (hats from ``learned.hats``) against the control's numpy form
    (phi from ``np.interp``): two implementations of the same phi."""
    rng = np.random.default_rng(1)
    x, v = rng.normal(size=(3, 9, 2)), rng.normal(size=(3, 9, 2))
    for R, c in ((1.0, (1.0, 3.0, -2.0, 0.5)), (0.8, (2.0,)), (0.0, (1.0, 2.0))):
        for normalise in ("flock", "ball"):
            ctl = C.PairwiseLocal(R, c, normalise=normalise)
            got = L.features(x, v, R, len(c), normalise) @ np.array(c)
            np.testing.assert_allclose(got, ctl.u(x, v, model.distances(x)).reshape(-1),
                                       rtol=1e-12, atol=1e-14)


def test_fit_recovers_coefficients_the_model_generated():
    """Targets from a PairwiseLocal on its own runs lie in the model's span, so least
    squares returns its coefficients and a zero residual."""
    cfg = replace(L.QUICK, N=8, size=4)
    for R, c, normalise in ((1.0, (0.5, 2.0, 1.0, 3.0), "flock"),
                            (2.0, (1.0, -0.5, 2.5, 1.5, 0.2, 1.1), "flock"),
                            (1.0, (2.0, 0.5, 1.0), "ball")):
        true = C.PairwiseLocal(R, c, normalise=normalise)
        x, v = L.trajectory_states(cfg, true)
        u = L.controls_at(true, CS, x, v)
        coef, rel, equations, _ = L.fit(x, v, u, R, len(c), normalise)
        np.testing.assert_allclose(coef, c, rtol=0, atol=1e-9)
        assert rel < 1e-10 and equations == x.size


def test_sdre_targets_are_its_compiled_feedback():
    """``controls_at`` on SDRE agrees with SDRE's numpy specification (LAPACK)."""
    rng = np.random.default_rng(2)
    x, v = rng.normal(size=(2, 6, 2)), rng.normal(size=(2, 6, 2))
    sdre = C.SDRE(0.25)
    np.testing.assert_allclose(L.controls_at(sdre, CS, x, v),
                               model.control_term(CS, sdre, x, v), rtol=1e-9, atol=1e-12)


def test_training_members_are_not_the_fair_members():
    from replication.paper.experiments import fair
    seeds = {s for k in fair.CONFIG.cohorts for s in (k.seed, k.tune_seed)}
    assert L.CONFIG.seed not in seeds
    x, *_ = fair._members(fair.CONFIG.cohorts[0])
    mine, *_ = L._members(L.CONFIG)
    assert mine.shape[1:] == x.shape[1:] == (20, 2)
    assert not np.isin(mine[:, 0, 0], x[:, 0, 0]).any()


@pytest.fixture(scope="module")
def quick_log(tmp_path_factory):
    folder = tmp_path_factory.mktemp("learned")
    return folder, L.run(L.QUICK, folder, force=True)[0]


def test_quick_log_loads_back(quick_log, tmp_path):
    folder, path = quick_log
    logs.validate(str(path))
    table = L.load(L.QUICK, folder)
    assert len(table) == 2 * len(L.QUICK.radii) * L.QUICK.nodes
    assert list(table.columns) == ["normalise", "R", "node", "r", "coefficient", "residual",
                                   "equations", "cond_R"]
    assert ((table.residual >= 0) & (table.residual <= 1)).all()
    meta = logs.read_index(str(path)).metadata["params"]
    assert meta["training.seed"] == str(L.QUICK.seed) and '"SDRE"' in meta["training.target.name"]
    ctl = L.from_table(table, 1.0, gain=2.0, normalise="ball")
    ball = table[table.normalise == "ball"]
    assert ctl.gain == 2.0 and ctl.coefficients == tuple(ball.coefficient)
    best = table.normalise[table.residual.idxmin()]
    assert L.from_table(table, 1.0).normalise == best
    with pytest.raises(ValueError, match="fitted radii 1"):
        L.from_table(table, 0.5)
    with pytest.raises(ValueError, match="fitted ball, flock"):
        L.from_table(table, 1.0, normalise="mean")
    # the same inputs write the same bytes
    again = L.run(L.QUICK, tmp_path, force=True)[0]
    digest = lambda p: hashlib.sha256(p.read_bytes()).hexdigest()  # noqa: E731
    assert digest(again) == digest(path)


def test_the_fitted_control_from_the_recorded_log(quick_log, tmp_path, monkeypatch, capsys):
    folder, path = quick_log
    monkeypatch.setenv("REPLICATION_ROOT", str(tmp_path))
    with pytest.raises(ValueError, match="run learned --quick"):
        L.control(1.0, quick=True)
    small = ["--N", "4", "--X0", "0.1,0.5", "--V0", "0.1", "--per-point", "2", "--t-end", "5"]
    out = tmp_path / "sweep.mcap"
    code = cli.main(["sweep", "--control", "learned", "--param", "quick=true", *small,
                     "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "no recorded log" in err and len(err.splitlines()) == 1, err
    (tmp_path / "data" / "quick").mkdir(parents=True)
    (tmp_path / "data" / "quick" / path.name).write_bytes(path.read_bytes())
    ctl = L.control(1.0, 1.5, quick=True)
    assert ctl == L.from_table(L.load(L.QUICK, folder), 1.0, 1.5)
    assert L.Learned(R=1.0, gain=1.5, quick=True) == L.Learned(1.0, ctl.coefficients, 1.5,
                                                               ctl.normalise, True)
    flock = L.Learned(R=1.0, normalise="flock", quick=True)
    assert flock.normalise == "flock"
    assert flock.coefficients == L.control(1.0, 1.0, "flock", quick=True).coefficients
    code = cli.main(["sweep", "--control", "learned", "--param", "R=1", "--param", "quick=true",
                     *small, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 0, err
    assert logs.load_sweep(str(out)).shape[0] == 4
    code = cli.main(["sweep", "--control", "learned", "--param", "R=2", "--param", "quick=true",
                     *small, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "R must be one of the fitted radii 1" in err and len(err.splitlines()) == 1
    code = cli.main(["sweep", "--control", "replication.engine.pairwise:PairwiseLocal",
                     "--param", "R=1", "--param", "coefficients=0.5,1,2", *small[:-2],
                     "--t-end", "2000", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 0 and "declares no guarantees" not in err, err  # audited, early labels
    assert (logs.load_sweep(str(out)).reason != "horizon").any()
