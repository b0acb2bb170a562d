"""``make cross-cpu``: every experiment's quick logs recomputed under emulated CPUs and
compared with the native ones (issue 29, item 2).

``tests/test_cpu.py`` emulates a lower CPU with environment variables, which change
numpy's SIMD dispatch and OpenBLAS's kernels but not glibc's ifunc choices (``pow``,
``exp``, ``memcpy``) nor the CPU numba compiles for.  Debian's ``qemu-user`` runs the
same Python under an emulated CPU whose ``cpuid`` every library sees: numpy, OpenBLAS,
glibc and LLVM.  For each CPU (default :data:`CPUS`: ``Nehalem-v2``, SSE4.2 and no AVX;
``Haswell-v4``, AVX2 and FMA; qemu 7.2 emulates no AVX-512):

1. **identify**: ``qemu-x86_64 -cpu CPU python`` reports the CPU name and features LLVM
   detects there (what numba compiles for), numpy's SIMD features, and a canary
   (:func:`probe`): whether numpy's ``exp``, ``log``, ``log10``, ``power`` give other
   bits there than on the host, i.e. whether the CPU changes numerics that are not
   portable (a CPU of the host's class, e.g. Haswell-v4 on a Zen 3, may not);
2. **compile natively**: the quick experiments run natively with numba told that CPU
   (``NUMBA_CPU_NAME``, ``NUMBA_CPU_FEATURES``) and a cache folder of its own
   (``REPLICATION_CACHE_DIR``, ``NUMBA_CACHE_DIR``: ``<cache>/cross-cpu/CPU``), so
   LLVM never runs emulated: emulated, it takes most of the time (issue 29: 452 s
   for two experiments).  Their logs are compared too (``native, code for CPU``);
   the host must have the CPU's features, since the code runs here;
3. **emulate**: the same experiments recomputed under ``qemu-x86_64 -cpu CPU``; numba
   loads the code of step 2, its cache key being the CPU name and features it
   detects.  The cache files written under emulation are counted (0 when step 2 took).

The reference is the native quick logs in ``data/quick/`` (git-ignored; written at
set-up and reused while current, recomputed here otherwise).  Each recomputed log is
compared with it by ``replication verify``'s rule (``experiments/verify.py``: bytes
where the numerics use only ``+ - * / sqrt``; where they call libm's ``pow``, labels
equal and numbers within its tolerance, ``close``); a log that is not identical is
reported with its first difference (row of a table, saved step of a run).  Exit code 0
when every log verifies, 1 otherwise, 2 on bad usage.  (What ``close`` is for: glibc's
``pow`` has an FMA and a non-FMA variant, picked by ``cpuid``, which differ in the last
bit of a few results, 18 of 20,000 random arguments here; under ``Nehalem-v2`` the
perturbed experiments' weights ``(1 + r^2)^-eps`` go through it.)

Each recomputation runs in one process pinned to one core: a process it started
(``map_members``'s pool) would run natively, outside the emulation, so starting one is
an error there, and with one usable core no experiment starts one.  The CPUs run side
by side, one per usable core.  Without ``qemu-x86_64``, ``--install`` installs Debian's
``qemu-user`` where it can (as root, with ``apt-get``); otherwise the check is skipped
with one line and exit code 0.

Usage: ``python tools/cross_cpu.py [--cpus Nehalem-v2,Haswell-v4] [--experiments
NAME,...] [--install] [--cache FOLDER] [--out FOLDER]``.
"""
from __future__ import annotations

import argparse
import json
import os
import queue
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

PROG = "cross-cpu"
#: emulated CPUs by default: no AVX at all, and AVX2 + FMA (the class of the Zen 3 on
#: which issue 29 found fair's logs differing)
CPUS = ("Nehalem-v2", "Haswell-v4")
QEMU = "qemu-x86_64"
#: numba's variables naming the CPU to compile for (set only for the native compile)
_NUMBA_CPU = ("NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES")
#: qemu's warning, once per thread, for each CPUID bit of the model its TCG does not
#: emulate (spec-ctrl; AVX-512): the identify step reports what is emulated instead
_QEMU_NOISE = "TCG doesn't support requested feature"


def say(line: str) -> None:
    print(line, flush=True)


# --------------------------------------------------------------------------- qemu

