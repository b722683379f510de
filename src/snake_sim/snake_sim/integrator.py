"""Compiled fixed-step RK4 integrator of the wheeled snake (numba, no validation).

State. The simulator integrates the state layout of :mod:`snake_model.state`,
augmented by two energy accumulators::

    z = [theta_1 .. theta_n, x_F, y_F, x_F_dot, y_F_dot, W, Q]      shape (n + 6,)

theta absolute link angles [rad], r = (x_F, y_F) the head (front tip of link 1)
[m], r_dot its velocity [m/s], W the work done by the joint actuators [J] and
Q the energy dissipated by friction [J] since the accumulators were zeroed.

Dynamics (eq. 5 with errata 2, 4 and 5 of ``docs/model.md``)::

    theta_dot = F(theta) r_dot                 no-sideslip constraint, exact by construction
    r_ddot    = M~^-1 (F^T E tau - (C~ + D~) r_dot)
    W_dot     = tau . phi_dot,                 phi_dot = E^T theta_dot
    Q_dot     = D_xy sum_i s_i^2 + D_theta sum_i theta_dot_i^2 + D_phi sum_j phi_dot_j^2

with s_i the speed of wheel i along its link. Because the wheels cannot slip
sideways, the ground constraint forces do no work and the kinetic energy
T = 1/2 r_dot^T M~ r_dot obeys T(t) - T(0) = W(t) - Q(t) exactly; RK4 keeps it
to its truncation error because W and Q are integrated with the same stages.

Integrator. Classic fourth-order Runge-Kutta with a fixed step h and the torque
held constant over the steps (zero-order hold)::

    k1 = f(z_k, tau)            k2 = f(z_k + h/2 k1, tau)
    k3 = f(z_k + h/2 k2, tau)   k4 = f(z_k + h k3, tau)
    z_{k+1} = z_k + h/6 (k1 + 2 k2 + 2 k3 + k4)

The first stage of step k+1 is the dynamics at the end state of step k with the
same torque; it is evaluated once and also gives the side forces there
(tail-to-head sweep of :func:`snake_model.kernels.side_force_sweep`), so the
slip check at every physics step costs one O(n) sweep and no extra dynamics
evaluation. The physics are the kernels of :mod:`snake_model.kernels`
(``link_terms``, ``reduced_terms``, ``solve2``, ``side_force_sweep``): the same
equations as :func:`snake_model.state_derivative`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from snake_model import kernels as K

__all__ = ["AUG", "rk4_hold", "rk4_step", "augmented_derivative", "derivative_into"]

#: Number of entries the augmented state z has beyond x = [theta, r, r_dot]: (W, Q).
AUG = 2


@njit(cache=True)
def derivative_into(z, tau, m, l, J, D_xy, D_theta, D_phi, zd):
    """Write dz/dt into ``zd`` (n + 6,) and return ``(link_terms, r_ddot)``."""
    n = z.shape[0] - 6
    lt = K.link_terms(z[:n], z[n + 2], z[n + 3], l)
    M, h, b = K.reduced_terms(lt, tau, m, J, D_xy, D_theta, D_phi)
    rdd = K.solve2(M, b - h)
    p_joint = 0.0
    p_diss = 0.0
    thd_prev = 0.0
    for i in range(n):
        thd = lt[i, K.C_THD]
        sp = lt[i, K.C_S]
        zd[i] = thd
        p_diss += D_xy * sp * sp + D_theta * thd * thd
        if i > 0:
            phd = thd - thd_prev
            p_joint += tau[i - 1] * phd
            p_diss += D_phi * phd * phd
        thd_prev = thd
    zd[n] = z[n + 2]
    zd[n + 1] = z[n + 3]
    zd[n + 2] = rdd[0]
    zd[n + 3] = rdd[1]
    zd[n + 4] = p_joint
    zd[n + 5] = p_diss
    return lt, rdd


@njit(cache=True)
def augmented_derivative(z, tau, m, l, J, D_xy, D_theta, D_phi):
    """dz/dt (n + 6,) of the augmented state at torque ``tau`` (n-1,) [N m]."""
    zd = np.empty(z.shape[0])
    derivative_into(z, tau, m, l, J, D_xy, D_theta, D_phi, zd)
    return zd


@njit(cache=True)
def rk4_step(z, tau, dt_s, m, l, J, D_xy, D_theta, D_phi, k1, k2, k3, k4, zt):
    """One RK4 step of ``dt_s`` in place: ``k1`` holds f(z) on entry and f(z_new) on return.

    ``k2``, ``k3``, ``k4``, ``zt``: (n + 6,) work arrays. Returns ``(link_terms, r_ddot)`` at
    the new state (for its side forces).
    """
    nz = z.shape[0]
    half = 0.5 * dt_s
    sixth = dt_s / 6.0
    for i in range(nz):
        zt[i] = z[i] + half * k1[i]
    derivative_into(zt, tau, m, l, J, D_xy, D_theta, D_phi, k2)
    for i in range(nz):
        zt[i] = z[i] + half * k2[i]
    derivative_into(zt, tau, m, l, J, D_xy, D_theta, D_phi, k3)
    for i in range(nz):
        zt[i] = z[i] + dt_s * k3[i]
    derivative_into(zt, tau, m, l, J, D_xy, D_theta, D_phi, k4)
    for i in range(nz):
        z[i] += sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    # first stage of the next step = dynamics at the new state
    return derivative_into(z, tau, m, l, J, D_xy, D_theta, D_phi, k1)


@njit(cache=True)
def force_peak(f, limit, f_max, peak):
    """The running peak side force and whether this step's forces exceed f_max.

    Returns ``(max(peak, max_i a_i), any_i a_i > f_max)`` with a_i = min(|f_i|, limit) [N]:
    ``limit`` is what the ground can carry (inf in the exact contact mode, mu m g in the
    coulomb mode), ``f_max`` the paper's side-force bound of the slip count.
    """
    exceeded = False
    for i in range(f.shape[0]):
        a = min(abs(f[i]), limit)
        if a > peak:
            peak = a
        if a > f_max:
            exceeded = True
    return peak, exceeded


@njit(cache=True)
def rk4_hold(z, tau, n_steps, dt_s, m, l, J, D_xy, D_theta, D_phi, f_max, f_out, zd_out):
    """Advance ``z`` in place by ``n_steps`` RK4 steps of ``dt_s`` with ``tau`` held.

    Args:
        z: (n + 6,) augmented state (layout in the module docstring), C-contiguous
            float64; overwritten with the state after ``n_steps`` steps.
        tau: (n - 1,) joint torques [N m], held over all the steps.
        n_steps: number of physics steps (>= 0; 0 only evaluates the outputs at z).
        dt_s: physics step h [s].
        m, l, J, D_xy, D_theta, D_phi: the fields of :class:`snake_model.SnakeParams`.
        f_max: side force bound [N]; a step slips when some |f_i| > f_max at its end.
        f_out: (n,) output, side forces f [N] at the final state with ``tau``.
        zd_out: (n + 6,) output, dz/dt at the final state with ``tau``
            (theta_dot [rad/s], r_dot, r_ddot [m/s^2], joint power, dissipation [W]).

    Returns:
        ``(slip_steps, max_abs_f_N, kinetic_energy_J)``: the number of steps whose
        end state has some |f_i| > f_max, the largest |f_i| over the end states
        of the steps (over the initial state when ``n_steps`` is 0), and the
        kinetic energy T = 1/2 sum (m s_i^2 + J theta_dot_i^2) at the final state.

    No input is validated: shapes, finiteness and parameters are the caller's job
    (:class:`snake_sim.core.Simulator` does it once per control period).
    """
    nz = z.shape[0]
    n = nz - 6
    k1 = np.empty(nz)
    k2 = np.empty(nz)
    k3 = np.empty(nz)
    k4 = np.empty(nz)
    zt = np.empty(nz)
    lt, rdd = derivative_into(z, tau, m, l, J, D_xy, D_theta, D_phi, k1)
    slip_steps = 0
    max_abs_f = 0.0
    if n_steps <= 0:
        f, _ = K.side_force_sweep(lt, rdd, tau, m, l, J, D_xy, D_theta, D_phi)
        max_abs_f, _ = force_peak(f, np.inf, f_max, max_abs_f)
    else:
        f = np.empty(n)
    for _ in range(n_steps):
        # k1 becomes the first stage of the next step; side forces at the new state
        lt, rdd = rk4_step(z, tau, dt_s, m, l, J, D_xy, D_theta, D_phi, k1, k2, k3, k4, zt)
        f, _ = K.side_force_sweep(lt, rdd, tau, m, l, J, D_xy, D_theta, D_phi)
        max_abs_f, slipped = force_peak(f, np.inf, f_max, max_abs_f)
        if slipped:
            slip_steps += 1
    for i in range(n):
        f_out[i] = f[i]
    for i in range(nz):
        zd_out[i] = k1[i]
    T = 0.0
    for i in range(n):
        sp = lt[i, K.C_S]
        thd = lt[i, K.C_THD]
        T += m * sp * sp + J * thd * thd
    return slip_steps, max_abs_f, 0.5 * T
