"""Issue 29.1: no CPU-dependent arithmetic where a logged number or a label is computed.

A static check over the AST of ``replication/engine/**`` and
``replication/paper/experiments/**``.  It flags

* numpy's transcendentals (``np.exp``, ``np.log``, ``np.power``, ``np.geomspace``, ...):
  numpy carries SIMD loops for them, chosen when numpy loads, by the CPU (AVX2 + FMA,
  AVX-512 / SVML; ``numpy.lib.introspect.opt_func_info`` lists them), and its
  baseline loops call glibc's libm;
* ``math``'s transcendentals and ``**`` with an exponent other than the literal 2
  (Python floats call libm ``pow``; numpy arrays take ``np.power``'s dispatched loop):
  glibc picks an FMA or a plain version of ``exp``, ``log``, ``pow``, ``sin``,
  ``atan``, ... by the CPU, and they differ in the last bit of some results (glibc
  2.36 on an AVX2 + FMA machine against itself with
  ``GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA``: Python's ``**`` 190, ``math.exp``
  218, ``math.sin`` 236, ``math.atan`` 27, ``math.log`` 7 of 300,000 inputs differ);
* BLAS: ``@``, ``np.dot`` / ``.dot``, ``np.matmul``, ``np.inner``, ``np.vdot``,
  ``np.tensordot``, ``np.linalg.*``, ``np.cov``, ``np.corrcoef``, ``np.polyfit`` and
  ``np.einsum(..., optimize=...)`` (OpenBLAS
  picks its kernel, and so its order of summation, by the CPU);
* ``scipy.special`` and ``scipy.linalg`` (libm and LAPACK inside), and
  ``scipy.optimize`` except ``minimize_scalar`` (its bounded Brent is Python arithmetic).

Not flagged: ``+ - * /``, ``sqrt`` and comparisons (correctly rounded by IEEE 754 on
every SIMD path), ``np.einsum`` without ``optimize`` (numpy's own C loops, no BLAS),
reductions (numpy's pairwise order does not depend on the CPU), and numpy's random
generators (their ziggurat calls libm ``exp`` only in a rejection test, which a
last-bit difference flips with probability about 1e-16 per draw).

What is left is in :data:`ALLOWED`, one entry per (module, enclosing function, what)
with the reason, independent of line numbers; an entry that no longer matches fails
too, so the list stays the list of what is there.
"""
from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1] / "replication"
SCANNED = ("engine", "paper/experiments")

#: numpy functions whose float64 results can depend on the CPU
NUMPY_TRANSCENDENTAL = frozenset("""
    exp exp2 expm1 log log2 log10 log1p logaddexp logaddexp2 power float_power pow
    sin cos tan arcsin arccos arctan arctan2 asin acos atan atan2 sinh cosh tanh
    arcsinh arccosh arctanh asinh acosh atanh cbrt hypot geomspace logspace sinc i0
    emath""".split())
#: numpy functions that call BLAS (or LAPACK): cov and corrcoef through dot, polyfit
#: through lstsq
NUMPY_BLAS = frozenset("dot vdot inner matmul tensordot linalg einsum_path cov corrcoef "
                       "polyfit polynomial".split())
#: numpy float64 ufuncs with dispatched loops that are nonetheless exact (correctly
#: rounded or no rounding at all), so the same bits on every path
NUMPY_EXACT = frozenset("""
    add subtract multiply divide true_divide sqrt square reciprocal absolute fabs
    negative positive maximum minimum fmax fmin equal not_equal less less_equal greater
    greater_equal rint floor ceil trunc frexp ldexp isnan isinf isfinite signbit copysign
    argmax argmin nextafter spacing modf fmod remainder floor_divide divmod conjugate
    sign heaviside logical_and logical_or logical_xor logical_not""".split())
#: math functions that call glibc's libm, whose code glibc picks by the CPU
MATH_LIBM = frozenset("""
    exp exp2 expm1 log log2 log10 log1p pow sin cos tan asin acos atan atan2 sinh cosh
    tanh asinh acosh atanh erf erfc gamma lgamma cbrt hypot dist""".split())
