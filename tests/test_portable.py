"""``engine.portable`` against 50-digit mpmath, and the same bits under another libm path.

The error bounds asserted here are the ones the docstrings state: ``exp``, ``log``,
``arctan`` and ``cos_sin`` within 1 ulp of the exact value, ``arctan2_one`` within
2 ulp, ``power`` within ``1 + 3 |b ln a|`` ulp, on seeded inputs over the whole range
(subnormal arguments and results, near 1 for ``log``, tiny and huge for ``arctan``,
near the ends of every reduction interval).
"""
import os
import subprocess
import sys

import mpmath  # a test dependency (pyproject.toml)
import numpy as np
import pytest

from replication.engine import portable as P

mpmath.mp.dps = 50


def _ulps(got, exact):
    """``|got - exact|`` in ulp of ``exact`` (the spacing of doubles at the exact
    value, 2**-1074 among subnormals)."""
    out = []
    for g, e in zip(np.atleast_1d(got), exact):
        if not mpmath.isfinite(e) or e == 0:
            out.append(0.0 if float(g) == float(e) else np.inf)
            continue
        u = mpmath.ldexp(1, max(int(mpmath.frexp(e)[1]) - 53, -1074))
        out.append(float(abs(mpmath.mpf(float(g)) - e) / u))
    return np.array(out)


def _signed(rng, x):
    return x * rng.choice([-1.0, 1.0], x.size)


