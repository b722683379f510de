family: serpenoid_pd_steer
n_links: 10
tau_max_Nm: 3.0
lookahead_m: 0.5
params:
  a_rad: 0.5670379780796262
  omega_radps: -10.235631903627768
  T_waves: 2.998960715605211
  kp_Nm_per_rad: 9.494095174276335
  kd_Nms_per_rad: 1.2460935233829211
  k_steer: -0.38540026339400413
training_return_m: 11.257703612601318
generation: 15
evals: 301
training_episodes:
- contact_model: exact
  mu: 1.6250954666046669
  heading_rad: 0.23832828058174532
- contact_model: coulomb
  mu: 1.6250954666046669
  heading_rad: 0.23832828058174532
- contact_model: exact
  mu: 1.7701409510034742
  heading_rad: -0.2328436534093894
- contact_model: coulomb
  mu: 1.7701409510034742
  heading_rad: -0.2328436534093894
config:
  seed: 7
  env:
    n_links: 10
    episode_s: 10.0
    tau_max_Nm: 3.0
    contact_models:
    - exact
    - coulomb
    mu_range:
    - 1.0
    - 2.0
    heading_range_rad:
    - -0.3
    - 0.3
  search:
    generations: 30
    popsize: 10
    sigma0: 0.25
    train_episodes: 2
    start:
      a_rad: 0.3
      omega_radps: -0.22
      T_waves: 1.0
      kp_Nm_per_rad: 5.0
      kd_Nms_per_rad: 0.5
      k_steer: 0.0
    bounds:
      a_rad:
      - 0.05
      - 1.0
      omega_radps:
      - -12.0
      - 0.0
      T_waves:
      - 0.5
      - 3.0
      kp_Nm_per_rad:
      - 0.5
      - 20.0
      kd_Nms_per_rad:
      - 0.0
      - 2.0
      k_steer:
      - -2.0
      - 2.0
  compare:
    seeds:
    - 101
    - 102
    - 103
    - 104
    - 105
    contact_models:
    - exact
    - coulomb
    controllers:
    - learned
    - serpenoid
    - proposed
    - proposed:1.0