SCIPY_FLAGGED = ("scipy.special", "scipy.linalg", "scipy.sparse.linalg", "scipy.optimize")
SCIPY_EXACT = frozenset({"scipy.optimize.minimize_scalar"})

_NUMBA_POW = ("numba-compiled: LLVM calls glibc's pow, whose FMA variant differs in the "
              "last bit of some results; replication.experiments.verify.libm_reason "
              "declares the logs of this kernel or control 'close', not bytes")
_AUDIT = ("guarantee audit: random test states and tolerances of 1e-9 relative; its "
          "verdict refuses a control or not and is never written into a log")
_SDRE = ("the numpy specification of the compiled SDRE hooks (LAPACK, the tests' oracle), "
         "run only by the numpy reference backend, which the logs never use")

#: (module under replication/, enclosing function, what) -> why it may stay
ALLOWED = {
    ("engine/kernels.py", "_cs_pow", "** (pow)"): _NUMBA_POW,
    ("engine/kernels.py", "cs_tail", "scipy.special.beta"):
        "CuckerSmale with delta other than 1/2 and 1 only (delta = 1 takes "
        "portable.arctan2_one); those runs already call libm pow in the kernel and are "
        "declared 'close' by verify.libm_reason",
    ("engine/kernels.py", "cs_tail", "scipy.special.betainc"):
        "as scipy.special.beta in cs_tail: delta other than 1/2 and 1 only",
    ("engine/controls.py", "_omega", "** (pow)"): _NUMBA_POW,
    ("engine/psi.py", "_psi_eps", "** (pow)"): _NUMBA_POW,
    ("engine/psi.py", "PsiEps.__call__", "** (pow)"):
        "numpy specification of _psi_eps, evaluated only by the numpy reference "
        "(Weighted with a numpy psi), which verify.libm_reason declares 'close'",
    ("engine/psi.py", "_psi_r_theta", "** (pow)"):
        _NUMBA_POW + " (PsiRTheta is in no experiment; verify.libm_reason does not name "
        "it yet)",
    ("engine/psi.py", "PsiRTheta.__call__", "** (pow)"):
        "numpy specification of _psi_r_theta, as PsiEps.__call__",
    ("engine/adjoint_kernels.py", "_kernel", "** (pow)"):
        _NUMBA_POW + " (delta other than 0 and 1; the optimal experiments use delta = 1)",
    ("engine/audit.py", "_state", "numpy.linalg"): _AUDIT,
    ("engine/audit.py", "_state", "** (pow)"): _AUDIT,
    ("engine/audit.py", "_violations", "@"): _AUDIT,
    ("engine/stability.py", "check_step", "** (pow)"):
        "rounds the largest stable dt down to 4 digits for the refusal's message; never "
        "logged, decides no label",
    ("engine/stability.py", "check_step", "math.log10"):
        "the same rounding of the refusal's message",
    ("engine/sdre.py", "gain_matrix", "numpy.linalg"): _SDRE,
    ("engine/sdre.py", "gain_matrix", "@"): _SDRE,
    ("engine/sdre.py", "SDRE.u", "@"): _SDRE,
}


def _int_literal(node):
    """The value of an integer written in the source (``-52`` too), or None."""
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        inner = _int_literal(node.operand)
        return None if inner is None else -inner
    if isinstance(node, ast.Constant) and type(node.value) is int:
        return node.value
    return None


def _exact_power(left, right) -> bool:
    """``x ** 2``, or a power whose value is exact: an integer to a non-negative
    integer (``10 ** 9``), or 2 to an integer (``2.0 ** -52``)."""
    n = _int_literal(right)
    if n is None:
        return False
    base = _int_literal(left)
    two = isinstance(left, ast.Constant) and left.value == 2
    return n == 2 or (base is not None and n >= 0) or two