#: Debian's package, installed non-interactively (after refreshing the package lists only
#: if the plain install fails: a fresh CI image may have none)
INSTALL = ["apt-get", "install", "-y", "-q", "qemu-user"]
UPDATE = ["apt-get", "update", "-q"]


def find_qemu(install: bool) -> tuple[Optional[str], str]:
    """(path of qemu-x86_64, or None and why not).  With ``install``, as root with
    apt-get on PATH, Debian's qemu-user is installed first."""
    found = shutil.which(QEMU)
    if found:
        return found, ""
    if not install:
        return None, f"no {QEMU} on PATH (Debian: apt-get install qemu-user)"
    if os.geteuid() != 0:
        return None, (f"no {QEMU} on PATH, and not root to install it (Debian: sudo "
                      f"apt-get install qemu-user)")
    if shutil.which("apt-get") is None:
        return None, f"no {QEMU} on PATH, and no apt-get to install qemu-user with"
    say(f"{PROG}: installing qemu-user ({' '.join(INSTALL)})")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    done = subprocess.run(INSTALL, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        subprocess.run(UPDATE, env=env, capture_output=True, text=True)
        done = subprocess.run(INSTALL, env=env, capture_output=True, text=True)
    found = shutil.which(QEMU)
    if found:
        return found, ""
    last = (done.stderr or done.stdout or "").strip().splitlines()
    if done.returncode == 0:
        return None, f"qemu-user installed, but no {QEMU} on PATH"
    return None, (f"{' '.join(INSTALL)} failed "
                  f"({last[-1] if last else f'exit code {done.returncode}'})")


# --------------------------------------------------------------------------- one CPU

@dataclass(frozen=True)
class Identity:
    """What the libraries detect on a CPU: LLVM's CPU name and numba's feature string
    (numba's cache key), numpy's SIMD features."""

    llvm: str
    features: str
    numpy: tuple
    #: function -> SHA-256 of numpy's results on :func:`probe_arguments` (the canary)
    probe: dict = field(default_factory=dict, compare=False)

    @property
    def enabled(self) -> set:
        return {f[1:] for f in self.features.split(",") if f.startswith("+")}

    def describe(self) -> str:
        simd = [f for f in ("SSE42", "AVX", "FMA3", "AVX2", "AVX512F") if f in self.numpy]
        lacks = [f for f in ("AVX", "FMA3", "AVX2", "AVX512F") if f not in self.numpy]
        return (f"LLVM {self.llvm}, numpy SIMD {' '.join(simd) or 'baseline'}"
                + (f" (no {', '.join(lacks)})" if lacks else ""))


#: numpy functions whose last bits depend on the CPU (SIMD paths, glibc's FMA variants)
PROBED = ("exp", "log", "log10", "power")


def probe() -> dict:
    """SHA-256 of each :data:`PROBED` function on 200,000 seeded arguments: a canary
    showing that the emulated CPU does change numerics which are not made portable
    (under Nehalem-v2 numpy's exp differed from a Zen 3's on 140 of them, power on
    150), so that identical logs mean portable code, not an emulation without effect."""
    import hashlib

    import numpy as np
    a = np.random.default_rng(29).random(200_000) * 50.0 - 25.0
    results = {"exp": np.exp(a), "log": np.log(np.abs(a) + 1e-3),
               "log10": np.log10(np.abs(a) + 1e-3), "power": np.power(np.abs(a) + 1.0, -0.3)}
    return {name: hashlib.sha256(results[name].tobytes()).hexdigest() for name in PROBED}


def llvm_cpu() -> str:
    """The CPU name numba compiles for here."""
    import llvmlite.binding as ll
    from numba.core import config
    return config.CPU_NAME or ll.get_host_cpu_name()


def identify() -> dict:
    """This process's CPU as the libraries see it (``--identify``)."""
    from numba.core import codegen
    from numpy._core._multiarray_umath import __cpu_features__ as have
    return {"llvm": llvm_cpu(),
            "features": codegen.get_host_cpu_features(),
            "numpy": sorted(k for k, on in have.items() if on), "probe": probe()}


def probe_differences(emulated: Identity, host: Identity) -> str:
    """Which probed functions give other bits on ``emulated`` than on ``host``."""
    other = [f for f in PROBED if emulated.probe.get(f) != host.probe.get(f)]
    return (f"numpy {', '.join(other)} give other last bits than on the host"
            if other else f"numpy {', '.join(PROBED)} give the host's bits")


def missing_features(emulated: Identity, host: Identity) -> list[str]:
    """The features code compiled for ``emulated`` may use that ``host`` lacks."""
    return sorted(emulated.enabled - host.enabled)


def _clean(stderr: str) -> str:
    return "\n".join(l for l in stderr.splitlines() if _QEMU_NOISE not in l).strip()


@dataclass
class Job:
    """One recomputation of the quick logs: natively for ``cpu``'s code, or emulated."""

    cpu: str
    mode: str            # "native" | "emulated"
    root: Path
    seconds: float = 0.0
    cpu_seconds: float = 0.0   # user + system time of the process (and its threads)
    compiled_under_emulation: int = 0
    steps: dict = field(default_factory=dict)


def child_command(cpu: str, mode: str, qemu: str, names, core: int, expect: str) -> list[str]:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", ",".join(names),
           "--core", str(core), "--expect-llvm", expect]
    return ([qemu, "-cpu", cpu] if mode == "emulated" else []) + cmd


