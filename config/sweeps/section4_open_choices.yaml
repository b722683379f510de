# Robustness of the paper's Section 4 claims to the choices it leaves open (docs/robustness.md).
#
#   snake-sweep config/sweeps/section4_open_choices.yaml --out runs/section4
#
# Design: the three two-way choices as a full factorial (grid: 2 x 2 x 2 = 8), crossed with
# an L9(3^4) orthogonal array over the four numeric choices (points: 9 rows, every level of
# every factor 3 times, every pair of levels of two factors once). The first level of each
# numeric factor is the shipped default, so the first row is the shipped controller.
# 8 x 9 = 72 points x 2 controllers = 144 runs of 60 s (docs/robustness.md: cost measured).
description: >-
  Section 4 open choices: alpha_m candidate frame, start posture (serpenoid a = 0.3 rad or
  near-straight eps = 0.1 rad, T = 1), start speed (0.05 m/s or at rest) in full; horizon
  0.1-2 s, look-ahead 0.5-4 m, |alpha_m| 0.5-2 m/s^2, 8-32 directions in an L9 array.
duration_s: 60
controllers: [proposed, ordinary]
base: {}
grid:
  controller.alpha_m_frame: [velocity, world]
  sim.initial.serpenoid_a_rad: [0.3, 0.1]
  sim.initial.head_velocity_mps: [[0.05, 0.0], [0.0, 0.0]]
points:
  - {controller.horizon_s: 0.5, controller.lookahead_m: 2.0, controller.alpha_m_norm_mps2: 1.0, controller.n_directions: 16}
  - {controller.horizon_s: 0.5, controller.lookahead_m: 0.5, controller.alpha_m_norm_mps2: 0.5, controller.n_directions: 8}
  - {controller.horizon_s: 0.5, controller.lookahead_m: 4.0, controller.alpha_m_norm_mps2: 2.0, controller.n_directions: 32}
  - {controller.horizon_s: 0.1, controller.lookahead_m: 2.0, controller.alpha_m_norm_mps2: 0.5, controller.n_directions: 32}
  - {controller.horizon_s: 0.1, controller.lookahead_m: 0.5, controller.alpha_m_norm_mps2: 2.0, controller.n_directions: 16}
  - {controller.horizon_s: 0.1, controller.lookahead_m: 4.0, controller.alpha_m_norm_mps2: 1.0, controller.n_directions: 8}
  - {controller.horizon_s: 2.0, controller.lookahead_m: 2.0, controller.alpha_m_norm_mps2: 2.0, controller.n_directions: 8}
  - {controller.horizon_s: 2.0, controller.lookahead_m: 0.5, controller.alpha_m_norm_mps2: 1.0, controller.n_directions: 32}
  - {controller.horizon_s: 2.0, controller.lookahead_m: 4.0, controller.alpha_m_norm_mps2: 0.5, controller.n_directions: 16}
