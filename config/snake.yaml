# ROS 2 parameters of the wheeled-snake node suite (use with --ros-args --params-file).
# Every value is the node's declared default; `ros2 param describe <node> <name>`
# shows the same description, unit and range, docs/ros.md tables them. A null of
# the configuration classes is spelled as the comment says (ROS cannot hold None).
# The recorder's output (the bag folder) is per run: --output DIR / -p output:=DIR.
# A section '/**/NAME:' is the node NAME in any namespace (also under -r __ns:=/snake1).
# Generated from the declared schema by scripts/gen_config.py (edit the dataclass, then run it);
# test/test_config_schema.py checks that this file equals its output.

/**:
  ros__parameters:
    robot:
      n_links: 10                   # [-] >= 3, <= 1000; number of links (link 1 carries the head)
      m: 0.68                       # [kg] > 0; link mass
      l: 0.5                        # [m] > 0; HALF link length (links are 2 l long)
      J: 0.0058                     # [kg m^2] > 0; link moment of inertia about its centre
      D_xy: 0.001                   # [kg/s] >= 0; wheel translational friction
      D_theta: 0.0084               # [kg m^2/s] >= 0; link rotational friction
      D_phi: 0.0                    # [kg m^2/s] >= 0; joint friction
      f_max: 500.0                  # [N] > 0; side force a wheel carries without slipping

/**/simulator:
  ros__parameters:
    dt_s: 0.001                     # [s] > 0, <= 1; physics step of the fixed-step RK4 integrator
    control_period_s: 0.01          # [s] > 0, <= 10; torque zero-order hold and report period; an
                                    #   integer multiple of dt_s
    initial:
      phi_rad: [0.0]                # [rad]; [0.0] = the serpenoid posture of eq. (21) (a = 0.3 rad,
                                    #   T = 1); joint angles phi_1..phi_{n-1} (n_links - 1 entries)
      heading_rad: 0.0              # [rad] >= -10, <= 10; mean link angle (0.0 = body along +x)
      head_xy_m: [0.0, 0.0]         # [m] 2 entries; head r = front tip of link 1 (x, y)
      head_velocity_mps: [0.05, 0.0]  # [m/s] 2 entries; head velocity r_dot (x, y), world frame;
                                      #   small but not zero: w_m = c |r_dot| / v vanishes at rest
    contact:
      model: exact                  # exact | coulomb; exact: no sideslip at any force; coulomb:
                                    #   wheels slide when |f_i| > mu m g
      mu: 2.0                       # [-] > 0; coulomb: static lateral friction coefficient
      mu_kinetic: 0.0               # [-] > 0; 0.0 = mu; coulomb: kinetic lateral friction
                                    #   coefficient (<= mu)
      g_mps2: 9.81                  # [m/s^2] > 0; coulomb: gravity; the normal load of a wheel is m
                                    #   g
    mode: lockstep                  # lockstep | free_running; stepping mode
    real_time_factor: 1.0           # [-] > 0, <= 1000; free_running: sim time per wall time
    command_timeout_s: 0.05         # [s] > 0, <= 3600; free_running: a command older than this (sim
                                    #   time) gives zero torque
    lockstep_timeout_s: 1.0         # [s] > 0, <= 3600; lockstep: wall time to wait for the answer
                                    #   to a state before stepping with zero torque
    republish_period_s: 0.5         # [s] > 0, <= 60; lockstep: re-publish a state not answered yet
                                    #   this often (wall): before the first command, and while waiting
                                    #   for an answer that may have been lost
    marker_period_s: 0.1            # [s] >= 0, <= 3600; markers every this much sim time; 0 = none
    clock_period_s: 0.01            # [s] >= 0, <= 3600; publish /clock with the first state at or
                                    #   after every this much sim time (the time of use_sim_time nodes
                                    #   advances in these steps); 0 = with every state
    side_forces_period_s: 0.01      # [s] >= 0, <= 3600; publish side_forces with the first state at
                                    #   or after every this much sim time; 0 = with every state
    publish_period_s: 0.01          # [s] >= 0, <= 3600; real-time mode (snake-realtime) only:
                                    #   publish joint_states, head_pose, head_twist, joint_commands,
                                    #   manipulability and alpha_m every this much sim time (0 = every
                                    #   period; the bag holds every period regardless); the separate
                                    #   simulator publishes every state
    trail_length: 300               # [-] >= 0, <= 100000; head trail points kept for the markers,
                                    #   one per marker_period_s of sim time
    diagnostics_period_s: 1.0       # [s] > 0, <= 3600; diagnostics every this much wall time
    max_lag_s: 0.05                 # [s] >= 0, <= 10; free_running: most lag behind wall time that
                                    #   is caught up by stepping several periods at once; a larger lag
                                    #   is dropped and counted
    latency_window: 2000            # [-] >= 10, <= 1000000; state-to-command latencies kept for the
                                    #   statistics on /diagnostics
    recorder_window_states: 0       # [-] >= 0, <= 100000; lockstep: step at most this many states
                                    #   past the newest one the recorder reports written
                                    #   (record_progress), so a lockstep bag holds every state at any
                                    #   load (keep it below the recorder's history depth, 1000); after
                                    #   lockstep_timeout_s without progress it steps on, warning; 0 =
                                    #   do not wait for a recorder (snake-bringup sets 100 when
                                    #   recording)
    monitor_window_states: 0        # [-] >= 0, <= 8; lockstep: step at most this many states past
                                    #   the newest one the manipulability monitor has answered (the
                                    #   stamps of its alpha_m), so its outputs hold every state at any
                                    #   load (keep it below its state history depth, 10); after
                                    #   lockstep_timeout_s without progress it steps on, warning; 0 =
                                    #   do not wait for a monitor (snake-bringup sets 5)
    start_joint_states_subscribers: 1  # [-] >= 0, <= 1000; hold t = 0 (publish no state, step
                                       #   nothing) until this many subscribers of each of
                                       #   joint_states, head_pose and head_twist are matched
                                       #   (controller, manipulability, recorder)
    start_joint_commands_publishers: 1  # [-] >= 0, <= 1000; hold t = 0 until this many publishers
                                        #   of joint_commands are matched (the controller)
    stop_at_s: 0.0                  # [s] >= 0, <= 1000000000; stop stepping after the state at the
                                    #   last period at or before this sim time (states t = 0 ..
                                    #   stop_at_s inclusive: 3001 states for 30 s at 100 Hz; /clock
                                    #   reaches it); the node keeps running until stopped; 0 = step
                                    #   until stopped (snake-bringup --duration sets it)
    start_timeout_s: 30.0           # [s] >= 0, <= 86400; start anyway, with a warning, after
                                    #   waiting this long (wall) for the peers; 0 = wait indefinitely
    executor: events                # events | single_threaded; executor spinning the node: events =
                                    #   rclpy.experimental.EventsExecutor (lower latency),
                                    #   single_threaded = rclpy.executors.SingleThreadedExecutor

