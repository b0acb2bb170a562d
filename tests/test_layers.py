"""The two layers: the engine never imports the paper layer, and the names of the flat
layout still import, as the same objects, or say where their code went."""
import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import replication

ROOT = Path(__file__).resolve().parents[1]
ENGINE = ROOT / "replication" / "engine"


def _absolute(module: str, node: ast.ImportFrom) -> str:
    """The absolute module a (possibly relative) ``from ... import`` starts from;
    ``module`` is dotted with ``__init__`` for a package (``replication.engine.__init__``),
    so that level k drops k components in both cases."""
    if not node.level:
        return node.module or ""
    package = module.split(".")[:-node.level]
    return ".".join(package + ([node.module] if node.module else []))


def _layer(name: str) -> str:
    """``name`` with a flat-layout prefix (``replication.theory``) replaced by the module
    it is an alias of (``replication.paper.theory``)."""
    parts = name.split(".")
    if len(parts) >= 2 and parts[0] == "replication" and parts[1] in replication.MOVED:
        return ".".join(["replication", *replication.MOVED[parts[1]].split("."), *parts[2:]])
    return name


def paper_imports(source: str, module: str) -> list[str]:
    """The imports of ``source`` (module ``module``, e.g. ``replication.engine.sweep``)
    that reach ``replication.paper``, directly or through a flat-layout alias."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(module, node)
            targets = [f"{base}.{a.name}" if base else a.name for a in node.names] + [base]
        else:
            continue
        found += [t for t in targets if _layer(t).split(".")[:2] == ["replication", "paper"]]
    return sorted(set(found))


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    return ".".join(rel.parts)


def test_no_engine_module_imports_the_paper_layer():
    modules = sorted(ENGINE.rglob("*.py"))
    assert len(modules) >= 13
    bad = {_module_name(p): paper_imports(p.read_text("utf-8"), _module_name(p))
           for p in modules}
    assert not {m: b for m, b in bad.items() if b}


def test_the_static_check_sees_every_spelling():
    module = "replication.engine.sweep"
    source = ("from ..paper import theory\nfrom .. import checks\nimport replication.paper.claims\n"
              "from replication.experiments import regions\nfrom . import kernels\n"
              "from ..engine import logs\nimport numpy\n"
              "def f():\n    from ..paper.figures import _style\n")
    assert paper_imports(source, module) == [
        "replication.checks", "replication.experiments", "replication.experiments.regions",
        "replication.paper", "replication.paper.claims", "replication.paper.figures",
        "replication.paper.figures._style", "replication.paper.theory"]
    init = "replication.engine.__init__"        # level 1 is the package itself here
    assert paper_imports("from .. import paper\n", init) == ["replication.paper"]
    assert paper_imports("from . import logs\nfrom .model import distances\n", init) == []
    assert paper_imports("from ..paper import report\n", "replication.engine.x") == [
        "replication.paper", "replication.paper.report"]


def test_importing_the_engine_loads_nothing_of_the_paper():
    code = ("import importlib, pkgutil, sys, replication.engine as e\n"
            "e.simulate, e.controls.Total, e.logs.load_run\n"
            "for m in pkgutil.walk_packages(e.__path__, 'replication.engine.'):\n"
            "    importlib.import_module(m.name)\n"
            "print(sorted(m for m in sys.modules if m.startswith('replication.paper')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_flat_names_are_the_same_objects():
    from replication import engine, paper
    assert replication.controls is engine.controls
    assert importlib.import_module("replication.controls") is engine.controls
    assert importlib.import_module("replication.theory") is paper.theory
    assert replication.logs.load_run is engine.logs.load_run
    from replication.experiments import regions
    from replication.paper.experiments import regions as regions_now
    assert regions is regions_now
    assert replication.simulate is engine.integrate.simulate


def test_python_m_replication_figures_still_runs():
    out = subprocess.run([sys.executable, "-m", "replication.figures", "--help"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert "usage" in out.stdout.lower()


@pytest.mark.parametrize("old, new", [("replication._fast", "replication.engine.compiled"),
                                      ("replication._rk4", "replication.engine.rk4_template")])
def test_removed_private_modules_name_their_successor(old, new):
    sys.modules.pop(old, None)
    with pytest.raises(ImportError, match=new.replace(".", r"\.")):
        importlib.import_module(old)


def engine_imports(root: Path) -> dict:
    """``{engine module: engine modules it imports}`` read from the sources under
    ``root`` (imports inside functions included, since they run): ``from pkg import
    name`` is the submodule ``pkg.name`` where there is one, else ``pkg``."""
    files = {_module_name_under(root, p): p for p in (root / "replication" / "engine").rglob("*.py")}
    names = {m.removesuffix(".__init__") for m in files}
    graph = {}
    for module, path in files.items():
        found = set()
        for node in ast.walk(ast.parse(path.read_text("utf-8"))):
            if isinstance(node, ast.Import):
                found |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = _absolute(module, node)
                found |= {f"{base}.{a.name}" if f"{base}.{a.name}" in names else base
                          for a in node.names}
        graph[module.removesuffix(".__init__")] = {_layer(t) for t in found if _layer(t) in names}
    return graph


def _module_name_under(root: Path, path: Path) -> str:
    return ".".join(path.relative_to(root).with_suffix("").parts)


def circles(graph: dict) -> list:
    """The modules that import, directly or through others, a module importing them back."""
    def reach(start):
        seen, todo = set(), list(graph[start])
        while todo:
            m = todo.pop()
            if m not in seen:
                seen.add(m)
                todo += graph.get(m, ())
        return seen
    return sorted(m for m in graph if m in reach(m))


def test_no_engine_module_imports_a_module_that_imports_it_back():
    """Issue 22 item 3.  A package's ``__init__`` importing its submodules is not a
    circle unless one of them imports the package itself (its names) back."""
    graph = engine_imports(ROOT)
    assert "replication.engine.rk4_template" in graph["replication.engine.compiled"]
    assert not circles(graph)


def test_the_circle_check_sees_a_circle_through_others():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert circles(graph) == ["a", "b", "c"]
    assert circles({"a": {"b"}, "b": set()}) == []
