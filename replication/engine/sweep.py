"""Consensus-region sweeps: empirical consensus probability over an (X0, V0) grid.

For every grid point ``(X0[i], V0[j])`` we draw ``per_point`` initial conditions
(section 6: uniform in [-1, 1], rescaled to (X0, V0)), integrate with RK4 and
label each run with the paper's test ``V(T) <= threshold``.  Runs are decided
early where a theorem fixes the label (``labels.py``), which is what makes
region maps affordable; ``early_stop=False`` integrates every run to T.

Seeding convention (every experiment module follows it)
-------------------------------------------------------
All randomness derives from one integer seed through ``numpy.random.SeedSequence``
spawn keys, never by seed arithmetic (``seed + 1000 k`` would make seed 20,
panel 1 draw what seed 1020, panel 0 draws).  A sweep draws the runs of grid
point ``(i, j)`` from ``SeedSequence(seed, spawn_key=spawn_key + (i, j))``; a
caller running several sweeps from one seed gives each its own ``spawn_key``
prefix (``SweepSpec.spawn_key``), e.g. ``(0, k)`` for panel ``k`` and ``(1, k, m)``
for the m-th extra sweep of that panel (``experiments/regions.py``).  Prefixes
of one seed must differ, and none may be a prefix of another plus a grid index.

Work is split into chunks of grid points.  A chunk's seeds derive only from
the spec and the grid indices, so results do not depend on chunking, worker
count or order.  Finished chunks are checkpointed (one atomically written file
each, with its grid points, row count and a SHA-256 of its content, so a
damaged or edited chunk is detected and recomputed, never used), and the
checkpoints outlive the output: :func:`run_sweep` with ``out=`` removes them
only after the log has been renamed into place.  The parallelism is numba's
threads over the runs of a chunk, or a Dask cluster (``dask_address``).
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import shutil
import sys
import warnings
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np
import pandas as pd

from . import kernels, labels, stability, validate as _validate
from . import keys
from .audit import audit_once
from .ensemble import dask_map
from .files import write_json
from .initial import initial_conditions
from .integrate import check_growth, check_memory, result_bytes, simulate
from .observables import CHUNK_ELEMENTS, V, X

CHECK_FIRST = 20.0  # time units before the first early-decision check


#: refuse sweeps with more runs than this (the result table is held in memory)
MAX_RUNS = 10**6
#: refuse horizons longer than this (time units); also keeps log times in int64 ns
MAX_T_END = 1e9
CHUNK_FORMAT = "replication.sweep-chunk/1"


class NoEarlyLabels(UserWarning):
    """The sweep's control declares nothing that an early label could use."""


class CheckpointWarning(UserWarning):
    """A checkpoint chunk was damaged or edited; it is recomputed."""


