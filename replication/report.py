"""The replication report, ``REPLICATION.md``, written by code from the recorded data.

``write(quick)`` loads every recorded log (never simulates), runs the checks of
:mod:`replication.checks`, and writes the markdown to
``paths.report_path(quick)``; for the paper settings it also refreshes the
status block of ``README.md`` (between ``<!-- status:start -->`` and
``<!-- status:end -->``).  Nothing in the output depends on the clock or on
where the repository lives: paths are repository-relative and every number is
printed with a fixed number of significant digits, so the same data give the
same file byte for byte.
"""
from __future__ import annotations

import ast
import inspect
import math
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd

from . import checks as Ck, paths, sweep, theory
from . import experiments as E
from .experiments import _common, leader as _leader, local as _local, perturbed as _perturbed
from .experiments import regions as _regions

START, END = "<!-- status:start -->", "<!-- status:end -->"
SIG = 4  # significant digits of every number in the report

FIGURES = {
    1: {"label": "fig:1", "experiment": "leader",
        "caption": "Leader-based feedback control, 100 agents, trajectories for four leader "
                   "weights q: as the strength of the leader is increased, convergent behaviour "
                   "is improved."},
    2: {"label": "fig:12", "experiment": "leader",
        "caption": "Leader-based feedback control: evolution of X(t) and V(t) for the "
                   "simulations of figure 1."},
    3: {"label": "fig:2", "experiment": "perturbed",
        "caption": "Total feedback under structured perturbations (beta = 10, eps = 1e-5), "
                   "trajectories for four alpha: the stronger the correct-information term, "
                   "the faster consensus is achieved."},
    4: {"label": "fig:22", "experiment": "perturbed",
        "caption": "Total feedback under structured perturbations: X(t) and V(t) for the "
                   "simulations of figure 3."},
    5: {"label": "fig:3", "experiment": "local",
        "caption": "Local feedback control, N = 40, different radii R: by increasing R the "
                   "system transits from uncontrolled behaviour, to partial flocking, up to "
                   "total, fast flocking."},
    6: {"label": "fig:4", "experiment": "regions2",
        "caption": "Local feedback control: empirical consensus regions and theoretical "
                   "estimates for two-agent systems (the estimate is sharp)."},
    7: {"label": "fig:5", "experiment": "regions20",
        "caption": "Local feedback control: empirical consensus regions and theoretical "
                   "estimates for N = 20 agents and different radii R (the estimate is "
                   "conservative and grows with R)."},
    8: {"label": "fig:6", "experiment": "regions20",
        "caption": "Local feedback control: empirical contour lines of 80 % consensus "
                   "probability for different radii (they move away from the origin as R "
                   "grows)."},
}

CLAIMS = [
    ("leader_consensus", "Leader feedback gives consensus for every 0 < q <= 1",
     "section 6: \"for 0 < q <= 1, the system will converge to consensus independently of "
     "the initial configuration\"", (1, 2)),
    ("leader_slower", "The weaker the leader, the longer consensus takes",
     "section 6: \"the weaker the influence of the leader, the longer the flock takes to reach "
     "consensus\"", (1, 2)),
    ("alpha_faster", "Larger alpha (correct-information gain) gives faster consensus",
     "section 6 / caption fig:2: \"the stronger the correct information term is, the faster "
     "consensus is achieved\"", (3, 4)),
    ("R_transition", "Growing R: uncontrolled -> partial flocking -> total flocking",
     "caption fig:3", (5,)),
    ("two_agent_sharp", "The two-agent estimate is sharp",
     "section 6: \"for R > 0, the consensus region predicted by the theorem coincides with the "
     "numerically observed ones\"", (6,)),
    ("N20_conservative", "The N = 20 estimate is conservative and grows with R",
     "section 6: \"the consensus region estimate is conservative ... the theoretical consensus "
     "region increases gradually as R grows\"", (7,)),
    ("contour_outward", "The 80 % contour moves away from the origin as R grows",
     "section 6: \"contour lines showing the 80% probability of consensus for different radii "
     "locate farther from the origin as R increases\"", (8,)),
]


# =========================================================================== formatting

def fmt(x, sig: int = SIG) -> str:
    """A number with ``sig`` significant digits; bools as yes/no; nan as n/a."""
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x == 0:
        return "0"
    return f"{x:.{sig}g}"


def pct(x) -> str:
    x = float(x)
    return "n/a" if math.isnan(x) else f"{100 * x:.2f} %"


def table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(out)


def measured_table(measured: dict) -> str:
    """``name[tag]`` keys as a table (rows: tags, columns: names); other keys listed below."""
    names, tags, cells, plain = [], [], {}, []
    for k, v in measured.items():
        m = re.fullmatch(r"(.+?)\[(.+)\]", k)
        if not m:
            plain.append((k, v))
            continue
        n, t = m.groups()
        if n not in names:
            names.append(n)
        if t not in tags:
            tags.append(t)
        cells[(t, n)] = v
    parts = []
    if tags:
        parts.append(table(["run / panel"] + [f"`{n}`" for n in names],
                           [[t] + [fmt(cells[(t, n)]) if (t, n) in cells else "" for n in names]
                            for t in tags]))
    if plain:
        parts.append("; ".join(f"`{k}` = {fmt(v)}" for k, v in plain))
    return "\n\n".join(parts)


def status_text(s: str) -> str:
    return {"reproduced": "**reproduced**", "partial": "**partial**",
            "not reproduced": "**NOT reproduced**"}[s]


def verdict_block(title: str, v: Ck.Verdict, name: str = "") -> str:
    tag = f" (`{name}`)" if name else ""
    out = [f"*{title}*{tag}: {status_text(v.status)}. Rule: {v.check}."]
    if v.note:
        out.append(f"Note: {v.note}.")
    out.append("")
    out.append(measured_table(v.measured))
    return "\n".join(out)


def _rel(path: Path) -> str:
    """Repository-relative path with forward slashes."""
    return Path(os.path.relpath(Path(path), paths.root())).as_posix()


