"""Suspected errata of the paper (NOTES.md), one function per erratum.

Each function returns a :class:`Erratum`: where, what the paper prints, the
correction, numeric evidence (computed here, or measured on the recorded runs
when passed in) and the tests that pin it.  :data:`ERRATA` lists them in report
order; :func:`from_results` feeds them the measured values of the recorded data.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ...engine import controls, kernels
from ...engine.model import acceleration, distances
from .. import theory
from .. import experiments
from ..checks import THRESHOLDS, panel
from .fig02 import LEADER_RATE
from .fig04 import PERTURBED_RATE


def star_configuration(k: int = 5, R: float = 1.0):
    """Centre with k leaves at 0.95 R (leaves mutually farther than R) plus two far agents
    balancing the mean velocity (tests/test_engine.py::test_true_local_mean_can_increase_V)."""
    cstar = 1.0 / (k + 1) + 0.5
    ang = 2 * np.pi * np.arange(k) / k
    leaves = 0.95 * R * np.stack([np.cos(ang), np.sin(ang)], 1)
    far = np.array([[1000.0, 0.0], [0.0, 1000.0]])
    x = np.vstack([[0.0, 0.0], leaves, far])
    vs = np.concatenate([[1.0], np.full(k, cstar), np.full(2, -(1.0 + k * cstar) / 2)])
    v = np.stack([vs, np.zeros_like(vs)], 1)
    return x, v


@dataclass(frozen=True)
class Erratum:
    """A suspected erratum with its numeric evidence and the test that pins it."""

    key: str
    where: str
    paper: str
    corrected: str
    evidence: dict
    tests: tuple
    confirmed: bool


def _rk_dt(x, v, control, kernel=kernels.CuckerSmale(1.0)):
    """(dX/dt, dV/dt, X, V) of the state (x, v) (shape (N, d)) under ``control``."""
    a = acceleration(kernel, control, x[None], v[None])[0]
    xp, vp = x - x.mean(0), v - v.mean(0)
    ap = a - a.mean(0)
    N = x.shape[0]
    return (2.0 / N * float((xp * vp).sum()), 2.0 / N * float((vp * ap).sum()),
            float((xp * xp).sum()) / N, float((vp * vp).sum()) / N)


def psi_R_theta() -> Erratum:
    """Psi_{R,theta} integral, N = 20, X0 = 0.1 (sqrt(2 N X0) = 2), theta = 2."""
    ev = {}
    for R in (1.0, 2.0, 5.0):
        ev[f"paper[R={R:g}]"] = float(theory.paper_psi_R_theta_integral_as_printed(0.1, 20, R, 2.0))
        ev[f"corrected[R={R:g}]"] = float(theory.extended_integral_psi_R_theta(0.1, 20, R, 2.0))
        ev[f"quadrature[R={R:g}]"] = float(theory.integral(controls.PsiRTheta(R=R, theta=2.0),
                                                           math.sqrt(0.1), 20, breaks=[R]))
    ev["V0_bound_paper[R=5]"] = float(theory.paper_psi_R_theta_v0_max_as_printed(0.1, 20, 5.0, 2.0))
    ev["V0_bound_corrected[R=5]"] = float(theory.psi_R_theta_v0_max(0.1, 20, 5.0, 2.0))
    ok = all(abs(ev[f"corrected[R={R:g}]"] - ev[f"quadrature[R={R:g}]"]) <= 1e-8
             and ev[f"paper[R={R:g}]"] > ev[f"quadrature[R={R:g}]"] * (1 + 1e-6)
             for R in (1.0, 2.0, 5.0))
    return Erratum(
        "psi_R_theta", "section 5, integral of psi_{R,theta} (last example)",
        "inner case: R/sqrt(2N) - sqrt(X0) + 1/(theta-1) (integrand printed with a stray 11); "
        "outer case: 1/((theta-1)(sqrt(2N X0)-R+1)^(theta-1))",
        "the theta terms carry a factor 1/sqrt(2N): R/sqrt(2N) - sqrt(X0) + 1/(sqrt(2N)(theta-1)), "
        "resp. 1/(sqrt(2N)(theta-1)(sqrt(2N X0)-R+1)^(theta-1))",
        ev, ("tests/test_theory.py::test_erratum_concrete_numbers_N20",
             "tests/test_theory.py::test_printed_psi_R_theta_formula_disagrees_with_quadrature"),
        ok)


def not_modified_by_R() -> Erratum:
    """"in practice not modified by R" (outer case, sqrt(2 N X0) > R)."""
    ev = {"sqrt(2 N X0)": math.sqrt(40.0)}
    for R in (0.0, 6.0):
        ev[f"integral[R={R:g}]"] = float(theory.extended_integral_psi_R_theta(1.0, 20, R, 2.0))
        ev[f"V0_bound[R={R:g}]"] = float(theory.psi_R_theta_v0_max(1.0, 20, R, 2.0))
    ev["integral_ratio_R6_over_R0"] = ev["integral[R=6]"] / ev["integral[R=0]"]
    ev["V0_bound_ratio_R6_over_R0"] = ev["V0_bound[R=6]"] / ev["V0_bound[R=0]"]
    ev["V0_bound[R=6,theta=3]"] = float(theory.psi_R_theta_v0_max(1.0, 20, 6.0, 3.0))
    return Erratum(
        "not_modified_by_R", "section 5, after the psi_{R,theta} outer case",
        "if sqrt(2N X0) > R the consensus region is in practice not modified by R",
        "the bound grows strictly with R (and falls with theta) in both cases",
        ev, ("tests/test_theory.py::test_psi_R_theta_outer_case_R_matters_substantially",
             "tests/test_theory.py::test_psi_R_theta_strictly_increasing_in_R_in_both_cases"),
        ev["V0_bound_ratio_R6_over_R0"] > 1.5)


def psi_eps_omegas() -> Erratum:
    """Psi_eps: Omega_CS and Omega_U swapped."""
    ev = {"integral[eps=0]": float(theory.extended_integral_psi_eps(0.1, 20, 0.0)),
          "integral[eps=inf]": float(theory.extended_integral_psi_eps(0.1, 20, math.inf)),
          "psi_0(r=10)": float(controls.PsiEps(0.0)(10.0)),
          "psi_inf(r=10)": float(controls.PsiEps(math.inf)(10.0))}
    return Erratum(
        "psi_eps_omegas", "section 5, first example after Theorem HaHaKimExtended",
        "Omega_CS = {0}, Omega_U = {inf} for psi_eps = (1 + r^2)^-eps",
        "Omega_U = {0} (psi_0 = 1: uniform feedback, integral inf), Omega_CS = {inf} "
        "(psi_inf = chi_{0}: plain Cucker-Smale, integral 0)",
        ev, ("tests/test_theory.py::test_psi_eps_limits",
             "tests/test_engine.py::test_weighted_family_limits"),
        math.isinf(ev["integral[eps=0]"]) and ev["integral[eps=inf]"] == 0.0)


def hahadecay() -> Erratum:
    """HaHaDecay factor and changevariable: two agents separating along x_rel."""
    x0 = np.array([[0.1, 0.2], [-0.1, 0.0]])
    e = (x0[0] - x0[1]) / np.linalg.norm(x0[0] - x0[1])
    v0 = np.array([0.3 + 0.4 * e, 0.3 - 0.4 * e])
    gamma, R = 0.7, 50.0
    dX, dV, X, V = _rk_dt(x0, v0, controls.Local(R=R, gamma=gamma, form="mean"))
    a = float(kernels.CuckerSmale(1.0)(math.sqrt(2 * 2 * X)))
    dsqrtV = dV / (2 * math.sqrt(V))
    dsqrtX = dX / (2 * math.sqrt(X))
    ev = {"X": X, "V": V, "a(sqrt(2NX)) + gamma": a + gamma,
          "-(d sqrtV/dt) / ((a + gamma) sqrtV)": -dsqrtV / ((a + gamma) * math.sqrt(V)),
          "(d sqrtX/dt) / sqrtV": dsqrtX / math.sqrt(V),
          "(dX/dt) / sqrtV": dX / math.sqrt(V)}
    return Erratum(
        "HaHaDecay",
        "proof of Theorem HaHaKimExtended, eqs. HaHaDecay, changevariable, growthbound",
        "d sqrt(V)/dt <= -2 (a + gamma N/eta psi) sqrt(V); dX/dt <= sqrt(V); X(t) inside the "
        "time integral",
        "factor 1: d sqrt(V)/dt <= -(a + ...) sqrt(V); d sqrt(X)/dt <= sqrt(V); X(s) in the "
        "integral (the final condition eq. HaHaKimLarge is unaffected)",
        ev, ("tests/test_engine.py::test_hahakim_extended_lyapunov_non_increasing",
             "tests/test_engine.py::test_two_agents_lyapunov_constant_when_separating"),
        abs(ev["-(d sqrtV/dt) / ((a + gamma) sqrtV)"] - 1) < 1e-9
        and abs(ev["(d sqrtX/dt) / sqrtV"] - 1) < 1e-9)


def distance_est() -> Erratum:
    """Eq. distance_est: squared norms under the root."""
    ev = {}
    for s in (10.0, 0.1):
        x = np.array([[s, 0.0], [-s, 0.0]])
        xp = x - x.mean(0)
        n = np.linalg.norm(xp, axis=1)
        ev[f"r_12[s={s:g}]"] = float(np.linalg.norm(x[0] - x[1]))
        ev[f"printed sqrt(2 sum|x_k|)[s={s:g}]"] = float(math.sqrt(2 * n.sum()))
        ev[f"corrected sqrt(2 sum|x_k|^2)[s={s:g}]"] = float(math.sqrt(2 * (n * n).sum()))
        ev[f"sqrt(2 N X)[s={s:g}]"] = float(math.sqrt(2 * 2 * (n * n).sum() / 2))
    return Erratum(
        "distance_est", "Lemma bigv_growth, eq. distance_est (and the Cauchy-Schwarz step of "
        "eq. changevariable)",
        "|x_i^perp| + |x_j^perp| <= sqrt(2) (sum_k |x_k^perp|)^(1/2) <= sqrt(2 N X)",
        "sqrt(2) (sum_k |x_k^perp|^2)^(1/2) = sqrt(2 N X)",
        ev, ("tests/test_engine.py::test_hahakim_extended_decay_inequality",
             "tests/test_checks.py::test_errata_evidence"),
        ev["printed sqrt(2 sum|x_k|)[s=10]"] < ev["r_12[s=10]"]
        and ev["printed sqrt(2 sum|x_k|)[s=0.1]"] > ev["sqrt(2 N X)[s=0.1]"])


def leader_q(leader_min_rate: Mapping[float, float] | None = None) -> Erratum:
    """Leader: section 6 q is section 4's 1/q."""
    ev = {}
    for q, rate in sorted((leader_min_rate or {}).items()):
        ev[f"measured_min_rate[q={q:g}]"] = rate
        ev[f"2q[q={q:g}]"] = 2 * q
        ev[f"2/q[q={q:g}]"] = 2 / q
    return Erratum(
        "leader_q", "section 4 (leader, conjugate exponents) vs section 6 (leader feedback)",
        "section 4: mean v_i/p + v_1/q, dV/dt <= -(2 gamma/q) V; section 6: mean "
        "(1 - q) v_i + q v_1 with the same letter q",
        "section 6's q is section 4's 1/q: V(t) <= V0 exp(-2 q t) (gamma = 1); the mean velocity "
        "is not conserved, d vbar/dt = q (v_1 - vbar)",
        ev, ("tests/test_engine.py::test_leader_V_bound",
             "tests/test_engine.py::test_leader_V_bound_is_sharp_for_far_agents",
             "tests/test_engine.py::test_leader_mean_velocity_closed_form"),
        bool(leader_min_rate)
        and all(ev[f"measured_min_rate[q={q:g}]"] >= 2 * q - THRESHOLDS["rate_tol"]
                for q in leader_min_rate)
        # q = 1 is the same in both conventions; any q < 1 tells them apart
        and all(ev[f"measured_min_rate[q={q:g}]"] < 2 / q for q in leader_min_rate if q < 1))


