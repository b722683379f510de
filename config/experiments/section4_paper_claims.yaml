# The point of the open choices that reproduces all three of the paper's Section 4 claims
# (docs/robustness.md, "Answer"): world-fixed alpha_m candidates and the near-straight start
# phi_i = 0.1 sin(2 pi (i-1)/n); every other setting is the shipped default (exact contact,
# no torque limit, horizon 0.5 s, look-ahead 2 m, |alpha_m| = 1 m/s^2, 16 directions).
# It is an isolated point, not a region: its neighbours along n_directions and
# alpha_m_norm_mps2 fail one claim each (docs/robustness.md). Run both measures with
#
#   snake-experiment --compare --duration 60 --config config/experiments/section4_paper_claims.yaml
#
# Format: docs/experiment.md, "--config FILE" (sections of config/robot.yaml, sim.yaml,
# controller.yaml; a missing key takes its default).
controller:
  alpha_m_frame: world          # candidates start at +x instead of at r_dot
sim:
  initial:
    serpenoid_a_rad: 0.1        # near-straight start (T = 1 by default), head at 0.05 m/s
