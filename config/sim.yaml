# Simulator settings (snake_sim.core.SimConfig), SI units. Read with
# snake_sim.core.load_sim_config(path); the robot is in config/robot.yaml.
# Posture: give at most one of phi_rad and theta_rad; with both null the serpenoid
# posture of eq. (21) (serpenoid_*) is used. The straight posture (all phi = 0) is
# singular: the manipulability sigma2 is 0 there.
# Generated from the declared schema by scripts/gen_config.py (edit the dataclass, then run it);
# test/test_config_schema.py checks that this file equals its output.
sim:
  dt_s: 0.001                   # [s] > 0, <= 1; physics step of the fixed-step RK4 integrator
  control_period_s: 0.01        # [s] > 0, <= 10; torque zero-order hold and report period; an
                                #   integer multiple of dt_s
  initial:                      # state at t = 0
    phi_rad: null               # [rad]; null = the serpenoid posture of eq. (21) (a = 0.3 rad, T =
                                #   1); joint angles phi_1..phi_{n-1} (n_links - 1 entries)
    heading_rad: 0.0            # [rad] >= -10, <= 10; mean link angle (0.0 = body along +x)
    head_xy_m: [0.0, 0.0]       # [m] 2 entries; head r = front tip of link 1 (x, y)
    head_velocity_mps: [0.05, 0.0]  # [m/s] 2 entries; head velocity r_dot (x, y), world frame;
                                    #   small but not zero: w_m = c |r_dot| / v vanishes at rest
    theta_rad: null             # [rad]; null = use phi_rad; absolute link angles (n_links entries)
    serpenoid_a_rad: 0.3        # [rad]; joint amplitude a of the default posture
    serpenoid_T: 1.0            # [-]; body waves T of the default posture
    serpenoid_omega_t_rad: 0.0  # [rad]; phase omega t of the default posture
  contact:                      # wheel contact model
    model: exact                # exact | coulomb; exact: no sideslip at any force; coulomb: wheels
                                #   slide when |f_i| > mu m g
    mu: 2.0                     # [-] > 0; coulomb: static lateral friction coefficient
    mu_kinetic: null            # [-] > 0; null = mu; coulomb: kinetic lateral friction coefficient
                                #   (<= mu)
    g_mps2: 9.81                # [m/s^2] > 0; coulomb: gravity; the normal load of a wheel is m g