@dataclass(frozen=True)
class SweepSpec:
    """Everything that determines a sweep's result (its config hash covers all of it,
    and the content of all the code that runs, :func:`replication.engine.keys.numbers_key`).

    ``X0``, ``V0``: grid values (length^2, velocity^2); ``per_point`` initial
    conditions per point; ``dt``, ``t_end`` in time units; ``threshold`` on V(T);
    ``spawn_key``: prefix of the seed spawn keys (see the module docstring).
    """

    control: object
    N: int
    X0: Sequence[float]
    V0: Sequence[float]
    kernel: object = field(default_factory=lambda: kernels.CuckerSmale(1.0))
    d: int = 2
    per_point: int = 20
    seed: int = 0
    dt: float = 0.05
    t_end: float = 2000.0
    threshold: float = 1e-5
    early_stop: bool = True
    spawn_key: tuple = ()

    def __post_init__(self):
        if not hasattr(self.control, "u") or not hasattr(self.control, "describe"):
            raise ValueError(f"control must be a control from replication.controls, "
                             f"got {self.control!r}")
        if not callable(self.kernel) or not hasattr(self.kernel, "describe"):
            raise ValueError(f"kernel must be a kernel from replication.kernels, "
                             f"got {self.kernel!r}")
        _validate.integer("N", self.N, low=2)
        if self.d not in (1, 2, 3) or isinstance(self.d, bool):
            raise ValueError(f"d must be 1, 2 or 3, got {self.d!r}")
        _validate.integer("per_point", self.per_point, low=1)
        _validate.integer("seed", self.seed, low=0)
        if not isinstance(self.spawn_key, (tuple, list)):
            raise ValueError(f"spawn_key must be a tuple of integers >= 0, "
                             f"got {self.spawn_key!r}")
        object.__setattr__(self, "spawn_key", tuple(
            _validate.integer("spawn_key entries", a, low=0) for a in self.spawn_key))
        _validate.number("dt", self.dt, low=0.0, low_open=True)
        _validate.number("t_end", self.t_end, low=0.0, low_open=True, high=MAX_T_END)
        _validate.number("threshold", self.threshold, low=0.0, low_open=True)
        if not isinstance(self.early_stop, (bool, np.bool_)):
            raise ValueError(f"early_stop must be True or False, got {self.early_stop!r}")
        for name in ("X0", "V0"):
            values = _validate.real_array(name, getattr(self, name))
            if values.ndim != 1 or not values.size or not np.all(np.isfinite(values)) \
                    or np.any(values < 0):
                raise ValueError(f"{name} must be a non-empty list of finite values >= 0")
            object.__setattr__(self, name, tuple(values.tolist()))
        runs = self.runs
        if runs > MAX_RUNS:
            raise ValueError(f"the grid has {len(self.X0)} x {len(self.V0)} points x "
                             f"{self.per_point} per_point = {runs:,} runs, more than the "
                             f"limit of {MAX_RUNS:,}: use a coarser grid or split the sweep")
        _validate.steps(self.dt, self.t_end)
        stability.check_step(self.control, self.kernel, self.dt)
        if abs(round(self.t_end / self.dt) * self.dt - self.t_end) > 1e-9 * self.t_end:
            raise ValueError(f"t_end must be a whole multiple of dt, got {self.t_end}, {self.dt}")

    def config(self) -> dict:
        return {"control": self.control.describe(), "kernel": self.kernel.describe(),
                "N": self.N, "d": self.d, "X0": list(self.X0), "V0": list(self.V0),
                "per_point": self.per_point, "seed": self.seed,
                "spawn_key": list(self.spawn_key), "dt": self.dt,
                "t_end": self.t_end, "threshold": self.threshold, "early_stop": self.early_stop,
                "code": self.code_key()}

    def code_key(self):
        """:func:`~replication.engine.keys.code_key` of what runs: this module (the integrate-and-label loop),
        the control and the kernel; None for code without a source file (a notebook) or
        changed on disk since it was imported (no checkpoint is kept under it)."""
        try:
            return keys.code_key(__name__, self.control, self.kernel, vouch=True)
        except keys.NoKeyError:
            return None

    def config_hash(self) -> str:
        """The reuse key of the sweep (its checkpoints are found under it): the config,
        code included.  Code without a source file has no key, so such a sweep never
        resumes from checkpoints (:func:`run_sweep` says so)."""
        return keys.digest(self.config())

    @property
    def points(self) -> list[tuple[int, int]]:
        return [(i, j) for i in range(len(self.X0)) for j in range(len(self.V0))]

    @property
    def runs(self) -> int:
        return len(self.X0) * len(self.V0) * self.per_point


def _check_times(dt, t_end):
    """Steps at which to try early decisions: at 0, 5, 10 and 15 time units (a check costs
    far less than 5 time units of integration, and most runs are decided by t = 20), then
    every 20 time units, then every t/4."""
    times = [k * CHECK_FIRST / 4 for k in range(4)]
    t = CHECK_FIRST
    while t < t_end:
        times.append(t)
        t = max(t + CHECK_FIRST, t * 1.25)
    steps = [round(s / dt) for s in times if s < t_end]
    return sorted(set(steps)) + [round(t_end / dt)]


def point_initial_conditions(spec: SweepSpec, i: int, j: int):
    """The ``per_point`` initial conditions ``(x, v)`` of grid point ``(X0[i], V0[j])``;
    run ``rep`` of a sweep row is ``x[rep], v[rep]``."""
    ss = np.random.SeedSequence(spec.seed, spawn_key=spec.spawn_key + (int(i), int(j)))
    return initial_conditions(ss, spec.per_point, spec.N, spec.d, spec.X0[i], spec.V0[j])


