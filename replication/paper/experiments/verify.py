"""``verify``: recompute a seeded sample of every recorded log and compare with data/.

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
  one seeded panel, and compare those rows value by value, bit for bit.

A log recorded with other inputs (config, numerics version or runner code,
see ``_common.config_hash``) is reported ``stale``: compare after ``make data``.
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Optional

import numpy as np
import pandas as pd

from ...engine import logs
from ._common import config_hash, describe, recorded_hash

#: numbers agree within this fraction of the largest magnitude of their array/column
RTOL = 1e-9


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
    """(bit-identical, relative max difference) of two float arrays of one shape."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.tobytes() == b.tobytes():
        return True, 0.0
    if not np.array_equal(np.isnan(a), np.isnan(b)) or not np.array_equal(
            np.isinf(a) * np.sign(a), np.isinf(b) * np.sign(b)):
        return False, np.inf
    ok = np.isfinite(a)
    if not ok.any():
        return False, 0.0
    scale = max(float(np.max(np.abs(b[ok]))), np.finfo(float).tiny)
    return False, float(np.max(np.abs(a[ok] - b[ok]))) / scale


def _verdict(identical, labels_ok, rel, libm, what):
    if identical:
        return "identical", ""
    if not labels_ok:
        return "MISMATCH", f"labels differ ({what})"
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

def recompute_all(exp, config, data_dir: Path, sample: int, rng) -> list[Row]:
    """Generic check: run the whole experiment into a scratch folder, compare every log."""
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
            check, result, detail = compare_files(p, Path(tmp) / p.name, libm)
            out.append(Row(p.name, check, result, detail))
    return out


def regions_sample(exp, config, data_dir: Path, sample: int, rng) -> list[Row]:
    """Sampled check of a region experiment (see the module docstring)."""
    from . import regions
    from ...engine.sweep import run_points

    libm = libm_reason(config)
    panels = config.panels()
    pick = int(rng.integers(len(panels)))
    out, picked = [], None
    for n, (form, R, spec) in enumerate(panels):
        path = regions.panel_path(config, data_dir, form, R)
        bad = _recorded(path, config)
        if bad is not None:
            out.append(bad)
            continue
        frame = logs.load_sweep(str(path))
        pts = [spec.points[i] for i in sorted(rng.choice(len(spec.points),
                                                         min(sample, len(spec.points)),
                                                         replace=False))]
        new = pd.DataFrame(run_points(spec, pts))
        if "exact" in frame.columns:
            new["exact"] = regions._exact_two_agent(spec, new)
        old = frame.set_index(["ix", "iv"]).loc[pts].reset_index()
        result, detail = compare_frames(old, new, libm)
        out.append(Row(path.name, f"{len(new)} of {len(frame)} rows", result, detail))
        if n == pick:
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

def verify(names, *, quick: bool = False, sample: int = 1, seed: int = 0,
           progress: Optional[bool] = None) -> list[Row]:
    """Check the recorded logs of the experiments ``names``; one :class:`Row` per log.
    ``progress``: a bar over the experiments on stderr (default: on a terminal)."""
    import sys
    from tqdm import tqdm
    from . import EXPERIMENTS, data_dir
    rows = []
    bar = tqdm(names, unit="experiment", desc="verify",
               disable=(not sys.stderr.isatty()) if progress is None else not progress)
    for name in bar:
        bar.set_postfix_str(name)
        exp = EXPERIMENTS[name]
        config = exp.pick(quick)
        rng = np.random.default_rng([seed, sum(map(ord, name))])
        check = exp.verify or recompute_all
        rows += [replace(r, log=f"{name}: {r.log}") for r in
                 check(exp, config, data_dir(quick), sample, rng)]
    return rows


def format_table(rows) -> str:
    head = ("log", "check", "result", "detail")
    body = [(r.log, r.check, r.result, r.detail) for r in rows]
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h)
              for i, h in enumerate(head)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(line, widths)).rstrip()
             for line in [head] + body]
    bad = sum(not r.ok for r in rows)
    lines.append(f"{len(rows)} logs checked, {bad} not verified" if bad else
                 f"{len(rows)} logs checked, all verified (numbers within relative {RTOL:g} "
                 f"where bytes may differ)")
    return "\n".join(lines)
