"""One compiled integrator per (kernel, control): the template ``rk4_template.py`` with
the kernel's ``pair`` and the control's ``weight`` / ``apply`` inlined.

numba cannot cache a function that receives other compiled functions as
arguments or closes over them (it recompiles in every process, seconds per
combination), so the specialisation is done in source: the hook imports of
the template are rewritten and the module is written to a cache folder under
its numbers key (:func:`~replication.engine.keys.numbers_key`): the generated source, and the
code, as loaded in this process, of every module that the hooks' modules and
this one take code from, transitively, with the numba version.  Editing a
control's module, or a helper module its hook calls, therefore compiles afresh
instead of reusing a stale integrator.  Hooks that cannot be imported by name
(defined in a notebook, an ``exec`` or a function body), or whose module changed
on disk after it was imported (:class:`~replication.engine.keys.StaleModuleWarning`), are bound
directly into an uncached module: same code, compiled once per process.

The cache folder is :func:`~replication.engine.cache.folder` (``REPLICATION_CACHE_DIR``
moves it); where it cannot be written, every integrator is built the uncached way, with one
warning (``cache.py``).  :func:`~replication.engine.warm.warm` (run by ``make setup``) fills
it, and numba's cache, with the built-ins for d = 1, 2, 3.
"""
from __future__ import annotations

import dis
import importlib.util
import os
import sys
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import numba
from numba import njit

from . import cores, keys
from .cache import NUMBA_CACHES, warn_uncached, writable
from .hooks import hook  # noqa: F401 (the compiler's public name for it)

_START, _END = "# hooks:start\n", "# hooks:end\n"
_built: dict = {}


def _where(fn):
    """(module, qualname) if ``fn`` can be imported by name from a source file, else None."""
    py = getattr(fn, "py_func", None)
    if py is None or "<locals>" in py.__qualname__:
        return None
    mod = sys.modules.get(py.__module__)
    path = getattr(mod, "__file__", None)
    if mod is None or path is None or not os.path.exists(path):
        return None
    obj = mod
    for part in py.__qualname__.split("."):
        obj = getattr(obj, part, None)
    if isinstance(obj, staticmethod):
        obj = obj.__func__
    if obj is not fn:
        return None
    return py.__module__, py.__qualname__


def _no_hook(*args):  # placeholder for an absent hook; its call is compiled out
    return 0.0


#: functions a pair hook may call and still vectorise (LLVM has vector forms of them)
VECTOR_CALLS = frozenset({"sqrt", "fabs", "abs", "min", "max", "isinf", "isnan", "isfinite",
                          "float", "int"})
_MODULES = frozenset({"math", "np", "numpy"})


def scalar_hook(fn) -> bool:
    """Whether a pair hook raises to a power or calls a function outside
    :data:`VECTOR_CALLS` (``pow``, ``exp``: libm calls that keep the pair loop
    scalar), read from its bytecode; unknown code counts as scalar."""
    code = getattr(getattr(fn, "py_func", fn), "__code__", None)
    if code is None:
        return True
    names = set()
    for ins in dis.get_instructions(code):
        if ins.opname == "BINARY_POWER" or (ins.opname == "BINARY_OP"
                                           and ins.argrepr.startswith("**")):
            return True
        if ins.opname in ("LOAD_GLOBAL", "LOAD_ATTR", "LOAD_METHOD"):
            names.add(ins.argval)
        if ins.opname.startswith("CALL") and not names - _MODULES <= VECTOR_CALLS:
            return True
    return False


def halved_pays(pair, weight) -> bool:
    """The pair layout measured faster for these hooks (``make bench``, item "layout"):
    half the pair evaluations when one of them is a scalar call; otherwise the
    vectorised loop over all ordered pairs (1.5x faster than half the pairs in a
    serial reduction, at every N from 20 to 4000)."""
    return scalar_hook(pair) or (weight is not None and scalar_hook(weight))


class Integrator:
    """The compiled RK4 of one (kernel, control) specialisation.

    ``batch``: the ``rk4_batch`` that integrates runs one per thread; ``split``:
    the same integrator with each run's agents spread over threads (numba
    ``parallel``), compiled on first use.  Both give the same bits.
    """

    def __init__(self, build):
        self._build = build
        self.batch = build(False)
        self._split = None

    @property
    def split(self):
        if self._split is None:
            self._split = self._build(True)
        return self._split


