"""Numerics version: a fingerprint of the code that computes recorded numbers.

A recorded log is reused only while its inputs are unchanged, and the code is
one of its inputs: the reuse key of every log (``experiments._common``) and of
every sweep checkpoint (``SweepSpec.config``) includes :func:`numerics_version`.
It hashes the syntax tree of the modules in :data:`NUMERICS_MODULES` (and, in
``sweep.py``, of ``run_points`` and everything it calls there), with docstrings
and every other bare string statement removed: editing a comment, a docstring
or the layout leaves data current, editing code (a sign, a constant, an error
message, a new branch) makes it stale.  The canonical form skips empty and
absent syntax fields, so it does not change between Python 3.11 and 3.13.

A new module of the package goes in :data:`NUMERICS_MODULES` if it can change
a recorded number, else in :data:`NOT_NUMERICS`; an experiment module's own code
is fingerprinted by ``experiments._common.config_hash`` through its config's class.
"""
from __future__ import annotations

import ast
import functools
import hashlib
import importlib
import inspect

#: modules whose code determines the numbers of a run (integrator, kernels,
#: controls, observables, initial conditions, labels and the bounds they use)
NUMERICS_MODULES = ("replication.engine.compiled", "replication.engine.rk4_template",
                    "replication.paper.clusters", "replication.engine.integrate",
                    "replication.engine.model", "replication.engine.kernels",
                    "replication.engine.controls", "replication.engine.observables",
                    "replication.engine.initial", "replication.engine.labels",
                    "replication.paper.theory")
#: in sweep.py only the integrate-and-label loop and what it calls count (the
#: checkpoint and Dask code around it does not change any number)
SWEEP_ROOTS = ("replication.engine.sweep", ("run_points", "point_initial_conditions"))
#: engine and paper-layer modules that change no recorded number (they accept or
#: refuse input, store, read, check or report); every module of the package outside
#: ``experiments/`` and ``figures/`` is in exactly one of these lists (a test checks it)
NOT_NUMERICS = ("replication", "replication.__main__", "replication.engine",
                "replication.engine.validate", "replication.engine.cost",
                "replication.paper", "replication.paper.checks",
                "replication.paper.cli", "replication.engine.keys", "replication.engine.logs",
                "replication.paper.paths", "replication.paper.report")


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


def _top_level_names(node) -> list[str]:
    if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
        return [node.name]
    if isinstance(node, ast.Assign):
        return [t.id for t in node.targets if isinstance(t, ast.Name)]
    if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
        return [node.target.id]
    return []


class _Names(ast.NodeVisitor):
    """Names a definition refers to, ignoring annotations (they compute nothing)."""

    def __init__(self):
        self.found = set()

    def visit_Name(self, node):
        self.found.add(node.id)

    def visit_arg(self, node):
        pass

    def visit_FunctionDef(self, node):
        for field in ("args", "body", "decorator_list"):
            value = getattr(node, field)
            for child in value if isinstance(value, list) else [value]:
                self.visit(child)

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_AnnAssign(self, node):
        if node.value is not None:
            self.visit(node.value)

    def visit_arguments(self, node):
        for default in node.defaults + [d for d in node.kw_defaults if d is not None]:
            self.visit(default)


def source_fingerprint(source: str, roots=None) -> str:
    """SHA-256 (16 hex digits) of the docstring-free syntax tree of ``source``.

    ``roots``: only these top-level definitions and, transitively, the
    top-level definitions of the same source they refer to.
    """
    tree = _strip_strings(ast.parse(source))
    body = tree.body
    if roots is not None:
        defs = {name: node for node in body for name in _top_level_names(node)}
        keep, todo = set(), [r for r in roots if r in defs]
        missing = sorted(set(roots) - set(defs))
        if missing:
            raise ValueError(f"roots not defined in the source: {missing}")
        while todo:
            name = todo.pop()
            if name in keep:
                continue
            keep.add(name)
            v = _Names()
            v.visit(defs[name])
            todo += [n for n in v.found if n in defs and n not in keep]
        body = [node for node in body if set(_top_level_names(node)) & keep]
    return hashlib.sha256(_canon(body).encode()).hexdigest()[:16]


def module_fingerprint(name: str, roots=None) -> str:
    """:func:`source_fingerprint` of the module ``name`` (a dotted import path)."""
    return source_fingerprint(inspect.getsource(importlib.import_module(name)), roots)


@functools.lru_cache(maxsize=None)
def numerics_version() -> str:
    """One fingerprint of all the numerics code (16 hex digits), computed once per process."""
    parts = [f"{m}:{module_fingerprint(m)}" for m in NUMERICS_MODULES]
    parts.append(f"{SWEEP_ROOTS[0]}:{module_fingerprint(*SWEEP_ROOTS)}")
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:16]