def run_child(cmd, env, label: str, names) -> tuple[dict, float]:
    """Run a recomputation, one progress line per experiment; ({name: seconds}, CPU
    seconds of the process: the load-independent cost)."""
    steps = {}
    with tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=err, text=True)
        for line in proc.stdout:
            word, *rest = line.split() or [""]
            if word == "done" and len(rest) == 2:
                steps[rest[0]] = float(rest[1])
                say(f"[{label}] {rest[0]}: {float(rest[1]):.0f} s "
                    f"({len(steps)}/{len(names)})")
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = code = os.waitstatus_to_exitcode(status)
        err.seek(0)
        text = _clean(err.read())
    if code != 0:
        tail = text.splitlines()[-1] if text else f"exit code {code}"
        raise RuntimeError(f"[{label}] failed: {tail}")
    return steps, usage.ru_utime + usage.ru_stime


def cache_files(folder: Path) -> int:
    return sum(1 for _ in folder.rglob("*.nb[ic]")) if folder.is_dir() else 0


def run_cpu(cpu: str, ident: Identity, qemu: str, names, cache: Path, out: Path,
            core: int) -> list[Job]:
    """Steps 2 and 3 of the module docstring for one CPU, pinned to ``core``."""
    folder = cache / cpu
    base = {**os.environ, "REPLICATION_CACHE_DIR": str(folder),
            "NUMBA_CACHE_DIR": str(folder / "numba")}
    for var in _NUMBA_CPU:
        base.pop(var, None)
    jobs = []
    for mode in ("native", "emulated"):
        job = Job(cpu, mode, out / cpu / mode)
        env = {**base, "REPLICATION_ROOT": str(job.root)}
        if mode == "native":
            env.update(NUMBA_CPU_NAME=ident.llvm, NUMBA_CPU_FEATURES=ident.features)
        label = f"{cpu} {'native, code for ' + ident.llvm if mode == 'native' else mode}"
        before, start = cache_files(folder), time.monotonic()
        cmd = child_command(cpu, mode, qemu, names, core, ident.llvm)
        job.steps, job.cpu_seconds = run_child(cmd, env, label, names)
        job.seconds = time.monotonic() - start
        if mode == "emulated":
            job.compiled_under_emulation = cache_files(folder) - before
        jobs.append(job)
    return jobs


# --------------------------------------------------------------------------- the child

def forbid_processes() -> None:
    """Make starting a process an error: under qemu-user a child process runs natively,
    outside the emulation, and its numbers would not be the emulated CPU's."""
    import multiprocessing.process

    def start(self):
        raise RuntimeError("an experiment started a process, which would run natively "
                           "outside the emulated CPU (with one usable core none should)")
    multiprocessing.process.BaseProcess.start = start


def child(names, core: Optional[int], expect: Optional[str]) -> int:
    """Recompute the quick logs of ``names`` into ``REPLICATION_ROOT``, one core, no
    process started; one ``done NAME SECONDS`` line each."""
    if core is not None:
        os.sched_setaffinity(0, {core})
    forbid_processes()
    if expect is not None and llvm_cpu() != expect:
        raise SystemExit(f"{PROG}: LLVM sees CPU {llvm_cpu()!r} here, not "
                         f"{expect!r}: the emulation did not take")
    from replication import experiments
    for name in names:
        start = time.perf_counter()
        experiments.ensure(name, quick=True, force=True, progress=False)
        print(f"done {name} {time.perf_counter() - start:.2f}", flush=True)
    return 0


