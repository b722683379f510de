# Follow-up of the 30 s pilot (docs/robustness.md): the only corner where all three claims held
# in the paper's window was world-fixed alpha_m candidates, the near-straight start
# (eps = 0.1 rad) and horizon 0.5 s. This full 3^3 grid around it (look-ahead, |alpha_m|,
# directions) asks whether that corner is a region, and with 60 s runs it gives both windows
# (15-30 s from the run30s.* columns, 30-60 s).
#
#   snake-sweep config/sweeps/section4_world_straight_60s.yaml --out runs/world_straight
description: >-
  Neighbourhood of the pilot's passing corner: world frame, near-straight start (a = 0.1 rad,
  T = 1), horizon 0.5 s; look-ahead 1-3 m x |alpha_m| 0.5-1.5 m/s^2 x 8-24 directions.
duration_s: 60
controllers: [proposed, ordinary]
base:
  controller: {alpha_m_frame: world, horizon_s: 0.5}
  sim:
    initial: {serpenoid_a_rad: 0.1}
grid:
  controller.lookahead_m: [1.0, 2.0, 3.0]
  controller.alpha_m_norm_mps2: [0.5, 1.0, 1.5]
  controller.n_directions: [8, 16, 24]