RNG = np.random.default_rng(20291)
K = 700
EXP_IN = np.concatenate([
    RNG.uniform(-745.13, 709.78, K),             # the whole range, subnormal results too
    RNG.uniform(-745.13, -708.0, K),             # subnormal results
    RNG.uniform(-1.0, 1.0, K), RNG.uniform(-0.35, 0.35, K),
    _signed(RNG, np.exp2(RNG.uniform(-1074, -1, K))),
    np.arange(-40, 41) * 0.6931471805599453 + RNG.uniform(-1e-3, 1e-3, 81),  # k ln 2
])
LOG_IN = np.concatenate([
    np.exp2(RNG.uniform(-1074, 1024, K)),        # the whole range
    np.exp2(RNG.uniform(-1074, -1022, K)),       # subnormal arguments
    1.0 + RNG.uniform(-0.3, 0.3, K),
    1.0 + _signed(RNG, np.exp2(RNG.uniform(-53, -4, K))),   # near 1
    np.sqrt(0.5) * (1.0 + RNG.uniform(-1e-3, 1e-3, K)),     # the reduction's boundary
    np.exp2(RNG.uniform(-30, 30, K)),
])
ATAN_IN = np.concatenate([
    _signed(RNG, np.exp2(RNG.uniform(-1074, 1024, K))),     # tiny to huge
    RNG.uniform(-1, 1, K), RNG.uniform(-5, 5, K),
    _signed(RNG, np.exp2(RNG.uniform(-30, 30, K))),
    _signed(RNG, np.repeat([7 / 16, 11 / 16, 19 / 16, 39 / 16], K // 4)
            * (1.0 + RNG.uniform(-1e-3, 1e-3, K // 4 * 4))),  # the reduction's boundaries
])
ANGLES = np.concatenate([
    RNG.uniform(0.0, 2.0 * np.pi, K), RNG.uniform(-1e5, 1e5, K),
    RNG.uniform(-P.COS_SIN_MAX, P.COS_SIN_MAX, K),
    _signed(RNG, np.exp2(RNG.uniform(-1074, 0, K))),
    np.pi / 2 * RNG.integers(1, 2**19, K) + RNG.uniform(-1e-6, 1e-6, K),  # near k pi/2
])


@pytest.mark.parametrize("f, ref, x", [(P.exp, mpmath.exp, EXP_IN), (P.log, mpmath.log, LOG_IN),
                                       (P.arctan, mpmath.atan, ATAN_IN)],
                         ids=["exp", "log", "arctan"])
def test_within_one_ulp_of_mpmath(f, ref, x):
    err = _ulps(f(x), [ref(mpmath.mpf(float(a))) for a in x])
    assert err.max() < 1.0, (err.max(), x[np.argmax(err)])


def test_cos_sin_within_one_ulp_of_mpmath():
    c, s = P.cos_sin(ANGLES)
    exact = [mpmath.mpf(float(a)) for a in ANGLES]
    assert _ulps(c, [mpmath.cos(a) for a in exact]).max() < 1.0
    assert _ulps(s, [mpmath.sin(a) for a in exact]).max() < 1.0


def test_arctan2_one_within_two_ulp_of_mpmath():
    t = ATAN_IN
    err = _ulps(P.arctan2_one(t), [mpmath.atan2(1, mpmath.mpf(float(a))) for a in t])
    assert err.max() < 2.0, err.max()


def test_power_within_its_stated_bound():
    a = np.exp2(RNG.uniform(-40, 40, 3 * K))
    b = RNG.uniform(-4, 4, 3 * K)
    err = _ulps(P.power(a, b), [mpmath.power(mpmath.mpf(float(x)), mpmath.mpf(float(y)))
                                for x, y in zip(a, b)])
    assert (err < 1.0 + 3.0 * np.abs(b * np.log(a))).all()
    for y in (1.0, -1.0, 2.0, 0.5):      # the exact forms: correctly rounded
        exact = [mpmath.power(mpmath.mpf(float(x)), y) for x in a]
        assert _ulps(P.power(a, y), exact).max() <= 0.5
    assert _ulps(P.power(a, -0.5), [1 / mpmath.sqrt(mpmath.mpf(float(x))) for x in a]).max() < 1.5


def test_geomspace_keeps_its_ends_and_ratios():
    g = P.geomspace(1e-3, 7.0, 25)
    assert g[0] == 1e-3 and g[-1] == 7.0
    ratio = g[1:] / g[:-1]
    np.testing.assert_allclose(ratio, (7.0 / 1e-3) ** (1 / 24), rtol=1e-14)


def test_the_split_constants_are_what_they_claim():
    """hi + lo pairs equal their value to 2**-100 relative (ln 2: 2**-84), and the parts
    multiplied by the reduction's integer have few enough bits to be exact."""
    two = mpmath.mpf(2)
    ln2 = mpmath.log(2)
    assert abs(mpmath.mpf(P._LN2_HI) + P._LN2_LO - ln2) < ln2 * two ** -84  # 32 + 53 bits
    assert np.frexp(P._LN2_HI)[0] * 2**42 % 1 == 0   # k * hi exact for |k| < 2**11
    for c, hi, lo in zip([0.5, 1, 1.5], P._ATAN_HI, P._ATAN_LO):
        exact = mpmath.atan(c)
        assert hi == float(exact) and abs(mpmath.mpf(hi) + lo - exact) < exact * two ** -100
    assert abs(mpmath.mpf(P._ATAN_HI[3]) + P._ATAN_LO[3] - mpmath.pi / 2) < two ** -100
    pio2 = sum(mpmath.mpf(p) for p in P._PIO2)
    assert abs(pio2 - mpmath.pi / 2) < two ** -115
    for part in P._PIO2[:2]:             # 33 bits: k * part exact for |k| < 2**20
        assert np.frexp(part)[0] * 2**33 % 1 == 0


def test_special_values():
    assert P.exp(np.inf) == np.inf and P.exp(-np.inf) == 0.0 and np.isnan(P.exp(np.nan))
    assert P.exp(-746.0) == 0.0 and P.exp(710.0) == np.inf and P.exp(0.0) == 1.0
    assert P.log(0.0) == -np.inf and P.log(np.inf) == np.inf and P.log(1.0) == 0.0
    assert np.isnan(P.log(-1.0)) and np.isnan(P.log(np.nan))
    assert P.log(5e-324) == float(mpmath.log(mpmath.mpf(5e-324)))
    assert P.arctan(np.inf) == np.pi / 2 and P.arctan(-np.inf) == -np.pi / 2
    assert np.signbit(P.arctan(-0.0)) and np.isnan(P.arctan(np.nan))
    assert P.power(0.0, 0.0) == 1.0 and P.power(1.0, np.inf) == 1.0
    assert P.power(0.0, 2.5) == 0.0 and P.power(0.0, -2.5) == np.inf
    assert np.isnan(P.power(-2.0, 0.5)) and P.power(np.inf, -0.3) == 0.0
    c, s = P.cos_sin(np.array([np.nan, np.inf, 0.0]))
    assert np.isnan(c[:2]).all() and np.isnan(s[:2]).all() and c[2] == 1.0 and s[2] == 0.0
    with pytest.raises(ValueError, match="a must lie in"):
        P.cos_sin(2.0 * P.COS_SIN_MAX)


_CHILD = """
import hashlib, sys
import numpy as np
from replication.engine import portable as P
x = np.random.default_rng(3).uniform(-30, 30, 100000)
y = np.abs(x) + 1e-3
def h(*a):
    return hashlib.sha256(b"".join(np.ascontiguousarray(v).tobytes() for v in a)).hexdigest()
print(h(np.exp(x), np.log(y), np.sin(x), np.arctan(x), np.power(y, 0.37)))
print(h(P.exp(x), P.log(y), *P.cos_sin(x), P.arctan(x), P.power(y, 0.37), P.arctan2_one(x),
        P.geomspace(1e-3, 7.0, 50)))
"""


def test_the_same_bits_when_glibc_and_numpy_take_their_plain_paths():
    """A child with glibc's FMA / AVX2 variants masked (``GLIBC_TUNABLES``, which picks
    libm's code for numpy's baseline loops and for Python) and numpy's AVX2 / AVX-512
    loops disabled: numpy's own exp, log, sin, arctan, power change bits on an
    AVX2 + FMA host; portable's do not."""
    from numpy._core._multiarray_umath import __cpu_features__ as have
    env = {**os.environ, "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA",
           "NPY_DISABLE_CPU_FEATURES": " ".join(
               f for f in ("X86_V3", "X86_V4", "AVX512_ICL", "AVX512_SPR") if have.get(f))}
    run = lambda e: subprocess.run([sys.executable, "-c", _CHILD], env=e, text=True,  # noqa: E731
                                   capture_output=True, check=True).stdout.split()
    here, there = run(dict(os.environ)), run(env)
    assert here[1] == there[1]
    if have.get("FMA3") and have.get("AVX2"):
        assert here[0] != there[0], "the emulation did not take: numpy's results equal"