def perturbed_sign(beta: float = 10.0, perturbation_ell: float | None = None,
                   perturbation_phi: float | None = None) -> Erratum:
    """Perturbed: sign of beta Delta."""
    rng = np.random.default_rng(40)
    x = rng.uniform(-1, 1, (5, 2)) * 20.0
    v = rng.uniform(-1, 1, (5, 2))
    far = controls.Perturbed(alpha=0.05, beta=beta, eps=400.0)
    plus = controls.Perturbed(alpha=0.05, beta=beta, eps=400.0,
                              delta_fn=lambda xx, vv: -far.perturbation(xx, vv, distances(xx)))
    _, dVm, _, Vm = _rk_dt(x, v, far)
    _, dVp, _, _ = _rk_dt(x, v, plus)
    ev = {"dV/dt / V, section 6 sign (-beta Delta), eps=400, N=5": dVm / Vm,
          "dV/dt / V, eq. cuckersmale_perturbed sign (+beta Delta)": dVp / Vm,
          "2 (alpha + N beta) (limit eps -> inf)": 2 * (0.05 + 5 * beta)}
    if perturbation_ell is not None:
        ev["max |Delta_i|/|v_i^perp| at eps=1e-5 (recorded runs)"] = perturbation_ell
    if perturbation_phi is not None:
        ev["max |phi| of eq. smallerror at eps=1e-5 (recorded runs)"] = perturbation_phi
        ev["rate change from flipping the sign, 4 beta max|phi|"] = 4 * beta * perturbation_phi
    return Erratum(
        "perturbed_sign", "eq. cuckersmale_perturbed vs section 6 (perturbed feedback)",
        "eq. cuckersmale_perturbed adds + beta Delta_i; section 6 writes u_i = -alpha (v_i - vbar) "
        "- beta Delta_i",
        "we simulate section 6 (- beta Delta_i) and test section 4 with the + sign through a "
        "user Delta; the perturbation adds +2 beta phi V to dV/dt with the section 6 sign and "
        "-2 beta phi V with the paper's (phi = -sum <Delta_i, v_i^perp> / sum |v_i^perp|^2), "
        "so at eps = 1e-5 flipping the sign changes the decay rate by at most 4 beta max|phi|",
        ev, ("tests/test_engine.py::test_perturbed_mean_velocity_drift",
             "tests/test_engine.py::test_suff_cond_consensus_estimate"),
        dVm < 0 < dVp)


