"""``verify``: recompute a seeded sample of every recorded log and compare with data/.

The recorded logs are the ones committed to git (:func:`committed_logs`), not the
working copy: in the README's order, ``make data`` then ``make verify``, the
working copy has just been rewritten by the machine that verifies.

What a rerun is guaranteed to give (README, "Reproducibility"): the same bytes
on any x86-64 machine, except where the numerics call a libm function whose
last bit may differ between machines (``pow``: the perturbed control's weights
``(1 + r^2)^-eps`` and Cucker-Smale kernels with delta not in {0, 1/2, 1});
there, the same labels and every number within :data:`RTOL`.

How each log is checked:

* an experiment without a sampled check (``Experiment.verify is None``) is
  recomputed whole into a scratch folder; every log must then be
  byte-identical (``bytes``), or, for the libm cases, have equal labels
  (every non-float column) and numbers within the tolerance (``close``);
* region sweeps (:func:`regions_sample`) re-run ``sample`` seeded grid points
  of every panel, the inside-region runs and the plain-RK4 validation runs of
  one seeded panel, and compare those rows value by value, bit for bit;
  other experiments of sweep panels (:func:`panels_sample`, figure 13's) re-run
  ``sample`` seeded grid points of every panel;
* the ensembles of ``fair`` and ``fronts`` (:func:`fair_sample`, :func:`fronts_sample`)
  re-run ``sample`` seeded members with every strategy, and ``sample`` evaluations of
  each gain search.

A log recorded with other inputs (config, numerics version or runner code,
see ``_common.config_hash``) is reported ``stale``: compare after ``make data``.
"""
from __future__ import annotations

import subprocess
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Optional

import numpy as np
import pandas as pd

from ...engine import logs
from ._common import config_hash, describe, recorded_hash

#: numbers agree within this fraction of the largest magnitude of their array/column
RTOL = 1e-9
#: controlled shares of an optimum may move by this much (absolute) in any case: where
#: the sparse solver stops at its iteration limit its zero pattern is not fixed (one ulp
#: in its start moved one |u_i| of 4000 across 1e-8: controlled_mean by 0.00025,
#: controlled_active by 0.0056, in the full optimal experiment); a chosen bound, 1 %
SHARE_ATOL = 0.01


@dataclass(frozen=True)
class Row:
    """One line of the verify table."""

    log: str
    check: str
    result: str   # identical | close | MISMATCH | stale | missing
    detail: str

    @property
    def ok(self) -> bool:
        return self.result in ("identical", "close")


def libm_reason(config):
    """Why the logs of ``config`` may differ in their last bits between machines
    (a libm call in the numerics), or None when the bytes must be equal."""
    found = []

    def walk(node):
        if isinstance(node, dict):
            name = str(node.get("name", ""))
            if name == "Perturbed" or name == "PsiEps":
                found.append("pow in the perturbation weights (1 + r^2)^-eps")
            elif name == "CuckerSmale" and node.get("delta") not in (0, 0.0, 0.5, 1, 1.0):
                found.append("pow in the kernel (1 + r^2)^-delta")
            elif name.startswith("Custom") or name == "Weighted":
                found.append(f"{name} evaluated by numpy")
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(describe(config))
    return "; ".join(sorted(set(found))) or None


# --------------------------------------------------------------------------- comparing

