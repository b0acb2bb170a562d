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
    cheb.apply(L, W, b, cheb.interpolant(b, 1.0 / nu)[1], y)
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


@pytest.mark.parametrize("b", [1e-3, 0.1, 0.6, 0.8, 2.0, 7.0])
@pytest.mark.parametrize("nu", [1e-3, 0.25, 4.0, 100.0])
def test_the_truncated_interpolant_meets_the_tolerance_with_fewer_terms(b, nu):
    """``interpolant`` drops trailing terms of the proven interpolant while their sum
    stays within half the budget: the result is still within ``TOLERANCE g(b)`` of ``g``
    (plus rounding, as above), never longer, and at ``nu = 1/4`` on ``[0, 0.8]`` (the
    balls of ``make bench``) shorter by at least 2, which is what the rule is for."""
    c = 1.0 / nu
    lam = np.linspace(0.0, b, 2001)
    g = c / (np.sqrt(lam * lam + c) + lam)
    K, q = cheb.interpolant(b, c)
    full = cheb.coefficients(b, c, cheb.degree(b, c))
    assert len(q) == K + 1 <= len(full) and np.array_equal(q, full[:K + 1])
    assert np.abs(full[K + 1:]).sum() <= 0.5 * cheb.TOLERANCE * g[-1]
    p = np.polynomial.chebyshev.chebval(2.0 * lam / b - 1.0, q)
    assert np.abs(p - g).max() <= cheb.TOLERANCE * g[-1] + 64 * np.finfo(float).eps * g[0]
    if (b, nu) == (0.8, 0.25):
        assert K <= cheb.degree(b, c) - 2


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
    # the proven truncation error, 1e-13 relative in the 2-norm, and rounding (1e-15)
    got = chebyshev_u(L, v, nu)
    assert np.linalg.norm(got - want) <= 1.1 * cheb.TOLERANCE * np.linalg.norm(want)


def ball_laplacians(x, a, R, N):
    """The Laplacian of every agent's ball of radius ``R`` (flock's 1/N)."""
    r = model.distances(x)
    return [sdre.laplacian(a[np.ix_(ball, ball)], N)
            for ball in (np.flatnonzero(row <= R) for row in r)]


@pytest.mark.parametrize("delta", [0.0, 0.5, 1.0, 3.0])
@pytest.mark.parametrize("d", [1, 2, 3])
def test_positive_definite_enclosure_holds_the_spectrum_and_halves_gershgorin(delta, d):
    """``Kernel.positive_definite`` of the Cucker-Smale kernel (Schoenberg): every ball's
    spectrum lies in ``[0, max_i L_ii + a(0)/N]``; the enclosure is the lesser of that
    and Gershgorin's, on these flocks about 0.6 of Gershgorin's where the kernel is
    not steep (so the degree falls)."""
    rng = np.random.default_rng(int(10 * delta) + d)
    kernel = K.CuckerSmale(delta)
    assert kernel.positive_definite
    narrower = {}
    for N, spread in ((5, 0.3), (20, 0.3), (40, 2.0)):
        x = rng.normal(size=(N, d)) * spread
        a = kernel(model.distances(x))
        assert np.linalg.eigvalsh(a).min() >= -1e-12 * a.sum(axis=1).max()
        for L in ball_laplacians(x, a, 1.0, N):
            if len(L) < 2:
                continue
            top = np.linalg.eigvalsh(L).max()
            assert top <= cheb.enclosure(L, self_term=1.0 / N)
            ratio = cheb.enclosure(L, self_term=1.0 / N) / cheb.enclosure(L)
            assert ratio <= 1.0
            narrower.setdefault(N, []).append(ratio)
    if delta in (0.5, 1.0):   # the dense flock
        assert np.median(narrower[20]) < 0.7


def test_a_kernel_that_is_not_positive_definite_breaks_the_narrower_bound():
    """Positive and non-increasing is not enough: a steep step kernel has balls whose
    largest eigenvalue exceeds ``max_i L_ii + a(0)/N``, so the narrower enclosure needs
    the kernel's declaration, and a user's kernel does not declare it."""
    step = K.Custom(lambda r: np.where(r < 1.0, 1.0, 1e-3), name="step")
    assert not step.positive_definite
    assert not C.SDRE().run_params(step).psd and C.SDRE().run_params(K.CuckerSmale()).psd
    x = np.array([0.0, 0.45, 0.9, 1.45, 2.0, 2.45, 2.9])[:, None]   # a chain
    a = step(model.distances(x))
    assert np.linalg.eigvalsh(a).min() < 0
    L = sdre.laplacian(a, len(x))
    assert np.linalg.eigvalsh(L).max() > cheb.enclosure(L, self_term=1.0 / len(x))


@pytest.mark.parametrize("R", [None, 0.7])
@pytest.mark.parametrize("nu", [0.01, 0.25, 4.0])
def test_compiled_hook_on_the_narrower_enclosure_gives_the_oracle(R, nu):
    """The hook as a run with the Cucker-Smale kernel calls it (``run_params``: ``psd``)
    agrees with the eigendecomposition to 1e-12, centralised and per ball."""
    x, v = flock(7, 25, spread=0.6)
    a = K.CuckerSmale(1.0)(model.distances(x))
    ctl = C.SDRE(nu=nu, R=R)
    want = ctl.u(x[None], v[None], model.distances(x)[None], a[None])[0]
    acc = np.zeros((2, 25))
    hook(ctl, "apply")(np.ascontiguousarray(x.T), np.ascontiguousarray(v.T),
                       np.ascontiguousarray(a), a.sum(axis=1), acc,
                       ctl.run_params(K.CuckerSmale(1.0)))
    assert np.linalg.norm(acc.T - want) <= 1e-12 * np.linalg.norm(want)


@pytest.mark.parametrize("nu", [1e-3, 0.25, 4.0, 1e6])
def test_tabulated_interpolants_are_the_computed_ones_bit_for_bit(nu):
    """``table`` (once per price, in ``SDRE.run_params``) holds exactly what ``lookup``
    would compute for each level; levels outside it, or of degree above 64, are computed."""
    c = 1.0 / nu
    coef, degrees = cheb.table(c)
    for b in (1e-19, 3e-7, 0.01, 0.3, 0.5946035575013605, 0.6, 1.0, 1.7, 2.0, 30.0, 1e3):
        top, deg, row = cheb.lookup(coef, degrees, b, c)
        assert top == cheb.level(b) >= b
        if row >= 0:
            kept, q = cheb.interpolant(top, c)
            assert deg == kept == degrees[row] and np.array_equal(coef[row, :kept + 1], q)
            assert not coef[row, kept + 1:].any()
        else:   # outside the table: its proven degree, to be computed
            assert deg == cheb.degree(top, c)
            assert deg > 64 or not 2.0 ** -64 <= top < 2.0 ** 8
    assert C.SDRE(nu=nu).run_params(K.CuckerSmale()).coef is coef