def local_mean() -> Erratum:
    """True local mean: vbar not conserved, V can increase."""
    xs, vs = star_configuration(5, 1.0)
    mean_ctl = controls.Local(R=1.0, gamma=1.0, form="mean")
    sym_ctl = controls.Local(R=1.0, gamma=1.0, form="symmetric")
    _, dV_mean, _, Vs = _rk_dt(xs, vs, mean_ctl)
    _, dV_sym, _, _ = _rk_dt(xs, vs, sym_ctl)
    am = acceleration(kernels.CuckerSmale(1.0), mean_ctl, xs[None], vs[None])[0].mean(0)
    asym = acceleration(kernels.CuckerSmale(1.0), sym_ctl, xs[None], vs[None])[0].mean(0)
    ev = {"N": xs.shape[0], "V": Vs, "dV/dt true local mean": dV_mean,
          "dV/dt symmetrised": dV_sym, "|d vbar/dt| true local mean": float(np.linalg.norm(am)),
          "|d vbar/dt| symmetrised": float(np.linalg.norm(asym))}
    return Erratum(
        "local_mean", "section 5, eq. truncated_perturbation vs Theorem HaHaKimExtended",
        "the figures' true local mean is treated by the theorem proved for the symmetrised "
        "control (1/eta_R) sum_j chi(r_ij)(v_j - v_i)",
        "the true local mean does not conserve vbar and can increase V (star cluster beside "
        "far agents, R = 1, gamma = 1); the theorem covers only the symmetrised form (N > 2)",
        ev, ("tests/test_engine.py::test_true_local_mean_can_increase_V",
             "tests/test_engine.py::test_symmetric_local_never_increases_V"),
        dV_mean > 0 > dV_sym and ev["|d vbar/dt| true local mean"] > 1e-6)


