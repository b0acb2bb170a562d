"""Reuse keys: the *numbers key* of what computes a result, the *file key* of a log.

Anything computed is reused only under the key of what determined it: its
parameters (JSON), the content of the code that computes it, and the versions
of the libraries that change numbers.

* :func:`numbers_key` (compiled integrators, guarantee audits, sweep
  checkpoints, the numbers of a recorded log): the code is found, not listed.
  :func:`code_key` starts from the modules defining the given objects (a
  control's class, a kernel's, a hook function, an experiment's config) and
  follows what they actually import, transitively, through every module that is
  not part of the standard library or an installed third-party package (the
  ``replication`` package and a user's own modules: a helper ``mymath.py``
  imported by ``mycontrols.py`` counts, numpy does not).  Imports inside
  functions count, since they run.  A package's ``__init__`` counts only where
  names are taken from it: ``import a.b`` counts ``a.b``, not ``a``;
  ``from pkg import name`` counts the submodule ``pkg.name`` if there is one,
  follows the import that binds ``name`` in ``pkg`` if it is re-exported, and
  counts ``pkg`` only if ``name`` is defined there.  A module may export names
  lazily, through a module ``__getattr__`` and a literal dict ``ELSEWHERE = {name:
  submodule}`` (``controls.SDRE`` lives in ``sdre.py``): ``from pkg.mod import
  name``, and an attribute ``alias.name`` (or ``alias.mod.name``) of a module
  imported as ``alias``, then count that submodule, so an experiment that builds
  ``controls.SDRE(...)`` is keyed by the SDRE code.  The log writer
  (:data:`WRITER`) and this module are not followed: they compute no number.
* :func:`file_key` of a log adds the code of the writer, :data:`WRITER`.  A
  log whose numbers key is current but whose file key is not can be re-encoded
  from its recorded arrays instead of recomputed.

Each module counts by the syntax tree of its source with docstrings and bare
string statements removed (:func:`source_fingerprint`): editing a comment, a
docstring or the layout leaves data current; editing code makes it stale.  The
canonical form skips empty and absent syntax fields, so it does not change
between Python 3.11 and 3.13.

The source is the one each module was *loaded from* (issue 21 item 2): a finder
on ``sys.meta_path`` records it when the module is imported (modules loaded
before this one are recorded when it is imported; others the first time they
are keyed), so a key always names the code running in this process.  A module
whose file changed on disk after it was imported is keyed by the code that ran,
warned about once (:class:`StaleModuleWarning`, naming the module), and the
caches (compiled integrators, audits, checkpoints) ask for ``vouch=True``:
:class:`UnvouchedKeyError`, so they run uncached rather than store what the next
process would wrongly reuse.  Code with no source file (a class typed into a
notebook) has no key: :class:`NoKeyError`, and callers recompute instead of
reusing.
"""
from __future__ import annotations

import ast
import dataclasses
import functools
import hashlib
import importlib
import importlib.abc
import importlib.util
import inspect
import json
import os
import sys
import sysconfig
import warnings
from pathlib import Path

#: bumped when what a key covers changes, so keys of the old scheme never match
SCHEME = 2
#: the code that writes logs: in the file key, not followed by the numbers key
WRITER = ("replication.engine.logs",)
#: modules that compute no number and are not followed: the writer and the keys
NOT_NUMBERS = WRITER + (__name__,)


class NoKeyError(LookupError):
    """The code of an object cannot be read (defined in a notebook or an ``exec``)."""


class UnvouchedKeyError(NoKeyError):
    """A module changed on disk after it was imported: a cache must not store under it."""


class StaleModuleWarning(UserWarning):
    """A module's file changed after it was imported; this process runs the old code."""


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


