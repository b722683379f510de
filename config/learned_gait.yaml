# The learned gait of config/gait_search_exact.yaml (seed 7), trained in the exact contact mode:
# snake-gait-search --config config/gait_search_exact.yaml (docs/gait_search.md). Deployed as the
# controller snake_gym/learned_gait with controller.plugin_config naming this file.
family: serpenoid_pd_steer
n_links: 10
tau_max_Nm: 3.0
lookahead_m: 0.5
params:
  a_rad: 0.42475169037057103
  omega_radps: -0.2526261303446802
  T_waves: 0.6116736078385209
  kp_Nm_per_rad: 5.068205193448889
  kd_Nms_per_rad: 0.34605206254510223
  k_steer: -0.2718211589095081
training_return_m: 6.868376536106768
generation: 30
evals: 301
training_episodes:
- contact_model: exact
  mu: 1.6250954666046669
  heading_rad: 0.23832828058174532
- contact_model: exact
  mu: 1.7701409510034742
  heading_rad: -0.2328436534093894
- contact_model: exact
  mu: 1.277970282193581
  heading_rad: -0.032908125619470596
- contact_model: exact
  mu: 1.9750335537195014
  heading_rad: 0.23074034227126256
config:
  seed: 7
  env:
    n_links: 10
    episode_s: 10.0
    tau_max_Nm: 3.0
    contact_models:
    - exact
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
    train_episodes: 4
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