def _link(path: Path, report: Path) -> str:
    """Markdown link to ``path`` from the report's folder, shown repository-relative."""
    target = Path(os.path.relpath(Path(path), Path(report).parent)).as_posix()
    return f"[`{_rel(path)}`]({target})"


def _choices(module) -> str:
    """The "Choices the paper leaves open" part of an experiment module docstring."""
    doc = inspect.getdoc(module) or ""
    i = doc.find("Choices")
    return doc[i:] if i >= 0 else doc


def _assigned_doc(module, name: str) -> str:
    """The string literal right after ``name = ...`` at module level (attribute docstring)."""
    tree = ast.parse(inspect.getsource(module))
    body = tree.body
    for a, b in zip(body, body[1:]):
        if isinstance(a, ast.Assign) and any(getattr(t, "id", None) == name for t in a.targets):
            if isinstance(b, ast.Expr) and isinstance(getattr(b, "value", None), ast.Constant) \
                    and isinstance(b.value.value, str):
                return inspect.cleandoc(b.value.value)
    return ""


def _quote(text: str) -> str:
    return "\n".join("> " + line if line else ">" for line in text.strip().splitlines())


# =========================================================================== collecting

def _with_inside(data) -> dict:
    """(form, R) -> the panel's grid runs together with its runs placed inside the
    theoretical region (``data["inside"]``, see experiments.regions.RegionConfig)."""
    inside = data.get("inside")
    out = {}
    for key, frame in data.items():
        if not isinstance(key, tuple):
            continue
        extra = None
        if inside is not None and len(inside):
            extra = inside[(inside.form == key[0]) & (inside.R == float(key[1]))]
        out[key] = frame if extra is None or not len(extra) else pd.concat(
            [frame, extra[frame.columns]], ignore_index=True)
    return out


def collect(quick: bool = False) -> dict:
    """Load the recorded data of every experiment and run every check."""
    cfg = {n: E.EXPERIMENTS[n].pick(quick) for n in E.EXPERIMENTS}
    data = {n: E.load(n, quick=quick) for n in E.EXPERIMENTS}
    ddir = E.data_dir(quick)
    files = {n: E.EXPERIMENTS[n].module.paths(cfg[n], ddir) for n in E.EXPERIMENTS}
    V = {}

    lead = data["leader"]
    qs = {lab: c.q for lab, c in cfg["leader"].runs}
    V["leader_consensus"] = Ck.all_reach_consensus(lead)
    V["leader_slower"] = Ck.faster_with(lead, qs, "q")
    V["leader_rate"] = Ck.proven_rate_respected(lead, qs, "q", gain=2.0)

    pert = data["perturbed"]
    pctl = dict(cfg["perturbed"].runs)
    V["perturbed_consensus"] = Ck.all_reach_consensus(pert)
    V["alpha_faster"] = Ck.faster_with(pert, {k: c.alpha for k, c in pctl.items()}, "alpha")
    V["perturbed_rate"] = Ck.perturbed_rates(pert, pctl)

    V["R_transition"] = Ck.local_transition(data["local"],
                                            {k: c.R for k, c in cfg["local"].runs})

    two, many = cfg["regions2"], cfg["regions20"]
    r2 = data["regions2"]
    b2 = lambda X0, R: theory.two_agent_v0_max_worst(X0, R=R, gamma=two.gamma)  # noqa: E731
    V["two_inside"] = Ck.inside_share(_with_inside(r2), b2, use_exact=True)
    V["two_sharp"] = Ck.sharpness(r2, b2)
    V["two_exact"] = Ck.exact_agreement(r2)

    r20 = data["regions20"]
    bN = lambda X0, R: theory.local_v0_max(X0, many.N, R, many.gamma)  # noqa: E731
    kink = lambda R: (R * R / (2 * many.N),)  # noqa: E731  sqrt(2 N X0) = R
    forms = list(many.forms)
    for form in forms:
        sub = {k: f for k, f in _with_inside(r20).items() if k[0] == form}
        V[f"N20_inside_{form}"] = Ck.inside_share(sub, bN)
        V[f"N20_conservative_{form}"] = Ck.conservative(r20, bN, form, kink=kink)
        V[f"contour_{form}"] = Ck.contour_outward(r20, form)
    V["N20_theory_grows"] = Ck.theory_grows(many.radii, bN, min(many.X0_max), kink)
    V["validation"] = Ck.validation({"regions2": r2["validation"], "regions20": r20["validation"]})

    primary = "mean" if "mean" in forms else forms[0]
    leader_min = {float(qs[k]): Ck.decay_rate(lead[k], Ck.THRESHOLDS["rate_floor"])["min_local"]
                  for k in qs}
    ell = max(v for k, v in V["perturbed_rate"].measured.items() if k.startswith("ell_max["))
    phi = max(v for k, v in V["perturbed_rate"].measured.items() if k.startswith("abs_phi_max["))
    err = Ck.errata(leader_min_rate=leader_min, perturbation_ell=ell, perturbation_phi=phi,
                    beta=float(next(iter(pctl.values())).beta))

    parts = {
        "leader_consensus": ["leader_consensus"],
        "leader_slower": ["leader_slower"],
        "alpha_faster": ["alpha_faster"],
        "R_transition": ["R_transition"],
        "two_agent_sharp": ["two_inside", "two_sharp", "two_exact"],
        "N20_conservative": [f"N20_conservative_{primary}", "N20_theory_grows"],
        "contour_outward": [f"contour_{primary}"],
    }
    fig_parts = {
        1: ["leader_consensus", "leader_slower"],
        2: ["leader_consensus", "leader_slower", "leader_rate"],
        3: ["perturbed_consensus", "alpha_faster"],
        4: ["perturbed_consensus", "alpha_faster", "perturbed_rate"],
        5: ["R_transition"],
        6: parts["two_agent_sharp"],
        7: parts["N20_conservative"],
        8: parts["contour_outward"],
    }
    return {"quick": quick, "cfg": cfg, "data": data, "files": files, "verdicts": V,
            "errata": err, "primary": primary, "forms": forms,
            "claim_parts": parts, "figure_parts": fig_parts,
            "claim_status": {k: Ck.combine(*(V[n] for n in v)) for k, v in parts.items()},
            "figure_status": {k: Ck.combine(*(V[n] for n in v)) for k, v in fig_parts.items()}}