@dataclasses.dataclass(frozen=True)
class ModuleInfo:
    """What the key needs of one module's source: its fingerprint, its imports
    ``(level, module, names)`` and, per top-level name, the imports that bind it
    (``None`` if the module defines it itself)."""

    fingerprint: str
    imports: tuple
    binds: dict
    #: ``{name: submodule}`` of a literal ``ELSEWHERE`` dict: names exported lazily
    lazy: dict = dataclasses.field(default_factory=dict)
    #: ``(level, module, name or None, alias)`` of every import that binds an alias
    aliases: tuple = ()
    #: ``{alias: attributes}``: every ``alias.attribute`` (``alias.mod.attribute``) used
    attributes: dict = dataclasses.field(default_factory=dict)


def _top_statements(body):
    """The statements that run at module level: ``body`` and the blocks of its ``if``,
    ``try``, ``with`` and loops (not function or class bodies)."""
    for s in body:
        yield s
        for name in ("body", "orelse", "finalbody", "handlers"):
            inner = getattr(s, name, None)
            if isinstance(inner, list) and not isinstance(
                    s, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                for h in inner:
                    yield from _top_statements(h.body if isinstance(h, ast.ExceptHandler)
                                               else [h])


def _bindings(tree: ast.Module) -> dict:
    """name -> tuple of imports ``(level, module, attr or None)`` that bind it at module
    level, or None where the module defines it itself (a def, a class, an assignment)."""
    out: dict = {}
    for s in _top_statements(tree.body):
        if isinstance(s, ast.ImportFrom):
            found = [(a.asname or a.name, (s.level, s.module or "", a.name)) for a in s.names]
        elif isinstance(s, ast.Import):
            found = [(a.asname, (0, a.name, None)) if a.asname
                     else (a.name.split(".")[0], (0, a.name.split(".")[0], None))
                     for a in s.names]
        else:
            if isinstance(s, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names = [s.name]
            elif isinstance(s, (ast.Assign, ast.AnnAssign, ast.AugAssign, ast.For, ast.With)):
                targets = [n for t in (getattr(s, "targets", None) or
                                       [getattr(s, "target", None)] +
                                       [i.optional_vars for i in getattr(s, "items", [])])
                           if t is not None for n in ast.walk(t)]
                names = [n.id for n in targets if isinstance(n, ast.Name)]
            else:
                names = []
            out.update({n: None for n in names})
            continue
        for name, how in found:
            if name != "*" and out.get(name, ()) is not None:
                out[name] = out.get(name, ()) + (how,)
    return out


_infos: dict = {}


def module_info(source: str) -> ModuleInfo:
    """:class:`ModuleInfo` of ``source``, cached by its content."""
    h = hashlib.sha256(source.encode()).digest()
    hit = _infos.get(h)
    if hit is None:
        tree = ast.parse(source)
        imports, aliases, attributes = [], [], {}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                imports += [(0, a.name, ()) for a in node.names]
                aliases += [(0, a.name, None, a.asname) if a.asname else
                            (0, a.name.split(".")[0], None, a.name.split(".")[0])
                            for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                imports.append((node.level, node.module or "", tuple(a.name for a in node.names)))
                aliases += [(node.level, node.module or "", a.name, a.asname or a.name)
                            for a in node.names if a.name != "*"]
            elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                attributes.setdefault(node.value.id, set()).add(node.attr)
            elif (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Attribute)
                  and isinstance(node.value.value, ast.Name)):   # rp.controls.SDRE
                attributes.setdefault(node.value.value.id, set()).add(
                    f"{node.value.attr}.{node.attr}")
        hit = _infos[h] = ModuleInfo(source_fingerprint(source), tuple(imports), _bindings(tree),
                                     _lazy(tree), tuple(aliases),
                                     {a: tuple(sorted(names)) for a, names in attributes.items()})
    return hit


def _lazy(tree: ast.Module) -> dict:
    """``{name: submodule}`` of a top-level ``ELSEWHERE = {...}`` of string literals."""
    for s in tree.body:
        if (isinstance(s, (ast.Assign, ast.AnnAssign)) and isinstance(s.value, ast.Dict)
                and any(isinstance(t, ast.Name) and t.id == "ELSEWHERE"
                        for t in getattr(s, "targets", [getattr(s, "target", None)]))):
            pairs = [(k.value, v.value) for k, v in zip(s.value.keys, s.value.values)
                     if isinstance(k, ast.Constant) and isinstance(v, ast.Constant)]
            return {k: v for k, v in pairs if isinstance(k, str) and isinstance(v, str)}
    return {}


# --------------------------------------------------------------------------- what ran

@functools.cache  # fixed for the interpreter's life; uncached it was 95 % of a quick sweep
def _third_party_roots() -> tuple:
    paths = sysconfig.get_paths()
    roots = {paths[k] for k in ("stdlib", "platstdlib", "purelib", "platlib") if k in paths}
    return tuple(os.path.realpath(r) + os.sep for r in roots)


def _ours(name: str, origin) -> bool:
    """Whether module ``name`` (file ``origin``) is project or user code, not a library."""
    if not origin or not origin.endswith(".py") or not os.path.isfile(origin):
        return False
    if name.split(".")[0] == "replication":
        return True
    return not os.path.realpath(origin).startswith(_third_party_roots())


def _stamp(path):
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_size, st.st_mtime_ns


#: module name -> (file, source text, (size, mtime) before the read), as imported
_loaded: dict = {}


def _record(name: str, origin) -> None:
    if not _ours(name, origin):
        return
    stamp = _stamp(origin)  # before the read: an edit during it shows as a change
    try:
        _loaded[name] = (origin, Path(origin).read_text(encoding="utf-8"), stamp)
    except (OSError, UnicodeDecodeError):
        _loaded.pop(name, None)


class _Recorder(importlib.abc.MetaPathFinder):
    """Asks the finders after it and records the source of the module found, as it
    is imported (the loader reads the same file a moment later)."""

    replication_recorder = True

    def find_spec(self, name, path=None, target=None):
        finders = sys.meta_path
        after = finders[finders.index(self) + 1:] if self in finders else ()
        for finder in after:
            find = getattr(finder, "find_spec", None)
            spec = find(name, path, target) if find is not None else None
            if spec is not None:
                _record(name, spec.origin)
                return spec
        return None


def _install() -> None:
    if not any(getattr(f, "replication_recorder", False) for f in sys.meta_path):
        sys.meta_path.insert(0, _Recorder())
    for name, module in list(sys.modules.items()):  # imported before this module
        if name not in _loaded:
            _record(name, getattr(getattr(module, "__spec__", None), "origin", None))


_install()


def _ran(name: str, path: str):
    """(the source of module ``name`` that runs in this process, whether its file
    ``path`` has changed code since it was imported).  A module not imported yet
    runs what is on disk."""
    disk = None
    if name not in sys.modules and name != "__main__":
        return Path(path).read_text(encoding="utf-8"), False
    rec = _loaded.get(name)
    if rec is None or rec[0] != path:
        _record(name, path)  # first keyed: the nearest we can get to the import
        rec = _loaded[name]
    if _stamp(path) == rec[2]:
        return rec[1], False
    try:
        disk = Path(path).read_text(encoding="utf-8")
        changed = module_info(disk).fingerprint != module_info(rec[1]).fingerprint
    except (OSError, UnicodeDecodeError, SyntaxError, ValueError):
        changed = True
    return rec[1], changed


def loaded_source(module) -> str:
    """The source text module ``module`` (a module object) was loaded from."""
    return _ran(module.__name__, module.__spec__.origin)[0]


_warned: set = set()


def _warn(modules) -> None:
    for name in sorted(set(modules) - _warned):
        _warned.add(name)
        warnings.warn(StaleModuleWarning(
            f"module {name} changed on disk after it was imported: this process runs the "
            f"code as imported, and caches nothing under it (restart Python to use the "
            f"edit)"), stacklevel=4)


# --------------------------------------------------------------------------- the closure

def _spec(name: str):
    """The module's spec, or None; a third-party top-level package is never imported."""
    top = name.split(".")[0]
    try:
        top_spec = importlib.util.find_spec(top)
        if top_spec is None or not _ours(top, top_spec.origin):
            return None
        return importlib.util.find_spec(name)
    except (ImportError, ValueError):  # ``from module import attribute``: not a submodule
        return None


def _canonical(name: str, spec) -> str:
    """The module's own name (``replication.controls`` is ``replication.engine.controls``)."""
    state = getattr(spec, "loader_state", None)
    return state if isinstance(state, str) and state.startswith("replication.") else name


def _path_of(name: str):
    """(canonical name, source file or None) of module ``name``."""
    if name == "__main__":
        return name, getattr(sys.modules.get("__main__"), "__file__", None)
    spec = _spec(name)
    if spec is None:
        return name, None
    return _canonical(name, spec), spec.origin


def _resolve(level: int, module: str, package: str):
    try:
        return importlib.util.resolve_name("." * level + module, package) if level else module
    except (ImportError, ValueError):
        return None


class _Walk:
    """One closure walk: the source and info of every module met, read once."""

    def __init__(self):
        self.info, self.paths, self.drifted = {}, {}, []

    def of(self, name: str):
        """(canonical name, ModuleInfo or None for a library or a missing module)."""
        real, path = _path_of(name)
        if real != name:
            return self.of(real)
        if real not in self.info:
            self.info[real] = None
            if _ours(real, path):
                text, changed = _ran(real, path)
                self.info[real], self.paths[real] = module_info(text), path
                if changed:
                    self.drifted.append(real)
        return real, self.info[real]

    def taken(self, base: str, name: str, depth: int = 0) -> list:
        """The modules ``from base import name`` takes code from: the submodule, the
        module an ``__init__`` re-exports it from, or ``base`` itself."""
        if name == "*" or depth > 20:
            return [base]
        sub = f"{base}.{name}"
        if _spec(sub) is not None:
            return [sub]
        real, info = self.of(base)
        binds = None if info is None else info.binds.get(name)
        if not binds:
            return self.lazy(real, name) or [real]
        package = self.package(real)
        out = []
        for level, module, attr in binds:
            target = _resolve(level, module, package)
            if target is not None:
                out += [target] if attr is None else self.taken(target, attr, depth + 1)
        return out

    def lazy(self, module: str, name: str) -> list:
        """The submodule a lazily exported ``module.name`` lives in (``ELSEWHERE``), or []."""
        real, info = self.of(module)
        if info is None or name not in info.lazy:
            return []
        return [f"{self.package(real)}.{info.lazy[name]}"]

    def package(self, name: str) -> str:
        """The package relative imports of module ``name`` resolve against."""
        return name if self.paths[name].endswith("__init__.py") else name.rpartition(".")[0]

    def imports(self, name: str, info: ModuleInfo) -> list:
        package = self.package(name)
        out = []
        for level, module, names in info.imports:
            base = _resolve(level, module, package)
            if base is None:
                continue
            out += [base] if not names else [m for n in names for m in self.taken(base, n)]
        for level, module, imported, alias in info.aliases:   # alias.attr of a lazy module
            base = _resolve(level, module, package) if alias in info.attributes else None
            if base is None:
                continue
            for target in [base] if imported is None else self.taken(base, imported):
                for attr in info.attributes[alias]:
                    inner, _, last = attr.rpartition(".")
                    for holder in self.taken(target, inner) if inner else [target]:
                        out += self.lazy(holder, last)
        return out


def _skipped(name: str, skip) -> bool:
    return any(name == s or name.startswith(s + ".") for s in skip)


def _walk(names, skip) -> _Walk:
    walk, found, todo = _Walk(), set(), list(names)
    while todo:
        name = todo.pop()
        if not name or _skipped(name, skip):
            continue
        real, info = walk.of(name)
        if info is None or real in found or _skipped(real, skip):
            continue
        found.add(real)
        todo += walk.imports(real, info)
    walk.found = found
    return walk


def module_closure(names, *, skip=NOT_NUMBERS) -> dict:
    """``{module name: source path}`` of ``names`` and every project or user module they
    take code from, transitively (standard library, installed packages and ``skip``
    excluded; see the module docstring for what an import counts)."""
    walk = _walk(names, skip)
    return {name: walk.paths[name] for name in sorted(walk.found)}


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


_closures: dict = {}


def _closure_of(names: tuple, skip: tuple):
    """(``{module: fingerprint}`` of the closure of ``names``, the modules changed since
    imported, the names with no source file), cached while ``sys.path`` and the size
    and modification time of every file in the closure are unchanged: walking some 500
    imports costs 20 ms, which a sweep paid per chunk."""
    where = (names, skip, tuple(sys.path))
    hit = _closures.get(where)
    if hit is not None and all(_stamp(p) == s for p, s in hit[1].items()):
        return hit[0]
    walk = _walk(names, skip)
    prints = {name: walk.info[name].fingerprint for name in sorted(walk.found)}
    missing = [n for n in names if n not in walk.found and _path_of(n)[0] not in walk.found
               and not _skipped(n, skip) and _spec_is_ours_or_unknown(n)]
    out = (prints, tuple(sorted(set(walk.drifted) & walk.found)), missing)
    _closures[where] = (out, {walk.paths[n]: _stamp(walk.paths[n]) for n in walk.found})
    return out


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


def code_key(*roots, skip=NOT_NUMBERS, vouch: bool = False) -> str:
    """16 hex digits: the code that runs from the modules defining ``roots`` (module
    names, modules, classes, functions, numba functions, or instances: their class and
    the code their fields hold), as loaded in this process, plus :func:`versions`.
    Raises :class:`NoKeyError` if one of them has no readable source file, and, with
    ``vouch=True`` (a cache about to store under the key), :class:`UnvouchedKeyError`
    if a module in it changed on disk after it was imported."""
    names = tuple(sorted({_module_of(r) for root in roots for r in _roots(root)}))
    prints, drifted, missing = _closure_of(names, tuple(skip))
    if missing:
        raise NoKeyError(f"no source file for module(s) {missing}: code defined in a notebook "
                         f"or an exec has no reuse key")
    if drifted:
        _warn(drifted)
        if vouch:
            raise UnvouchedKeyError(f"module(s) {', '.join(drifted)} changed on disk after "
                                    f"they were imported")
    text = json.dumps({"modules": prints, "versions": versions(), "scheme": SCHEME},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def digest(value) -> str:
    """16 hex digits of SHA-256 of the canonical JSON of ``value`` (sorted keys, no
    spaces): the one config-hash helper."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def numbers_key(params, *roots, vouch: bool = False) -> str:
    """The numbers key (16 hex digits): ``params`` (JSON-able) and :func:`code_key` of
    ``roots``.  Used for compiled integrators, audits, sweep checkpoints and the
    numbers of recorded logs."""
    return digest({"params": params, "code": code_key(*roots, vouch=vouch)})


def writer_key() -> str:
    """:func:`code_key` of the log writer, :data:`WRITER`, and what it imports."""
    return code_key(*WRITER, skip=(__name__,))


def file_key(numbers: str) -> str:
    """The file key of a log holding numbers of key ``numbers``: that key, the code
    that writes the file (:func:`writer_key`) and the package version it records."""
    from .version import __version__
    return digest({"numbers": numbers, "writer": writer_key(), "version": __version__})


def provenance(obj) -> dict:
    """Where the code of a control or kernel comes from, for the logs: its class's module
    and qualified name, the ``module:qualname`` of the code its fields hold (a
    ``Custom`` kernel's ``fn``, a ``delta_fn``), and :func:`code_key` of all of it
    (None when some has no source file)."""
    cls = obj if inspect.isclass(obj) else type(obj)
    try:
        source = code_key(obj)
    except NoKeyError:
        source = None
    out = {"module": cls.__module__, "qualname": cls.__qualname__, "source": source}
    if not inspect.isclass(obj) and dataclasses.is_dataclass(obj):
        held = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
        held = {name: getattr(fn, "py_func", fn) for name, fn in held.items()
                if callable(fn) and not dataclasses.is_dataclass(fn)}
        if held:
            out["held"] = {name: f"{getattr(fn, '__module__', '?')}:"
                                 f"{getattr(fn, '__qualname__', type(fn).__qualname__)}"
                           for name, fn in sorted(held.items())}
    return out
