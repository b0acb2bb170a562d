"""The replication report, ``REPLICATION.md``: a generic renderer over the claims registry.

``write(quick)`` evaluates every check of :mod:`replication.paper.claims` on the
recorded logs (never simulates) and writes the markdown to
``paths.report_path(quick)``; for the paper settings it also refreshes the
status block of ``README.md`` (between ``<!-- status:start -->`` and
``<!-- status:end -->``).  Nothing here knows a particular figure: captions,
checks, key numbers and prose come from the declarations, the description of
the experiments and of the label rules from the modules' own docstrings.
Nothing in the output depends on the clock or on where the repository lives:
paths are repository-relative and every number has a fixed number of
significant digits, so the same data give the same file byte for byte.
"""
from __future__ import annotations

import ast
import importlib.util
import inspect
import os
from pathlib import Path

from . import checks, claims, paths
from ..engine import controls, labels, sweep
from . import experiments
from .claims import errata as _errata
from .claims._regions import panel_keys
from .claims._text import fmt, pct, table  # noqa: F401  (re-exported for users)
from .experiments import _common, regions as _regions, trajectories as _trajectories, \
    verify as _verify

START, END = "<!-- status:start -->", "<!-- status:end -->"


# =========================================================================== formatting

def measured_table(measured: checks.Measured) -> str:
    """A check's tidy table as markdown: one row per panel, one column per quantity;
    quantities of the whole check (panel ``""``) listed below."""
    rows = measured.rows()
    names = list(dict.fromkeys(q for q, p, _ in rows if p))
    panels = list(dict.fromkeys(p for _, p, _ in rows if p))
    cells = {(p, q): v for q, p, v in rows}
    parts = []
    if panels:
        parts.append(table(["run / panel"] + [f"`{n}`" for n in names],
                           [[p] + [fmt(cells[(p, n)]) if (p, n) in cells else "" for n in names]
                            for p in panels]))
    plain = [(q, v) for q, p, v in rows if not p]
    if plain:
        parts.append("; ".join(f"`{q}` = {fmt(v)}" for q, v in plain))
    return "\n\n".join(parts)


def status_text(s: str) -> str:
    return {checks.REPRODUCED: "**reproduced**", checks.PARTIAL: "**partial**",
            checks.NOT_REPRODUCED: "**NOT reproduced**"}[s]


def verdict_block(check: claims.Check, v: checks.Verdict) -> str:
    out = [f"*{check.title}* (`{check.name}`): {status_text(v.status)}. Rule: {v.check}."]
    if check.why:
        out.append(f"Why: {check.why}.")
    if check.thresholds:
        out.append("Thresholds: " + ", ".join(f"`{t}` = {fmt(checks.THRESHOLDS[t])}"
                                              for t in check.thresholds) + ".")
    if v.note:
        out.append(f"Note: {v.note}.")
    out.append("")
    out.append(measured_table(v.measured))
    return "\n".join(out)


def _text(value, res) -> str:
    return value(res) if callable(value) else str(value)


def _rel(path: Path) -> str:
    """Repository-relative path with forward slashes."""
    return Path(os.path.relpath(Path(path), paths.root())).as_posix()


def _link(path: Path, report: Path) -> str:
    """Markdown link to ``path`` from the report's folder, shown repository-relative."""
    target = Path(os.path.relpath(Path(path), Path(report).parent)).as_posix()
    return f"[`{_rel(path)}`]({target})"


def _quote(text: str) -> str:
    return "\n".join("> " + line if line else ">" for line in text.strip().splitlines())


def _source_file(module) -> str:
    """``replication/paper/figures/figure1.py``: the module's path from the repository root."""
    return Path(inspect.getfile(module)).resolve().relative_to(
        Path(__file__).resolve().parents[2]).as_posix()


# =========================================================================== experiments

def _definition(experiment):
    """(module, attribute) of the experiments package where the paper config of
    ``experiment`` is defined (e.g. ``leader.CONFIG``, ``regions.TWO``)."""
    cfg = experiment.config
    for mod_name in sorted(n for n in dir(experiments) if not n.startswith("_")):
        mod = getattr(experiments, mod_name)
        if inspect.ismodule(mod) and mod.__name__.startswith(experiments.__name__ + "."):
            for attr, value in vars(mod).items():
                if value is cfg and attr.isupper():
                    return mod, attr
    return experiment.module, ""