def integrator(pair, weight, apply, fastmath=None, cost=False, halved=None,
               what="", reads_kernel=False) -> Integrator:
    """The compiled :class:`Integrator` for these hooks (``weight``/``apply`` may be None);
    ``what`` names them in the message printed when a new one is compiled.
    ``reads_kernel``: ``apply`` receives the run's kernel matrix and its row sums in
    place of the weight sums (``Control.reads_kernel``; then there is no ``weight``).

    ``fastmath`` overrides the template's flags (``make bench`` measures their cost);
    ``cost=True`` compiles the accumulation of the running costs in (a separate
    specialisation, so runs without it pay nothing); ``halved`` forces the pair
    layout (default :func:`halved_pays`; both layouts give the same bits).
    """
    reads_kernel = bool(reads_kernel)
    if reads_kernel and (weight is not None or apply is None):
        raise ValueError("a control that reads the kernel has an apply hook and no weight "
                         "hook: apply receives the kernel matrix in place of the weight sums")
    halved = halved_pays(pair, weight) if halved is None else bool(halved)
    key = (pair, weight, apply, None if fastmath is None else repr(fastmath), bool(cost),
           halved, reads_kernel)
    if key not in _built:
        _built[key] = Integrator(lambda split: _build(pair, weight, apply, fastmath, cost,
                                                      halved, split, what, reads_kernel))
    return _built[key]


def cached_source(pair, weight, apply, fastmath=None, cost=False, halved=False,
                  split=False, reads_kernel=False):
    """(the generated module's source, its numbers key, the uncached variant's source)
    for these hooks and flags; the key is None for hooks not importable by name or whose code changed on disk since
    it was imported (they compile uncached).  The key covers the generated source and
    every module the hooks and this one take code from, as loaded."""
    from . import rk4_template  # not run: its source is the template
    template = keys.loaded_source(rk4_template)  # the text this process runs
    head, rest = template.split(_START)
    _, tail = rest.split(_END)
    if fastmath is not None:
        tail = tail.replace("FASTMATH = False", f"FASTMATH = {fastmath!r}")
    hooks = {"kernel_pair": pair, "control_weight": weight, "control_apply": apply}
    present = {name: fn for name, fn in hooks.items() if fn is not None}
    places = {name: _where(fn) for name, fn in present.items()}
    absent = "".join(f"{name} = _no_hook\n" for name in hooks if name not in present)
    flags = (f"HAS_WEIGHT = {weight is not None}\nHAS_APPLY = {apply is not None}\n"
             f"READS_KERNEL = {bool(reads_kernel)}\nCOST = {bool(cost)}\n"
             f"HALVED = {halved and not split}\nSPLIT = {split}\n")
    uncached = head + _NO_HOOK + absent + flags + "CACHE = False\n" + tail
    if any(p is None for p in places.values()):
        return uncached, None, uncached
    lines = []
    for name, (module, qualname) in sorted(places.items()):
        root, *attrs = qualname.split(".")
        lines.append(f"from {module} import {root} as {name}\n")
        lines += [f"{name} = {name}.{attr}\n" for attr in attrs]
        lines.append(f"{name} = _inlined({name})\n")
    src = head + _NO_HOOK + "".join(lines) + absent + flags + "CACHE = True\n" + tail
    try:
        return (src, keys.numbers_key({"source": src}, __name__, *present.values(), vouch=True),
                uncached)
    except keys.NoKeyError:
        return uncached, None, uncached