# =========================================================================== key numbers

def _series(measured: dict, name: str) -> list[tuple[str, float]]:
    out = []
    for k, v in measured.items():
        m = re.fullmatch(re.escape(name) + r"\[(.+)\]", k)
        if m:
            out.append((m.group(1), v))
    return out


def _join(pairs, unit: str = "") -> str:
    return ", ".join(f"{fmt(v)}{unit} ({t})" for t, v in pairs)


def key_numbers(res: dict) -> dict:
    V = res["verdicts"]
    p = res["primary"]
    out = {}
    tl = _series(V["leader_slower"].measured, "t_consensus")
    out[1] = "t(V <= 1e-5) = " + _join(tl)
    fits = _series(V["leader_rate"].measured, "rate_min_local")
    out[2] = "min rate of V = " + ", ".join(
        f"{fmt(v)} >= 2q = {fmt(V['leader_rate'].measured[f'rate_proven[{t}]'])}" for t, v in fits)
    out[3] = "t(V <= 1e-5) = " + _join(_series(V["alpha_faster"].measured, "t_consensus"))
    rates = _series(V["perturbed_rate"].measured, "rate_min_local")
    out[4] = "min rate of V = " + ", ".join(
        f"{fmt(v)} vs 2 alpha = {fmt(V['perturbed_rate'].measured[f'rate_total_feedback[{t}]'])}"
        for t, v in rates)
    fl = _series(V["R_transition"].measured, "flocks")
    vt = dict(_series(V["R_transition"].measured, "V_T"))
    out[5] = "flocks at T / V(T): " + ", ".join(f"{t}: {fmt(n)} / {fmt(vt[t])}" for t, n in fl)
    m2 = V["two_inside"].measured
    out[6] = (f"inside the bound {pct(m2['inside_share'])} of {fmt(m2['inside_runs'])} runs reach "
              f"consensus; sharp columns {fmt(V['two_sharp'].measured['sharp_columns'])}/"
              f"{fmt(V['two_sharp'].measured['columns'])}; agreement with exact criterion "
              f"{pct(V['two_exact'].measured['agreement'])}")
    r100 = [v for _, v in _series(V[f"N20_conservative_{p}"].measured, "ratio_100")]
    out[7] = (f"{p} form: area(p = 1) / area(theory) = {fmt(min(r100)) if r100 else 'n/a'} to "
              f"{fmt(max(r100)) if r100 else 'n/a'}; theory area over R: " + ", ".join(
                  fmt(v) for _, v in _series(V["N20_theory_grows"].measured, "area_theory")))
    c = V[f"contour_{p}"].measured
    out[8] = (f"{p} form: {fmt(c['conclusive_increases'])}/{fmt(c['pairs'])} consecutive R pairs "
              "with a larger 80 % area; areas " + ", ".join(
                  f"{fmt(v)} ({t.split(',')[1]})" for t, v in _series(c, "area_80")))
    return out


# =========================================================================== rendering

def _files_line(res, names, report: Path) -> str:
    fs = [f for n in names for f in res["files"][n]]
    return ", ".join(_link(f, report) for f in fs)


def _figure_paths(n: int, quick: bool, report: Path) -> str:
    d = paths.figures_dir(quick)
    return f"{_link(d / f'figure{n}.png', report)} ({_link(d / f'figure{n}.pdf', report)})"


def _image(n: int, quick: bool, report: Path) -> str:
    target = Path(os.path.relpath(paths.figures_dir(quick) / f"figure{n}.png", report.parent))
    return f"![figure {n}]({target.as_posix()})"


def _traj_params(c) -> str:
    runs = ", ".join(f"`{lab}`: {_describe_control(ctl)}" for lab, ctl in c.runs)
    return (f"N = {c.N}, d = {c.d}, X0 = {fmt(c.X0)}, V0 = {fmt(c.V0)}, seed = {c.seed}, "
            f"dt = {fmt(c.dt)}, T = {fmt(c.t_end)}, a frame every {c.save_every} steps "
            f"({fmt(c.save_every * c.dt)} time units), kernel delta = "
            f"{fmt(c.kernel.delta)}; runs: {runs}")


def _describe_control(ctl) -> str:
    d = ctl.describe()
    name = d.pop("name")
    d.pop("delta_fn", None)
    return f"{name}(" + ", ".join(f"{k}={fmt(v) if not isinstance(v, str) else v}"
                                  for k, v in d.items()) + ")"


def _region_params(c) -> str:
    rows = []
    for k, R in enumerate(c.radii):
        rows.append([fmt(R), fmt(c.X0_max[k]), fmt(c.V0_max[k]), fmt(c.X0_max[k] / c.n_X),
                     fmt(c.V0_max[k] / c.n_V), str(c.seed + 1000 * k)])
    head = (f"N = {c.N}, forms: {', '.join(c.forms)}, grid {c.n_X} x {c.n_V} points, "
            f"{c.per_point} initial conditions per point, gamma = {fmt(c.gamma)}, dt = "
            f"{fmt(c.dt)}, T = {fmt(c.t_end)}, threshold V(T) <= {fmt(c.threshold)}, "
            f"{c.validation_points} validation point(s) per panel.")
    return head + "\n\n" + table(["R", "X0 max", "V0 max", "dX", "dV", "panel seed"], rows)


def _reasons(res) -> str:
    rows = []
    for name in ("regions2", "regions20"):
        for key in sorted((k for k in res["data"][name] if isinstance(k, tuple)),
                          key=lambda k: (k[0], float(k[1]))):
            f = res["data"][name][key]
            cnt = f.reason.value_counts()
            rows.append([name, key[0], fmt(float(key[1])), str(len(f))]
                        + [str(int(cnt.get(r, 0))) for r in
                           ("diameter", "monotone", "certified", "separated", "horizon")]
                        + [pct(f.consensus.mean()) if len(f) else "n/a"])
    return table(["experiment", "form", "R", "runs", "diameter", "monotone", "certified",
                  "separated", "horizon", "consensus"], rows)