def _assigned_doc(module, name: str) -> str:
    """The string literal right after ``name = ...`` at module level (attribute docstring)."""
    body = ast.parse(inspect.getsource(module)).body
    for a, b in zip(body, body[1:]):
        if isinstance(a, ast.Assign) and any(getattr(t, "id", None) == name for t in a.targets):
            if isinstance(b, ast.Expr) and isinstance(getattr(b, "value", None), ast.Constant) \
                    and isinstance(b.value.value, str):
                return inspect.cleandoc(b.value.value)
    return ""


def experiment_doc(experiment) -> str:
    """Why the experiment's values were chosen: the attribute docstring of its config,
    else the "Choices the paper leaves open" part of its module docstring."""
    mod, attr = _definition(experiment)
    doc = _assigned_doc(mod, attr) if attr else ""
    if doc:
        return doc
    doc = inspect.getdoc(mod) or ""
    i = doc.find("Choices")
    return doc[i:] if i >= 0 else doc


def _describe_control(ctl) -> str:
    d = ctl.describe()
    name = d.pop("name")
    d.pop("delta_fn", None)
    return f"{name}(" + ", ".join(f"{k}={fmt(v)}" for k, v in d.items()) + ")"


def _traj_params(c) -> str:
    runs = ", ".join(f"`{lab}`: {_describe_control(ctl)}" for lab, ctl in c.runs)
    return (f"N = {c.N}, d = {c.d}, X0 = {fmt(c.X0)}, V0 = {fmt(c.V0)}, seed = {c.seed}, "
            f"dt = {fmt(c.dt)}, T = {fmt(c.t_end)}, a frame every {c.save_every} steps "
            f"({fmt(c.save_every * c.dt)} time units), kernel delta = "
            f"{fmt(c.kernel.delta)}; runs: {runs}.")


def _region_params(c) -> str:
    rows = [[fmt(R), fmt(c.X0_max[k]), fmt(c.V0_max[k]), fmt(c.X0_max[k] / c.n_X),
             fmt(c.V0_max[k] / c.n_V), f"{spec.seed}, key {spec.spawn_key}"]
            for k, (R, (_, _, spec)) in enumerate(zip(c.radii, c.panels()))]
    head = (f"N = {c.N}, forms: {', '.join(c.forms)}, grid {c.n_X} x {c.n_V} points, "
            f"{c.per_point} initial conditions per point, gamma = {fmt(c.gamma)}, dt = "
            f"{fmt(c.dt)}, T = {fmt(c.t_end)}, threshold V(T) <= {fmt(c.threshold)}, "
            f"{c.validation_points} validation point(s) per panel.")
    return head + "\n\n" + table(["R", "X0 max", "V0 max", "dX", "dV", "seed, spawn key"], rows)


def experiment_params(experiment, quick: bool) -> str:
    """The experiment's parameters: its module's ``describe_params(config)`` if it has
    one, else the trajectory / region description."""
    cfg = experiment.pick(quick)
    own = getattr(experiment.module, "describe_params", None)
    if own is not None:
        return own(cfg)
    if isinstance(cfg, _trajectories.TrajectoryConfig):
        return _traj_params(cfg)
    if isinstance(cfg, _regions.RegionConfig):
        return _region_params(cfg)
    return str(_common.describe(cfg))


# =========================================================================== sections

def _summary(res) -> str:
    figs = claims.figures()
    rows = [[str(n), f"`{f.label}`", f.claim, status_text(res.figure_status(n)),
             f.key_number(res)] for n, f in figs.items()]
    L = [table(["figure", "paper label", "claim", "status", "key number"], rows), "",
         "### Claims of the paper", ""]
    rows = [[c.title, c.paper, ", ".join(str(f) for f in c.figures),
             status_text(res.claim_status(c)),
             "; ".join(f"`{check.name}`: {res.verdict(check).status}" for check in c.checks)]
            for c in claims.claims()]
    L.append(table(["claim", "paper", "figures", "status", "checks (see the figure sections)"],
                   rows))
    L += ["", "A figure or claim is reproduced when all its checks are, not reproduced when "
          "none is, partial otherwise."]
    return "\n".join(L)


