# Simulator settings (snake_sim.core.SimConfig), SI units. Loaded with
# snake_sim.core.load_sim_config("config/sim.yaml"). The robot's physical
# parameters are in config/robot.yaml under `robot:`.
sim:
  dt_s: 0.001              # physics step of the fixed-step RK4 integrator [s]
  control_period_s: 0.01   # torque zero-order hold and report period [s] (100 Hz);
                           # must be an integer multiple of dt_s
  initial:                 # state at t = 0
    # Posture: give at most one of phi_rad (n_links - 1 joint angles [rad]) and
    # theta_rad (n_links absolute link angles [rad]); with both null the
    # serpenoid posture of eq. (21) below is used. The straight posture
    # (all phi = 0) is singular: the manipulability sigma2 is 0 there.
    phi_rad: null
    theta_rad: null
    heading_rad: 0.0       # mean link angle [rad] (0.0 = body along +x); must
                           # stay 0.0 when theta_rad is given
    serpenoid_a_rad: 0.3   # joint amplitude a [rad] of the default posture
    serpenoid_T: 1.0       # body waves T along the n links (dimensionless)
    serpenoid_omega_t_rad: 0.0  # phase omega t [rad]
    head_xy_m: [0.0, 0.0]  # head r = front tip of link 1 [m]
    head_velocity_mps: [0.05, 0.0]  # head velocity r_dot [m/s], world frame. Small
                           # but not zero: the controller's manipulability
                           # weight w_m = 0.3 |r_dot| / v vanishes at rest. Any
                           # r_dot respects no sideslip (theta_dot = F r_dot).