def _float_diff(a: np.ndarray, b: np.ndarray):
    """(bit-identical, relative max difference) of two float arrays of one shape.

    The difference is relative to the largest finite magnitude in *either* array, so
    a zero reference against a non-zero value is a difference of 1, not inf; inf is
    returned only when NaN or infinite entries sit in different places."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.tobytes() == b.tobytes():
        return True, 0.0
    signed_inf = lambda z: np.where(np.isinf(z), np.sign(z), 0.0)  # noqa: E731
    if not np.array_equal(np.isnan(a), np.isnan(b)) or not np.array_equal(signed_inf(a),
                                                                           signed_inf(b)):
        return False, np.inf
    ok = np.isfinite(a)
    scale = max(float(np.max(np.abs(a[ok]), initial=0.0)),
                float(np.max(np.abs(b[ok]), initial=0.0)))
    if scale == 0.0:  # only zeros of other signs
        return False, 0.0
    return False, float(np.max(np.abs(a[ok] - b[ok]))) / scale


def _verdict(identical, labels_ok, rel, libm, what):
    if identical:
        return "identical", ""
    if not labels_ok:
        return "MISMATCH", f"labels differ ({what})"
    if rel == np.inf:
        return "MISMATCH", f"NaN or infinite values in different places ({what})"
    if rel > RTOL:
        return "MISMATCH", f"numbers differ by {rel:.3g} (relative) > {RTOL:g} ({what})"
    if libm is None:
        return "MISMATCH", (f"not bit-identical where it must be (max relative difference "
                            f"{rel:.3g})")
    return "close", f"labels equal, max relative difference {rel:.3g} ({libm})"


def compare_frames(recorded: pd.DataFrame, new: pd.DataFrame, libm=None):
    """(result, detail) for table ``new`` against the same columns and rows of
    ``recorded``: non-float columns are labels (equal), float columns numbers."""
    missing = [c for c in new.columns if c not in recorded.columns]
    if missing:
        return "MISMATCH", f"recorded log lacks columns {missing}"
    if len(recorded) != len(new):
        return "MISMATCH", f"{len(recorded)} recorded rows, {len(new)} recomputed"
    identical, labels_ok, rel, bad, far = True, True, 0.0, [], []
    for c in new.columns:
        a, b = recorded[c].to_numpy(), new[c].to_numpy()
        if new[c].dtype.kind == "f" and recorded[c].dtype.kind == "f":
            same, r = _float_diff(a, b)
            identical &= same
            rel = max(rel, r)
            far += [c] if r > RTOL else []
        elif not all(x == y or (x is None and y is None) for x, y in zip(a.tolist(), b.tolist())):
            identical = labels_ok = False
            bad.append(c)
    return _verdict(identical, labels_ok, rel, libm, "columns " + ", ".join(bad or far))


def _run_arrays(log):
    return {k: getattr(log, k) for k in ("t", "x", "v", "X", "V", "vbar", "x_final", "v_final")
            if getattr(log, k) is not None}


def compare_files(recorded: Path, recomputed: Path, libm=None):
    """(check, result, detail) for two log files: bytes, else their content."""
    a, b = Path(recorded).read_bytes(), Path(recomputed).read_bytes()
    if a == b:
        return "bytes", "identical", f"{len(a)} bytes"
    meta = [logs.read_index(str(p)).metadata for p in (recorded, recomputed)]
    if logs.SWEEP_FORMAT in meta[1].get("layout", {}).get("format", ""):
        check = "bytes, then rows"
        result, detail = compare_frames(logs.load_sweep(str(recorded)),
                                        logs.load_sweep(str(recomputed)), libm)
    else:
        check = "bytes, then arrays"
        old, new = (_run_arrays(logs.load_run(str(p))) for p in (recorded, recomputed))
        if new.keys() != old.keys() or any(new[k].shape != old[k].shape for k in new):
            return check, "MISMATCH", "arrays of different shapes"
        diffs = [_float_diff(old[k], new[k]) for k in new]
        result, detail = _verdict(all(s for s, _ in diffs), True,
                                  max(r for _, r in diffs), libm, "")
    if result == "identical":  # same content, other bytes: the metadata differ
        keys = sorted(k for name in set(meta[0]) | set(meta[1])
                      for k in set(meta[0].get(name, {})) | set(meta[1].get(name, {}))
                      if meta[0].get(name, {}).get(k) != meta[1].get(name, {}).get(k))
        return check, "MISMATCH", f"same content, metadata differ: {', '.join(keys[:5])}"
    return check, result, detail


def _recorded(path: Path, config):
    """A Row if the recorded log cannot be compared (missing, unreadable, stale), else None."""
    if not path.exists():
        return Row(path.name, "-", "missing", "no recorded log: run make data")
    try:
        logs.validate(str(path))
    except logs.LogError as e:
        return Row(path.name, "-", "MISMATCH", f"unreadable: {e}")
    if recorded_hash(path) != config_hash(config):
        return Row(path.name, "-", "stale", "recorded with another config, numerics version "
                                            "or runner code: run make data")
    return None


# --------------------------------------------------------------------------- strategies

def recompute_all(exp, config, data_dir: Path, sample: int, rng,
                  compare=compare_files) -> list[Row]:
    """Generic check: run the whole experiment into a scratch folder, compare every log
    (``compare(recorded, recomputed, libm)`` gives (check, result, detail))."""
    recorded = [Path(p) for p in exp.module.paths(config, data_dir)]
    rows = {p.name: _recorded(p, config) for p in recorded}
    if all(r is not None for r in rows.values()):
        return list(rows.values())
    libm = libm_reason(config)
    with tempfile.TemporaryDirectory(prefix="verify-") as tmp:
        # an experiment that reads other recorded logs (the convergence study reads
        # the region panels) finds them beside its own, as in data/
        for other in Path(data_dir).glob("*.mcap"):
            if other.name not in rows:
                (Path(tmp) / other.name).symlink_to(other.resolve())
        from . import _run_options
        exp.module.run(config, Path(tmp), force=True,
                       **({"progress": False} if "progress" in _run_options(exp.name) else {}))
        out = []
        for p in recorded:
            if rows[p.name] is not None:
                out.append(rows[p.name])
                continue
            check, result, detail = compare(p, Path(tmp) / p.name, libm)
            out.append(Row(p.name, check, result, detail))
    return out


def _solver_rows(frame: pd.DataFrame) -> np.ndarray:
    """Rows computed by an iterative solver: optima and receding-horizon runs (a
    ``kind`` column), or the raster rows of the optima (their ``strategy``)."""
    if "kind" in frame.columns:
        return frame["kind"].isin(["optimum", "mpc"]).to_numpy()
    return frame["strategy"].str.startswith("opt_").to_numpy()


def _compare_optima(old: pd.DataFrame, new: pd.DataFrame):
    """(result, detail) for the optima rows: labels equal, the controlled shares within
    ``controlled_near`` (the share of |u_i| within 0.1 % of the threshold), each
    optimum's own objective ``J_<cost>`` within the decrease its solver still
    made over its last iterations (``J_tail`` of either log, plus :data:`RTOL`); the
    other numbers are not fixed by the stopping test (reported, not compared)."""
    exact = [c for c in new.columns if new[c].dtype.kind != "f"]
    for c in exact:
        if not np.array_equal(old[c].to_numpy(), new[c].to_numpy()):
            return "MISMATCH", f"labels differ (columns {c})"
    shares = [c for c in ("controlled_median", "controlled_mean", "controlled_active")
              if c in new.columns]
    if shares and "controlled_near" in new.columns:
        band = np.maximum(np.maximum(old["controlled_near"].to_numpy(),
                                     new["controlled_near"].to_numpy()), SHARE_ATOL)
        for c in shares:
            if not np.all(np.abs(old[c].to_numpy() - new[c].to_numpy()) <= band + 1e-12):
                return "MISMATCH", (f"{c} moved by more than the share of |u_i| near the "
                                    f"threshold (controlled_near)")
        exact += shares
    worst, other = 0.0, 0.0
    if "J_tail" in new.columns:
        for cost in ("quadratic", "sparse"):
            mine = (new["strategy"] == f"opt_{cost}").to_numpy()
            a, b = old[f"J_{cost}"].to_numpy()[mine], new[f"J_{cost}"].to_numpy()[mine]
            slack = np.maximum(old["J_tail"].to_numpy()[mine], new["J_tail"].to_numpy()[mine])
            slack = slack + RTOL * np.maximum(np.abs(a), np.abs(b))
            if not np.all(np.abs(a - b) <= slack):
                return "MISMATCH", (f"an optimum's J_{cost} moved by more than its solver's "
                                    f"last decrease J_tail")
            worst = max(worst, float(np.max(np.abs(a - b) / slack, initial=0.0)))
    for c in new.columns:
        if new[c].dtype.kind == "f" and c not in exact:
            other = max(other, _float_diff(old[c].to_numpy(), new[c].to_numpy())[1])
    return "close", (f"optima: J within {worst:.2g} of the solver's last decrease; other "
                     f"numbers differ by up to {other:.3g} (relative), not compared")


def compare_solver_logs(recorded: Path, recomputed: Path, libm=None):
    """:func:`compare_files` for the logs of an experiment with iterative optima
    (``optimal``): bytes; else every other row by the usual rule, the rows of the
    solvers by ``_compare_optima`` (receding-horizon rows within :data:`RTOL`)."""
    check, result, detail = compare_files(recorded, recomputed, libm)
    if result == "identical" or "rows" not in check:
        return check, result, detail
    old, new = logs.load_sweep(str(recorded)), logs.load_sweep(str(recomputed))
    if len(old) != len(new) or not np.array_equal(_solver_rows(old), _solver_rows(new)):
        return check, "MISMATCH", "other rows or strategies"
    mine = _solver_rows(new)
    parts = [compare_frames(old[~mine], new[~mine], libm)]
    if "kind" in new.columns:
        mpc = (new["kind"] == "mpc").to_numpy()
        parts.append(compare_frames(old[mpc], new[mpc], "iterative solver"))
        optima = (new["kind"] == "optimum").to_numpy()
        parts.append(_compare_optima(old[optima].reset_index(drop=True),
                                     new[optima].reset_index(drop=True)))
    else:
        parts.append(_compare_optima(old[mine].reset_index(drop=True),
                                     new[mine].reset_index(drop=True)))
    bad = [d for r, d in parts if r == "MISMATCH"]
    if bad:
        return check, "MISMATCH", "; ".join(bad)
    return check, "close", "; ".join(d for r, d in parts if r == "close") or "equal"


def solver_check(exp, config, data_dir: Path, sample: int, rng) -> list[Row]:
    """Check of an experiment with iterative optima: :func:`recompute_all` with
    :func:`compare_solver_logs`."""
    return recompute_all(exp, config, data_dir, sample, rng, compare=compare_solver_logs)


def _panel_row(path: Path, spec, config, sample: int, rng, libm, extra=None):
    """``(Row, frame)`` for one sweep panel: ``sample`` seeded grid points re-run and
    compared with the recorded rows (``extra``: constant columns the experiment adds
    after the sweep, such as the gain); ``frame`` is None if the log is unreadable."""
    from ...engine.sweep import run_points
    bad = _recorded(path, config)
    if bad is not None:
        return bad, None
    frame = logs.load_sweep(str(path))
    pts = [spec.points[i] for i in sorted(rng.choice(len(spec.points),
                                                     min(sample, len(spec.points)),
                                                     replace=False))]
    new = pd.DataFrame(run_points(spec, pts))
    for column, value in (extra or {}).items():
        new[column] = value
    old = frame.set_index(["ix", "iv"]).loc[pts].reset_index()
    result, detail = compare_frames(old, new, libm)
    return Row(path.name, f"{len(new)} of {len(frame)} rows", result, detail), frame


def regions_sample(exp, config, data_dir: Path, sample: int, rng) -> list[Row]:
    """Sampled check of a region experiment (see the module docstring)."""
    from . import regions

    libm = libm_reason(config)
    panels = config.panels()
    pick = int(rng.integers(len(panels)))
    out, picked = [], None
    for n, (form, R, spec) in enumerate(panels):
        row, frame = _panel_row(regions.panel_path(config, data_dir, form, R), spec, config,
                                sample, rng, libm)
        out.append(row)
        if n == pick and frame is not None:
            picked = (form, R, spec, frame)
    for path, make in ((regions.inside_path(config, data_dir), _inside_rows),
                       (regions.validation_path(config, data_dir), _validation_rows)):
        bad = _recorded(path, config)
        if bad is not None or picked is None:
            out.append(bad or Row(path.name, "-", "MISMATCH", "its panel is unreadable"))
            continue
        frame = logs.load_sweep(str(path))
        form, R, spec, panel = picked
        old, new = make(config, form, R, spec, panel, frame, sample)
        result, detail = compare_frames(old, new, libm)
        out.append(Row(path.name, f"{len(new)} of {len(frame)} rows (form {form}, R {R:g})",
                       result, detail))
    return out


def panels_sample(exp, config, data_dir: Path, sample: int, rng) -> list[Row]:
    """Sampled check of an experiment made of sweep panels: ``sample`` seeded grid points
    of every panel of ``exp.module.sweep_panels(config, data_dir)`` (``(path, spec,
    extra columns)``), re-run and compared row by row."""
    libm = libm_reason(config)
    return [_panel_row(path, spec, config, sample, rng, libm, extra)[0]
            for path, spec, extra in exp.module.sweep_panels(config, data_dir)]


def _pick(rng, eligible, sample: int) -> np.ndarray:
    """``sample`` seeded members of ``eligible``, in order."""
    return np.sort(rng.choice(eligible, min(sample, len(eligible)), replace=False))


def _shared(cohort, counts) -> np.ndarray:
    """The members every strategy of ``cohort`` runs on: the subset of the smallest of
    the positive member ``counts`` (subsets are nested), else all."""
    counts = [n for n in counts if n > 0]
    return cohort.subset(min(counts)) if counts else np.arange(cohort.size)


def _member_row(path: Path, old: pd.DataFrame, new: pd.DataFrame, total: int, what: str,
                libm) -> Row:
    result, detail = compare_frames(old.reset_index(drop=True), new, libm)
    return Row(path.name, f"{len(new)} of {total} rows ({what})", result, detail)


def fair_sample(exp, config, data_dir: Path, sample: int, rng) -> list[Row]:
    """Sampled check of ``fair``: ``sample`` seeded members of each cohort, drawn from
    those that every strategy runs on (``Cohort.subset`` of the smallest count), every
    strategy recomputed on them at the tuned gains recorded beside (``fair.recompute``);
    and ``sample`` seeded evaluations of each gain search re-evaluated."""
    from . import fair
    runs_path, tuning_path = (Path(p) for p in fair.paths(config, data_dir))
    bad = [_recorded(p, config) for p in (runs_path, tuning_path)]
    if any(bad):
        return [b or Row(p.name, "-", "MISMATCH", "not checked: the other log of the pair "
                                                  "cannot be compared")
                for b, p in zip(bad, (runs_path, tuning_path))]
    libm = libm_reason(config)
    runs, tuning = logs.load_sweep(str(runs_path)), logs.load_sweep(str(tuning_path))
    members = {}
    for k in config.cohorts:
        members[k.N] = _pick(rng, _shared(k, (k.mpc_members, k.mpc_local_members,
                                              k.opt_members, k.sdre_local_members)), sample)
    new = fair.recompute(config, data_dir, members)
    mine = np.zeros(len(runs), bool)
    for N, ms in members.items():
        mine |= ((runs.N == N) & runs.member.isin(ms)).to_numpy()
    out = [_member_row(runs_path, runs[mine], new[list(runs.columns)], len(runs),
                       "members " + ", ".join(f"{[int(m) for m in ms]} of N = {N}"
                                              for N, ms in members.items()), libm)]
    picked = []
    for _, search in tuning.groupby(["N", "family", "R"], sort=False, dropna=False):
        picked += list(search.index[_pick(rng, np.arange(len(search)), sample)])
    old = tuning.loc[picked]
    new = old.copy()
    new["median_J"] = [fair.evaluate(config, int(r.N), r.family, float(r.R), float(r.gain))
                       for r in old.itertuples()]
    out.append(_member_row(tuning_path, old, new.reset_index(drop=True), len(tuning),
                           f"{sample} evaluation(s) of each gain search", libm))
    return out


def fronts_sample(exp, config, data_dir: Path, sample: int, rng) -> list[Row]:
    """Sampled check of ``fronts``: ``sample`` seeded members of those every family runs
    on (the receding horizon's subset), every family at every value and radius
    recomputed on them (``fronts.recompute``, reading ``fair``'s and ``learned``'s
    recorded logs beside)."""
    from . import fronts
    (path,) = (Path(p) for p in fronts.paths(config, data_dir))
    bad = _recorded(path, config)
    if bad is not None:
        return [bad]
    frame = logs.load_sweep(str(path))
    k = config.cohort()
    members = _pick(rng, _shared(k, [getattr(k, f.subset) for f in config.families
                                     if f.subset]), sample)
    new = fronts.recompute(config, data_dir, members)
    return [_member_row(path, frame[frame.member.isin(members)], new[list(frame.columns)],
                        len(frame), f"members {[int(m) for m in members]}", libm_reason(config))]


def _inside_rows(config, form, R, spec, panel, frame, sample):
    from . import regions
    new = regions._inside(config, form, R, spec)
    mine = (frame.form == form) & (frame.R == float(R))
    return frame[mine].reset_index(drop=True), new


def _validation_rows(config, form, R, spec, panel, frame, sample):
    from ...engine.sweep import run_points
    mine = frame[(frame.form == form) & (frame.R == float(R))]
    pts = list(dict.fromkeys(map(tuple, mine[["ix", "iv"]].to_numpy().tolist())))[:sample]
    old = mine[[tuple(p) in pts for p in mine[["ix", "iv"]].to_numpy().tolist()]]
    plain = pd.DataFrame(run_points(replace(spec, early_stop=False), pts)) if pts else \
        pd.DataFrame({"ix": [], "iv": [], "rep": [], "V_decided": [], "consensus": []})
    early = panel.set_index(["ix", "iv", "rep"]).loc[
        list(map(tuple, plain[["ix", "iv", "rep"]].to_numpy().tolist()))] if pts else panel[:0]
    new = pd.DataFrame({"ix": plain.ix.astype(old.ix.dtype), "iv": plain.iv.astype(old.iv.dtype),
                        "rep": plain.rep.astype(old.rep.dtype),
                        "V_T": plain.V_decided.astype(float),
                        "consensus_plain": plain.consensus.astype(bool),
                        "consensus_early": early.consensus.to_numpy().astype(bool),
                        "reason_early": early.reason.to_numpy()})
    return old.reset_index(drop=True), new


# --------------------------------------------------------------------------- entry point

def _git(folder: Path, *args) -> Optional[bytes]:
    """The output of ``git args`` run in ``folder``, or None (no git, not a checkout,
    not tracked)."""
    try:
        done = subprocess.run(["git", *args], cwd=folder, capture_output=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout if done.returncode == 0 else None


@contextmanager
def committed_logs(data_dir: Path):
    """A folder holding the recorded logs of ``data_dir`` *as committed* (``git show
    HEAD:...``), with a one-line note saying so, for the duration of the block.

    ``make data`` rewrites data/ before ``make verify`` runs; comparing with those
    logs would compare the recomputation with itself.  A log git does not track (the
    quick data, a new experiment) is taken from the working copy, and the note says
    how many."""
    data_dir = Path(data_dir)
    head = _git(data_dir, "rev-parse", "--short", "HEAD") if data_dir.is_dir() else None
    tracked = set()
    if head is not None:
        listed = _git(data_dir, "ls-tree", "--name-only", "HEAD", "./") or b""
        tracked = {Path(n).name for n in listed.decode().splitlines() if n.endswith(".mcap")}
    names = sorted(tracked | {p.name for p in data_dir.glob("*.mcap")})
    with tempfile.TemporaryDirectory(prefix="verify-recorded-") as tmp:
        changed, disk = [], 0
        for name in names:
            blob = _git(data_dir, "show", f"HEAD:./{name}") if name in tracked else None
            if blob is None:
                (Path(tmp) / name).symlink_to((data_dir / name).resolve())
                disk += 1
                continue
            (Path(tmp) / name).write_bytes(blob)
            here = data_dir / name
            if not here.exists() or here.read_bytes() != blob:
                changed.append(name)
        if head is None or not tracked:
            note = f"recorded logs: {data_dir} as on disk (not tracked by git)"
        else:
            note = (f"recorded logs: as committed at HEAD {head.decode().strip()} (git), not "
                    f"the working copy of {data_dir.name}/ that make data may have rewritten")
            note += f"; {len(changed)} working-copy logs differ from them" if changed else ""
            note += f"; {disk} untracked logs read from disk" if disk else ""
        yield Path(tmp), note


def verify(names, *, quick: bool = False, sample: int = 1, seed: int = 0,
           progress: Optional[bool] = None, recorded: Optional[Path] = None,
           jobs: int = 1) -> list[Row]:
    """Check the recorded logs of the experiments ``names``; one :class:`Row` per log, in
    the order of ``names``.  ``recorded``: the folder of the recorded logs (default:
    the committed ones, :func:`committed_logs`); ``progress``: a bar over the
    experiments on stderr (default: on a terminal); ``jobs``: experiments checked at
    once, each in its own process (the rows do not depend on it: each experiment's
    sample is seeded by its name)."""
    from . import data_dir
    if recorded is None:
        with committed_logs(data_dir(quick)) as (folder, _):
            return verify(names, quick=quick, sample=sample, seed=seed, progress=progress,
                          recorded=folder, jobs=jobs)
    import sys
    from tqdm import tqdm
    from . import critical_first
    bar = tqdm(total=len(names), unit="experiment", desc="verify",
               disable=(not sys.stderr.isatty()) if progress is None else not progress)
    args = [(name, quick, sample, seed, str(recorded)) for name in names]
    found = {}
    if jobs == 1:
        for a in args:
            bar.set_postfix_str(a[0])
            found[a[0]] = _check(a)
            bar.update()
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed
        order = {n: k for k, n in enumerate(critical_first(list(names)))}  # longest first
        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(_check, a): a[0] for a in sorted(args, key=lambda a: order[a[0]])}
            for fut in as_completed(futures):
                found[futures[fut]] = fut.result()
                bar.update()
    bar.close()
    return [row for name in names for row in found[name]]


def _check(args) -> list[Row]:
    """The rows of one experiment (module-level: a worker process runs it)."""
    name, quick, sample, seed, recorded = args
    from . import EXPERIMENTS
    exp = EXPERIMENTS[name]
    config = exp.pick(quick)
    rng = np.random.default_rng([seed, sum(map(ord, name))])
    check = exp.verify or recompute_all
    return [replace(r, log=f"{name}: {r.log}") for r in
            check(exp, config, Path(recorded), sample, rng)]


def rules_text() -> str:
    """How ``make verify`` compares a recomputation with the committed logs (for the
    report)."""
    from .optimal import TAIL
    return ("`make verify` recomputes the logs and compares them with the logs *as "
            "committed to git* (`git show HEAD:data/...`), not with the working copy that "
            "`make data` may just have rewritten. Every operation whose result could depend "
            "on the CPU goes through fixed-order code (`replication/engine/portable.py`: "
            "`exp`, `log`, `arctan` and sums written out in IEEE arithmetic; "
            "`replication/engine/lbfgs.py`: L-BFGS with those sums instead of scipy's, "
            "whose inner products come from BLAS), so the same command gives the same "
            "bytes on every x86-64 CPU; this was checked with numpy's AVX2 / AVX-512 paths "
            "disabled, OpenBLAS's Prescott kernels and numba's generic CPU. Rules: bytes "
            "must be equal where the numerics use only `+ - * /` and `sqrt`; where they "
            f"call the C library's `pow` (compiled hooks), labels equal and numbers within "
            f"a relative {RTOL:g}. The iterative optima of figures 11 and 12 can stop at "
            "their iteration limit before their stopping test (a gradient of 1e-9) is "
            "met (the sparse one does), so a last-bit change of their input can move them by more "
            f"than rounding: there each optimum's own cost must agree within `J_tail`, "
            f"the decrease its solver still made over its last {TAIL} iterations (the "
            "accuracy its stopping point fixes); its controlled shares (counts of "
            "|u_i| > 1e-8) within the larger of `controlled_near`, the largest share over "
            "steps of agents with |u_i| within 0.1 % of 1e-8 (the entries a perturbation "
            f"below 0.1 % can flip), and {SHARE_ATOL:g} absolute (a chosen bound: where "
            "the sparse solver stops at its iteration limit its zero pattern is not "
            "fixed; one ulp in its start moved one |u_i| of 4000 across 1e-8, "
            "controlled_active by 0.0056); `controlled_margin` records how far the "
            "nearest |u_i| sits from 1e-8 (the quadratic optimum's controls pass through "
            "1e-8 on their way to 0 at T, so some sit within 1e-4 of it). The other "
            "numbers of the optima (their controls, u2, V(T)) are not fixed by the stopping point and are not "
            f"compared; receding-horizon rows within a relative {RTOL:g}.")


def format_table(rows, note: str = "") -> str:
    """The table of ``rows`` and the summary line, which ends with ``note`` (where the
    recorded logs came from)."""
    head = ("log", "check", "result", "detail")
    body = [(r.log, r.check, r.result, r.detail) for r in rows]
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h)
              for i, h in enumerate(head)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(line, widths)).rstrip()
             for line in [head] + body]
    bad = sum(not r.ok for r in rows)
    summary = (f"{len(rows)} logs checked, {bad} not verified" if bad else
               f"{len(rows)} logs checked, all verified (numbers within relative {RTOL:g} "
               f"where bytes may differ)")
    lines.append(f"{summary}; {note}" if note else summary)
    return "\n".join(lines)