def _data_table(res, report: Path) -> str:
    rows = []
    for n in E.EXPERIMENTS:
        want = _common.config_hash(res["cfg"][n])
        for f in res["files"][n]:
            got = _common.recorded_hash(f)
            rows.append([_link(f, report), n, f"`{got}`",
                         "yes" if got == want else f"no (current config: `{want}`)"])
    return table(["file", "experiment", "config hash", "matches the current config"], rows)


def _errata_section(res) -> str:
    rows = []
    for i, e in enumerate(res["errata"], 1):
        ev = "; ".join(f"{k} = {fmt(v)}" for k, v in e.evidence.items()) or "notation only"
        rows.append([str(i), e.where, e.paper, e.corrected, ev,
                     "<br>".join(f"`{t}`" for t in e.tests),
                     "yes" if e.confirmed else "**no**"])
    return table(["#", "where", "paper", "corrected", "numeric evidence", "pinned by",
                  "confirmed"], rows)


def _horizon_evidence(res) -> str:
    m = res["verdicts"]["two_inside"].measured
    parts = []
    for t, n in _series(m, "inside_failures"):
        parts.append(f"{t}: {fmt(n)} of {fmt(m[f'inside_runs[{t}]'])} runs inside the region "
                     f"missed the threshold, all undecided until T "
                     f"({fmt(m[f'inside_failures_horizon[{t}]'])} predicted convergent by the "
                     f"exact criterion), V0 / bound <= {fmt(m[f'fail_max_V0_over_bound[{t}]'])}, "
                     f"V(T) <= {fmt(m[f'fail_max_V_T_over_threshold[{t}]'])} x 1e-5")
    return "; ".join(parts) if parts else "none"


