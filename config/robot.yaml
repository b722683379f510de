# Physical parameters of the wheeled snake (snake_model.SnakeParams), SI units.
# Values of Section 4 of Date, Hoshi and Sampei. l is the HALF link length.
robot:
  n_links: 10          # number of links (>= 3); link 1 carries the head
  m: 0.68              # link mass [kg]
  l: 0.5               # half link length [m] (links are 2 l = 1.0 m long)
  J: 5.8e-3            # link moment of inertia about its centre [kg m^2]
  D_xy: 1.0e-3         # wheel translational friction [kg/s]
  D_theta: 8.4e-3      # link rotational friction [kg m^2/s]
  D_phi: 0.0           # joint friction [kg m^2/s]
  f_max: 500.0         # side force a wheel carries without slipping [N]
