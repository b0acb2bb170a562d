"""The claims registry: declarations are consistent, refer to experiments and checks as
objects, and a figure is added by one fixed pair of files."""
import importlib
import sys
import textwrap

import pytest

from replication import checks, claims, experiments


def _clear():
    for f in (claims.modules, claims.figures, claims.checks):
        f.cache_clear()


def test_registry_is_consistent():
    figs, chk = claims.figures(), claims.checks()
    assert list(figs) == sorted(figs) and 1 in figs
    used = set()
    for n, f in figs.items():
        # the registered experiment objects themselves, not copies or names
        assert f.experiments and all(experiments.EXPERIMENTS[e.name] is e
                                     for e in f.experiments + f.evidence)
        assert f.experiment is f.experiments[0]
        assert importlib.util.find_spec(f.script) is not None, f.script
        assert all(chk[c.name] is c for c in f.checks + f.shown)
        used |= {c.name for c in f.checks + f.shown}
    for c in claims.claims():
        assert all(n in figs for n in c.figures) and all(chk[k.name] is k for k in c.checks)
    used |= {c.name for s in claims.sections() for c in s.checks}
    assert set(chk) == used, set(chk) - used            # no check is declared and never shown
    for c in chk.values():
        assert all(t in checks.THRESHOLDS and checks.REASONS[t] for t in c.thresholds)


def test_figure_scripts_draw_the_declared_experiment():
    from replication import figures
    for n, module in figures.FIGURES.items():
        assert module.__name__.endswith(f"figures.figure{n}")
        if hasattr(module, "EXPERIMENT"):
            assert module.EXPERIMENT is claims.figures()[n].experiment, n


def test_unknown_threshold_or_empty_experiments_are_rejected():
    with pytest.raises(ValueError, match="unknown thresholds"):
        claims.Check("x", "x", run=lambda ctx: None, thresholds=("nope",))
    with pytest.raises(ValueError, match="experiments"):
        claims.Figure(99, "fig:x", "c", "c", (), (), key_number=str)


def test_names_in_place_of_objects_are_rejected():
    check = claims.Check("x", "x", run=lambda ctx: None)
    with pytest.raises(ValueError, match="experiments must be Experiment objects"):
        claims.Figure(99, "fig:x", "c", "c", ("leader",), (check,), key_number=str)
    with pytest.raises(ValueError, match="evidence must be Experiment objects"):
        claims.Figure(99, "fig:x", "c", "c", (experiments.LEADER,), (check,), key_number=str,
                      evidence=("leader_ensemble",))
    with pytest.raises(ValueError, match="checks must be Check objects"):
        claims.Figure(99, "fig:x", "c", "c", (experiments.LEADER,), ("x",), key_number=str)
    with pytest.raises(ValueError, match="checks must be Check objects"):
        claims.Claim("k", "t", "p", (1,), ("leader_consensus",))
    with pytest.raises(ValueError, match="checks must be Check objects"):
        claims.Section("t", ("validation",))


def test_a_check_used_but_not_declared_is_rejected(tmp_path, monkeypatch):
    (tmp_path / "fig98.py").write_text(textwrap.dedent('''
        from replication import experiments
        from replication.claims import Check, Figure

        HIDDEN = Check("hidden_check", "Not in CHECKS", run=lambda ctx: None)
        FIGURE = Figure(number=98, label="fig:hidden", claim="c", caption="c",
                        experiments=(experiments.LEADER,), checks=(HIDDEN,),
                        key_number=lambda res: "")
    '''))
    monkeypatch.setattr(claims, "__path__", list(claims.__path__) + [str(tmp_path)])
    _clear()
    try:
        with pytest.raises(ValueError, match=r"figure 98 uses checks \['hidden_check'\]"):
            claims.checks()
    finally:
        monkeypatch.undo()
        sys.modules.pop("replication.claims.fig98", None)
        _clear()


def test_a_new_figure_is_one_declaration_file(tmp_path, monkeypatch):
    """The registry side of the pair (claims/figNN.py); its script is figures/figureN.py."""
    (tmp_path / "fig99.py").write_text(textwrap.dedent('''
        from replication import checks, experiments
        from replication.claims import Check, Claim, Figure

        DEMO = Check("demo_check", "Demo", run=lambda ctx: checks.Verdict(
            checks.REPRODUCED, {"runs": 1}, "always"), thresholds=("consensus_V",))
        CHECKS = (DEMO,)
        FIGURE = Figure(number=99, label="fig:demo", claim="demo", caption="demo",
                        experiments=(experiments.LEADER,), checks=(DEMO,),
                        key_number=lambda res: "1 run")
        CLAIMS = (Claim("demo", "Demo claim", "nowhere", (99,), (DEMO,)),)
    '''))
    monkeypatch.setattr(claims, "__path__", list(claims.__path__) + [str(tmp_path)])
    _clear()
    try:
        assert 99 in claims.figures() and "demo_check" in claims.checks()
        assert claims.figures_of(experiments.LEADER)[-1] == 99
        assert claims.figures()[99].script == "replication.paper.figures.figure99"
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
    m = checks.Measured([("V_T", "q=1", 1e-9), ("runs", "", 4)])
    m["V_T", "q=2"] = 2e-9
    assert m["runs"] == 4 and m["V_T", "q=2"] == 2e-9
    assert m.series("V_T") == [("q=1", 1e-9), ("q=2", 2e-9)]
    f = m.frame()
    assert list(f.columns) == ["quantity", "panel", "value"] and len(f) == 3
