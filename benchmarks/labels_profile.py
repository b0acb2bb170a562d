"""Cost of the early labels on a seeded subsample of the paper's region grids.

For every panel of ``regions.TWO`` and ``regions.MANY`` this runs
``sweep.run_points`` on the grid points ``(i, j)`` with ``(i + j) % stride == 0``
(the same seeds as ``make data``) and reports, per panel:

* run-steps (RK4 steps summed over runs) per label reason, the deterministic
  proxy for integration time, and the same for the recorded log in ``data/``
  (``--compare``), which shows the saving without rerunning the old code;
* wall time inside ``simulate`` versus inside ``labels.decide`` (noisy on a
  shared machine: read the share, not the seconds);
* label mismatches against the recorded log (whose labels agree with plain RK4,
  see the validation logs);
* "path steps": per chunk of 400 runs, the sum over check intervals of the
  interval's steps times ``ceil(active / threads)``, the wall-time proxy of the
  compiled integrator, which runs one run per thread (few active runs idle a core).

    python benchmarks/labels_profile.py [--stride 8] [--panels regions20-mean-R0 ...]
"""
from __future__ import annotations

import argparse
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pandas as pd

from replication import labels, logs, sweep
from replication.experiments import regions


def _instrument(clock):
    real_sim, real_decide = sweep.simulate, labels.decide

    def sim(x, v, *a, **kw):
        t0 = time.perf_counter()
        try:
            return real_sim(x, v, *a, **kw)
        finally:
            clock["simulate"] += time.perf_counter() - t0

    def decide(*a, **kw):
        t0 = time.perf_counter()
        try:
            return real_decide(*a, **kw)
        finally:
            clock["decide"] += time.perf_counter() - t0

    sweep.simulate, labels.decide = sim, decide
    return lambda: (setattr(sweep, "simulate", real_sim), setattr(labels, "decide", real_decide))


def path_steps(frame, spec, chunk_of, threads=2):
    """Critical-path steps of each chunk's segments (see module docstring), summed."""
    ends = np.array([0] + sweep._check_times(spec.dt, spec.t_end))
    total = 0
    for _, rows in frame.groupby(chunk_of):
        steps = np.round(rows.t_decided.to_numpy() / spec.dt)
        active = (steps[None, :] > ends[:-1, None]).sum(axis=1)
        total += int((np.diff(ends) * np.ceil(active / threads)).sum())
    return total


def profile_panel(config, form, R, spec, stride, data_dir, chunk=400):
    pts = [p for p in spec.points if (p[0] + p[1]) % stride == 0]
    per = max(1, chunk // spec.per_point)
    clock = defaultdict(float)
    restore = _instrument(clock)
    t0 = time.perf_counter()
    try:
        rows = [r for k in range(0, len(pts), per) for r in sweep.run_points(spec, pts[k:k + per])]
    finally:
        restore()
    wall = time.perf_counter() - t0
    new = pd.DataFrame(rows)
    new["steps"] = (new.t_decided / spec.dt).round().astype(np.int64)
    out = {"panel": f"{config.name}-{form}-R{R:g}", "runs": len(new),
           "steps_new": int(new.steps.sum()), "wall": wall,
           "simulate": clock["simulate"], "decide": clock["decide"]}
    out.update({f"new:{k}": int(v) for k, v in new.groupby("reason").steps.sum().items()})
    chunk_of = np.arange(len(new)) // (per * spec.per_point)
    out["path_new"] = path_steps(new, spec, chunk_of)
    path = regions.panel_path(config, data_dir, form, R)
    if path.exists():
        old = logs.load_sweep(str(path)).set_index(["ix", "iv", "rep"]).loc[
            list(map(tuple, new[["ix", "iv", "rep"]].to_numpy()))]
        old_steps = (old.t_decided.to_numpy() / spec.dt).round().astype(np.int64)
        out["steps_old"] = int(old_steps.sum())
        out.update({f"old:{k}": int(v) for k, v in
                    pd.Series(old_steps).groupby(old.reason.to_numpy()).sum().items()})
        out["mismatch"] = int((old.consensus.to_numpy() != new.consensus.to_numpy()).sum())
        # the recorded run decided at t_decided under the schedule it was run with; both
        # proxies use the current schedule's intervals, close enough for a ratio
        out["path_old"] = path_steps(old.reset_index(), spec, chunk_of)
    return out, new


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stride", type=int, default=8, help="keep points with (i + j) %% stride == 0")
    ap.add_argument("--panels", nargs="*", help="panel names, e.g. regions20-mean-R0 (default all)")
    ap.add_argument("--data", default="data", help="folder of the recorded logs")
    ap.add_argument("--csv", help="write the per-panel table here")
    args = ap.parse_args(argv)
    table = []
    for config in (regions.TWO, regions.MANY):
        for form, R, spec in config.panels():
            name = f"{config.name}-{form}-R{R:g}"
            if args.panels and name not in args.panels:
                continue
            row, _ = profile_panel(config, form, R, spec, args.stride, Path(args.data))
            table.append(row)
            share = row["decide"] / max(row["wall"], 1e-9)
            print(f"{name}: runs {row['runs']} steps {row['steps_new'] / 1e6:.2f}M "
                  f"(recorded {row.get('steps_old', 0) / 1e6:.2f}M), wall {row['wall']:.1f}s, "
                  f"decide {100 * share:.0f}%, mismatches {row.get('mismatch')}, path steps "
              f"{row['path_new'] / 1e6:.2f}M (recorded {row.get('path_old', 0) / 1e6:.2f}M)",
              flush=True)
    frame = pd.DataFrame(table).fillna(0)
    if args.csv:
        frame.to_csv(args.csv, index=False)
    tot = frame[[c for c in ("steps_new", "steps_old", "path_new", "path_old", "wall",
                             "simulate", "decide") if c in frame]].sum()
    print(tot.to_string())


if __name__ == "__main__":
    main()
