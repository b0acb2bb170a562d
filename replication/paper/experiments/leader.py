"""Section 6, leader-based feedback (figures 1 and 2).

``u_i = -(v_i - mean_i)``, ``mean_i = (1 - q) v_i + q v_1`` (Leader, gamma = 1,
leader = agent 0), N = 100 agents (paper), four leader weights q.

Choices the paper leaves open, and why:
* q in {0.05, 0.1, 0.25, 1}: from a weak leader to the leader being the whole
  local average; the theory predicts V <= V0 exp(-2 q t), so the weakest needs
  t ~ 115 to gain the 1e-5 factor of the consensus test.
* X0 = 1, V0 = 1: far outside the uncontrolled Ha-Ha-Kim region (for N = 100,
  X0 = 1 it certifies only V0 <= 2.5e-5), so any consensus is the control's work.
* T = 150, dt = 0.05 (as in the region maps), a frame every 0.5 time units.
"""
from dataclasses import replace

from ...engine.controls import Leader
from .trajectories import TrajectoryConfig

CONFIG = TrajectoryConfig(
    name="leader",
    runs=tuple((f"q{q:g}", Leader(q=q, gamma=1.0, leader=0)) for q in (0.05, 0.1, 0.25, 1.0)),
    N=100, X0=1.0, V0=1.0, seed=1, t_end=150.0, save_every=10)

QUICK = replace(CONFIG, N=8, t_end=4.0, save_every=8)