/**/controller:
  ros__parameters:
    kind: proposed                  # controller: proposed | ordinary (head tracking with that
                                    #   manipulability term), none (tracking only), serpenoid (the
                                    #   baseline), or an installed plugin's PACKAGE/NAME
                                    #   (docs/plugins.md)
    k_per_s: 1.0                    # [1/s] > 0; velocity gain k of eq. (22)
    v_mps: 0.35                     # [m/s] > 0; desired head speed v = |v_t|
    w_t: 1.0                        # [-] >= 0; weight of alpha_t in eq. (23)
    c_wm: 0.3                       # [-] >= 0; c in w_m = c |r_dot| / v
    n_directions: 16                # [-] >= 2, <= 360; candidate directions K of alpha_m
    alpha_m_frame: velocity         # velocity | world; frame of the alpha_m candidate directions:
                                    #   velocity (start at r_dot), world (start at +x)
    horizon_s: 0.5                  # [s] > 0, <= 60; rollout horizon H of the alpha_m search
    rollout_steps: 5                # [-] >= 1, <= 10000; RK4 steps over the horizon
    alpha_m_norm_mps2: 1.0          # [m/s^2] > 0; |alpha_m|
    lookahead_m: 2.0                # [m] > 0; look-ahead distance L of the guidance law
    tau_max_Nm: 0.0                 # [N m] > 0; 0.0 = no limit; per-joint torque limit |tau_j| <=
                                    #   tau_max
    rcond: 1.0e-10                  # [-] >= 0, < 1; relative eigenvalue cut-off of (F^T E)^+ in eq.
                                    #   (24)
    pinv_rcond: 1.0e-10             # [-] >= 0, < 1; relative cut-off of X^+ in eq. (19)
    plugin_config: ""               # a controller plugin's settings: path of a YAML or JSON file it
                                    #   reads (empty: none; the built-in kinds ignore it;
                                    #   docs/plugins.md)
    serpenoid:
      a_rad: 0.3                    # [rad] >= 0, < 3.141592653589793; joint amplitude a
      T_waves: 1.0                  # [-] > 0; body waves T along the n links
      omega_radps: -0.22            # [rad/s] >= -100, <= 100; angular frequency omega; < 0 moves
                                    #   head first
      kp_Nm_per_rad: 5.0            # [N m/rad] >= 0; joint PD proportional gain Kp
      kd_Nms_per_rad: 0.5           # [N m s/rad] >= 0; joint PD derivative gain Kd
      phase0_rad: 0.0               # [rad] >= -100, <= 100; phase at t = 0
    diagnostics_period_s: 1.0       # [s] > 0, <= 3600; diagnostics every this much wall time
    executor: events                # events | single_threaded; executor spinning the node: events =
                                    #   rclpy.experimental.EventsExecutor (lower latency),
                                    #   single_threaded = rclpy.executors.SingleThreadedExecutor

