# Physical parameters of the wheeled snake (snake_model.SnakeParams), SI units: the
# values of Section 4 of Date, Hoshi and Sampei. l is the HALF link length.
# Read with snake_model.load_params(path).
# Generated from the declared schema by scripts/gen_config.py (edit the dataclass, then run it);
# test/test_config_schema.py checks that this file equals its output.
robot:
  n_links: 10                   # [-] >= 3, <= 1000; number of links (link 1 carries the head)
  m: 0.68                       # [kg] > 0; link mass
  l: 0.5                        # [m] > 0; HALF link length (links are 2 l long)
  J: 0.0058                     # [kg m^2] > 0; link moment of inertia about its centre
  D_xy: 0.001                   # [kg/s] >= 0; wheel translational friction
  D_theta: 0.0084               # [kg m^2/s] >= 0; link rotational friction
  D_phi: 0.0                    # [kg m^2/s] >= 0; joint friction
  f_max: 500.0                  # [N] > 0; side force a wheel carries without slipping
