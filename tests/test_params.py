"""Issue 14, item 3: hooks read their parameters by name, so the order of a control's
fields changes no number, and bad field values are refused before compiling."""
import pickle
from dataclasses import dataclass

import numpy as np
import pytest

from replication import controls, kernels, simulate
from replication.engine import params
from replication.engine.controls import _leader_apply
from replication.initial import initial_conditions


@dataclass(frozen=True)
class LeaderQFirst(controls.Control):
    q: float = 0.25
    gamma: float = 1.5
    leader: int = 2
    apply = _leader_apply


@dataclass(frozen=True)
class LeaderReversed(controls.Control):
    leader: int = 2
    gamma: float = 1.5
    q: float = 0.25
    apply = _leader_apply


def test_reordered_fields_give_the_same_bits():
    x0, v0 = initial_conditions(seed=4, batch=3, N=6, d=2, X0=0.5, V0=0.4)
    runs = [simulate(x0, v0, c, dt=0.05, t_end=2.0, store="observables")
            for c in (controls.Leader(q=0.25, gamma=1.5, leader=2), LeaderQFirst(),
                      LeaderReversed())]
    assert LeaderQFirst().params() != LeaderReversed().params()   # different layouts ...
    for r in runs[1:]:                                              # ... same physics
        assert np.array_equal(r.x_final, runs[0].x_final)
        assert np.array_equal(r.v_final, runs[0].v_final)
    # and the leader actually matters: another leader gives other numbers
    other = simulate(x0, v0, LeaderReversed(leader=0), dt=0.05, t_end=2.0, store="observables")
    assert not np.array_equal(other.v_final, runs[0].v_final)


def test_parameters_are_named_and_typed():
    p = controls.Leader(q=0.5, gamma=2.0, leader=3).params()
    assert (p.q, p.gamma, p.leader) == (0.5, 2.0, 3)
    assert isinstance(p.leader, int) and isinstance(p.gamma, float)
    assert controls.Local(2.0, gamma=0.5).weight_params().R2 == 4.0
    assert kernels.CuckerSmale(0.75).params().delta == 0.75
    assert controls.Uncontrolled().params() == ()


def test_parameter_classes_pickle_by_name():
    """numba's on-disk cache index pickles the argument types: the class must be found
    again by its name in a new process."""
    p = controls.Leader(q=0.5).params()
    cls = type(p)
    assert getattr(params, cls.__name__) is cls
    assert pickle.loads(pickle.dumps(p)) == p


@dataclass(frozen=True)
class Typed(controls.Control):
    k: int = 3
    gamma: float = 1.0
    apply = _leader_apply


@pytest.mark.parametrize("kwargs, words", [({"k": "abc"}, "Typed.k must be of type int"),
                                           ({"k": 2.5}, "Typed.k must be a whole number"),
                                           ({"gamma": "fast"}, "Typed.gamma must be of type float"),
                                           ({"k": True}, "Typed.k must be of type int")])
def test_bad_field_values_are_refused_naming_the_field(kwargs, words):
    with pytest.raises(ValueError, match=words):
        Typed(**kwargs).params()
