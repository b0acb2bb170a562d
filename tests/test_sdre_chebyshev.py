"""The SDRE gain without eigendecompositions (issue 30, ``engine/sdre_chebyshev.py``):
the Chebyshev path against LAPACK's eigendecomposition (the oracle), the proven degree
against the measured interpolation error, the nodes against libm, and the compiled
hook's choice of path."""
from __future__ import annotations

import math

import numpy as np
import pytest

from replication import controls as C, kernels as K
from replication.engine import model, sdre, sdre_chebyshev as cheb
from replication.engine.compiled import hook


def flock(seed, N, spread):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(N, 2)) * spread, rng.normal(size=(N, 2))


def chebyshev_u(L, v, nu):
    """``-Pi p_K(L) Pi v`` through the Chebyshev path alone."""
    W = np.ascontiguousarray((v - v.mean(axis=0)).T)
    b = cheb.enclosure(L)
    y = np.empty_like(W)
    cheb.apply(L, W, b, cheb.coefficients(b, 1.0 / nu, cheb.degree(b, 1.0 / nu)), y)
    return -(y - y.mean(axis=1, keepdims=True)).T


@pytest.mark.parametrize("N", [2, 3, 7, 20, 60, 200])
@pytest.mark.parametrize("delta", [0.0, 0.5, 1.0, 3.0])
@pytest.mark.parametrize("nu", [0.01, 0.25, 4.0])
def test_chebyshev_path_gives_the_oracles_control(N, delta, nu):
    """Within 1e-12 relative of ``-S v`` with ``S`` from LAPACK's eigendecomposition."""
    x, v = flock(N + int(10 * delta), N, spread=[0.2, 1.0, 3.0][N % 3])
    L = sdre.laplacian(K.CuckerSmale(delta)(model.distances(x)), N)
    want = -sdre.gain_matrix(L, nu) @ v
    got = chebyshev_u(L, v, nu)
    assert np.linalg.norm(got - want) <= 1e-12 * np.linalg.norm(want)


@pytest.mark.parametrize("b", [1e-3, 0.1, 0.6, 2.0, 7.0])
@pytest.mark.parametrize("nu", [1e-3, 0.25, 4.0, 100.0])
def test_the_proven_degree_meets_the_tolerance_and_a_third_of_it_does_not(b, nu):
    """The interpolant of degree ``degree(b, 1/nu)`` is within ``TOLERANCE g(b)`` of
    ``g`` on a fine grid of ``[0, b]``, plus the rounding of evaluating it in float64
    (``64 eps g(0)``, the largest value); the check can fail: at a third of the degree
    (where it is at least 9) the error is above the tolerance."""
    c = 1.0 / nu
    lam = np.linspace(0.0, b, 2001)
    g = c / (np.sqrt(lam * lam + c) + lam)

    def error(K):
        coef = cheb.coefficients(b, c, K)
        p = np.polynomial.chebyshev.chebval(2.0 * lam / b - 1.0, coef)
        return np.abs(p - g).max()

    K = cheb.degree(b, c)
    allowed = cheb.TOLERANCE * g[-1] + 64 * np.finfo(float).eps * g[0]
    assert 1 <= K <= cheb.MAX_DEGREE
    assert error(K) <= allowed
    if K >= 9:
        assert error(K // 3) > allowed


def test_the_degree_grows_with_the_spectrum_and_with_nu():
    degrees = [[cheb.degree(b, 1.0 / nu) for b in (0.01, 0.1, 1.0, 2.0)]
               for nu in (0.01, 0.25, 4.0)]
    for row in degrees:
        assert row == sorted(row)
    for col in zip(*degrees):
        assert list(col) == sorted(col)
    assert cheb.degree(0.0, 4.0) == 0


def test_nodes_are_libm_sines_to_round_off_and_antisymmetric_bit_for_bit():
    q = (4000 - 2 * np.arange(4001)) / 4000   # the nodes' arguments: antisymmetric
    got = np.array([cheb._sin_half_pi(t) for t in q])
    assert np.abs(got - np.sin(q * math.pi / 2)).max() <= 2.3e-16
    assert np.array_equal(got, -got[::-1])


def test_weak_controls_and_tiny_balls_take_the_cheaper_eigendecomposition():
    """The compiled hook chooses by operation count; both paths give the oracle."""
    assert not cheb.cheaper_than_eigh(cheb.degree(2.0, 1e-6), 50, 2)   # nu = 1e6: K ~ 1600
    assert cheb.cheaper_than_eigh(cheb.degree(1.0, 4.0), 50, 2)
    for nu in (1e6, 0.25):
        x, v = flock(3, 30, spread=0.5)
        a = K.CuckerSmale(1.0)(model.distances(x))
        want = -sdre.gain_matrix(sdre.laplacian(a, 30), nu) @ v
        ctl = C.SDRE(nu=nu)
        acc = np.zeros((2, 30))
        hook(ctl, "apply")(np.ascontiguousarray(x.T), np.ascontiguousarray(v.T),
                           np.ascontiguousarray(a), a.sum(axis=1), acc, ctl.params())
        assert np.linalg.norm(acc.T - want) <= 1e-12 * np.linalg.norm(want)


def test_constant_kernel_closed_form_through_the_chebyshev_path():
    """delta = 0 on a ball of n of N agents: ``L = (n/N) Pi``, ``g(L) Pi v = g(n/N) Pi v``."""
    x, v = flock(4, 12, spread=1.0)
    N = 40
    L = sdre.laplacian(K.CuckerSmale(0.0)(model.distances(x)), N)
    nu = 0.25
    lam = 12 / N
    want = -(math.sqrt(lam * lam + 1 / nu) - lam) * (v - v.mean(axis=0))
    np.testing.assert_allclose(chebyshev_u(L, v, nu), want, rtol=0, atol=1e-14)
