# Controller of the wheeled snake (snake_controller.ControllerConfig), SI units.
# Head tracking with the manipulability term, Section 4 of Date, Hoshi and Sampei:
#   alpha_t = k (v_t - r_dot)                       (eq. 22), |v_t| = v toward the path
#   alpha   = w_t alpha_t + w_m alpha_m, w_m = c |r_dot| / v                 (eq. 23)
#   tau     = (F^T E)^+ [M~ alpha + (C~ + D~) r_dot]                        (eq. 24)
# alpha_m: the best of n_directions evenly spaced directions (norm alpha_m_norm_mps2), each
# scored by sigma2 of `measure` at the posture predicted horizon_s ahead (rollout_steps RK4
# steps of theta_dot = F(theta) r_dot with r_ddot held at w_t alpha_t + w_m alpha_m).
# The values below are the defaults of ControllerConfig (the paper's where it gives them).
controller:
  k_per_s: 1.0              # velocity gain k of eq. (22) [1/s] (paper: 1)
  v_mps: 0.35               # desired head speed v = |v_t| [m/s] (paper: 0.35)
  w_t: 1.0                  # weight of alpha_t in eq. (23) [-] (paper: 1)
  c_wm: 0.3                 # c in w_m = c |r_dot| / v [-] (paper: 0.3)
  measure: proposed         # proposed (side force, eq. 20) | ordinary (eq. 13) | none (alpha_m = 0)
  n_directions: 16          # candidate directions K of alpha_m [-]
  horizon_s: 0.5            # rollout horizon H [s] (short ~0.5 s behaves like the paper)
  rollout_steps: 5          # RK4 steps over the horizon [-] (h = 0.1 s)
  alpha_m_norm_mps2: 1.0    # |alpha_m| [m/s^2] (not given by the paper)
  lookahead_m: 2.0          # look-ahead distance L of the guidance law [m]
  tau_max_Nm: null          # per-joint torque limit |tau_j| <= tau_max [N m]; null = no limit
  rcond: 1.0e-10            # eigenvalue cut-off of (F^T E)^+ in eq. (24), relative [-]
  pinv_rcond: 1.0e-10       # singular-value cut-off of X^+ in eq. (19), relative [-]
  control_rate_hz: 100.0    # rate at which the controller node runs compute [Hz]
  serpenoid:                # baseline: joint PD to phi_ref_i = a sin(omega t + phase0 + 2 pi T (i-1)/n)
    a_rad: 0.3              # joint amplitude a [rad]
    T_waves: 1.0            # body waves along the n links T [-]
    omega_radps: -0.22      # angular frequency omega [rad/s]; < 0 moves the robot head first
    kp_Nm_per_rad: 5.0      # proportional gain Kp [N m/rad]
    kd_Nms_per_rad: 0.5     # derivative gain Kd [N m s/rad]
    phase0_rad: 0.0         # phase at t = 0 [rad]
  path:                     # desired head path
    kind: line              # line | polyline | circle
    start: [0.0, 0.0]       # line: a point of the line [m] (paper: the x axis)
    direction: [1.0, 0.0]   # line: direction of travel [-] (paper: toward +x)
    points: []              # polyline: waypoints [[x, y], ...] [m], at least 2
    center: [0.0, 0.0]      # circle: centre [m]
    radius_m: 5.0           # circle: radius [m]
    ccw: true               # circle: travel counter-clockwise