def _reasons(res) -> str:
    rows = []
    for experiment in experiments.EXPERIMENTS.values():
        if not isinstance(res.ctx.cfg(experiment), _regions.RegionConfig):
            continue
        panels = res.ctx.data(experiment).panels
        for key in panel_keys(panels):
            f = panels[key]
            cnt = f.reason.value_counts()
            rows.append([experiment.name, key[0], fmt(float(key[1])), str(len(f))]
                        + [str(int(cnt.get(r, 0))) for r in
                           ("diameter", "monotone", "certified", "separated", "horizon")]
                        + [pct(f.consensus.mean()) if len(f) else "n/a"])
    return table(["experiment", "form", "R", "runs", "diameter", "monotone", "certified",
                  "separated", "horizon", "consensus"], rows)


def _methods(res) -> str:
    cfgs = [res.ctx.cfg(e) for e in experiments.EXPERIMENTS.values()]
    dts = sorted({float(c.dt) for c in cfgs if hasattr(c, "dt")})
    region = [c for c in cfgs if isinstance(c, _regions.RegionConfig)]
    L = ["**Model.** Controlled Cucker-Smale system, eq. `cuckersmale`: dx_i/dt = v_i, "
         "dv_i/dt = (1/N) sum_j a(r_ij) (v_j - v_i) + u_i, with a(r) = (1 + r^2)^-delta, "
         "delta = 1, d = 2 (section 6). X and V are the position and velocity spreads "
         "(1/(2N^2)) sum_ij |x_i - x_j|^2 of section 2; X0 = X(0), V0 = V(0). Controls: "
         f"`{_source_file(controls)}`.", "",
         f"**Experiments.** Trajectory experiments (from `{_source_file(_trajectories)}`):",
         "", _quote(inspect.getdoc(_trajectories)), "",
         f"Region experiments (from `{_source_file(_regions)}`):", "",
         _quote(inspect.getdoc(_regions)), "",
         f"**Integrator.** Classical RK4 with a fixed step dt = "
         f"{', '.join(fmt(d) for d in dts)} (compiled with numba; the numpy reference "
         "right-hand side is the specification, `tests/test_fast.py`).", ""]
    if region:
        c = region[-1]
        ct = [s * c.dt for s in sweep._check_times(c.dt, c.t_end)]
        L += [f"**Labels** (from `{_source_file(labels)}`; early decisions are tried at t = "
              f"{', '.join(fmt(t) for t in ct)} for T = {fmt(c.t_end)}):", "",
              _quote(inspect.getdoc(labels)), "", "Decisions per rule and panel:", "",
              _reasons(res), ""]
    L += ["**Thresholds of the checks** (`replication.checks.THRESHOLDS`, reasons "
          "`replication.checks.REASONS`):", "",
          table(["name", "value", "why this value"],
                [[f"`{k}`", fmt(v), checks.REASONS[k]] for k, v in checks.THRESHOLDS.items()])]
    return "\n".join(L)


def _figure_section(n: int, res, report: Path, shown: dict) -> str:
    f = claims.figures()[n]
    quick = res.quick
    fig_dir = paths.figures_dir(quick)
    png = Path(os.path.relpath(fig_dir / f"figure{n}.png", report.parent)).as_posix()
    script = importlib.util.find_spec(f.script)
    script_doc = ""
    if script is not None and script.origin:
        script_doc = ast.get_docstring(ast.parse(Path(script.origin).read_text("utf-8"))) or ""
    script_file = f.script.replace(".", "/") + ".py"
    out = [f"### Figure {n} (`{f.label}`): {status_text(res.figure_status(n))}", "",
           f"Paper caption (summary): {f.caption}", "", f"![figure {n}]({png})", "",
           "What our figure shows (from the docstring of its script):", "",
           _quote(script_doc or f"({script_file} has no docstring yet)"), "",
           f"Our figure: {_link(fig_dir / f'figure{n}.png', report)} "
           f"({_link(fig_dir / f'figure{n}.pdf', report)}), drawn by `{script_file}` from "
           + ", ".join(f"experiment `{e.name}` (`{_source_file(_definition(e)[0])}`)"
                       for e in f.experiments) + ".", ""]
    if f.evidence:
        out += ["Further evidence for its checks: " + ", ".join(
            f"experiment `{e.name}` (`{_source_file(_definition(e)[0])}`)" for e in f.evidence)
                + ".", ""]
    for e in f.experiments + f.evidence:
        out += [f"Data of `{e.name}`: " + ", ".join(_link(p, report) for p in res.ctx.files(e))
                + ".", "", f"Parameters of `{e.name}`: " + experiment_params(e, quick), "",
                "Why these values (from the experiment's docstring):", "",
                _quote(experiment_doc(e)), ""]
    prose = _text(f.prose, res)
    if prose:
        out += [prose, ""]
    for check in f.checks + f.shown:
        v = res.verdict(check)
        if check.name in shown:
            out += [f"*{check.title}* (`{check.name}`): {status_text(v.status)}, "
                    f"as in figure {shown[check.name]}.", ""]
        else:
            shown[check.name] = n
            out += [verdict_block(check, v), ""]
    return "\n".join(out).rstrip()