/**/manipulability:
  ros__parameters:
    measure: proposed               # proposed | ordinary; measure of sigma2 and of the alpha_m
                                    #   search
    k_per_s: 1.0                    # [1/s] > 0; velocity gain k of eq. (22)
    v_mps: 0.35                     # [m/s] > 0; desired head speed v = |v_t|
    w_t: 1.0                        # [-] >= 0; weight of alpha_t in eq. (23)
    c_wm: 0.3                       # [-] >= 0; c in w_m = c |r_dot| / v
    n_directions: 16                # [-] >= 2, <= 360; candidate directions K of alpha_m
    alpha_m_frame: velocity         # velocity | world; frame of the alpha_m candidate directions:
                                    #   velocity (start at r_dot), world (start at +x)
    horizon_s: 0.5                  # [s] > 0, <= 60; rollout horizon H of the alpha_m search
    rollout_steps: 5                # [-] >= 1, <= 10000; RK4 steps over the horizon
    alpha_m_norm_mps2: 1.0          # [m/s^2] > 0; |alpha_m|
    lookahead_m: 2.0                # [m] > 0; look-ahead distance L of the guidance law
    pinv_rcond: 1.0e-10             # [-] >= 0, < 1; relative cut-off of X^+ in eq. (19)
    marker_period_s: 0.1            # [s] >= 0, <= 3600; markers every this much sim time; 0 = none
    detail_period_s: 0.01           # [s] >= 0, <= 3600; publish manipulability_detail (both
                                    #   measures) with the first state at or after every this much sim
                                    #   time; 0 = with every state
    ellipse_scale_m: 0.5            # [m] > 0; drawn length of the ellipse's major semi-axis
    diagnostics_period_s: 1.0       # [s] > 0, <= 3600; diagnostics every this much wall time
    executor: events                # events | single_threaded; executor spinning the node: events =
                                    #   rclpy.experimental.EventsExecutor (lower latency),
                                    #   single_threaded = rclpy.executors.SingleThreadedExecutor

/**/recorder:
  ros__parameters:
    topics:                         # at least 1 entry; topics to record (resolved against the
                                    #   node's namespace and remaps); default: every suite topic
      - /clock
      - joint_states
      - head_pose
      - head_twist
      - side_forces
      - wheel_slip
      - markers
      - manipulability
      - manipulability_detail
      - alpha_m
      - goal_path
      - goal_accepted
      - joint_commands
      - /diagnostics
    compression: zstd               # zstd | lz4 | none; MCAP chunk compression
    flush_period_s: 0.2             # [s] >= 0, <= 60; close the open chunk and hand it to the OS
                                    #   this often (wall); a SIGKILL loses at most about this much; 0
                                    #   = only on close
    split_size_mb: 0.0              # [MiB] >= 0, <= 1000000; start a new file NAME_<k>.mcap before
                                    #   it would exceed this size; 0 = no split by size
    split_duration_s: 0.0           # [s] >= 0, <= 10000000; start a new file when its messages span
                                    #   more than this (log time); 0 = no split by duration
    discovery_period_s: 0.5         # [s] > 0, <= 60; look for publishers of wanted topics this
                                    #   often (wall)
    executor: single_threaded       # single_threaded | events; executor spinning the recorder:
                                    #   single_threaded stores the DDS source timestamp as
                                    #   publish_time; events (rclpy.experimental.EventsExecutor,
                                    #   several times the message rate) cannot pass message info in
                                    #   this rclpy, so publish_time is the wall time of reception