# --------------------------------------------------------------------------- comparing

def _bits(a):
    import numpy as np
    a = np.asarray(a)
    if a.dtype.kind == "f":
        return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)
    return a


def first_difference(recorded: Path, recomputed: Path) -> str:
    """Where two logs first differ: the first row of a table (with its label columns)
    and the columns that differ there, or the first array of a run and its saved step."""
    import numpy as np
    from replication.engine import logs
    kind = logs.read_index(str(recomputed)).metadata.get("layout", {}).get("format", "")
    if logs.SWEEP_FORMAT in kind:
        old, new = logs.load_sweep(str(recorded)), logs.load_sweep(str(recomputed))
        if list(old.columns) != list(new.columns) or len(old) != len(new):
            return f"other columns or row count ({len(old)} rows recorded, {len(new)} now)"
        differs = {c: ~_equal(old[c].to_numpy(), new[c].to_numpy()) for c in new.columns}
        rows = np.flatnonzero(np.any(np.column_stack(list(differs.values())), axis=1))
        if not len(rows):
            return "same rows, other metadata"
        r = int(rows[0])
        cols = [c for c, d in differs.items() if d[r]]
        labels = ", ".join(f"{c}={new[c].iloc[r]}" for c in new.columns
                           if new[c].dtype.kind != "f" and c not in cols)[:200]
        return (f"row {r} of {len(new)} ({labels}): {', '.join(cols)}; "
                f"{len(rows)} rows differ")
    old, new = logs.load_run(str(recorded)), logs.load_run(str(recomputed))
    first = {}   # array -> the first saved step where it differs (-1: not per step)
    for name in ("t", "x", "v", "X", "V", "vbar", "x_final", "v_final"):
        a, b = getattr(old, name), getattr(new, name)
        if a is None and b is None:
            continue
        if a is None or b is None or np.shape(a) != np.shape(b):
            return f"array {name} of another shape"
        bad = ~_equal(a, b)
        if bad.any():
            per_step = name not in ("x_final", "v_final") and bad.ndim
            first[name] = int(np.flatnonzero(bad.reshape(len(bad), -1).any(axis=1))[0]) \
                if per_step else -1
    if not first:
        return "same arrays, other metadata"
    steps = [k for k in first.values() if k >= 0]
    if not steps:
        return f"final states {', '.join(first)}"
    k = min(steps)
    return (f"saved step {k} (t = {old.t[k]:g}): {', '.join(n for n, s in first.items() if s == k)}"
            f"; differing later or only at the end: "
            f"{', '.join(n for n, s in first.items() if s != k) or 'none'}")


def _equal(a, b):
    """Element-wise bitwise equality (floats by their bits, so NaN equals itself)."""
    import numpy as np
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind == "f" or b.dtype.kind == "f":
        return _bits(a) == _bits(b)
    if a.dtype.kind == "O" or b.dtype.kind == "O":
        return np.array([x == y or (x is None and y is None)
                         for x, y in zip(a.ravel().tolist(), b.ravel().tolist())],
                        dtype=bool).reshape(a.shape)
    return a == b


@dataclass(frozen=True)
class Outcome:
    """One recomputed log against its reference."""

    cpu: str
    mode: str
    experiment: str
    log: str
    result: str     # identical | close | MISMATCH
    detail: str


def compare_job(job: Job, names, reference: Path) -> list[Outcome]:
    """Every log of ``names`` recomputed by ``job`` against ``reference``."""
    from replication.paper.experiments import EXPERIMENTS, verify
    out = []
    for name in names:
        exp = EXPERIMENTS[name]
        compare = verify.compare_solver_logs if exp.verify is verify.solver_check \
            else verify.compare_files
        here = job.root / "data" / "quick"
        for path in exp.module.paths(exp.quick, reference):
            mine = here / Path(path).name
            if not mine.exists():
                out.append(Outcome(job.cpu, job.mode, name, mine.name, "MISMATCH",
                                   "not written"))
                continue
            _, result, detail = compare(Path(path), mine, verify.libm_reason(exp.quick))
            if result != "identical":
                detail = f"{detail}; first difference: {first_difference(Path(path), mine)}"
            out.append(Outcome(job.cpu, job.mode, name, mine.name, result, detail))
    return out