def run_points(spec: SweepSpec, points: Sequence[tuple[int, int]]) -> list[dict]:
    """Integrate and label every run of the given grid points; one dict per run."""
    xs, vs, meta = [], [], []
    for i, j in points:
        x, v = point_initial_conditions(spec, i, j)
        xs.append(x)
        vs.append(v)
        meta += [(i, j, k) for k in range(spec.per_point)]
    labelled = label_states(spec, np.concatenate(xs), np.concatenate(vs))
    # run (i, j, k) is draw k of point_initial_conditions(spec, i, j): spec + indices rebuild it
    return [{"ix": i, "iv": j, "rep": k, "seed": spec.seed, "X0": spec.X0[i], "V0": spec.V0[j],
             **row} for row, (i, j, k) in zip(labelled, meta)]


def label_states(spec: SweepSpec, x, v) -> list[dict]:
    """Integrate and label given initial states ``x, v`` (B, N, d) with the control,
    kernel, step, horizon, threshold and early decisions of ``spec`` (its grid and
    seed are not used); one dict per run: consensus, reason, t_decided, V/X_decided."""
    x, v = np.array(x, float), np.array(v, float)
    n = x.shape[0]
    status = np.zeros(n, int)
    reason = np.full(n, "", dtype=object)
    t_dec = np.full(n, spec.t_end)
    V_dec = np.zeros(n)
    X_dec = np.zeros(n)
    active = np.arange(n)
    done_steps = 0
    total_steps = round(spec.t_end / spec.dt)
    checks = _check_times(spec.dt, spec.t_end) if spec.early_stop else [total_steps]
    scale = stability.start_scale(v)   # each simulate guards only its own segment
    for stop in checks:
        seg = stop - done_steps
        if seg > 0 and active.size:
            res = simulate(x[active], v[active], spec.control, kernel=spec.kernel, dt=spec.dt,
                           t_end=seg * spec.dt, save_every=seg, store="observables",
                           progress=False)
            x[active], v[active] = res.x_final, res.v_final
            now = np.zeros(n)
            now[active] = res.V[:, -1]
            check_growth(spec.control, np.where(now > 0, scale, 0.0), now[:, None],
                                   [stop * spec.dt], spec.dt)
        done_steps = stop
        if not active.size:
            break
        t_left = (total_steps - stop) * spec.dt
        if stop == total_steps:
            st = np.where(labels.final_label(V(v[active]), spec.threshold),
                          labels.CONSENSUS, labels.NO_CONSENSUS)
            why = np.full(active.size, "horizon", dtype=object)
        else:
            st, why = labels.decide(spec.control, spec.kernel, x[active], v[active], t_left,
                                    spec.threshold, dt=spec.dt)
        fin = st != labels.UNDECIDED
        idx = active[fin]
        status[idx], reason[idx] = st[fin], why[fin]
        t_dec[idx] = stop * spec.dt
        V_dec[idx], X_dec[idx] = V(v[idx]), X(x[idx])
        active = active[~fin]
    return [{"consensus": bool(status[r] == labels.CONSENSUS), "reason": str(reason[r]),
             "t_decided": float(t_dec[r]), "V_decided": float(V_dec[r]),
             "X_decided": float(X_dec[r])} for r in range(n)]


def chunk_bytes(spec: SweepSpec, runs: int) -> float:
    """Peak bytes of labelling ``runs`` runs together: the integrator's
    (:func:`~replication.engine.integrate.result_bytes`, two saves, observables only),
    the states held by :func:`label_states` (``4 N d`` floats per run), and the early
    labels (``labels.decide``): per run, the ``2 N`` candidate directions of the
    separated label with their norms and copies (about ``(6 d + 4) N`` floats), plus the
    blocks of the pairwise scans, some ten arrays of ``observables.CHUNK_ELEMENTS / 8``
    floats or three of ``CHUNK_ELEMENTS`` at a time (taken as four).  Linear in N."""
    early = ((6 * spec.d + 4) * spec.N * runs + 4 * CHUNK_ELEMENTS) if spec.early_stop else 0
    return result_bytes(runs, spec.N, spec.d, 0, 2,
                        bool(getattr(spec.control, "reads_kernel", False))) \
        + 8.0 * (4 * runs * spec.N * spec.d + early)


