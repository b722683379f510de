"""snake_model: dynamics and manipulability of a wheeled snake robot.

Pure numpy/scipy (with numba-compiled O(n) kernels); imports no ROS.
Implements Date, Hoshi and Sampei, "Dynamic manipulability of a snake-like
robot with consideration of side force and its application to locomotion
control", with the corrections listed in ``docs/model.md``.

Arrays: theta (n,) absolute link angles [rad]; r, r_dot (2,) head (front tip
of link 1) position [m] and velocity [m/s]; tau (n-1,) joint torques [N m];
alpha (2,) head acceleration [m/s^2]; f (n,) side forces [N].
"""

from .dynamics import (
    DEFAULT_RCOND,
    F_dot,
    ReducedDynamics,
    dissipation_power,
    dynamics_with_side_forces,
    forward_dynamics,
    inverse_dynamics,
    joint_power,
    kinetic_energy,
    reduced_dynamics,
    side_force_terms,
    side_forces,
)
from .errors import ParameterError, SnakeModelError, StateError
from .kinematics import (
    E_matrix,
    F_matrix,
    constraint_matrices,
    joint_positions,
    link_angle_rates,
    phi_from_theta,
    theta_from_phi,
    wheel_positions,
    wheel_velocities,
)
from .manipulability import MEASURES, Manipulability, manipulability, manipulability_ellipse
from .params import SnakeParams, load_params, params_from_mapping
from .serpenoid import serpenoid_angles, serpenoid_theta
from .state import pack_state, state_derivative, state_size, unpack_state

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_RCOND",
    "MEASURES",
    "E_matrix",
    "F_dot",
    "F_matrix",
    "Manipulability",
    "ParameterError",
    "ReducedDynamics",
    "SnakeModelError",
    "SnakeParams",
    "StateError",
    "constraint_matrices",
    "dissipation_power",
    "dynamics_with_side_forces",
    "forward_dynamics",
    "inverse_dynamics",
    "joint_positions",
    "joint_power",
    "kinetic_energy",
    "link_angle_rates",
    "load_params",
    "manipulability",
    "manipulability_ellipse",
    "pack_state",
    "params_from_mapping",
    "phi_from_theta",
    "reduced_dynamics",
    "serpenoid_angles",
    "serpenoid_theta",
    "side_force_terms",
    "side_forces",
    "state_derivative",
    "state_size",
    "theta_from_phi",
    "unpack_state",
    "wheel_positions",
    "wheel_velocities",
]