def _build(pair, weight, apply, fastmath, cost, halved, split, what, reads_kernel):
    """The module for these hooks and flags (:func:`cached_source`), written to the
    cache and imported, or executed uncached; its ``rk4_batch``."""
    src, digest, uncached = cached_source(pair, weight, apply, fastmath, cost, halved, split,
                                          reads_kernel)
    folder = writable()
    if digest is not None and folder is not None:
        path = folder / f"rk4_{digest}.py"
        if not path.exists() or path.read_text() != src:
            if sys.stderr.isatty():  # like the progress bars: for a person watching
                print(f"compiling the integrator for {what or 'these hooks'} (once per "
                      f"machine, about 5 s)", file=sys.stderr, flush=True)
            tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
            tmp.write_text(src)
            os.replace(tmp, path)
        spec = importlib.util.spec_from_file_location(f"replication_rk4_{path.stem}", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        spec.loader.exec_module(module)
    else:
        from . import rk4_template
        if folder is None:
            warn_uncached()
        src = uncached
        namespace = {"__name__": "replication_rk4_uncached"}
        hooks = {"kernel_pair": pair, "control_weight": weight, "control_apply": apply}
        namespace.update({name: inlined(fn) for name, fn in hooks.items() if fn is not None})
        exec(compile(src, rk4_template.__file__, "exec"), namespace)
        module = type(sys)("replication_rk4_uncached")
        module.__dict__.update(namespace)
    return module.rk4_batch


#: one run's agents are spread over threads from this many agents on: a stage is then
#: 1e6 pairs (about 1 ms), far more than a fork and join of the threads (on a shared
#: 2-core machine ``make bench`` measured the split at N = 256 ten times slower, at
#: N = 500 to 4000 the same speed as one thread: the second core was busy)
SPLIT_MIN_AGENTS = 1000
_split_lock = threading.Lock()


def run_batch(integ, x, v, dt, nsteps, save_every, kernel_params, weight_params,
              control_params, outs, status, cost=None, blocks=None):
    """Run a compiled :class:`Integrator` over the batch with
    ``numba.get_num_threads()`` threads: runs in contiguous slices, one slice per
    thread (``rk4_batch`` releases the GIL), or, with fewer runs than threads and at
    least :data:`SPLIT_MIN_AGENTS` agents, each run's agents in blocks over the
    threads whose cores are free now (:func:`~replication.engine.cores.free`; a thread
    that another process holds off its core stalls the others at every stage).  Every agent's pair
    sum keeps its order, so none of these choices changes any number.  ``cost``
    (B, 3) accumulates the running costs (an integrator compiled with ``cost=True``);
    ``blocks`` forces that many blocks per run instead (``make bench`` compares)."""
    B, N = x.shape[:2]
    threads = numba.get_num_threads()
    cost = np.zeros((B, 3)) if cost is None else cost
    dim = (0,) * x.shape[-1]  # its length d, a compile-time constant, resolves the branches
    args = (x, v, dt, nsteps, save_every, kernel_params, weight_params, control_params,
            *outs, cost, status, dim)
    if blocks is not None or (B < threads and N >= SPLIT_MIN_AGENTS):
        _run_split(integ, args, B, cores.free(threads) if blocks is None else blocks)
        return
    n = max(1, min(threads, B))
    if n == 1:
        integ.batch(*args, 0, B, 1)
        return
    cuts = [B * k // n for k in range(n + 1)]
    for f in [_pool(threads).submit(integ.batch, *args, lo, hi, 1)
              for lo, hi in zip(cuts[:-1], cuts[1:])]:
        f.result()


def _run_split(integ, args, B, blocks):
    """Runs ``0 <= b < B``, each with its agents in ``blocks`` blocks, one per thread
    (on the calling thread alone when ``blocks`` is 1)."""
    if blocks == 1:
        integ.batch(*args, 0, B, 1)
        return
    # numba's default thread pool takes one parallel launch at a time
    with _split_lock:
        before = numba.get_num_threads()
        numba.set_num_threads(min(blocks, numba.config.NUMBA_NUM_THREADS))  # none idle
        try:
            integ.split(*args, 0, B, blocks)
        finally:
            numba.set_num_threads(before)


_pools: dict = {}
_pools_lock = threading.Lock()


def _pool(threads: int) -> ThreadPoolExecutor:
    """One pool per process and thread count: ``simulate`` calls :func:`run_batch` every
    0.2 s slice, and starting threads each time cost a sweep about 20 %.  Keyed by the
    process id too, since a forked child inherits the pool but not its threads."""
    where = (os.getpid(), threads)
    with _pools_lock:  # two threads asking at once must not both start a pool
        if where not in _pools:
            _pools[where] = ThreadPoolExecutor(threads, thread_name_prefix="rk4")
        return _pools[where]


_NO_HOOK = "from replication.engine.compiled import inlined as _inlined, no_hook as _no_hook\n"


def inlined(fn):
    """A fresh copy of hook ``fn`` that numba inlines into the integrator's own IR.

    A hook compiled earlier in the process (or loaded from numba's cache) is machine
    code that LLVM cannot inline; called once per pair, it would keep the pair loop
    scalar (2-3x slower).  Re-jitting its Python source with ``inline="always"``
    makes the integrator's speed independent of that history.
    """
    return numba.njit(inline="always")(getattr(fn, "py_func", fn))
no_hook = numba.njit(cache=NUMBA_CACHES)(_no_hook)