/**/foxglove:
  ros__parameters:
    host: 127.0.0.1                 # address the WebSocket server binds (an IP address; the server
                                    #   is unauthenticated, so anything but loopback exposes the suite
                                    #   to the network)
    port: 8765                      # [-] >= 0, <= 65535; TCP port of the WebSocket server; 0 = any
                                    #   free port (the log line 'listening on ws://...' names it)
    namespaces:                     # at least 1 entry; the robots shown: the namespace of each
                                    #   robot's topics, resolved against the node's namespace like a
                                    #   topic name ('.' = the node's own, snake1 = <node
                                    #   namespace>/snake1, /snake2 as it is); several draw several
                                    #   robots in one scene (snake-foxglove --namespace NS, repeated)
      - .
    rate_hz:
      clock: 10.0                   # [Hz] >= 0, <= 1000000; forward /clock at most this often
                                    #   (wall); 0 = every message
      joint_states: 50.0            # [Hz] >= 0, <= 1000000; forward joint_states at most this often
                                    #   (wall); 0 = every message
      head_pose: 50.0               # [Hz] >= 0, <= 1000000; forward head_pose at most this often
                                    #   (wall); 0 = every message
      head_twist: 50.0              # [Hz] >= 0, <= 1000000; forward head_twist at most this often
                                    #   (wall); 0 = every message
      side_forces: 50.0             # [Hz] >= 0, <= 1000000; forward side_forces at most this often
                                    #   (wall); 0 = every message
      wheel_slip: 50.0              # [Hz] >= 0, <= 1000000; forward wheel_slip at most this often
                                    #   (wall); 0 = every message
      markers: 0.0                  # [Hz] >= 0, <= 1000000; forward markers at most this often
                                    #   (wall); 0 = every message
      manipulability: 50.0          # [Hz] >= 0, <= 1000000; forward manipulability at most this
                                    #   often (wall); 0 = every message
      manipulability_detail: 50.0   # [Hz] >= 0, <= 1000000; forward manipulability_detail at most
                                    #   this often (wall); 0 = every message
      alpha_m: 50.0                 # [Hz] >= 0, <= 1000000; forward alpha_m at most this often
                                    #   (wall); 0 = every message
      goal_path: 0.0                # [Hz] >= 0, <= 1000000; forward goal_path at most this often
                                    #   (wall); 0 = every message
      goal_accepted: 0.0            # [Hz] >= 0, <= 1000000; forward goal_accepted at most this
                                    #   often (wall); 0 = every message
      joint_commands: 50.0          # [Hz] >= 0, <= 1000000; forward joint_commands at most this
                                    #   often (wall); 0 = every message
      diagnostics: 0.0              # [Hz] >= 0, <= 1000000; forward /diagnostics at most this often
                                    #   (wall); 0 = every message
    scene_period_s: 0.1             # [s] > 0, <= 60; publish the 3D scene this often (wall), when a
                                    #   new state arrived
    trail_period_s: 0.05            # [s] >= 0, <= 60; add a head position to the trail every this
                                    #   much sim time (0 = every head_pose)
    trail_points: 2000              # [-] >= 2, <= 1000000; head positions kept in the trail
    force_scale_m_per_N: 0.0        # [m/N] >= 0; drawn length of a side-force arrow per newton; 0 =
                                    #   from the run's own forces (the median over the last 100 scenes
                                    #   of each scene's largest |f_i| is drawn 0.4-1 force_arrow_m
                                    #   long; the scene shows the scale)
    force_arrow_m: 1.0              # [m] > 0, <= 100; with force_scale_m_per_N = 0: drawn length of
                                    #   a typical largest side force (the scale is rounded to 1, 2 or
                                    #   5 times a power of ten newtons per metre)
    force_warn_fraction: 0.8        # [-] > 0, <= 1; a side-force arrow turns red when |f_i| exceeds
                                    #   this fraction of f_max
    alpha_m_scale_m_per_mps2: 0.5   # [m/(m/s^2)] > 0; drawn length of the alpha_m arrow per m/s^2
    goal_ray_m: 50.0                # [m] >= 0, <= 1000000; the goal's first and last segments are
                                    #   drawn extended by this much (the controller follows them as
                                    #   rays)
    diagnostics_period_s: 1.0       # [s] > 0, <= 3600; diagnostics every this much wall time
    executor: events                # events | single_threaded; executor spinning the node: events =
                                    #   rclpy.experimental.EventsExecutor (lower latency),
                                    #   single_threaded = rclpy.executors.SingleThreadedExecutor