#: the work of a default chunk, in runs x agents^2: 1000 runs at N = 20, 40 at N = 100,
#: one at N = 1000.  Big enough that the runs still undecided late in a chunk keep both
#: cores busy and the early labels see arrays, not a few rows (each ``labels.decide``
#: call costs numpy's per-call overhead some hundred times); small enough that Ctrl-C
#: drops seconds of work at N = 20 and T = 2000.
CHUNK_WORK = 400_000
#: and never more runs than this in one chunk (memory and progress steps at small N)
CHUNK_RUNS_MAX = 1000


def default_runs_per_chunk(N: int) -> int:
    """The default ``runs_per_chunk`` of :func:`run_sweep` for flocks of ``N`` agents
    (:data:`CHUNK_WORK`); the chunking never changes a result (seeds follow grid indices)."""
    return max(1, min(CHUNK_RUNS_MAX, CHUNK_WORK // (int(N) * int(N))))


def _chunks(spec: SweepSpec, runs_per_chunk: int):
    per = max(1, runs_per_chunk // spec.per_point)
    pts = spec.points
    return [pts[k:k + per] for k in range(0, len(pts), per)]


def _load_checkpoint(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def _digest(points, rows) -> str:
    text = json.dumps({"points": points, "rows": rows}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _chunk_record(spec: SweepSpec, points, rows) -> dict:
    pts = [list(p) for p in points]
    return {"format": CHUNK_FORMAT, "config_hash": spec.config_hash(), "points": pts,
            "rows": rows, "sha256": _digest(pts, rows)}


def _chunk_problem(spec: SweepSpec, points, got) -> Optional[str]:
    """Why the checkpoint record ``got`` of a chunk cannot be used, or None if it can."""
    if got is None:
        return "unreadable"
    if not isinstance(got, dict) or got.get("format") != CHUNK_FORMAT:
        return "not a checkpoint chunk"
    pts, rows = got.get("points"), got.get("rows")
    if pts != [list(p) for p in points]:
        return "grid points differ"
    if got.get("config_hash") != spec.config_hash():
        return "written for another sweep"
    if not isinstance(rows, list) or len(rows) != len(points) * spec.per_point:
        return (f"{len(rows) if isinstance(rows, list) else 'no'} rows, expected "
                f"{len(points) * spec.per_point}")
    want = [(i, j, k) for i, j in points for k in range(spec.per_point)]
    try:
        have = [(r["ix"], r["iv"], r["rep"]) for r in rows]
    except (TypeError, KeyError):
        return "malformed rows"
    if have != want:
        return "rows are not the runs of its grid points"
    if got.get("sha256") != _digest(pts, rows):
        return "checksum mismatch (content edited or corrupt)"
    return None


def checkpoint_path(spec: SweepSpec, checkpoint_dir) -> str:
    """The folder holding the finished chunks of ``spec`` under ``checkpoint_dir``."""
    return os.path.join(os.fspath(checkpoint_dir), spec.config_hash())


def clear_checkpoint(spec: SweepSpec, checkpoint_dir) -> None:
    """Remove the chunks of ``spec`` (and ``checkpoint_dir`` itself once it is empty).
    Call it only after the sweep's output is safely written."""
    shutil.rmtree(checkpoint_path(spec, checkpoint_dir), ignore_errors=True)
    try:
        os.rmdir(checkpoint_dir)
    except OSError:
        pass  # not empty (other sweeps' chunks) or already gone


def run_sweep(spec: SweepSpec, *, checkpoint_dir: Optional[str] = None,
              out: Optional[str] = None, meta: Optional[dict] = None,
              dask_address: Optional[str] = None, dask_timeout: float = 30.0,
              runs_per_chunk: Optional[int] = None,
              progress: Optional[bool] = None) -> pd.DataFrame:
    """Run (or resume) a sweep; returns one row per run, ordered by (ix, iv, rep).

    ``checkpoint_dir``: where finished chunks are kept (in a folder named by the
    config hash, locked with ``fcntl`` while a sweep uses it: an identical sweep started
    meanwhile waits, then reuses the output written by the first, or resumes; empty
    folders are removed).  ``out``: write the sweep log there (``logs.write_sweep`` with
    ``meta``) and only then remove the checkpoints; without ``out`` they stay
    until :func:`clear_checkpoint`, so a caller that writes the result itself
    loses nothing if that write fails.  ``dask_address``: run chunks on that
    Dask scheduler (needs the ``dask`` extra), waiting at most ``dask_timeout``
    seconds for a worker.  ``runs_per_chunk`` bounds the work between two
    checkpoints (and so the work Ctrl-C drops; the interrupt itself acts within a
    compiled slice of :func:`~replication.engine.integrate.simulate`); by default
    :func:`default_runs_per_chunk` of the spec's N.  ``progress``:
    a tqdm bar (default: on a terminal).
    """
    runs_per_chunk = (default_runs_per_chunk(spec.N) if runs_per_chunk is None else
                      _validate.integer("runs_per_chunk", runs_per_chunk, low=1))
    dask_timeout = _validate.number("dask_timeout", dask_timeout, low=0.0, low_open=True)
    if spec.early_stop and not labels.early_rules(spec.control, spec.kernel):
        warnings.warn(NoEarlyLabels(
            f"{type(spec.control).__name__} declares no guarantees an early label uses "
            f"(controls.Guarantees): "
            f"no early label applies, every run is integrated to t_end = {spec.t_end:g}"),
            stacklevel=2)
    elif spec.early_stop and not labels.rk4_inherits(spec.control, spec.kernel, spec.dt):
        warnings.warn(NoEarlyLabels(_not_inherited(spec)), stacklevel=2)
    elif spec.early_stop:
        # the early labels are proofs only if the declarations they read are true, for
        # the ODE and for one RK4 step at this dt
        audit_once(spec.control, spec.kernel, dt=spec.dt).raise_if_failed()
    chunks = _chunks(spec, runs_per_chunk)
    check_memory(chunk_bytes(spec, max(len(c) for c in chunks) * spec.per_point),
                 f"a chunk of {max(len(c) for c in chunks) * spec.per_point} runs at "
                 f"N = {spec.N}, d = {spec.d}")
    if checkpoint_dir is not None and spec.code_key() is None:
        warnings.warn(CheckpointWarning(
            f"{type(spec.control).__name__} or its kernel has no source file (defined in a "
            f"notebook or an exec) or changed on disk since it was imported: its code "
            f"cannot be keyed, so no checkpoint is kept or resumed"), stacklevel=2)
        checkpoint_dir = None
    if checkpoint_dir is None:
        return _run_chunks(spec, chunks, None, out, meta, dask_address, dask_timeout, progress)
    ckpt = checkpoint_path(spec, checkpoint_dir)
    # one sweep at a time owns these checkpoints: a second identical sweep waits here,
    # then reuses the output the first wrote, or resumes from what it left
    with _locked(ckpt + ".lock") as waited:
        try:
            if waited and out is not None:
                frame = _written_by_twin(spec, out, meta)
                if frame is not None:
                    return frame
            os.makedirs(ckpt, exist_ok=True)
            return _run_chunks(spec, chunks, ckpt, out, meta, dask_address, dask_timeout,
                               progress)
        finally:
            _remove_empty(ckpt)


def _not_inherited(spec: SweepSpec) -> str:
    """Why the declared guarantees of ``spec.control`` are not used at ``spec.dt``."""
    name = type(spec.control).__name__
    z = labels.step_z(spec.control, spec.kernel, spec.dt)
    if not np.isfinite(z):
        why = f"{name} declares no pull (Guarantees.pull), so its RK4 step cannot be bounded"
    else:
        why = (f"dt (pull + a(0)) = {z:g} > {labels.Z_LABELS:g} at dt = {spec.dt:g}: one RK4 "
               f"step need not inherit {name}'s declared guarantees")
    return f"{why}; no early label is used, every run is integrated to t_end = {spec.t_end:g}"


def _remove_empty(folder) -> None:
    try:
        os.rmdir(folder)
    except OSError:
        pass  # not empty (finished chunks to resume from) or already gone


@contextlib.contextmanager
def _locked(path):
    """Hold an exclusive ``fcntl`` lock on the file ``path`` (created, and removed on
    release, together with its folder once empty); yields whether another process held
    it first.  A waiter that wakes on a lock file removed meanwhile locks the new one."""
    import fcntl
    waited = False
    while True:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except FileNotFoundError:
            continue  # the folder was removed between the two calls
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            waited = True
            fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            if os.fstat(fd).st_ino == os.stat(path).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    try:
        yield waited
    finally:
        try:
            os.unlink(path)  # still held: a waiter wakes, sees it gone and starts afresh
        except OSError:
            pass
        os.close(fd)
        _remove_empty(os.path.dirname(path))


def _written_by_twin(spec: SweepSpec, out, meta) -> Optional[pd.DataFrame]:
    """The sweep an identical run wrote to ``out`` while we waited, or None: reused only
    if its metadata equal ours and carry this spec's config hash (which fixes the rows)."""
    from . import logs
    if (meta or {}).get("config_hash") != spec.config_hash():
        return None
    try:
        info = logs.read_index(out)
        if info.metadata["provenance"].get("config_sha256") != logs.config_sha256(meta):
            return None
        frame = logs.load_sweep(out)
    except (logs.LogError, OSError, KeyError):
        return None
    frame.attrs = {"config": spec.config(), "config_hash": spec.config_hash()}
    return frame


def _run_chunks(spec, chunks, ckpt, out, meta, dask_address, dask_timeout, progress):
    """Run the chunks not finished in ``ckpt`` (a folder, or None for no checkpoints),
    then write ``out`` and remove the checkpoints; see :func:`run_sweep`."""
    results: dict[int, list] = {}
    if ckpt:
        for k in range(len(chunks)):
            path = os.path.join(ckpt, f"chunk-{k:05d}.json")
            if not os.path.exists(path):
                continue
            got = _load_checkpoint(path)
            why = _chunk_problem(spec, chunks[k], got)
            if why is None:
                results[k] = got["rows"]
            else:
                warnings.warn(f"{path}: damaged checkpoint chunk ({why}); recomputing it",
                              CheckpointWarning, stacklevel=2)
    todo = [k for k in range(len(chunks)) if k not in results]
    from tqdm import tqdm
    bar = tqdm(total=spec.runs, unit="run", desc="sweep",
               initial=sum(len(r) for r in results.values()),
               disable=(not sys.stderr.isatty()) if progress is None else not progress)

    def finish(k, rows):
        results[k] = rows
        if ckpt:
            write_json(os.path.join(ckpt, f"chunk-{k:05d}.json"),
                       _chunk_record(spec, chunks[k], rows))
        bar.update(len(rows))

    try:
        if dask_address:
            for pos, rows in dask_map(functools.partial(run_points, spec),
                                      [chunks[k] for k in todo], dask_address, dask_timeout):
                finish(todo[pos], rows)
        else:
            for k in todo:
                finish(k, run_points(spec, chunks[k]))
    finally:
        bar.close()
    frame = pd.DataFrame([row for k in range(len(chunks)) for row in results[k]])
    frame = frame.sort_values(["ix", "iv", "rep"], kind="stable").reset_index(drop=True)
    frame.attrs["config"] = spec.config()
    frame.attrs["config_hash"] = spec.config_hash()
    if out is not None:
        from . import logs
        logs.write_sweep(out, frame, meta=meta)
        if ckpt is not None:
            shutil.rmtree(ckpt, ignore_errors=True)
    return frame


def probability_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Empirical consensus probability per grid point: columns X0, V0, p, n."""
    g = frame.groupby(["ix", "iv"], sort=True)
    out = g.agg(X0=("X0", "first"), V0=("V0", "first"), p=("consensus", "mean"),
                n=("consensus", "size")).reset_index()
    return out
