"""The pairwise observables and the early labels work in blocks: the same bits for
any block size, against an independent pairwise reference, in memory O(B N d)."""
from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from hypothesis import given, strategies as st
from scipy.spatial.distance import pdist

from replication import controls as C, kernels as K, labels
from replication.engine import labels as L, observables as O


def _split_flock(seed, B, N, d):
    """Two groups far apart and moving apart along x (the ``separated`` rule fires for
    some runs), the rest a plain random flock."""
    rng = np.random.default_rng(seed)
    x, v = rng.normal(size=(B, N, d)) * 3, rng.normal(size=(B, N, d)) * 0.2
    x[: B // 2, : N // 2, 0] += 30.0
    v[: B // 2, : N // 2, 0] += 2.0
    return x, v


@given(st.integers(1, 4), st.integers(2, 25), st.integers(1, 3), st.integers(1, 200),
       st.integers(0, 2**32 - 1))
def test_diameter_is_the_largest_pairwise_distance_for_any_block(B, N, d, chunk, seed):
    a = np.random.default_rng(seed).normal(size=(B, N, d))
    want = np.array([pdist(a[b]).max() for b in range(B)])
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(O, "CHUNK_ELEMENTS", chunk)
        got = O.diameter(a)
    np.testing.assert_allclose(got, want, rtol=1e-15)
    assert O.diameter(a[0]).shape == () and O.diameter(a[None]).shape == (1, B)


@pytest.mark.parametrize("control", [C.Local(1.0), C.Local(1.0, form="symmetric")],
                         ids=["mean", "symmetric"])
def test_labels_do_not_depend_on_the_block_size(control):
    x, v = _split_flock(1, 6, 30, 2)
    ref = labels.decide(control, K.CuckerSmale(1.0), x, v, 5.0, 1e-5, dt=0.05)
    assert (ref[0] == labels.NO_CONSENSUS).sum() >= 2  # the rule under test fires
    for chunk in (1, 7, 30 * 8 * 3 + 5):  # one direction per block, a few, blocks across runs
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(L, "CHUNK_ELEMENTS", chunk)
            mp.setattr(O, "CHUNK_ELEMENTS", chunk)
            got = labels.decide(control, K.CuckerSmale(1.0), x, v, 5.0, 1e-5, dt=0.05)
        np.testing.assert_array_equal(got[0], ref[0])
        assert list(got[1]) == list(ref[1])


def test_label_memory_is_linear_in_the_number_of_agents(monkeypatch):
    """At N = 1500, B = 2 the former (B, 2N, N) projections alone took 72 MB each."""
    monkeypatch.setattr(L, "CHUNK_ELEMENTS", 2**18)
    monkeypatch.setattr(O, "CHUNK_ELEMENTS", 2**18)
    x, v = _split_flock(2, 2, 1500, 2)
    tracemalloc.start()
    try:
        status, _ = labels.decide(C.Local(1.0), K.CuckerSmale(1.0), x, v, 5.0, 1e-5, dt=0.05)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert status[0] == labels.NO_CONSENSUS
    assert peak < 20e6, f"peak {peak / 1e6:.0f} MB"


@pytest.mark.parametrize("control", [C.Local(0.3), C.Total(0.5)], ids=["local", "total"])
def test_the_sweep_memory_estimate_bounds_a_chunk_and_is_linear(control):
    """``check_memory`` lets a sweep through on ``chunk_bytes``: it must not under-count
    what labelling a chunk allocates (traced: the numpy arrays), and it must grow like N,
    not N^2, or it refuses large flocks the blocked labels handle."""
    from replication.engine import sweep
    spec = sweep.SweepSpec(control, N=600, d=2, X0=[0.5], V0=[0.3, 2.0], per_point=15,
                           t_end=1.0, dt=0.05)
    sweep.run_points(spec, spec.points[:1])  # compile first: numba's own allocations
    tracemalloc.start()
    try:
        sweep.run_points(spec, spec.points)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= sweep.chunk_bytes(spec, spec.runs)
    at = {N: sweep.chunk_bytes(sweep.SweepSpec(control, N=N, X0=[1.0], V0=[1.0]), 1)
          for N in (10_000, 20_000, 40_000)}
    assert at[40_000] - at[20_000] == pytest.approx(2 * (at[20_000] - at[10_000]))
