"""The claims registry: declarations are consistent, and a figure is added by one file."""
import importlib
import sys
import textwrap

import pytest

from replication import checks as Ck, claims, experiments as E


def _clear():
    for f in (claims.modules, claims.figures, claims.checks):
        f.cache_clear()


def test_registry_is_consistent():
    figs, chk = claims.figures(), claims.checks()
    assert list(figs) == sorted(figs) and 1 in figs
    used = set()
    for n, f in figs.items():
        assert f.experiments and all(e in E.EXPERIMENTS for e in f.experiments)
        assert importlib.util.find_spec(f.script) is not None, f.script
        used |= set(f.checks + f.shown)
    for c in claims.claims():
        assert all(n in figs for n in c.figures) and all(n in chk for n in c.checks)
    used |= {n for s in claims.sections() for n in s.checks}
    assert set(chk) == used, set(chk) - used            # no check is declared and never shown
    for c in chk.values():
        assert all(t in Ck.THRESHOLDS and Ck.REASONS[t] for t in c.thresholds)


def test_unknown_threshold_or_empty_experiments_are_rejected():
    with pytest.raises(ValueError, match="unknown thresholds"):
        claims.Check("x", "x", run=lambda ctx: None, thresholds=("nope",))
    with pytest.raises(ValueError, match="experiments"):
        claims.Figure(99, "fig:x", "c", "c", (), (), key_number=str)


def test_a_new_figure_is_one_file(tmp_path, monkeypatch):
    (tmp_path / "fig99.py").write_text(textwrap.dedent('''
        from replication import checks as Ck
        from replication.claims import Check, Claim, Figure

        CHECKS = (Check("demo_check", "Demo", run=lambda ctx: Ck.Verdict(
            Ck.REPRODUCED, {"runs": 1}, "always"), thresholds=("consensus_V",)),)
        FIGURE = Figure(number=99, label="fig:demo", claim="demo", caption="demo",
                        experiments=("leader",), checks=("demo_check",),
                        key_number=lambda res: "1 run")
        CLAIMS = (Claim("demo", "Demo claim", "nowhere", (99,), ("demo_check",)),)
    '''))
    monkeypatch.setattr(claims, "__path__", list(claims.__path__) + [str(tmp_path)])
    _clear()
    try:
        assert 99 in claims.figures() and "demo_check" in claims.checks()
        assert claims.figures_of("leader")[-1] == 99
        assert claims.figures()[99].script == "replication.figures.figure99"
        from replication import figures
        assert 99 in figures.NUMBERS
        assert [c.key for c in claims.claims()][-1] == "demo"
    finally:
        monkeypatch.undo()
        sys.modules.pop("replication.claims.fig99", None)
        _clear()
    assert 99 not in claims.figures()


def test_duplicate_check_names_are_rejected(tmp_path, monkeypatch):
    (tmp_path / "figdup.py").write_text(textwrap.dedent('''
        from replication.claims import Check
        CHECKS = (Check("leader_consensus", "again", run=lambda ctx: None),)
    '''))
    monkeypatch.setattr(claims, "__path__", list(claims.__path__) + [str(tmp_path)])
    _clear()
    try:
        with pytest.raises(ValueError, match="declared twice"):
            claims.checks()
    finally:
        monkeypatch.undo()
        sys.modules.pop("replication.claims.figdup", None)
        _clear()


def test_measured_is_a_tidy_table():
    m = Ck.Measured([("V_T", "q=1", 1e-9), ("runs", "", 4)])
    m["V_T", "q=2"] = 2e-9
    assert m["runs"] == 4 and m["V_T", "q=2"] == 2e-9
    assert m.series("V_T") == [("q=1", 1e-9), ("q=2", 2e-9)]
    f = m.frame()
    assert list(f.columns) == ["quantity", "panel", "value"] and len(f) == 3