class _Checker(ast.NodeVisitor):
    def __init__(self):
        self.alias = {}          # local name -> dotted module or object it stands for
        self.scope = []
        self.found = []          # (enclosing function, what)

    # names
    def visit_Import(self, node):
        for a in node.names:
            self.alias[a.asname or a.name.split(".")[0]] = a.name if a.asname else \
                a.name.split(".")[0]

    def visit_ImportFrom(self, node):
        # relative imports (``from . import portable``) start with a dot: never flagged
        module = "." * node.level + (node.module or "")
        for a in node.names:
            self.alias[a.asname or a.name] = f"{module}.{a.name}"

    def _dotted(self, node):
        """The dotted name ``node`` stands for, through the imports, or None."""
        if isinstance(node, ast.Name):
            return self.alias.get(node.id)
        if isinstance(node, ast.Attribute):
            base = self._dotted(node.value)
            return None if base is None else f"{base}.{node.attr}"
        return None

    def _flag(self, what):
        self.found.append((".".join(self.scope) or "<module>", what))

    # scopes
    def _scoped(self, node):
        self.scope.append(node.name)
        self.generic_visit(node)
        self.scope.pop()

    visit_FunctionDef = visit_AsyncFunctionDef = visit_ClassDef = _scoped

    # operations
    def _name_flag(self, name):
        parts = name.split(".")
        if parts[0] == "numpy" and len(parts) > 1:
            if parts[1] in NUMPY_TRANSCENDENTAL or parts[1] in NUMPY_BLAS:
                return f"numpy.{parts[1]}"
        elif parts[0] == "math" and len(parts) == 2 and parts[1] in MATH_LIBM:
            return name
        elif any(name == m or name.startswith(m + ".") for m in SCIPY_FLAGGED) \
                and name not in SCIPY_EXACT and name.count(".") >= 2:
            return name
        return None

    def visit_Attribute(self, node):
        name = self._dotted(node)
        flag = None if name is None else self._name_flag(name)
        if flag:
            self._flag(flag)
            return  # np.linalg.norm: one finding, not one per attribute
        self.generic_visit(node)

    def visit_Name(self, node):
        name = self.alias.get(node.id)
        flag = None if name is None else self._name_flag(name)
        if flag:
            self._flag(flag)

    def visit_Call(self, node):
        f = node.func
        if isinstance(f, ast.Attribute) and f.attr == "dot" and self._dotted(f) is None:
            self._flag(".dot (BLAS)")        # ndarray.dot; portable.dot is a module's
        if isinstance(f, ast.Name) and f.id == "pow":
            self._flag("** (pow)")
        if self._dotted(f) == "numpy.einsum" and any(
                k.arg == "optimize" and not (isinstance(k.value, ast.Constant)
                                             and k.value.value is False)
                for k in node.keywords):
            self._flag("numpy.einsum(optimize=...)")
        self.generic_visit(node)

    def _binop(self, op, left, right):
        if isinstance(op, ast.MatMult):
            self._flag("@")
        elif isinstance(op, ast.Pow):
            if not _exact_power(left, right):
                self._flag("** (pow)")

    def visit_BinOp(self, node):
        self._binop(node.op, node.left, node.right)
        self.generic_visit(node)

    def visit_AugAssign(self, node):
        self._binop(node.op, node.target, node.value)
        self.generic_visit(node)


def check_source(source: str) -> list:
    """(enclosing function, what) of every CPU-dependent operation in ``source``."""
    checker = _Checker()
    checker.visit(ast.parse(source))
    return checker.found


def findings() -> set:
    """Every (module, enclosing function, what) found under :data:`SCANNED`."""
    out = set()
    for top in SCANNED:
        for path in sorted((ROOT / top).rglob("*.py")):
            module = path.relative_to(ROOT).as_posix()
            out |= {(module, scope, what) for scope, what in check_source(path.read_text())}
    return out


def unexplained(found) -> list:
    return sorted(set(found) - set(ALLOWED))


