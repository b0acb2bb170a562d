"""Issue 21, part 6: the early labels of many agents take linear-time shortcuts
(``labels._diameter``, ``labels._connected_at``) that must give the same labels and the
same diameters, bit for bit, as the full pairwise scans (run here by raising
``PRUNE_AGENTS`` above N).  The time ratio is a ``make bench`` row, not a test."""
import numpy as np
import pytest

from replication import controls as C, kernels as K
from replication.engine import labels as L, observables as O
from replication.engine.initial import initial_conditions

CS = K.CuckerSmale(1.0)
N = 300


def states():
    """(x, v) batches: uniform flocks, two groups far apart flying apart, one outlier,
    agents on a circle (every agent ties for the widest pair), coincident agents."""
    x, v = initial_conditions(3, 4, N, 2, 0.5, 0.5)
    rng = np.random.default_rng(1)
    two = x.copy(), v.copy()
    two[0][:, N // 2:, 0] += 30.0
    two[1][:, N // 2:, 0] += 5.0
    out = x.copy(), v.copy()
    out[0][:, -1] += 40.0
    out[1][:, -1] += 2.0
    phi = rng.uniform(0, 2 * np.pi, (2, N))
    ring = np.stack([np.cos(phi), np.sin(phi)], -1), np.stack([np.cos(phi), np.sin(phi)], -1)
    same = np.zeros((1, N, 2)), np.ones((1, N, 2))
    three = initial_conditions(4, 2, N, 3, 2.0, 0.1)
    return [(x, v), two, out, ring, same, three]


@pytest.mark.parametrize("case", range(6))
def test_diameter_shortcut_gives_the_same_bits(case):
    for a in states()[case]:
        np.testing.assert_array_equal(L._diameter(a), O.diameter(a))


@pytest.mark.parametrize("control", [C.Local(1.0), C.Local(1.0, form="symmetric"),
                                     C.Uncontrolled(), C.Total(1.0)],
                         ids=["mean", "symmetric", "none", "total"])
@pytest.mark.parametrize("case", range(6))
def test_labels_with_and_without_the_shortcuts_agree(control, case, monkeypatch):
    x, v = states()[case]
    for t_left in (5.0, 500.0):
        fast = L.decide(control, CS, x, v, t_left, 1e-5, dt=0.05)
        with monkeypatch.context() as mp:
            mp.setattr(L, "PRUNE_AGENTS", 10**9)
            full = L.decide(control, CS, x, v, t_left, 1e-5, dt=0.05)
        np.testing.assert_array_equal(fast[0], full[0])
        assert list(fast[1]) == list(full[1])


def test_split_flocks_are_not_shown_connected():
    x, _ = states()[1]
    assert not any(L._connected_at(x[b], 1.0) for b in range(len(x)))
    x, _ = states()[0]
    assert all(L._connected_at(x[b], 1.0) for b in range(len(x)))
    # a gap just wider than R along a diagonal is never bridged
    a = np.array([[0.0, 0.0], [1.0, 1.0]]) / np.sqrt(2) * 1.0000001
    assert not L._connected_at(a, 1.0)
