"""REPLICATION.md from quick data: deterministic, complete, no machine paths; the README
status block is replaced in place and nothing else is touched."""
import pytest

from replication import claims, paths, report


@pytest.fixture(scope="module")
def quick_root(quick_copy):
    return quick_copy("report")


@pytest.fixture
def in_root(quick_root, monkeypatch):
    monkeypatch.setenv("REPLICATION_ROOT", str(quick_root))
    return quick_root


def test_report_is_deterministic_and_complete(in_root):
    first = report.write(quick=True)
    assert first == paths.report_path(True) and first.is_file()
    text = first.read_bytes()
    again = report.write(quick=True)
    assert again.read_bytes() == text
    md = text.decode()
    for n, fig in claims.figures().items():
        assert f"### Figure {n} (`{fig.label}`)" in md
        assert f"replication/paper/figures/figure{n}.py" in md
    for claim in claims.claims():
        assert claim.title in md
    for name in claims.checks():
        assert f"(`{name}`)" in md
    for section in ("## Summary", "## Methods", "## Further checks",
                    "## Errata and mismatches", "## Obstacles and deviations", "## Recorded data"):
        assert section in md
    # the errata that need recorded numbers get them (the leader erratum, from leader_rate)
    assert "measured_min_rate[q=" in md
    # repository-relative paths only, links relative to the report's folder
    assert str(in_root) not in md and "/tmp" not in md
    assert "`data/quick/leader-q1.mcap`" in md and "(../../data/quick/leader-q1.mcap)" in md
    assert "(figure1.png)" in md
    # every status word is one of the three
    res = report.collect(quick=True)
    for n in claims.figures():
        assert res.figure_status(n) in ("reproduced", "partial", "not reproduced")


def test_quick_report_does_not_touch_the_readme(in_root):
    readme = in_root / "README.md"
    readme.write_text(f"# x\n{report.START}\nold\n{report.END}\n")
    report.write(quick=True)
    assert readme.read_text() == f"# x\n{report.START}\nold\n{report.END}\n"


def test_readme_status_block_is_replaced(in_root):
    res = report.collect(quick=True)
    block = report.readme_block(res)
    assert "(REPLICATION.md)" in block and "| figure | claim | status | key number |" in block
    readme = in_root / "README.md"
    head, tail = "# replication\n\nIntro text.\n\n", "\n\n## Usage\n\nmore text\n"
    readme.write_text(head + report.START + "\nstale table\n" + report.END + tail)
    assert report.update_readme(block, readme)
    text = readme.read_text()
    assert text.startswith(head) and text.endswith(tail)
    assert "stale table" not in text
    inner = text[text.index(report.START) + len(report.START):text.index(report.END)]
    assert inner.strip() == block.strip()
    for n, fig in claims.figures().items():
        assert f"| {n} (`{fig.label}`)" in inner
    # idempotent
    assert report.update_readme(block, readme)
    assert readme.read_text() == text
    # default path is root()/README.md
    readme.write_text(head + report.START + report.END + tail)
    assert report.update_readme(block)
    assert readme.read_text() == text


def test_readme_without_markers_or_missing_is_left_alone(in_root, tmp_path):
    plain = tmp_path / "README.md"
    plain.write_text("# no markers here\n")
    assert not report.update_readme("block", plain)
    assert plain.read_text() == "# no markers here\n"
    assert not report.update_readme("block", tmp_path / "missing.md")
    assert not (tmp_path / "missing.md").exists()


def test_numbers_are_formatted_with_fixed_significant_digits():
    assert report.fmt(1 / 3) == "0.3333"
    assert report.fmt(6.63999282317693e-09) == "6.64e-09"
    assert report.fmt(float("inf")) == "inf" and report.fmt(float("nan")) == "n/a"
    assert report.fmt(True) == "yes" and report.fmt(7) == "7"
    assert report.pct(0.9963125) == "99.63 %"


def test_a_failing_check_is_reported_as_not_reproduced(in_root, monkeypatch):
    import dataclasses

    from replication import checks
    name = claims.figures()[1].checks[0].name
    failing = dataclasses.replace(claims.checks()[name], run=lambda ctx: checks.Verdict(
        checks.NOT_REPRODUCED, {"runs": 4, "runs_in_consensus": 0}, "synthetic failure"))
    monkeypatch.setitem(claims.checks(), name, failing)
    res = report.collect(quick=True)
    assert res.figure_status(1) in (checks.PARTIAL, checks.NOT_REPRODUCED)
    md = report.render(res)
    assert f"(`{name}`): **NOT reproduced**. Rule: synthetic failure." in md
    assert f"`{name}`: not reproduced" in md
    block = report.readme_block(res)
    row = next(line for line in block.splitlines() if line.startswith("| 1 (`fig:1`) |"))
    assert f"| {res.figure_status(1)} |" in row
    tidy = res.measured()
    assert list(tidy.columns) == ["check", "quantity", "panel", "value"]
    assert set(tidy.check) == set(claims.checks())
