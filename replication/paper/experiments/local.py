"""Section 6, local feedback of radius R (figure 5): N = 40 agents (paper).

The control is the true local mean over the ball of radius R, eq.
(truncated_perturbation), gamma = 1, as in the paper's figures.

Choices the paper leaves open, and why:
* R in {0, 0.5, 1, 1.5, 2, 10}: R = 0 is the uncontrolled model; at X0 = 1 the
  initial flock has diameter about 4.5, so R = 10 covers it at all times and acts
  like total feedback; the radii in between show the partial flocking regime.
* X0 = 1, V0 = 1 (outside every certified region for R <= 2), seed 3, T = 100.
"""
from dataclasses import replace

from ...engine.controls import Local
from .trajectories import TrajectoryConfig

CONFIG = TrajectoryConfig(
    name="local",
    runs=tuple((f"R{R:g}", Local(R=R, gamma=1.0, form="mean")) for R in (0, 0.5, 1, 1.5, 2, 10)),
    N=40, X0=1.0, V0=1.0, seed=3, t_end=100.0, save_every=10)

QUICK = replace(CONFIG, N=8, t_end=4.0, save_every=8)