def summary(jobs, outcomes, load: tuple, wall: float) -> tuple[str, bool]:
    """The final table (one row per CPU and recomputation: wall and CPU time, logs
    identical, close, differing) and whether every log verified."""
    lines = ["", "summary (reference: the native quick logs):",
             f"  {'CPU':<12} {'recomputation':<26} {'wall':>7} {'CPU':>7} {'identical':>9} "
             f"{'close':>5} {'differ':>6}"]
    for job in jobs:
        mine = [o for o in outcomes if (o.cpu, o.mode) == (job.cpu, job.mode)]
        count = {r: sum(o.result == r for o in mine) for r in ("identical", "close", "MISMATCH")}
        what = "native, code for the CPU" if job.mode == "native" else "emulated (qemu)"
        lines.append(f"  {job.cpu:<12} {what:<26} {job.seconds:>5.0f} s {job.cpu_seconds:>5.0f} s "
                     f"{count['identical']:>9} "
                     f"{count['close']:>5} {count['MISMATCH']:>6}")
    lines += [f"  {o.cpu} {o.mode}: {o.experiment}: {o.log}: {o.result}: {o.detail}"
              for o in outcomes if o.result != "identical"]
    emulated = [j for j in jobs if j.mode == "emulated"]
    recompiled = sum(j.compiled_under_emulation for j in emulated)
    lines.append(f"  numba cache files written under emulation: {recompiled}"
                 + ("" if not recompiled else " (LLVM ran emulated: the native compile "
                                               "missed them)"))
    bad = sum(o.result == "MISMATCH" for o in outcomes)
    close = sorted({o.experiment for o in outcomes if o.result == "close"})
    same = sum(o.result == "identical" for o in outcomes)
    lines.append(f"{PROG}: {len(outcomes)} logs compared, {same} identical, "
                 f"{len(outcomes) - same - bad} close"
                 + (f" ({', '.join(close)}: libm, within verify's tolerance)" if close else "")
                 + f", {bad} differ; {wall:.0f} s in all ({sum(j.cpu_seconds for j in jobs):.0f} s "
                   f"of CPU in the recomputations), load average {load[0]:.1f} at the start, "
                   f"{os.getloadavg()[0]:.1f} at the end")
    return "\n".join(lines), bad == 0


# --------------------------------------------------------------------------- main

def _names(text: Optional[str]) -> list[str]:
    """The experiments to check, with those they read (``Experiment.after``), in the
    registry's order except that each comes after those it reads."""
    from replication.paper.experiments import EXPERIMENTS, _in_dependency_order
    if not text:
        return _in_dependency_order(list(EXPERIMENTS))
    wanted = [n for n in text.split(",") if n]
    unknown = [n for n in wanted if n not in EXPERIMENTS]
    if unknown or not wanted:
        raise ValueError(f"--experiments: unknown experiment {unknown[0] if unknown else text!r}; "
                         f"valid: {', '.join(EXPERIMENTS)}")
    todo = set()
    while wanted:
        n = wanted.pop()
        todo.add(n)
        wanted += [m for m in EXPERIMENTS[n].after if m not in todo]
    return _in_dependency_order([n for n in EXPERIMENTS if n in todo])


def _identify(cmd) -> Identity:
    """The :class:`Identity` of a Python started by ``cmd`` (qemu and its options, or
    nothing), as detected: numba's CPU variables of this environment left out."""
    env = {k: v for k, v in os.environ.items() if k not in _NUMBA_CPU}
    done = subprocess.run(cmd + [sys.executable, str(Path(__file__).resolve()), "--identify"],
                          capture_output=True, text=True, env=env)
    if done.returncode != 0:
        text = _clean(done.stderr)
        raise ValueError(text.splitlines()[-1] if text else f"exit code {done.returncode}")
    found = json.loads(done.stdout.strip().splitlines()[-1])
    return Identity(found["llvm"], found["features"], tuple(found["numpy"]), found["probe"])


