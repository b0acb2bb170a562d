"""Region logs load as a typed RegionData: panels, validation re-runs and inside runs,
never one dict mixing (form, R) keys with names."""
import pandas as pd
import pytest

from replication.experiments import regions


def _frame(form=None, R=None, n=3, X0=0.5):
    f = pd.DataFrame({"ix": range(n), "iv": [0] * n, "rep": [0] * n, "X0": [X0] * n,
                      "V0": [0.1 * (k + 1) for k in range(n)], "consensus": [True] * n})
    if form is not None:
        f.insert(0, "form", form)
        f.insert(1, "R", float(R))
    return f


def _data(inside=None):
    panels = {("mean", 0.0): _frame(), ("mean", 1.0): _frame(n=2), ("symmetric", 1.0): _frame()}
    if inside is None:
        inside = pd.concat([_frame("mean", 1.0, n=4, X0=0.01), _frame("symmetric", 0.0, n=5)],
                           ignore_index=True)
    return regions.RegionData(panels=panels, validation=pd.DataFrame(), inside=inside)


def test_inside_runs_join_only_their_own_panel():
    data = _data()
    joined = data.panels_with_inside()
    assert list(joined) == list(data.panels)                      # same panels, same order
    assert len(joined["mean", 1.0]) == 2 + 4                      # its 4 inside runs appended
    assert (joined["mean", 1.0].X0.iloc[2:] == 0.01).all()
    assert list(joined["mean", 1.0].columns) == list(data.panels["mean", 1.0].columns)
    assert joined["mean", 0.0] is data.panels["mean", 0.0]        # no inside runs: unchanged
    assert joined["symmetric", 1.0] is data.panels["symmetric", 1.0]  # R = 0 runs stay at R = 0
    assert len(_data(inside=pd.DataFrame()).panels_with_inside()["mean", 1.0]) == 2


def test_with_panels_keeps_the_rest_and_the_keys():
    data = _data()
    changed = {k: f.assign(consensus=False) for k, f in data.panels.items()}
    new = data.with_panels(changed)
    assert new.inside is data.inside and new.validation is data.validation
    assert not new.panels["mean", 0.0].consensus.any() and data.panels["mean", 0.0].consensus.all()
    with pytest.raises(ValueError, match="panels: keys must be"):
        data.with_panels({("mean", 0.0): _frame()})


@pytest.mark.parametrize("panels, match", [
    ({"validation": _frame()}, "keys must be \\(form, R\\) pairs"),
    ({("mean",): _frame()}, "keys must be \\(form, R\\) pairs"),
    ({("mean", 1.0): {"X0": [1]}}, "must be a DataFrame"),
])
def test_mixed_or_untyped_panels_are_rejected(panels, match):
    with pytest.raises(ValueError, match=match):
        regions.RegionData(panels=panels, validation=pd.DataFrame(), inside=pd.DataFrame())


def test_validation_and_inside_must_be_frames():
    with pytest.raises(ValueError, match="inside must be a DataFrame"):
        regions.RegionData(panels={}, validation=pd.DataFrame(), inside=None)
