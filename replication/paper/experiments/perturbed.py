"""Section 6, total feedback under structured perturbation (figures 3 and 4).

``u_i = -alpha (v_i - vbar) - beta Delta_i``, ``Delta_i = (1/eta_i) sum_j
omega_ij (v_j - vbar)``, ``omega_ij = (1 + r_ij^2)^-eps``, ``eta_i = (1/N)
sum_j omega_ij``, with the paper's beta = 10 and eps = 1e-5.

Choices the paper leaves open, and why:
* alpha in {0.05, 0.1, 0.5, 1}: the consensus rate is about 2 alpha, so these
  span slow to fast convergence on one horizon.
* N = 100 (as in the leader test), X0 = 1, V0 = 1, seed 2, T = 150.
At eps = 1e-5 the weights are 1 - O(1e-5), so |Delta| is about 1e-5 |v_perp|:
the runs are close to total feedback with gain alpha (measured in the report).
"""
from dataclasses import replace

from ...engine.controls import Perturbed
from .trajectories import TrajectoryConfig

CONFIG = TrajectoryConfig(
    name="perturbed",
    runs=tuple((f"alpha{a:g}", Perturbed(alpha=a, beta=10.0, eps=1e-5))
               for a in (0.05, 0.1, 0.5, 1.0)),
    N=100, X0=1.0, V0=1.0, seed=2, t_end=150.0, save_every=10)

QUICK = replace(CONFIG, N=8, t_end=4.0, save_every=8)
