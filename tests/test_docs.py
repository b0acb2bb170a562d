"""Issue 24, item 3: ``make docs`` fails on a broken cross-reference (``docs/build.py``).

pdoc renders a reference it cannot resolve as plain code; the build's check finds each
reference role of a docstring in the rendered page and requires a link.  Here a small
package with one good and two broken references, one broken link and a README with a
link to a missing anchor is rendered by the real pdoc, and the check names exactly
the broken ones.  (CI runs ``make docs`` on the package itself.)
"""
import importlib.util
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _build_module():
    spec = importlib.util.spec_from_file_location("docs_build", ROOT / "docs" / "build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


build = _build_module()

DEMO = '''
"""A demo: :func:`good` links, :func:`missing` does not, nor :class:`_Hidden`;
``literal`` is no reference.  A broken link: `there <nowhere.html>`_.
"""


class _Hidden:
    pass


def good():
    """Fine: :func:`~{name}.other` and :mod:`{name}` link."""


def other():
    """Its method-free peer: :meth:`good.__call__` is no public object."""
'''


@pytest.fixture
def demo(tmp_path, monkeypatch):
    name = f"docs_demo_{tmp_path.name.replace('-', '_')}"
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(DEMO).replace("{name}", name))
    monkeypatch.syspath_prepend(str(tmp_path))
    yield name, tmp_path / "out"
    sys.modules.pop(name, None)


def test_the_check_names_each_unresolved_reference_and_broken_link(demo, tmp_path):
    name, out = demo
    build.render([name], out)
    readme = tmp_path / "README.md"
    readme.write_text(f"[ok](docs/api/{name}.html#good) and [bad](docs/api/{name}.html#gone)\n")
    found = sorted(build.problems(out, readme))
    assert found == sorted([
        f"{name}.html: unresolved reference 'missing()'",
        f"{name}.html: unresolved reference '_Hidden'",
        f"{name}.html: unresolved reference 'good.__call__()'",
        f"{name}.html: broken link 'nowhere.html' (no such page)",
        f"README.md: broken link 'docs/api/{name}.html#gone' (no anchor #gone)"]), found


def test_the_markers_are_invisible_and_references_still_link(demo):
    name, out = demo
    build.render([name], out)
    page = (out / f"{name}.html").read_text()
    assert f'<a href="#good">good()</a>' in page
    assert f'<a href="#other">{name}.other()</a>' in page      # "~" dropped, full name shown
    assert "\x00" not in page and ":func:" not in page


def test_render_refuses_to_clear_a_folder_that_is_no_build(tmp_path, demo):
    name, _ = demo
    keep = tmp_path / "mine"
    keep.mkdir()
    (keep / "notes.txt").write_text("keep me")
    with pytest.raises(SystemExit, match="not empty"):
        build.render([name], keep)
    assert (keep / "notes.txt").read_text() == "keep me"
