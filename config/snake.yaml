# ROS 2 parameters of the wheeled-snake node suite (use with --ros-args --params-file).
# Every value here is the node's declared default; the descriptions, units and ranges are
# declared in the nodes (ros2 param describe <node> <name>) and tabled in docs/ros.md.
# test/test_config_schema.py checks this file against the declared schemas.

/**:
  ros__parameters:
    robot:                      # snake_model.SnakeParams (paper, Section 4); same for every node
      n_links: 10               # number of links
      m: 0.68                   # link mass [kg]
      l: 0.5                    # HALF link length [m]
      J: 5.8e-3                 # link inertia about its centre [kg m^2]
      D_xy: 1.0e-3              # wheel translational friction [kg/s]
      D_theta: 8.4e-3           # link rotational friction [kg m^2/s]
      D_phi: 0.0                # joint friction [kg m^2/s]
      f_max: 500.0              # side force a wheel carries without slipping [N]

simulator:
  ros__parameters:
    dt_s: 0.001                 # physics step, RK4 [s]
    control_period_s: 0.01      # torque hold and state publication period [s] (100 Hz)
    mode: lockstep              # lockstep | free_running
    real_time_factor: 1.0       # free_running: sim time per wall time [-]
    command_timeout_s: 0.05     # free_running: older commands give zero torque [s, sim]
    lockstep_timeout_s: 1.0     # lockstep: wait this long for an answer, then zero torque [s, wall]
    republish_period_s: 0.5     # lockstep: re-publish an unanswered state this often [s, wall]
    marker_period_s: 0.1        # markers every this much sim time [s]
    trail_length: 300           # head trail points in the markers [-]
    initial:
      phi_rad: [0.0]            # [0.0] = default serpenoid posture (a = 0.3 rad, T = 1)
      heading_rad: 0.0          # mean link angle [rad]
      head_xy_m: [0.0, 0.0]     # head position [m]
      head_velocity_mps: [0.05, 0.0]  # head velocity [m/s]
    diagnostics_period_s: 1.0   # [s, wall]
    max_lag_s: 0.05             # free_running: lag caught up, more is dropped [s, wall]
    latency_window: 2000        # state-to-command latencies kept for /diagnostics [-]
    executor: events            # events | single_threaded

controller:
  ros__parameters:
    kind: proposed              # proposed | ordinary | none | serpenoid
    k_per_s: 1.0                # eq. (22) gain k [1/s]
    v_mps: 0.35                 # desired head speed v [m/s]
    w_t: 1.0                    # eq. (23) weight of alpha_t [-]
    c_wm: 0.3                   # w_m = c |r_dot| / v [-]
    n_directions: 16            # alpha_m candidates [-]
    horizon_s: 0.5              # alpha_m rollout horizon [s]
    rollout_steps: 5            # RK4 steps over the horizon [-]
    alpha_m_norm_mps2: 1.0      # |alpha_m| [m/s^2]
    lookahead_m: 2.0            # guidance look-ahead [m]
    tau_max_Nm: 0.0             # per-joint torque limit [N m]; 0 = none
    rcond: 1.0e-10              # cut-off of (F^T E)^+ [-]
    pinv_rcond: 1.0e-10         # cut-off of X^+ [-]
    serpenoid:
      a_rad: 0.3                # [rad]
      T_waves: 1.0              # [-]
      omega_radps: -0.22        # [rad/s]; < 0 moves head first
      kp_Nm_per_rad: 5.0        # [N m/rad]
      kd_Nms_per_rad: 0.5       # [N m s/rad]
      phase0_rad: 0.0           # [rad]
    diagnostics_period_s: 1.0   # [s, wall]
    executor: events            # events | single_threaded

manipulability:
  ros__parameters:
    measure: proposed           # proposed | ordinary
    k_per_s: 1.0                # [1/s]
    v_mps: 0.35                 # [m/s]
    w_t: 1.0                    # [-]
    c_wm: 0.3                   # [-]
    n_directions: 16            # [-]
    horizon_s: 0.5              # [s]
    rollout_steps: 5            # [-]
    alpha_m_norm_mps2: 1.0      # [m/s^2]
    lookahead_m: 2.0            # [m]
    pinv_rcond: 1.0e-10         # [-]
    marker_period_s: 0.1        # [s, sim]
    ellipse_scale_m: 0.5        # [m]
    diagnostics_period_s: 1.0   # [s, wall]
    executor: events            # events | single_threaded

recorder:                       # output (the bag folder) is per run: --output DIR / -p output:=DIR
  ros__parameters:
    topics:                     # every suite topic (snake_msgs_py.conventions.SUITE_TOPICS)
      - /clock
      - joint_states
      - head_pose
      - head_twist
      - side_forces
      - markers
      - manipulability
      - manipulability_detail
      - alpha_m
      - goal_path
      - joint_commands
      - /diagnostics
    compression: zstd           # zstd | lz4 | none (MCAP chunks)
    flush_period_s: 0.2         # a SIGKILL loses at most about this much [s, wall]
    split_size_mb: 0.0          # new file before this size [MiB]; 0 = no split
    split_duration_s: 0.0       # new file after this much log time [s]; 0 = no split
    discovery_period_s: 0.5     # look for late publishers this often [s, wall]
