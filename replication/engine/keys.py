"""The one reuse key: compiled integrators, recorded logs and sweep checkpoints.

Anything computed is reused only under :func:`reuse_key` of what determined
it: its parameters (JSON), the content of every source that runs to compute
it, and the versions of the libraries that change numbers.  "Every source that
runs" is found, not listed: :func:`code_key` starts from the modules defining
the given objects (a control's class, a kernel's, a hook function, an
experiment's config) and follows their imports, transitively, through every
module that is not part of the standard library or an installed third-party
package: the ``replication`` package and a user's own modules (a helper
``mymath.py`` imported by ``mycontrols.py`` counts, numpy does not).  Imports
inside functions count too, since they run.

Each module counts by the syntax tree of its source with docstrings and bare
string statements removed (:func:`source_fingerprint`): editing a comment, a
docstring or the layout leaves data current; editing code (a sign, a constant,
an error message, a new branch) makes it stale.  The canonical form skips
empty and absent syntax fields, so it does not change between Python 3.11 and
3.13.  Code with no source file (a class typed into a notebook) has no key:
:class:`NoKeyError`, and callers recompute instead of reusing.
"""
from __future__ import annotations

import ast
import dataclasses
import functools
import hashlib
import importlib
import importlib.util
import inspect
import json
import os
import sys
import sysconfig
from pathlib import Path


class NoKeyError(LookupError):
    """The code of an object cannot be read (defined in a notebook or an ``exec``)."""


#: libraries whose version can change a computed number (compiled code, RNG streams,
#: special functions of the bounds), with the Python version
NUMERIC_LIBRARIES = ("numpy", "numba", "scipy")


def versions() -> dict:
    out = {"python": "%d.%d" % sys.version_info[:2]}
    for name in NUMERIC_LIBRARIES:
        out[name] = importlib.import_module(name).__version__
    return out


# --------------------------------------------------------------------------- one module

def _strip_strings(tree: ast.AST) -> ast.AST:
    """Drop bare string statements (docstrings, attribute docstrings): they do nothing."""
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list):
            node.body = [s for s in body if not (
                isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant)
                and isinstance(s.value.value, str))] or [ast.Pass()]
    return tree


def _canon(node) -> str:
    if isinstance(node, ast.AST):
        parts = [type(node).__name__]
        for name in node._fields:
            value = getattr(node, name, None)
            if value is None or value == []:
                continue
            parts.append(f"{name}={_canon(value)}")
        return "(" + " ".join(parts) + ")"
    if isinstance(node, list):
        return "[" + ",".join(_canon(a) for a in node) + "]"
    return f"{type(node).__name__}:{node!r}"


def source_fingerprint(source: str) -> str:
    """SHA-256 (16 hex digits) of the docstring-free syntax tree of ``source``."""
    return hashlib.sha256(_canon(_strip_strings(ast.parse(source)).body).encode()).hexdigest()[:16]


_parsed: dict = {}