def reference_logs(names) -> Path:
    """The native quick logs (``data/quick/``), recomputed where not current."""
    from replication.paper import experiments
    stale = [n for n in names if experiments.stale(n, quick=True)]
    say(f"[native] reference: the quick logs in {experiments.data_dir(True)}"
        + (f"; recomputing {', '.join(stale)}" if stale else " (current, reused)"))
    for n in stale:
        experiments.ensure(n, quick=True, progress=False)
    return experiments.data_dir(True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    p.add_argument("--cpus", default=",".join(CPUS),
                   help=f"qemu CPU models, comma-separated ({QEMU} -cpu help lists them)")
    p.add_argument("--experiments", default=None, help="comma-separated (default: all)")
    p.add_argument("--install", action="store_true",
                   help="install qemu-user with apt-get if missing (as root)")
    p.add_argument("--cache", default=None,
                   help="folder of the per-CPU caches (default: <cache folder>/cross-cpu)")
    p.add_argument("--out", default=None,
                   help="keep the recomputed logs here (default: a temporary folder)")
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    p.add_argument("--core", type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument("--expect-llvm", default=None, help=argparse.SUPPRESS)
    p.add_argument("--identify", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.identify:
        print(json.dumps(identify()))
        return 0
    if args.child is not None:
        return child(args.child.split(","), args.core, args.expect_llvm)
    try:
        return _check(args)
    except ValueError as e:      # bad usage: an unknown CPU model or experiment
        print(f"{PROG}: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    except RuntimeError as e:    # a recomputation failed: the check did not pass
        print(f"{PROG}: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 1


def _check(args) -> int:
    load, start = os.getloadavg(), time.monotonic()
    cpus = [c for c in args.cpus.split(",") if c]
    if not cpus:
        raise ValueError("--cpus: give at least one qemu CPU model, e.g. Nehalem-v2")
    qemu, why = find_qemu(args.install)
    if qemu is None:
        say(f"{PROG}: skipped: {why}")
        return 0
    names = _names(args.experiments)
    from replication.engine.cache import folder
    cache = Path(args.cache) if args.cache else folder() / "cross-cpu"
    emulated = {}
    for cpu in cpus:
        try:
            emulated[cpu] = _identify([qemu, "-cpu", cpu])
        except ValueError as e:
            raise ValueError(f"{QEMU} -cpu {cpu} fails: {e} ({QEMU} -cpu help lists the "
                             f"models)") from None
    host = _identify([])
    say(f"{PROG}: host {host.describe()}; emulated CPUs {', '.join(cpus)}; "
        f"{len(names)} experiment{'s' * (len(names) != 1)}; load average {load[0]:.1f}")
    runnable = {}
    for cpu, ident in emulated.items():
        lacks = missing_features(ident, host)
        if lacks:
            say(f"[{cpu}] skipped: {ident.describe()}; the host lacks {', '.join(lacks)}, "
                f"which numba's code for {ident.llvm} may use (it is compiled and run "
                f"natively before the emulation)")
            continue
        say(f"[{cpu}] emulated: {ident.describe()}; canary: {probe_differences(ident, host)}")
        runnable[cpu] = ident
    if not runnable:
        say(f"{PROG}: skipped: no emulated CPU can be checked on this host")
        return 0
    reference = reference_logs(names)
    with tempfile.TemporaryDirectory(prefix="cross-cpu-") as tmp:
        out = Path(args.out) if args.out else Path(tmp)
        cores = queue.Queue()
        for c in sorted(os.sched_getaffinity(0)):
            cores.put(c)

        def pipeline(cpu):
            core = cores.get()
            try:
                return run_cpu(cpu, runnable[cpu], qemu, names, cache, out, core)
            finally:
                cores.put(core)

        with ThreadPoolExecutor(min(len(runnable), cores.qsize())) as pool:
            jobs = [j for done in pool.map(pipeline, list(runnable)) for j in done]
        outcomes = [o for job in jobs for o in compare_job(job, names, reference)]
    for job in jobs:
        mine = [o for o in outcomes if (o.cpu, o.mode) == (job.cpu, job.mode)]
        same = sum(o.result == "identical" for o in mine)
        say(f"[{job.cpu} {job.mode}] {same} of {len(mine)} logs identical to the native ones")
    text, ok = summary(jobs, outcomes, load, time.monotonic() - start)
    say(text)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
