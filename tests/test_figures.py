"""Figures 1-14 render from recorded (quick) data, to PNG and PDF, reproducibly.

One module-scoped fixture records the quick data of every experiment into a
temporary REPLICATION_ROOT and renders all figures once; the tests then check
the files and that a second render is byte-identical.
"""
import hashlib

import pytest

from replication import paths


@pytest.fixture(scope="module")
def rendered(quick_copy):
    root = quick_copy("figroot")
    mp = pytest.MonkeyPatch()
    mp.setenv("REPLICATION_ROOT", str(root))
    try:
        from replication import figures
        written = figures.render_all(quick=True)
        digests = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in written}
        yield root, figures, written, digests
    finally:
        mp.undo()


def test_every_figure_writes_png_and_pdf(rendered):
    root, figures, written, _ = rendered
    out = paths.figures_dir(quick=True)
    assert out == root / "figures" / "quick"
    assert sorted(figures.FIGURES) == list(range(1, 15))
    assert len(written) == 28
    for n in range(1, 15):
        png, pdf = out / f"figure{n}.png", out / f"figure{n}.pdf"
        assert png in written and pdf in written
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert png.stat().st_size > 10_000, png
        assert pdf.read_bytes()[:5] == b"%PDF-"
        assert pdf.stat().st_size > 5_000, pdf
    # nothing but the figures (no leftover partial files)
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in written)


def test_figure_modules_expose_main(rendered):
    root, figures, _, _ = rendered
    for n, module in figures.FIGURES.items():
        assert callable(module.main)
        assert module.NAME == f"figure{n}"


def test_rerender_is_byte_identical(rendered, monkeypatch):
    root, figures, _, digests = rendered
    monkeypatch.setenv("REPLICATION_ROOT", str(root))
    again = figures.render_all(quick=True)
    for p in again:
        assert hashlib.sha256(p.read_bytes()).hexdigest() == digests[p.name], p.name


def test_pdf_has_no_timestamp(rendered):
    _, _, written, _ = rendered
    for p in written:
        if p.suffix == ".pdf":
            data = p.read_bytes()
            assert b"/CreationDate" not in data and b"/ModDate" not in data, p.name


def test_missing_data_is_reported_not_simulated(tmp_path, monkeypatch):
    monkeypatch.setenv("REPLICATION_ROOT", str(tmp_path))
    from replication.figures import figure1
    with pytest.raises(FileNotFoundError, match="python -m replication run leader --quick"):
        figure1.main(quick=True)
    assert not (tmp_path / "data").exists() or not any((tmp_path / "data").rglob("*.mcap"))