def render(res: dict) -> str:
    quick = res["quick"]
    report = paths.report_path(quick)
    cfg, V = res["cfg"], res["verdicts"]
    keys = key_numbers(res)
    L = []
    add = L.append

    add("# Replication report: (Un)conditional consensus emergence under feedback controls")
    add("")
    add("Bongini, Fornasier, Kalise. This file is generated by `replication/report.py` from the "
        "recorded data (never edited by hand): `python -m replication figures"
        + (" --quick" if quick else "") + "` re-renders the figures and rewrites it; the same "
        "data give the same file. Every verdict below is computed by `replication/checks.py`, "
        "whose thresholds are listed in the methods section with their reasons.")
    if quick:
        add("")
        add("**Quick preset**: small N, grids and horizons (tests only); the verdicts below "
            "are not about the paper's settings.")
    add("")
    add("## Summary")
    add("")
    add(table(["figure", "paper label", "claim", "status", "key number"],
              [[str(n), f"`{FIGURES[n]['label']}`", _fig_claim(n),
                status_text(res["figure_status"][n]), keys[n]] for n in FIGURES]))
    add("")
    add("### Claims of sections 4-6")
    add("")
    rows = []
    for key, claim, wording, figs in CLAIMS:
        rows.append([claim, wording, ", ".join(str(f) for f in figs),
                     status_text(res["claim_status"][key]),
                     "; ".join(f"`{n}`: {V[n].status}" for n in res["claim_parts"][key])])
    add(table(["claim", "paper", "figures", "status", "checks (see the figure sections)"], rows))
    add("")
    add("A figure or claim is reproduced when all its checks are, not reproduced when none is, "
        "partial otherwise.")
    add("")

    # ---------------------------------------------------------------- methods
    add("## Methods")
    add("")
    add("**Model.** Controlled Cucker-Smale system, eq. `cuckersmale`: dx_i/dt = v_i, "
        "dv_i/dt = (1/N) sum_j a(r_ij) (v_j - v_i) + u_i, with a(r) = (1 + r^2)^-delta, "
        "delta = 1, d = 2 (section 6). X and V are the position and velocity spreads "
        "(1/(2N^2)) sum_ij |x_i - x_j|^2 of section 2; X0 = X(0), V0 = V(0).")
    add("")
    add("**Controls** (`replication/controls.py`): leader u_i = -gamma (v_i - ((1 - q) v_i + "
        "q v_1)) (section 6, gamma = 1); perturbed u_i = -alpha (v_i - vbar) - beta Delta_i, "
        "Delta_i = (1/eta_i) sum_j omega_ij (v_j - vbar), omega_ij = (1 + r_ij^2)^-eps, "
        "eta_i = (1/N) sum_j omega_ij (section 6); local feedback of radius R: the true local "
        "mean over the ball (eq. `truncated_perturbation`, form `mean`, used by the paper's "
        "figures) and the symmetrised control (1/eta_R) sum_j chi_[0,R](r_ij)(v_j - v_i), "
        "eta_R = max_i #Lambda_R(i) (eq. `cuckersmale_R`, form `symmetric`, covered by "
        "Theorem HaHaKimExtended).")
    add("")
    add("**Initial conditions.** Positions and velocities uniform in [-1, 1]^(2N), rescaled to "
        "the prescribed (X0, V0) (section 6). Trajectory experiments draw one initial "
        "condition from the experiment seed and run every control from it; region sweeps draw "
        "the runs of grid point (i, j) from `SeedSequence(panel seed, spawn_key=(i, j))`, "
        "independent of chunking, worker count and order.")
    add("")
    dts = sorted({float(c.dt) for c in cfg.values()})
    add(f"**Integrator.** Classical RK4 with a fixed step dt = {', '.join(fmt(d) for d in dts)} "
        "(compiled with numba; the numpy reference right-hand side is the specification, "
        "`tests/test_fast.py`). RK4 order and the proven bounds along the integrated flow are "
        "tested in `tests/test_engine.py`.")
    add("")
    many = cfg["regions20"]
    ct = [s * many.dt for s in sweep._check_times(many.dt, many.t_end)]
    add(f"**Labels.** A run reaches consensus when V(T) <= {fmt(many.threshold)} (section 6). "
        f"Region sweeps integrate to T = {fmt(many.t_end)} but stop a run early when a theorem "
        "already fixes its label at T (`replication/labels.py`; the system is autonomous, so a "
        "sufficient condition applied to the current state is a proof about the rest of the "
        f"run). Early decisions are tried at t = {', '.join(fmt(t) for t in ct)}:")
    add("")
    add("* `diameter`: the velocity diameter D never grows when every dv_i/dt is a non-negative "
        "combination of v_j - v_i (all controls here but the perturbed one) and V <= D^2/2, so "
        "D^2/2 <= 1e-5 fixes consensus.")
    add("* `monotone`: V is non-increasing for the uncontrolled, total, leader and symmetrised "
        "local controls (Lemma bigv_growth, eq. maintrick), so V(t) <= 1e-5 fixes consensus "
        "(not used for the true local mean, which can increase V).")
    add("* `certified`: Theorem HaHaKimExtended (Theorem hhk for R = 0) from the current "
        "state: if sqrt V <= int_{sqrt X}^{s} (a + gamma chi)(sqrt(2N) r) dr then X stays "
        "below s^2 and V(T) <= V exp(-2 kappa (T - t)); certified when that bound is <= 1e-5. "
        "For the true local mean it is only used while the whole flock fits in the ball "
        "(sqrt(2N) s <= R), where that control is total feedback.")
    add("* `separated`: two groups split by a gap g > R along a direction, the slowest of the "
        "front group ahead of the fastest of the rear one by c > 0 with c^2 >= 4 D_e "
        "int_g^inf a: the gap never closes and V stays above |A||B|/N^2 c_+^2 > 1e-5, so no "
        "consensus.")
    add("* `horizon`: otherwise the run is integrated to T and labelled by V(T).")
    add("")
    add("Decisions per rule and panel:")
    add("")
    add(_reasons(res))
    add("")
    add(verdict_block("Validation of the early decisions", V["validation"], "validation"))
    add("")
    add("**Thresholds of the checks** (`replication.checks.THRESHOLDS`; the reason for each "
        "value is a comment in the source):")
    add("")
    add(table(["name", "value"], [[f"`{k}`", fmt(v)] for k, v in Ck.THRESHOLDS.items()]))
    add("")

    # ---------------------------------------------------------------- figures
    add("## Figures")
    add("")
    for n in FIGURES:
        add(_figure_section(n, res, report))
        add("")

    # ---------------------------------------------------------------- claims detail
    add("## Theory versus simulation")
    add("")
    add("**Decay rates.** Leader: the proven bound is V(t) <= V0 exp(-2 q t) (section 4 with "
        "the section 6 convention, gamma = 1). It holds from every state, so every interval "
        "between two saved frames must decay at least at rate 2q; `rate_min_local` is the "
        "smallest such rate, `rate_fit` the least-squares rate of log V (frames with V >= "
        f"{fmt(Ck.THRESHOLDS['rate_floor'])}).")
    add("")
    add(verdict_block("Leader rate", V["leader_rate"], "leader_rate"))
    add("")
    add("Perturbed feedback: the weights omega_ij / eta_i are not symmetric, so the section 4 "
        "theorems do not apply verbatim; the expectation is total feedback with gain alpha "
        "(rate 2 alpha). `ell_max` is the largest |Delta_i| / |v_i^perp| over the saved frames "
        "and agents (the last theorem of section 3 needs ell < alpha / beta), `norm_ratio_max` "
        "the same over all agents at once, `phi_max` the largest -sum <Delta_i, v_i^perp> / sum "
        "|v_i^perp|^2 of eq. smallerror with the section 6 sign (negative: the perturbation "
        "helps), and `rate_theorem_with_measured_phi` = 2 (alpha - beta max(phi_max, 0)).")
    add("")
    add(verdict_block("Perturbed rate", V["perturbed_rate"], "perturbed_rate"))
    add("")
    add("**Share of runs inside the theoretical region that reach consensus.** Two agents "
        "(theory: the exact worst-direction bound `theory.two_agent_v0_max_worst`, equal to "
        "Theorem HaHaKimExtended for N = 2, where both local controls coincide):")
    add("")
    add(verdict_block("N = 2", V["two_inside"], "two_inside"))
    add("")
    for form in res["forms"]:
        cover = ("covered by Theorem HaHaKimExtended" if form == "symmetric"
                 else "not covered by the theorem for N > 2, shown for comparison")
        add(verdict_block(f"N = {many.N}, form `{form}` ({cover}; bound `theory.local_v0_max`)",
                          V[f"N20_inside_{form}"], f"N20_inside_{form}"))
        add("")
    add("**Conservativeness** (figure 7): areas in (X0, V0) units inside each panel's grid; "
        "`ratio_100` = area of the cells with p = 1 over the theoretical area, `ratio_80` the "
        "same for p >= 0.8; `contained`: in every X0 column the first grid point with p < 1 "
        "is above the theoretical boundary.")
    add("")
    for form in res["forms"]:
        add(verdict_block(f"N = {many.N}, form `{form}`", V[f"N20_conservative_{form}"],
                          f"N20_conservative_{form}"))
        add("")
    add(verdict_block("Theoretical region grows with R", V["N20_theory_grows"],
                      "N20_theory_grows"))
    add("")

    # ---------------------------------------------------------------- errata
    add("## Errata and mismatches (numeric evidence)")
    add("")
    add("Each suspected erratum of `NOTES.md` with numbers computed by "
        "`replication.checks.errata` and the test that pins it. Proof typos (eqs. HaHaDecay, "
        "changevariable, distance_est) do not change the theorems' final conditions; the "
        "psi_{R,theta} integral and the \"not modified by R\" remark change the stated regions.")
    add("")
    add(_errata_section(res))
    add("")

    # ---------------------------------------------------------------- obstacles
    add(_obstacles(res, report))
    add("")
    add("## Recorded data")
    add("")
    add(_data_table(res, report))
    add("")
    return "\n".join(L)


