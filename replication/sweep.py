"""Consensus-region sweeps: empirical consensus probability over an (X0, V0) grid.

For every grid point ``(X0[i], V0[j])`` we draw ``per_point`` initial conditions
(section 6: uniform in [-1, 1], rescaled to (X0, V0)), integrate with RK4 and
label each run with the paper's test ``V(T) <= threshold``.  Runs are decided
early where a theorem fixes the label (``labels.py``), which is what makes
region maps affordable; ``early_stop=False`` integrates every run to T.

Work is split into chunks of grid points.  A chunk's seeds derive only from
the sweep seed and the grid indices (``SeedSequence(seed, spawn_key=(i, j))``),
so results do not depend on chunking, worker count or order.  Finished chunks
are checkpointed (one atomically written file each), so an interrupted sweep
resumes without recomputing or double counting; the parallelism is numba's
threads over the runs of a chunk, or a Dask cluster (``dask_address``).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import sys
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np
import pandas as pd

from . import _validate, labels, kernels as K
from .initial import initial_conditions
from .integrate import simulate
from .observables import V, X

CHECK_FIRST = 20.0  # time units before the first early-decision check


@dataclass(frozen=True)
class SweepSpec:
    """Everything that determines a sweep's result (its config hash covers all of it).

    ``X0``, ``V0``: grid values (length^2, velocity^2); ``per_point`` initial
    conditions per point; ``dt``, ``t_end`` in time units; ``threshold`` on V(T).
    """

    control: object
    N: int
    X0: Sequence[float]
    V0: Sequence[float]
    kernel: object = field(default_factory=lambda: K.CuckerSmale(1.0))
    d: int = 2
    per_point: int = 20
    seed: int = 0
    dt: float = 0.05
    t_end: float = 2000.0
    threshold: float = 1e-5
    early_stop: bool = True

    def __post_init__(self):
        _validate.integer("N", self.N, low=2)
        if self.d not in (1, 2, 3):
            raise ValueError(f"d must be 1, 2 or 3, got {self.d!r}")
        _validate.integer("per_point", self.per_point, low=1)
        _validate.integer("seed", self.seed, low=0)
        _validate.number("dt", self.dt, low=0.0, low_open=True)
        _validate.number("t_end", self.t_end, low=0.0, low_open=True)
        _validate.number("threshold", self.threshold, low=0.0, low_open=True)
        for name in ("X0", "V0"):
            values = tuple(float(a) for a in getattr(self, name))
            if not values or any(not math.isfinite(a) or a < 0 for a in values):
                raise ValueError(f"{name} must be a non-empty list of finite values >= 0")
            object.__setattr__(self, name, values)
        if abs(round(self.t_end / self.dt) * self.dt - self.t_end) > 1e-9 * self.t_end:
            raise ValueError(f"t_end must be a whole multiple of dt, got {self.t_end}, {self.dt}")

    def config(self) -> dict:
        return {"control": self.control.describe(), "kernel": self.kernel.describe(),
                "N": self.N, "d": self.d, "X0": list(self.X0), "V0": list(self.V0),
                "per_point": self.per_point, "seed": self.seed, "dt": self.dt,
                "t_end": self.t_end, "threshold": self.threshold, "early_stop": self.early_stop}

    def config_hash(self) -> str:
        text = json.dumps(self.config(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @property
    def points(self) -> list[tuple[int, int]]:
        return [(i, j) for i in range(len(self.X0)) for j in range(len(self.V0))]


def _check_times(dt, t_end):
    """Steps at which to try early decisions: every 20 time units, then every t/4."""
    times, t = [], CHECK_FIRST
    while t < t_end:
        times.append(t)
        t = max(t + CHECK_FIRST, t * 1.25)
    return [round(s / dt) for s in times] + [round(t_end / dt)]


def point_initial_conditions(spec: SweepSpec, i: int, j: int):
    """The ``per_point`` initial conditions ``(x, v)`` of grid point ``(X0[i], V0[j])``;
    run ``rep`` of a sweep row is ``x[rep], v[rep]``."""
    ss = np.random.SeedSequence(spec.seed, spawn_key=(int(i), int(j)))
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
    # run (i, j, k) is draw k of SeedSequence(seed, spawn_key=(i, j)): seed + indices rebuild it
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
    for stop in checks:
        seg = stop - done_steps
        if seg > 0 and active.size:
            res = simulate(x[active], v[active], spec.control, kernel=spec.kernel, dt=spec.dt,
                           t_end=seg * spec.dt, save_every=seg, store="observables",
                           progress=False)
            x[active], v[active] = res.x_final, res.v_final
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
                                    spec.threshold)
        fin = st != labels.UNDECIDED
        idx = active[fin]
        status[idx], reason[idx] = st[fin], why[fin]
        t_dec[idx] = stop * spec.dt
        V_dec[idx], X_dec[idx] = V(v[idx]), X(x[idx])
        active = active[~fin]
    return [{"consensus": bool(status[r] == labels.CONSENSUS), "reason": str(reason[r]),
             "t_decided": float(t_dec[r]), "V_decided": float(V_dec[r]),
             "X_decided": float(X_dec[r])} for r in range(n)]


def _chunks(spec: SweepSpec, runs_per_chunk: int):
    per = max(1, runs_per_chunk // spec.per_point)
    pts = spec.points
    return [pts[k:k + per] for k in range(0, len(pts), per)]


def _write_json_atomic(path, obj):
    tmp = f"{path}.tmp-{os.getpid()}"
    with open(tmp, "w") as f:
        json.dump(obj, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _load_checkpoint(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None  # a damaged checkpoint is recomputed, never half-used


def run_sweep(spec: SweepSpec, *, checkpoint_dir: Optional[str] = None,
              dask_address: Optional[str] = None, runs_per_chunk: int = 400,
              progress: Optional[bool] = None) -> pd.DataFrame:
    """Run (or resume) a sweep; returns one row per run, ordered by (ix, iv, rep).

    ``checkpoint_dir``: where finished chunks are kept until the sweep completes
    (removed on success).  ``dask_address``: run chunks on that Dask scheduler
    (needs the ``dask`` extra).  ``progress``: a tqdm bar (default: on a terminal).
    """
    chunks = _chunks(spec, runs_per_chunk)
    ckpt = None
    if checkpoint_dir is not None:
        ckpt = os.path.join(checkpoint_dir, spec.config_hash())
        os.makedirs(ckpt, exist_ok=True)
    results: dict[int, list] = {}
    if ckpt:
        for k in range(len(chunks)):
            got = _load_checkpoint(os.path.join(ckpt, f"chunk-{k:05d}.json"))
            if got is not None and got.get("points") == [list(p) for p in chunks[k]]:
                results[k] = got["rows"]
    todo = [k for k in range(len(chunks)) if k not in results]
    from tqdm import tqdm
    bar = tqdm(total=len(spec.points) * spec.per_point, unit="run", desc="sweep",
               disable=(not sys.stderr.isatty()) if progress is None else not progress)
    bar.update(sum(len(r) for r in results.values()))

    def finish(k, rows):
        results[k] = rows
        if ckpt:
            _write_json_atomic(os.path.join(ckpt, f"chunk-{k:05d}.json"),
                               {"points": [list(p) for p in chunks[k]], "rows": rows})
        bar.update(len(rows))

    try:
        if dask_address:
            for k, rows in _dask_map(dask_address, spec, [(k, chunks[k]) for k in todo]):
                finish(k, rows)
        else:
            for k in todo:
                finish(k, run_points(spec, chunks[k]))
    finally:
        bar.close()
    frame = pd.DataFrame([row for k in range(len(chunks)) for row in results[k]])
    frame = frame.sort_values(["ix", "iv", "rep"], kind="stable").reset_index(drop=True)
    frame.attrs["config"] = spec.config()
    frame.attrs["config_hash"] = spec.config_hash()
    if ckpt:
        shutil.rmtree(ckpt, ignore_errors=True)
    return frame


def _dask_chunk(spec, k, points):
    return k, run_points(spec, points)


def _dask_map(address, spec, work):
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ValueError("--dask needs the optional dependency 'distributed' "
                         "(pip install 'replication[dask]')") from exc
    try:
        client = Client(address, timeout="5s", set_as_default=True)
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"dask scheduler at {address!r} is unreachable: {exc}") from None
    try:
        futures = [client.submit(_dask_chunk, spec, k, pts, pure=False) for k, pts in work]
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.close()


def probability_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Empirical consensus probability per grid point: columns X0, V0, p, n."""
    g = frame.groupby(["ix", "iv"], sort=True)
    out = g.agg(X0=("X0", "first"), V0=("V0", "first"), p=("consensus", "mean"),
                n=("consensus", "size")).reset_index()
    return out