def _sections(res) -> str:
    L = []
    for s in claims.sections():
        L += [f"### {s.title}", ""]
        prose = _text(s.prose, res)
        if prose:
            L += [prose, ""]
        for check in s.checks:
            L += [verdict_block(check, res.verdict(check)), ""]
    return "\n".join(L).rstrip()


def _errata_section(res) -> str:
    rows = []
    for i, e in enumerate(_errata.from_results(res), 1):
        ev = "; ".join(f"{k} = {fmt(v)}" for k, v in e.evidence.items()) or "notation only"
        rows.append([str(i), e.where, e.paper, e.corrected, ev,
                     "<br>".join(f"`{t}`" for t in e.tests),
                     "yes" if e.confirmed else "**no**"])
    return ("Each suspected erratum of `NOTES.md` with numbers computed by "
            f"`{_source_file(_errata)}` (one function per erratum) and the test that pins "
            "it. Proof typos (eqs. HaHaDecay, changevariable, distance_est) do not change the "
            "theorems' final conditions; the psi_{R,theta} integral and the \"not modified by "
            "R\" remark change the stated regions.\n\n"
            + table(["#", "where", "paper", "corrected", "numeric evidence", "pinned by",
                     "confirmed"], rows))


def _data_table(res, report: Path) -> str:
    rows = []
    for experiment in experiments.EXPERIMENTS.values():
        want = _common.config_hash(res.ctx.cfg(experiment))
        figs = ", ".join(str(k) for k in claims.figures_of(experiment)) or "-"
        for f in res.ctx.files(experiment):
            got = _common.recorded_hash(f)
            rows.append([_link(f, report), experiment.name, figs, f"`{got}`",
                         "yes" if got == want else f"no (current config: `{want}`)"])
    return table(["file", "experiment", "figures", "config hash", "matches the current config"],
                 rows)


def render(res: claims.Results) -> str:
    quick = res.quick
    report = paths.report_path(quick)
    L = ["# Replication report: (Un)conditional consensus emergence under feedback controls", "",
         "Bongini, Fornasier, Kalise. This file is generated by `replication/paper/report.py` from the "
         "recorded data (never edited by hand): `python -m replication figures"
         + (" --quick" if quick else "") + "` re-renders the figures and rewrites it; the same "
         f"data give the same file. Every verdict below is declared in "
         f"`{Path(_source_file(claims)).parent.as_posix()}/` (one module per figure) and "
         f"computed by `{_source_file(checks)}`; thresholds and "
         "their reasons are listed in the methods section."]
    if quick:
        L += ["", "**Quick preset**: small N, grids and horizons (tests only); the verdicts "
              "below are not about the paper's settings."]
    shown: dict = {}
    L += ["", "## Summary", "", _summary(res), "", "## Methods", "", _methods(res), "",
          "## Figures", ""]
    for n in claims.figures():
        L += [_figure_section(n, res, report, shown), ""]
    extra = _sections(res)
    if extra:
        L += ["## Further checks", "", extra, ""]
    L += ["## Errata and mismatches (numeric evidence)", "", _errata_section(res), "",
          "## Obstacles and deviations", ""]
    for note in claims.notes():
        L += [note(res), ""]
    L += ["## Recorded data", "", _data_table(res, report), "", _verify.rules_text(), ""]
    return "\n".join(L)


# =========================================================================== README

def readme_block(res: claims.Results) -> str:
    """The status block for README.md (without the markers)."""
    rows = [[f"{n} (`{f.label}`)", f.claim, res.figure_status(n), f.key_number(res)]
            for n, f in claims.figures().items()]
    return ("Replication status per figure of the paper (generated from the recorded data by "
            "`replication/paper/report.py`; details, numbers and errata in "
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


def collect(quick: bool = False) -> claims.Results:
    """Every verdict of the registry on the recorded data of preset ``quick``."""
    return claims.evaluate(quick)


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