def _fig_claim(n: int) -> str:
    return {1: "consensus for every q; weaker leader slower",
            2: "V decays; at least at the proven rate 2q",
            3: "larger alpha, faster consensus",
            4: "larger alpha, faster decay of V",
            5: "R = 0 uncontrolled -> partial -> total flocking",
            6: "two-agent estimate sharp",
            7: "N = 20 estimate conservative, grows with R",
            8: "80 % contour moves outward with R"}[n]


def _figure_section(n: int, res: dict, report: Path) -> str:
    quick = res["quick"]
    f = FIGURES[n]
    name = f["experiment"]
    cfg, V = res["cfg"], res["verdicts"]
    c = cfg[name]
    out = [f"### Figure {n} (`{f['label']}`): {status_text(res['figure_status'][n])}", ""]
    out.append(f"Paper caption (summary): {f['caption']}")
    out.append("")
    out.append(_image(n, quick, report))
    out.append("")
    out.append("What our figure shows (from the docstring of its script):")
    out.append("")
    out.append(_quote(_script_doc(n)))
    out.append("")
    out.append(f"Our figure: {_figure_paths(n, quick, report)}, drawn by "
               f"`replication/figures/figure{n}.py` from experiment `{name}` "
               f"(`replication/experiments/{_module_file(name)}`).")
    out.append("")
    out.append(f"Data: {_files_line(res, [name], report)}.")
    out.append("")
    mod = {"leader": _leader, "perturbed": _perturbed, "local": _local}.get(name)
    if mod is not None:
        out.append("Parameters: " + _traj_params(c) + ".")
        out.append("")
        out.append("Why these values (from the experiment's docstring):")
        out.append("")
        out.append(_quote(_choices(mod)))
    else:
        out.append("Parameters: " + _region_params(c))
        out.append("")
        out.append("Why these values (from the experiment's docstring):")
        out.append("")
        out.append(_quote(_assigned_doc(_regions, "TWO" if name == "regions2" else "MANY")))
    out.append("")
    if n == 1:
        out += [verdict_block("Consensus for every q", V["leader_consensus"],
                              "leader_consensus"), "",
                verdict_block("Weaker leader slower", V["leader_slower"], "leader_slower")]
    elif n == 2:
        out += ["X(t) and V(t) of the runs of figure 1 with the proven bound V0 exp(-2 q t).", "",
                verdict_block("Decay at least at the proven rate", V["leader_rate"],
                              "leader_rate"), "",
                "Consensus and ordering as in figure 1: "
                f"{status_text(V['leader_consensus'].status)}, "
                f"{status_text(V['leader_slower'].status)}."]
    elif n == 3:
        out += [verdict_block("Consensus for every alpha", V["perturbed_consensus"],
                              "perturbed_consensus"), "",
                verdict_block("Larger alpha faster", V["alpha_faster"], "alpha_faster")]
    elif n == 4:
        out += ["X(t) and V(t) of the runs of figure 3 beside the total-feedback rate 2 alpha.", "",
                verdict_block("Decay rate versus 2 alpha", V["perturbed_rate"],
                              "perturbed_rate"), "",
                "Consensus and ordering as in figure 3: "
                f"{status_text(V['perturbed_consensus'].status)}, "
                f"{status_text(V['alpha_faster'].status)}."]
    elif n == 5:
        out += ["`flocks`: connected components of r_ij(T) <= "
                f"{fmt(Ck.THRESHOLDS['cluster_cut'])}; `largest_flock_share`: agents in the "
                "largest flock / N; `max_V_within_flock`: largest velocity spread inside a "
                "flock (partial flocking: each flock aligned, flocks not).", "",
                verdict_block("Transition with R", V["R_transition"], "R_transition")]
    elif n == 6:
        out += ["Theory: `theory.two_agent_v0_max_worst` (the exact two-agent criterion in the "
                "worst direction, v_rel parallel to x_rel and separating; equal to Theorem "
                "HaHaKimExtended for N = 2). For N = 2 the true local mean and the symmetrised "
                "control coincide (`tests/test_engine.py::test_two_agents_mean_equals_symmetric`).",
                "", verdict_block("Inside the region", V["two_inside"], "two_inside"), "",
                verdict_block("Sharpness", V["two_sharp"], "two_sharp"), "",
                verdict_block("Agreement with the exact criterion", V["two_exact"], "two_exact")]
    elif n == 7:
        p = res["primary"]
        out += [f"Status from the `{p}` form (the paper's simulated controller) and the growth "
                "of the theoretical region; the other form is reported for comparison.", ""]
        for form in res["forms"]:
            out += [verdict_block(f"Conservative, form `{form}`", V[f"N20_conservative_{form}"],
                                  f"N20_conservative_{form}"), ""]
        out += [verdict_block("Theoretical region grows with R", V["N20_theory_grows"],
                              "N20_theory_grows"), ""]
        for form in res["forms"]:
            out += [verdict_block(f"Inside the theoretical region, form `{form}`",
                                  V[f"N20_inside_{form}"], f"N20_inside_{form}"), ""]
    elif n == 8:
        p = res["primary"]
        out += ["80 % contour per X0 column: walking up from (V0 = 0, p = 1), the V0 where the "
                "empirical probability first drops below 0.8 (linear interpolation between grid "
                "points); a column that never drops is censored at the panel's V0 max (its "
                "height is only a lower bound). `area_80` integrates the contour over the X0 "
                "range common to all panels; the pairwise comparison uses only the X0 where the "
                f"smaller-R contour is not censored. Status from the `{p}` form.", ""]
        for form in res["forms"]:
            out += [verdict_block(f"Contour moves outward, form `{form}`", V[f"contour_{form}"],
                                  f"contour_{form}"), ""]
    return "\n".join(out).rstrip()


def _script_doc(n: int) -> str:
    """Docstring of ``replication/figures/figureN.py`` (read, not imported)."""
    path = Path(__file__).resolve().parent / "figures" / f"figure{n}.py"
    try:
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))
    except (OSError, SyntaxError):
        doc = None
    return doc or f"(replication/figures/figure{n}.py has no docstring yet)"


def _module_file(name: str) -> str:
    return {"leader": "leader.py", "perturbed": "perturbed.py", "local": "local.py",
            "regions2": "regions.py", "regions20": "regions.py"}[name]


