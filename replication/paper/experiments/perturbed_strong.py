"""Section 6 perturbed feedback with a perturbation strong enough to test the theorem.

``u_i = -alpha (v_i - vbar) - beta Delta_i`` as in figures 3 and 4, but with
eps = 0.1 instead of 1e-5: at eps = 1e-5 the perturbation term of dV/dt,
``2 beta phi V`` (eq. smallerror), is below 10 % of the feedback term
``2 alpha V`` for every alpha, so those runs are total feedback and cannot test
Theorem perpbound_convergence.

Choices the paper leaves open, and why:
* eps = 0.1, beta = 10 (the paper's beta): on the initial states |beta phi| is
  0.5 - 1.5, comparable with or larger than every alpha, while phi <= 0 < alpha/beta
  (with the section 6 sign the structured term damps), so the theorem's
  hypothesis holds and its rate 2 (alpha - beta max(phi, 0)) is a real
  prediction about runs that are far from total feedback.
* alpha, N, X0, V0 and seed as in figures 3 and 4, T = 60 (V reaches round-off
  well before), a frame every 0.5 time units.
* The section 6 sign, not the + beta Delta_i of eq. cuckersmale_perturbed (erratum
  table): with + beta Delta_i and eps = 0.1 phi is positive and grows as the flock
  spreads (for isolated agents Delta_i -> N v_i^perp), so no ell < alpha/beta bounds
  it for all times; an unrecorded pilot (alpha = 0.2, beta = 1, N = 100) left
  every finite range by t = 10 at dt = 0.05.
"""
from dataclasses import replace

from ...engine.controls import Perturbed
from . import perturbed
from .trajectories import TrajectoryConfig

CONFIG = TrajectoryConfig(
    name="perturbed_strong",
    runs=tuple((f"alpha{a:g}", Perturbed(alpha=a, beta=10.0, eps=0.1))
               for a in (0.05, 0.1, 0.5, 1.0)),
    N=perturbed.CONFIG.N, X0=perturbed.CONFIG.X0, V0=perturbed.CONFIG.V0,
    seed=perturbed.CONFIG.seed, t_end=60.0, save_every=10)

QUICK = replace(CONFIG, N=8, t_end=4.0, save_every=8)