def test_no_cpu_dependent_arithmetic_outside_the_allow_list():
    found = findings()
    new = unexplained(found)
    assert not new, ("CPU-dependent operations where logs or labels are computed; use "
                     "replication.engine.portable, or add them to ALLOWED with a reason: "
                     + "; ".join(map(str, new)))
    stale = sorted(set(ALLOWED) - found)
    assert not stale, f"ALLOWED names operations that are no longer there: {stale}"


def test_every_allow_list_entry_gives_a_reason():
    for key, why in ALLOWED.items():
        assert isinstance(why, str) and len(why) > 20, key


def test_a_planted_np_exp_in_a_logged_path_fails_the_check():
    """The issue's acceptance test: ``np.exp`` planted in labels.py is reported."""
    source = (ROOT / "engine/labels.py").read_text() + (
        "\n\ndef planted(V, rate, t):\n    return V * np.exp(-2.0 * rate * t)\n")
    found = {("engine/labels.py", scope, what) for scope, what in check_source(source)}
    assert unexplained(found) == [("engine/labels.py", "planted", "numpy.exp")]


@pytest.mark.parametrize("line, what", [
    ("y = np.exp(x)", "numpy.exp"),
    ("y = numpy.log(x)", "numpy.log"),
    ("y = np.geomspace(1, 2, 5)", "numpy.geomspace"),
    ("f = np.arctan2", "numpy.arctan2"),
    ("y = e(x)", "numpy.exp"),
    ("y = math.atan(x)", "math.atan"),
    ("y = x ** 0.5", "** (pow)"),
    ("y = x ** 3", "** (pow)"),
    ("y = 10 ** -3", "** (pow)"),
    ("y = 2 ** 0.5", "** (pow)"),
    ("x **= k", "** (pow)"),
    ("y = a @ b", "@"),
    ("y = a.dot(b)", ".dot (BLAS)"),
    ("y = np.linalg.norm(a)", "numpy.linalg"),
    ("y = np.cov(a)", "numpy.cov"),
    ("y = np.einsum('ij,jk', a, b, optimize=True)", "numpy.einsum(optimize=...)"),
    ("y = sp.betainc(1, 2, x)", "scipy.special.betainc"),
])
def test_the_checker_flags(line, what):
    head = ("import math\nimport numpy\nimport numpy as np\nfrom numpy import exp as e\n"
            "from scipy import special as sp\n")
    assert check_source(head + "def f(x, a, b, k):\n    " + line + "\n") == [("f", what)]


@pytest.mark.parametrize("line", [
    "y = x ** 2", "y = 2.0 ** -52", "y = 10 ** 9", "y = 2 ** 63 - 1",
    "y = np.sqrt(x) * x / 3.0 + 1.0",
    "y = math.sqrt(x)", "y = np.einsum('ij,jk->ik', a, b)", "y = portable.dot(a, b)",
    "y = portable.exp(x)", "y = minimize_scalar(f)", "y = np.maximum(a, b).sum()",
])
def test_the_checker_passes(line):
    head = ("import math\nimport numpy as np\nfrom replication.engine import portable\n"
            "from scipy.optimize import minimize_scalar\n")
    assert check_source(head + "def f(x, a, b):\n    " + line + "\n") == []


def test_every_dispatched_numpy_ufunc_is_flagged_or_known_exact():
    """numpy's own list of float64 loops with CPU-specific versions: each is either
    flagged here or exact (so every version gives the same bits)."""
    introspect = pytest.importorskip("numpy.lib.introspect")
    info = introspect.opt_func_info(signature="float64")
    # "available" lists the targets built in, e.g. "X86_V4 X86_V3 baseline(X86_V2)"
    dispatched = {name for name, sigs in info.items()
                  if any(len(t["available"].split()) > 1 for t in sigs.values())}
    unknown = sorted(dispatched - NUMPY_TRANSCENDENTAL - NUMPY_EXACT)
    assert not unknown, f"numpy dispatches these by CPU; flag or list them as exact: {unknown}"
    assert dispatched & {"exp", "log", "power", "sin", "arctan"}, np.__version__
