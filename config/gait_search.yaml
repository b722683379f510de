# CMA-ES gait search: snake-gait-search --config config/gait_search.yaml --out DIR
# (docs/gait_search.md). Same file, same seed => the same policy.yaml, curve.csv, compare.csv.
seed: 7

# The learning env (snake_gym.layout.EnvConfig fields; the rest keep their defaults).
env:
  n_links: 10
  episode_s: 10.0
  tau_max_Nm: 3.0
  contact_models: [exact, coulomb]
  mu_range: [1.0, 2.0]            # coulomb friction and f_ref = mu m g of the side-force cost
  heading_range_rad: [-0.3, 0.3]  # the goal line's heading, drawn per episode

search:
  generations: 30
  popsize: 10
  sigma0: 0.25            # in the box's normalized coordinates (the box spans 1.0)
  train_episodes: 2       # per contact model: 4 episodes per candidate
  # The first mean: the serpenoid baseline (snake_controller SerpenoidConfig defaults).
  start: {a_rad: 0.3, omega_radps: -0.22, T_waves: 1.0, kp_Nm_per_rad: 5.0,
          kd_Nms_per_rad: 0.5, k_steer: 0.0}
  bounds:
    a_rad: [0.05, 1.0]
    omega_radps: [-12.0, 0.0]
    T_waves: [0.5, 3.0]
    kp_Nm_per_rad: [0.5, 20.0]
    kd_Nms_per_rad: [0.0, 2.0]
    k_steer: [-2.0, 2.0]

# Held-out episodes: one per seed and contact model (both modes get the same draws).
compare:
  seeds: [101, 102, 103, 104, 105]
  contact_models: [exact, coulomb]
  # KIND:TAU_MAX: the baseline clips its own torques at TAU_MAX [N m] (docs/slip.md chose
  # 1 N m for the coulomb mode; without it the paper's controller diverges at the start)
  controllers: [learned, serpenoid, proposed, "proposed:1.0"]