def phi_rowsums() -> Erratum:
    """Corollary phi_consensus: row sums <= 1."""
    rng = np.random.default_rng(7)
    x = rng.uniform(-1, 1, (10, 2)) * 3.0
    v = rng.uniform(-1, 1, (10, 2))
    r = distances(x)
    phi = (1.0 + r * r) ** -1.0
    omega = phi / phi.sum(1).max()
    rows = omega.sum(1)
    vp = v - v.mean(0)
    Delta = omega @ vp
    ev = {"N": 10, "min row sum": float(rows.min()), "max row sum": float(rows.max()),
          "|mean Delta| = |d vbar/dt| / beta": float(np.linalg.norm(Delta.mean(0)))}
    return Erratum(
        "phi_rowsums", "Corollary phi_consensus / Remark re:corollary_phi",
        "the results after Theorem suff_cond_consensus assume sum_j omega_ij = 1, so vbar is "
        "conserved",
        "with eta = max_i sum_j phi(r_ij) the row sums are <= 1 (only the fullest row is 1), "
        "mean Delta != 0 and vbar is not conserved",
        ev, ("tests/test_checks.py::test_errata_evidence",
             "tests/test_engine.py::test_suff_cond_consensus_estimate"),
        ev["min row sum"] < 1 - 1e-6 and abs(ev["max row sum"] - 1) < 1e-12
        and ev["|mean Delta| = |d vbar/dt| / beta"] > 1e-6)