def _obstacles(res: dict, report: Path) -> str:
    cfg, V = res["cfg"], res["verdicts"]
    lead, pert, loc, two, many = (cfg[n] for n in ("leader", "perturbed", "local", "regions2",
                                                   "regions20"))
    L = ["## Obstacles and deviations", ""]
    L.append("**Parameters the paper does not give** (our value, and why; quoted from the "
             "experiment modules):")
    L.append("")
    rows = [
        ["leader q values", ", ".join(fmt(c.q) for _, c in lead.runs),
         "from a weak leader to the leader being the whole local average; 2q t must reach "
         "log(1e5) within T"],
        ["leader (X0, V0), seed, T", f"({fmt(lead.X0)}, {fmt(lead.V0)}), {lead.seed}, "
         f"{fmt(lead.t_end)}", "far outside the uncontrolled Ha-Ha-Kim region (N = 100, X0 = 1 "
         f"certifies only V0 <= {fmt(theory.hhk_v0_max(1.0, 100))}), so consensus is the "
         "control's work"],
        ["perturbed alpha values", ", ".join(fmt(c.alpha) for _, c in pert.runs),
         "rate about 2 alpha: slow to fast on one horizon"],
        ["perturbed N", str(pert.N), "not stated by the paper; "
         + ("as in the leader test" if pert.N == lead.N else f"the leader test has N = {lead.N}")],
        ["perturbed (X0, V0), seed, T", f"({fmt(pert.X0)}, {fmt(pert.V0)}), {pert.seed}, "
         f"{fmt(pert.t_end)}", "as in the leader test"],
        ["local R values", ", ".join(fmt(c.R) for _, c in loc.runs),
         "R = 0 uncontrolled; R = 10 covers the flock (diameter about 4.5) at all times, i.e. "
         "total feedback; the radii between show partial flocking"],
        ["local (X0, V0), seed, T", f"({fmt(loc.X0)}, {fmt(loc.V0)}), {loc.seed}, "
         f"{fmt(loc.t_end)}", "outside every certified region for R <= 2"],
        ["trajectory step and frames", f"dt = {fmt(lead.dt)}, a frame every "
         f"{fmt(lead.save_every * lead.dt)} time units", "as in the region maps"],
        ["two-agent radii and grids", "R = " + ", ".join(fmt(R) for R in two.radii) +
         f"; {two.n_X} x {two.n_V} points, X0 max " + ", ".join(fmt(x) for x in two.X0_max) +
         ", V0 max " + ", ".join(fmt(v) for v in two.V0_max),
         "reaches past the exact worst-case boundary so that the sharp bound and the "
         "direction-averaged transition are both visible"],
        ["N = 20 radii and grids", "R = " + ", ".join(fmt(R) for R in many.radii) +
         f"; {many.n_X} x {many.n_V} points, X0 max " + ", ".join(fmt(x) for x in many.X0_max)
         + ", V0 max " + ", ".join(fmt(v) for v in many.V0_max),
         "from a coarse pilot sweep, so the 80 % contour is (mostly) inside each panel"],
        ["region horizon", f"T = {fmt(many.t_end)}, dt = {fmt(many.dt)}",
         "NOTES: non-consensus runs settle at a positive plateau of V, slow converging runs "
         "near the boundary still have V(500) ~ 1e-5; T = 2000 separates them, shorter "
         "horizons mislabel runs"],
        ["gamma (local feedback gain)", fmt(many.gamma), "the figures' controller u = -(v_i - "
         "vbar_i) has gain 1"],
    ]
    L.append(table(["parameter", "our value", "why"], rows))
    L.append("")
    val = V["validation"].measured
    L.append("**Horizon and early decisions.** Every region run is integrated towards "
             f"T = {fmt(many.t_end)}; it is stopped early only when one of the proven rules of "
             "the methods section fixes its label at T. The rules are validated by re-running "
             "without early stopping the runs of the grid points whose probability is closest "
             "to 1/2 (the hardest ones): " + ", ".join(
                 f"{name}: {fmt(val[f'runs[{name}]'])} runs, agreement "
                 f"{pct(val[f'agreement[{name}]'])}" for name in ("regions2", "regions20")) + ".")
    L.append("")
    fails = _series(V["two_inside"].measured, "inside_failures")
    L.append("**Finite horizon.** The operational label V(T) <= 1e-5 is a finite-time proxy "
             "for V -> 0. Near the boundary convergence becomes very slow (the agents drift "
             "far apart while they align, so the kernel that aligns them becomes weak)"
             + (", so some runs inside the theoretical region have not reached 1e-5 at T"
                if fails else "; no two-agent run inside the theoretical region missed the "
                "threshold") + ". Two agents: " + _horizon_evidence(res)
             + ". Mismatches with the exact "
             "two-agent criterion: " + ", ".join(
                 f"{t}: {fmt(v)} (of which undecided until T with exact = convergent: "
                 f"{fmt(V['two_exact'].measured[f'mismatches_horizon_exact_true[{t}]'])})"
                 for t, v in _series(V["two_exact"].measured, "mismatches")) + ".")
    L.append("")
    wrong = [(t, v) for t, v in _series(V["two_exact"].measured,
                                         "mismatches_sim_consensus_exact_not") if v]
    L.append("**Step size at the ball boundary.** "
             + ("The opposite mismatch, a simulated consensus where the exact two-agent "
                "criterion predicts a positive limit of V, occurs in "
                + ", ".join(f"{t}: {fmt(v)}" for t, v in wrong)
                + " run(s); a longer horizon cannot explain it. " if wrong else
                "No run reached simulated consensus where the exact two-agent criterion "
                "predicts a positive limit of V. ")
             + f"The local control switches on and off where r_ij crosses R: the right-hand "
             "side is discontinuous there and fixed-step RK4 (dt = "
             f"{fmt(two.dt)}) is only first-order accurate across the switch "
             "(`tests/test_engine.py::test_two_agents_lyapunov_constant_when_separating` "
             "allows an O(dt) jump there), so labels of runs very close to the boundary can "
             "depend on dt. The early-decision validation re-runs at the same dt and does not "
             "test this; the recorded data contain no step-size study.")
    L.append("")
    ins = {f: V[f"N20_inside_{f}"].measured for f in res["forms"]}
    reach = ", ".join(f"{t}: {fmt(v)}" for t, v in Ck.bound_reach(
        res["data"]["regions20"],
        lambda X0, R: theory.local_v0_max(X0, many.N, R, many.gamma)).items())
    L.append(f"**N = {many.N} theoretical region versus the grid.** The certified region of "
             "Theorem HaHaKimExtended is tiny compared with the empirical one: the largest "
             "certified V0 over each panel's X0 values, in units of the panel's lowest grid "
             f"V0, is {reach}. "
             + ("No recorded run lies inside it, so the share-inside check is untested for "
                f"N = {many.N} (it is tested for N = 2 and by "
                "`tests/test_engine.py::test_hahakim_extended_conclusion`); conservativeness is "
                "judged by the areas and by containment column by column."
                if all(m["inside_runs"] == 0 for m in ins.values()) else
                "So each panel also has runs placed inside it on purpose (`data/"
                f"{many.name}-inside.mcap`; X0 = f X0_max, f in {list(many.inside_X0)}, "
                f"V0 = g V0_max(X0), g in {list(many.inside_V0)}): "
                + ", ".join(f"{f}: {fmt(m['inside_runs'])} runs, "
                            f"{pct(m['inside_share'])} reach consensus"
                            for f, m in ins.items()) + "."))
    L.append("")
    cens = ", ".join(f"{t}: {fmt(v)}/{many.n_X}" for f in res["forms"]
                     for t, v in _series(V[f"contour_{f}"].measured, "censored_columns"))
    L.append("**80 % contour at small X0.** At small X0 the empirical probability stays >= 0.8 "
             "up to the top of some panels, so there the contour is censored (a lower bound); "
             f"censored columns per panel within the common X0 range: {cens}. Figure 8's check "
             "compares radii only where the smaller radius' contour is inside its panel.")
    L.append("")
    pm = V["perturbed_rate"].measured
    ell = max(v for _, v in _series(pm, "ell_max"))
    nr = max(v for _, v in _series(pm, "norm_ratio_max"))
    below = [t for t, v in _series(pm, "ell_max") if v < pm[f"alpha_over_beta[{t}]"]]
    n_alpha = len(_series(pm, "ell_max"))
    if len(below) == n_alpha:
        small = ("below alpha/beta for every alpha, so the last theorem of section 3 applies on "
                 "the saved frames and the runs are close to total feedback with gain alpha")
    else:
        small = (f"below alpha/beta only for {', '.join(below) or 'no alpha'} (of {n_alpha}), "
                 "so the last theorem of section 3 does not cover every run")
    L.append("**Size of the structured perturbation.** At eps = 1e-5 the weights are "
             "1 - O(eps log(1 + r^2)), so Delta_i = -(eps/eta_i) sum_j log(1 + r_ij^2) v_j^perp "
             f"+ O(eps^2): a sum over all N = {pert.N} agents. Measured over the saved frames: "
             f"|Delta| / |v_perp| <= {fmt(nr)} for the whole flock and |Delta_i| / |v_i^perp| <= "
             f"{fmt(ell)} per agent (NOTES.md anticipated about 1e-5), {small} (see the "
             "perturbed-rate table).")
    L.append("")
    L.append("**True local mean versus the symmetrised control.** The paper's figures use the "
             "true local mean (eq. truncated_perturbation); Theorem HaHaKimExtended is proved "
             "for the symmetrised form, which conserves vbar and never increases V. The true "
             "local mean does neither (erratum table, star configuration). Figures 5 and 6 use "
             f"the true local mean (for N = 2 the two coincide); for N = {many.N} we record both "
             "forms (" + ", ".join(f"`{f}`" for f in res["forms"]) + ") and judge the paper's "
             f"claims on `{res['primary']}`, the theorem's validity on `symmetric`.")
    L.append("")
    L.append("**Consensus claims are tested, not proven, by simulation.** \"Consensus for "
             "every 0 < q <= 1 independently of the initial configuration\" is a theorem "
             "(section 4, tested for random states in "
             "`tests/test_engine.py::test_leader_V_bound`); "
             f"the recorded data check it for {len(lead.runs)} values of q from one initial "
             "condition.")
    return "\n".join(L)