def _module_info(path: str):
    """(fingerprint, absolute names imported) of the source file ``path``, cached while
    the file's size and modification time are unchanged."""
    st = os.stat(path)
    stamp = (st.st_size, st.st_mtime_ns)
    hit = _parsed.get(path)
    if hit is not None and hit[0] == stamp:
        return hit[1], hit[2]
    source = Path(path).read_text(encoding="utf-8")
    tree = ast.parse(source)
    imports = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imports += [(0, a.name, ()) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            imports.append((node.level, node.module or "", tuple(a.name for a in node.names)))
    fp = source_fingerprint(source)
    _parsed[path] = (stamp, fp, imports)
    return fp, imports


# --------------------------------------------------------------------------- the closure

@functools.cache  # fixed for the interpreter's life; uncached it was 95 % of a quick sweep
def _third_party_roots() -> tuple:
    paths = sysconfig.get_paths()
    roots = {paths[k] for k in ("stdlib", "platstdlib", "purelib", "platlib") if k in paths}
    return tuple(os.path.realpath(r) + os.sep for r in roots)


def _ours(name: str, origin) -> bool:
    """Whether module ``name`` (file ``origin``) is project or user code, not a library."""
    if not origin or not os.path.isfile(origin) or not origin.endswith(".py"):
        return False
    if name.split(".")[0] == "replication":
        return True
    return not os.path.realpath(origin).startswith(_third_party_roots())


def _spec(name: str):
    """The module's spec, or None; a third-party top-level package is never imported."""
    top = name.split(".")[0]
    try:
        top_spec = importlib.util.find_spec(top)
        if top_spec is None or not _ours(top, top_spec.origin):
            return None
        return importlib.util.find_spec(name)
    except ModuleNotFoundError:  # ``from module import attribute``: not a submodule
        return None


def _canonical(name: str, spec) -> str:
    """The module's own name (``replication.controls`` is ``replication.engine.controls``)."""
    state = getattr(spec, "loader_state", None)
    return state if isinstance(state, str) and state.startswith("replication.") else name


def _imports_of(name: str, is_package: bool, imports) -> list:
    package = name if is_package else name.rpartition(".")[0]
    out = []
    for level, module, names in imports:
        try:
            base = importlib.util.resolve_name("." * level + module, package) if level else module
        except (ImportError, ValueError):
            continue
        parts = base.split(".")
        out += [".".join(parts[:k]) for k in range(1, len(parts) + 1)]  # parents run first
        out += [f"{base}.{n}" for n in names if n != "*"]                # maybe submodules
    return out


def module_closure(names) -> dict:
    """``{module name: source path}`` of ``names`` and every project or user module they
    import, transitively (standard library and installed packages excluded)."""
    found, todo = {}, list(names)
    while todo:
        name = todo.pop()
        if not name or name in found:
            continue
        if name == "__main__":
            path = getattr(sys.modules.get("__main__"), "__file__", None)
            spec = None
        else:
            spec = _spec(name)
            path = spec.origin if spec is not None else None
        if spec is not None:
            real = _canonical(name, spec)
            if real != name:
                todo.append(real)
                continue
        if not _ours(name, path):
            continue
        found[name] = path
        is_package = Path(path).name == "__init__.py"
        todo += _imports_of(name, is_package, _module_info(path)[1])
        todo += [".".join(name.split(".")[:k]) for k in range(1, name.count(".") + 1)]
    return found


def _module_of(obj) -> str:
    if isinstance(obj, str):
        return obj
    obj = getattr(obj, "py_func", obj)          # a numba dispatcher: its Python function
    if inspect.ismodule(obj):
        return obj.__name__
    if not (inspect.isclass(obj) or inspect.isfunction(obj)):
        obj = type(obj)
    return obj.__module__


def _roots(obj) -> list:
    """``obj`` and, for a dataclass instance (a control, a kernel), the code its fields
    hold: a numpy ``fn`` of ``Custom``, a ``delta_fn``, a ``psi``."""
    out = [obj]
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if callable(value) or dataclasses.is_dataclass(value):
                out += _roots(value)
    return out


def code_key(*roots) -> str:
    """16 hex digits: the content of every source that runs from the modules defining
    ``roots`` (module names, modules, classes, functions, numba functions, or instances:
    their class and the code their fields hold), plus :func:`versions`.  Raises
    :class:`NoKeyError` if one of them has no readable source file."""
    names = tuple(sorted({_module_of(r) for root in roots for r in _roots(root)}))
    closure, missing = _closure_of(names)
    if missing:
        raise NoKeyError(f"no source file for module(s) {missing}: code defined in a notebook "
                         f"or an exec has no reuse key")
    parts = {name: _module_info(path)[0] for name, path in sorted(closure.items())}
    text = json.dumps({"modules": parts, "versions": versions()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


_closures: dict = {}


def _stamp(path):
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_size, st.st_mtime_ns


def _closure_of(names: tuple):
    """(:func:`module_closure` of ``names``, the names with no source file), cached while
    ``sys.path`` and the size and modification time of every file in the closure are
    unchanged: walking some 500 imports costs 20 ms, which a sweep paid per chunk."""
    where = (names, tuple(sys.path))
    hit = _closures.get(where)
    if hit is not None and all(_stamp(p) == s for p, s in hit[2].items()):
        return hit[0], hit[1]
    closure = module_closure(names)
    missing = [n for n in names if n not in closure and _canonical(n, _spec(n)) not in closure
               and _spec_is_ours_or_unknown(n)]
    _closures[where] = (closure, missing, {p: _stamp(p) for p in closure.values()})
    return closure, missing


def _spec_is_ours_or_unknown(name: str) -> bool:
    """A root module that is neither ours (then it is in the closure) nor a library."""
    if name == "__main__":
        return True
    top = name.split(".")[0]
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return True
    return spec is None or not spec.origin or not os.path.realpath(spec.origin).startswith(
        _third_party_roots())


def digest(value) -> str:
    """16 hex digits of SHA-256 of the canonical JSON of ``value`` (sorted keys, no
    spaces): the one config-hash helper."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def reuse_key(params, *roots) -> str:
    """The one reuse key (16 hex digits): ``params`` (JSON-able) and :func:`code_key` of
    ``roots``.  Used for compiled integrators, recorded logs and sweep checkpoints."""
    return digest({"params": params, "code": code_key(*roots)})


def provenance(obj) -> dict:
    """Where the code of a control or kernel comes from, for the logs: its class's module,
    qualified name and :func:`code_key` (None when it has no source file)."""
    cls = obj if inspect.isclass(obj) else type(obj)
    try:
        source = code_key(cls)
    except NoKeyError:
        source = None
    return {"module": cls.__module__, "qualname": cls.__qualname__, "source": source}
