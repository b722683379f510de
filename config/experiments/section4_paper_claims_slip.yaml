# The point that reproduces all three Section 4 claims (section4_paper_claims.yaml) on wheels
# that can slip: one cell of the friction study of docs/slip.md (bench/slip_study.py),
#
#   snake-experiment --compare --duration 60 --config config/experiments/section4_paper_claims_slip.yaml
#
# Contact: coulomb, mu = 0.3 (the lowest friction of the study; mu m g = 2.0 N per wheel).
# Torque limit: 1 N m per joint, for both controllers alike. Why (measured, docs/slip.md):
# without a limit every coulomb run of the study diverges within 0.1 s (the inverse dynamics
# of eq. 24 assume no sideslip and answer sliding wheels with ever larger torques); 1 N m is
# above every joint torque either controller commands in the no-slip runs once the start-up
# transient is over (at most 0.68 N m after t = 1 s), so it clips only the start and the
# answers to sliding.
controller:
  alpha_m_frame: world          # as section4_paper_claims.yaml
  tau_max_Nm: 1.0               # [N m] per-joint torque limit (reason above)
sim:
  initial:
    serpenoid_a_rad: 0.1        # as section4_paper_claims.yaml
  contact:
    model: coulomb
    mu: 0.3                     # static = kinetic lateral friction coefficient
