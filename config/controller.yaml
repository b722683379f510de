# Controller of the wheeled snake (snake_controller.config.ControllerConfig), SI units.
# Head tracking with the manipulability term, Section 4 of Date, Hoshi and Sampei:
#   alpha_t = k (v_t - r_dot)                       (eq. 22), |v_t| = v toward the path
#   alpha   = w_t alpha_t + w_m alpha_m, w_m = c |r_dot| / v                 (eq. 23)
#   tau     = (F^T E)^+ [M~ alpha + (C~ + D~) r_dot]                        (eq. 24)
# alpha_m: the best of n_directions evenly spaced directions (norm alpha_m_norm_mps2),
# each scored by sigma2 of `measure` at the posture predicted horizon_s ahead
# (rollout_steps RK4 steps of theta_dot = F(theta) r_dot). Read with
# snake_controller.config.load_controller_config(path).
# Generated from the declared schema by scripts/gen_config.py (edit the dataclass, then run it);
# test/test_config_schema.py checks that this file equals its output.
controller:
  k_per_s: 1.0                  # [1/s] > 0; velocity gain k of eq. (22)
  v_mps: 0.35                   # [m/s] > 0; desired head speed v = |v_t|
  w_t: 1.0                      # [-] >= 0; weight of alpha_t in eq. (23)
  c_wm: 0.3                     # [-] >= 0; c in w_m = c |r_dot| / v
  measure: proposed             # proposed | ordinary | none; manipulability measure: proposed (side
                                #   force, eq. 20), ordinary (eq. 13), none (alpha_m = 0)
  n_directions: 16              # [-] >= 2, <= 360; candidate directions K of alpha_m
  alpha_m_frame: velocity       # velocity | world; frame of the alpha_m candidate directions:
                                #   velocity (start at r_dot), world (start at +x)
  horizon_s: 0.5                # [s] > 0, <= 60; rollout horizon H of the alpha_m search
  rollout_steps: 5              # [-] >= 1, <= 10000; RK4 steps over the horizon
  alpha_m_norm_mps2: 1.0        # [m/s^2] > 0; |alpha_m|
  lookahead_m: 2.0              # [m] > 0; look-ahead distance L of the guidance law
  tau_max_Nm: null              # [N m] > 0; null = no limit; per-joint torque limit |tau_j| <=
                                #   tau_max
  rcond: 1.0e-10                # [-] >= 0, < 1; relative eigenvalue cut-off of (F^T E)^+ in eq.
                                #   (24)
  pinv_rcond: 1.0e-10           # [-] >= 0, < 1; relative cut-off of X^+ in eq. (19)
  control_rate_hz: 100.0        # [Hz] > 0; rate at which a node calls compute
  plugin_config: ""             # a controller plugin's settings: path of a YAML or JSON file it
                                #   reads (empty: none; the built-in kinds ignore it; docs/plugins.md)
  serpenoid:                    # baseline: joint PD to phi_ref_i = a sin(omega t + phase0 + 2 pi T
                                #   (i-1)/n)
    a_rad: 0.3                  # [rad] >= 0, < 3.141592653589793; joint amplitude a
    T_waves: 1.0                # [-] > 0; body waves T along the n links
    omega_radps: -0.22          # [rad/s] >= -100, <= 100; angular frequency omega; < 0 moves head
                                #   first
    kp_Nm_per_rad: 5.0          # [N m/rad] >= 0; joint PD proportional gain Kp
    kd_Nms_per_rad: 0.5         # [N m s/rad] >= 0; joint PD derivative gain Kd
    phase0_rad: 0.0             # [rad] >= -100, <= 100; phase at t = 0
  path:                         # desired head path
    kind: line                  # line | polyline | circle; kind of path
    start: [0.0, 0.0]           # [m] 2 entries; line: a point of the line
    direction: [1.0, 0.0]       # [-] 2 entries; line: direction of travel
    points: []                  # [m]; polyline: waypoints [[x, y], ...], at least 2
    center: [0.0, 0.0]          # [m] 2 entries; circle: centre
    radius_m: 5.0               # [m] > 0; circle: radius
    ccw: true                   # circle: travel counter-clockwise