# =========================================================================== README

def readme_block(res: dict) -> str:
    """The status block for README.md (without the markers)."""
    keys = key_numbers(res)
    rows = [[f"{n} (`{FIGURES[n]['label']}`)", _fig_claim(n), res["figure_status"][n], keys[n]]
            for n in FIGURES]
    return ("Replication status per figure of the paper (generated from the recorded data by "
            "`replication/report.py`; details, numbers and errata in "
            "[REPLICATION.md](REPLICATION.md)):\n\n"
            + table(["figure", "claim", "status", "key number"], rows))


def update_readme(block: str, readme: Path | None = None) -> bool:
    """Replace the text between the status markers of ``readme`` (default
    ``paths.root()/README.md``) by ``block``.  Returns True if the file was
    rewritten; a missing file or missing markers leave everything untouched."""
    readme = Path(readme) if readme is not None else paths.root() / "README.md"
    if not readme.is_file():
        return False
    text = readme.read_text(encoding="utf-8")
    i, j = text.find(START), text.find(END)
    if i < 0 or j < 0 or j < i:
        return False
    new = text[: i + len(START)] + "\n" + block.strip() + "\n" + text[j:]
    if new != text:
        _atomic_write(readme, new)
    return True


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.partial-{os.getpid()}")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write(quick: bool = False) -> Path:
    """Write REPLICATION.md from the recorded data (and the README status block when
    ``quick`` is False); returns the report's path."""
    res = collect(quick)
    out = paths.report_path(quick)
    out.parent.mkdir(parents=True, exist_ok=True)
    _atomic_write(out, render(res))
    if not quick:
        update_readme(readme_block(res))
    return out