def cs_rewrite() -> Erratum:
    """Notation only: the CS-type rewrite of the local control."""
    return Erratum(
        "cs_rewrite", "section 5, CS-type rewrite of eq. cuckersmale_R and eq. derivationR",
        "(vbar - v_i) in the rewrite; eq. derivationR sums over i",
        "(v_j - v_i); the sum in eq. derivationR runs over j", {},
        ("tests/test_engine.py::test_symmetric_local_never_increases_V",
         "tests/test_engine.py::test_local_radius_limits"), True)


def b_x0_x0() -> Erratum:
    """Notation only: X0 and V0 in the theorem statements."""
    return Erratum(
        "B_x0_x0", "statements of Theorems hhk and HaHaKimExtended",
        "X0 = B(x0, x0), V0 = B(v0, v0) written with the states", "X0 = X(0), V0 = V(0)", {},
        ("tests/test_engine.py::test_initial_conditions_hit_targets",), True)


ERRATA = (psi_R_theta, not_modified_by_R, psi_eps_omegas, hahadecay, distance_est, leader_q,
          perturbed_sign, local_mean, phi_rowsums, cs_rewrite, b_x0_x0)


def from_results(res) -> list[Erratum]:
    """Every erratum, with the measured leader rates and perturbation sizes of the
    recorded runs (verdicts ``leader_rate`` and ``perturbed_rate``)."""
    from .fig01 import leader_q as run_q  # (leader_q here is the erratum)
    lr = res.verdict(LEADER_RATE).measured
    rates = {float(q): lr["rate_min_local", panel("q", q)] for q in run_q(res.ctx).values()}
    pm = res.verdict(PERTURBED_RATE).measured
    beta = float(next(iter(res.ctx.cfg(experiments.PERTURBED).runs))[1].beta)
    measured = {
        leader_q: dict(leader_min_rate=rates),
        perturbed_sign: dict(beta=beta,
                             perturbation_ell=max(v for _, v in pm.series("ell_max")),
                             perturbation_phi=max(v for _, v in pm.series("abs_phi_max"))),
    }
    return [fn(**measured.get(fn, {})) for fn in ERRATA]
