"""Build the HTML API reference from the docstrings (``make docs``), strictly.

pdoc renders every public module of the package into ``docs/api/`` (git-ignored).  pdoc has
no strict mode: a cross-reference it cannot resolve is rendered as plain code and the build
passes.  So this script fails (exit code 1, one line per problem) when

* an explicit reference role of a docstring (``:func:`simulate```, ``:class:``,
  ``:mod:``, ``:meth:``, ...) does not become a link: each role is marked before pdoc
  converts it, and the marked code spans of the rendered pages are checked for a link;
* a link inside the generated pages points to a page or an anchor that is not there;
* a link of the README into ``docs/api/`` points to a page or an anchor that is not
  there (the README's entry points for a researcher).

Usage: ``python docs/build.py [--out FOLDER]``.
"""
from __future__ import annotations

import argparse
import html.parser
import os
import pkgutil
import re
import sys
import warnings
from pathlib import Path
from urllib.parse import urldefrag

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "api"
PACKAGE = "replication"
ROLE = re.compile(r"(?::py)?:(mod|func|data|const|class|meth|attr|exc|obj):`~?([^`<>]+)`")
MARK = "<!--xref-->"
PLACEHOLDER = "\x00xref\x00"
MARKED = re.compile(re.escape(MARK) + r"<code>(.*?)</code>", re.S)
README_LINK = re.compile(r"\]\((docs/api/[^)\s]+)\)")


def modules() -> list[str]:
    """Every public module of the package.  Named one by one: given a package, pdoc
    renders only the submodules its ``__all__`` names (the engine's names five)."""
    import importlib
    package = importlib.import_module(PACKAGE)
    found = [PACKAGE] + [m.name for m in pkgutil.walk_packages(package.__path__, PACKAGE + ".")]
    return [name for name in found if not any(p.startswith("_") for p in name.split("."))]


def mark_roles(docstring: str) -> str:
    """Each reference role as pdoc would render it (``name()`` for functions and
    methods), preceded by a placeholder that :func:`convert_marked` turns into an
    invisible marker (after pdoc's reST conversion, which would read a ``<`` as a link)."""
    def repl(m: re.Match) -> str:
        kind, target = m.groups()
        return f"{PLACEHOLDER}`{target}{'()' if kind in ('func', 'meth') else ''}`"
    return ROLE.sub(repl, docstring)


def convert_marked(convert):
    """pdoc's docstring conversion, with every reference role marked for the check."""
    def marked(docstring, docformat, source_file):
        return convert(mark_roles(docstring), docformat, source_file).replace(PLACEHOLDER, MARK)
    return marked


def render(names: list[str], out: Path) -> None:
    """Write the pages into ``out``, after removing a previous build there (stale pages
    of removed modules would hide broken links); refuse any other non-empty folder."""
    import shutil

    import pdoc
    import pdoc.docstrings
    import pdoc.render

    pdoc.render.configure(docformat="restructuredtext", show_source=False, search=True)
    # matplotlib asks fc-list for fonts on import; pdoc refuses subprocesses otherwise
    os.environ.setdefault("PDOC_ALLOW_EXEC", "1")
    if out.is_dir() and any(out.iterdir()):
        if not (out / "index.html").is_file():
            raise SystemExit(f"docs: {out} is not empty and holds no earlier build; "
                             f"give an empty or new --out folder")
        shutil.rmtree(out)
    convert = pdoc.docstrings.convert
    pdoc.docstrings.convert = convert_marked(convert)
    try:
        with warnings.catch_warnings():
            # each module is named, so pdoc's walk from a package meets it twice
            warnings.filterwarnings("ignore", message="The module specification")
            # pdoc also adds the private submodules a package's __all__ names: drop them
            pdoc.pdoc(*names, r"!.*\._", output_directory=out)
    finally:
        pdoc.docstrings.convert = convert


class _Page(html.parser.HTMLParser):
    """The ids and the local links of one HTML page."""

    def __init__(self):
        super().__init__()
        self.ids, self.links = set(), []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if attrs.get("id"):
            self.ids.add(attrs["id"])
        href = attrs.get("href") if tag == "a" else None
        if href and not re.match(r"[a-z]+:|//", href):
            self.links.append(href)


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def _missing(target: Path, anchor: str, pages: dict) -> str | None:
    """Why a link to ``target#anchor`` is broken, or None."""
    if not target.is_file():
        return "no such page"
    if anchor and target.suffix == ".html":
        page = pages.get(target) or pages.setdefault(target, _parse(target))
        if anchor not in page.ids:
            return f"no anchor #{anchor}"
    return None


def problems(out: Path, readme: Path | None = None) -> list[str]:
    """Every unresolved reference role and broken link under ``out`` (and of the
    README's links into it), one line each."""
    found, pages = [], {p.resolve(): _parse(p) for p in sorted(out.rglob("*.html"))}
    for path, page in pages.items():
        rel = path.relative_to(out.resolve()).as_posix()
        for code in MARKED.findall(path.read_text(encoding="utf-8")):
            if not code.startswith("<a "):
                found.append(f"{rel}: unresolved reference {html.unescape(code)!r}")
        for href in page.links:
            url, anchor = urldefrag(href)
            why = _missing((path.parent / url).resolve() if url else path, anchor, pages)
            if why:
                found.append(f"{rel}: broken link {href!r} ({why})")
    if readme is not None:
        for href in README_LINK.findall(readme.read_text(encoding="utf-8")):
            url, anchor = urldefrag(href)
            local = out.resolve() / Path(url).relative_to("docs/api")
            why = _missing(local, anchor, pages)
            if why:
                found.append(f"{readme.name}: broken link {href!r} ({why})")
    return found


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=OUT, help="output folder")
    args = parser.parse_args(argv)
    render(modules(), args.out)
    found = problems(args.out, ROOT / "README.md" if args.out == OUT else None)
    for line in found:
        print(f"docs: {line}", file=sys.stderr)
    if found:
        print(f"docs: {len(found)} problem(s); the reference is in {args.out}", file=sys.stderr)
        return 1
    print(f"docs: {sum(1 for _ in args.out.rglob('*.html'))} pages in {args.out}, "
          f"every reference and link resolves")
    return 0


if __name__ == "__main__":
    sys.exit(main())
