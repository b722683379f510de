"""Manipulability maps over serpenoid postures (Figs. 3-6 of Date, Hoshi and Sampei).

For each amplitude a [rad], undulation period T (body waves per n links) and
phase omega t [rad] the posture is the serpenoid of eq. (21) (erratum 10:
i runs over the n - 1 joints),

    phi_i = a sin(omega t + 2 pi T (i - 1) / n),   i = 1 .. n-1,

with the link angles shifted so that their mean is 0 (:func:`serpenoid_theta`;
sigma does not depend on the heading). The measure is sigma2, the minor
semi-axis of the manipulability ellipse:

* ``"ordinary"``: singular values of M~^-1 F^T E (eq. 13, erratum 6)
  [m/s^2 per N m];
* ``"proposed"``: singular values of M~^-1 F^T E X^+ N (eq. 20) with
  N = diag(max(f_max - |Y_i|, 0)) (eq. 18) [m/s^2].

Y(theta, r_dot) (eq. 16) needs a head velocity. The maps use
r_dot = v e_1 = v (cos theta_1, sin theta_1): the head moving along its own link
at the speed v (default 0.35 m/s, the paper's v), i.e. the velocity the wheels
allow when the body slides along itself. With f_max = 500 N the side forces
|Y_i| are far below f_max, so v hardly changes the proposed map.

Phase aggregate: the heat maps show the **mean over the sampled phases**
(:data:`PHASE_AGGREGATE`; ``median`` on request), i.e. the cycle average of
sigma2 along one period of a steady serpenoid gait. Phases are evenly spaced in
[0, 2 pi). Because the posture at omega t + pi is the mirror image of the one at
omega t (same sigma), an odd number K of phases samples the cycle as finely as
2K phases would. The posture at (n - T, omega t) is the mirror image of the one
at (T, -omega t), so phase-aggregated maps are symmetric about T = n / 2 (the
zigzag, phi_i alternating in sign) and the command looks for peaks in T <= n/2.

This module holds the computation only (:func:`compute_map`, :func:`evaluate_map`,
:func:`phase_aggregate`, :func:`peak_T`, :func:`self_crossing`); the plots
(:mod:`snake_study.map_plots`) and the command ``snake-maps``
(:mod:`snake_study.maps_cli`) live in the offline study, snake_study.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import kernels as K
from .errors import ParameterError
from .manipulability import DEFAULT_PINV_RCOND, FAST_PATH_TOL, MEASURES
from .params import SnakeParams

__all__ = [
    "CSV_COLUMNS",
    "DEFAULT_SPEED_MPS",
    "AGGREGATES",
    "PHASE_AGGREGATE",
    "MapValues",
    "PeakSummary",
    "ProgressFn",
    "UNITS_TEXT",
    "compute_map",
    "evaluate_map",
    "peak_T",
    "phase_aggregate",
    "phase_values",
    "self_crossing",
    "serpenoid_theta_grid",
]

CSV_COLUMNS = ("n_links", "a", "T", "omega_t", "sigma2_ordinary", "sigma2_proposed")
#: Head speed [m/s] used for Y (eq. 16) when none is given: the paper's v.
DEFAULT_SPEED_MPS = 0.35
#: How the heat maps aggregate the phases omega t (default; ``median`` is the alternative).
PHASE_AGGREGATE = "mean"
AGGREGATES = ("mean", "median")
#: Units of sigma2 of each measure, as plain text.
UNITS_TEXT = {"ordinary": "m/s^2/(N m)", "proposed": "m/s^2"}

ProgressFn = Callable[[int, int], None]


# --------------------------------------------------------------------------- pure part


def _as_grid(name: str, values, *, minimum: float | None = None) -> np.ndarray:
    arr = np.ascontiguousarray(values, dtype=np.float64)
    if arr.ndim != 1 or arr.size == 0:
        raise ParameterError(f"{name} must be a non-empty 1-D array, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ParameterError(f"{name} holds NaN or inf: {arr}")
    if minimum is not None and arr.min() < minimum:
        raise ParameterError(f"{name} must be >= {minimum}, got {arr.min()!r}")
    return arr


def phase_values(k: int) -> np.ndarray:
    """``k`` phases omega t = 2 pi j / k, j = 0 .. k-1 [rad], evenly spaced in [0, 2 pi)."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ParameterError(f"number of phases must be an integer >= 1, got {k!r}")
    return 2.0 * math.pi * np.arange(k) / k


def serpenoid_theta_grid(n_links: int, a_values, T_values, omega_t_values) -> np.ndarray:
    """Link angles (len(a), len(T), len(phases), n_links) [rad] of eq. (21).

    Same numbers as :func:`snake_model.serpenoid_theta` (heading 0: mean link
    angle 0) for every grid point, computed at once.
    """
    if isinstance(n_links, bool) or not isinstance(n_links, (int, np.integer)) or n_links < 3:
        raise ParameterError(f"n_links must be an integer >= 3, got {n_links!r}")
    a = _as_grid("a_values", a_values)
    T = _as_grid("T_values", T_values)
    w = _as_grid("omega_t_values", omega_t_values)
    i = np.arange(n_links - 1)
    # Same operation order as serpenoid_angles: a * sin(omega_t + 2 pi T i / n).
    wave = 2.0 * math.pi * T[:, None] * i[None, :] / n_links  # (nT, n-1)
    phi = a[:, None, None, None] * np.sin(w[None, None, :, None] + wave[None, :, None, :])
    theta = np.zeros(phi.shape[:3] + (n_links,))
    theta[..., 1:] = np.cumsum(phi, axis=-1)
    return theta - theta.mean(axis=-1, keepdims=True)


@dataclass(frozen=True)
class MapValues:
    """One measure over a grid; arrays (len(a), len(T), len(phases)).

    sigma1, sigma2: semi-axes of the ellipse (units of the measure).
    n_clamped: wheels with f_max - |Y_i| <= 0 (eq. 18; always 0 for "ordinary").
    near_x_rank_loss: X close to rank loss, ellipse computed with pinv(X).
    """

    measure: str
    sigma1: np.ndarray
    sigma2: np.ndarray
    n_clamped: np.ndarray
    near_x_rank_loss: np.ndarray


def evaluate_map(
    params: SnakeParams,
    a_values,
    T_values,
    omega_t_values,
    measure: str,
    speed_mps: float = DEFAULT_SPEED_MPS,
    *,
    rcond: float = DEFAULT_PINV_RCOND,
    progress: ProgressFn | None = None,
) -> MapValues:
    """Evaluate ``measure`` at every serpenoid posture of the grid.

    The head velocity is r_dot = speed_mps * e_1 (along the head link, toward
    the head). ``params.n_links`` sets the number of links. ``progress(done,
    total)`` is called after each amplitude row. Raises :class:`ParameterError`
    for an unknown measure, a bad grid (NaN, empty, a < 0) or a bad speed.
    Each point costs one call of :func:`snake_model.kernels.sigma_kernel`
    (the same numbers as :func:`snake_model.manipulability`).
    """
    if measure not in MEASURES:
        raise ParameterError(f"measure must be one of {MEASURES}, got {measure!r}")
    if not (isinstance(speed_mps, (int, float)) and math.isfinite(speed_mps) and speed_mps >= 0):
        raise ParameterError(f"speed_mps must be a finite number >= 0, got {speed_mps!r}")
    if not (0.0 <= rcond < 1.0):
        raise ParameterError(f"rcond must be in [0, 1), got {rcond!r}")
    a = _as_grid("a_values", a_values, minimum=0.0)
    T = _as_grid("T_values", T_values)
    w = _as_grid("omega_t_values", omega_t_values)
    theta = serpenoid_theta_grid(params.n_links, a, T, w)
    shape = theta.shape[:3]
    s1 = np.empty(shape)
    s2 = np.empty(shape)
    clamped = np.zeros(shape, dtype=np.int64)
    rank_loss = np.zeros(shape, dtype=bool)
    proposed = measure == "proposed"
    v = float(speed_mps)
    p = params
    for ia in range(shape[0]):
        for it in range(shape[1]):
            for k in range(shape[2]):
                th = theta[ia, it, k]
                c1 = math.cos(th[0])
                sn1 = math.sin(th[0])
                r = K.sigma_kernel(th, v * c1, v * sn1, p.m, p.l, p.J, p.D_xy, p.D_theta,
                                   p.D_phi, p.f_max, rcond, FAST_PATH_TOL, proposed)
                s1[ia, it, k] = r[0]
                s2[ia, it, k] = r[1]
                clamped[ia, it, k] = r[4]
                rank_loss[ia, it, k] = r[5]
        if progress is not None:
            progress(ia + 1, shape[0])
    return MapValues(measure, s1, s2, clamped, rank_loss)


def compute_map(
    params: SnakeParams,
    a_values,
    T_values,
    omega_t_values,
    measure: str,
    speed_mps: float = DEFAULT_SPEED_MPS,
    *,
    rcond: float = DEFAULT_PINV_RCOND,
    progress: ProgressFn | None = None,
) -> np.ndarray:
    """sigma2 of ``measure`` (len(a), len(T), len(phases)) over the serpenoid grid.

    Units: m/s^2 per N m ("ordinary"), m/s^2 ("proposed"). See
    :func:`evaluate_map` for the head velocity and the errors.
    """
    return evaluate_map(params, a_values, T_values, omega_t_values, measure, speed_mps,
                        rcond=rcond, progress=progress).sigma2


def phase_aggregate(values: np.ndarray, how: str = PHASE_AGGREGATE) -> np.ndarray:
    """The heat-map value: ``how`` ("mean" or "median") over the phase axis (last).

    (len(a), len(T), len(phases)) -> (len(a), len(T)). The mean is the cycle
    average of a steady gait (default); the median ignores the few phases where
    the proposed measure has sharp ridges or singular dips.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 3:
        raise ParameterError(f"values must be (len(a), len(T), len(phases)), got {values.shape}")
    if how == "mean":
        return values.mean(axis=-1)
    if how == "median":
        return np.median(values, axis=-1)
    raise ParameterError(f"phase aggregate must be one of {AGGREGATES}, got {how!r}")


def self_crossing(n_links: int, a_values, T_values, omega_t_values) -> np.ndarray:
    """True where the serpenoid body centreline crosses itself, (len(a), len(T), len(phases)).

    Links are the segments between consecutive joints (head tip, joints, tail
    tip); two links that do not share a joint must not intersect. The model
    (and the paper) ignores this, so such postures are reported, not removed.
    The test is scale-free (independent of l) and ignores the link width.
    """
    theta = serpenoid_theta_grid(n_links, a_values, T_values, omega_t_values)
    e = np.stack((np.cos(theta), np.sin(theta)), axis=-1)  # (..., n, 2)
    P = np.concatenate((np.zeros(theta.shape[:3] + (1, 2)), -np.cumsum(e, axis=-2)), axis=-2)
    out = np.zeros(theta.shape[:3], dtype=bool)

    def cross(o, p, q):
        return (p[..., 0] - o[..., 0]) * (q[..., 1] - o[..., 1]) - (
            p[..., 1] - o[..., 1]) * (q[..., 0] - o[..., 0])

    for i in range(n_links):
        for j in range(i + 2, n_links):
            A, B, C, D = P[..., i, :], P[..., i + 1, :], P[..., j, :], P[..., j + 1, :]
            hit = (cross(C, D, A) * cross(C, D, B) < 0) & (cross(A, B, C) * cross(A, B, D) < 0)
            out |= hit
    return out


@dataclass(frozen=True)
class PeakSummary:
    """Where a phase-aggregated map S(a, T) peaks in T.

    a_best, T_best, value_best: the grid maximum of S.
    T_profile: argmax over T of mean_a S(a, T) / max_T S(a, T): the period that
        is best on average over the amplitudes, each amplitude weighted equally
        (its profile normalised by its own maximum).
    profile_value: that normalised profile at T_profile (1 = best for every a).
    T_per_a: (len(a),) best T for each amplitude (NaN where the row is masked or 0).
    n_rows: amplitudes that took part.
    """

    a_best: float
    T_best: float
    value_best: float
    T_profile: float
    profile_value: float
    T_per_a: np.ndarray
    n_rows: int

    def describe(self, units: str) -> str:
        """Two lines of text with the peak values."""
        t = self.T_per_a[np.isfinite(self.T_per_a)]
        q = np.percentile(t, [25, 50, 75]) if t.size else [math.nan] * 3
        return (
            f"grid max sigma2 = {self.value_best:.4g} {units} at a = {self.a_best:.3f} rad, "
            f"T = {self.T_best:.3f}\n"
            f"a-averaged normalised profile peaks at T = {self.T_profile:.3f} "
            f"(mean fraction of each a's max {self.profile_value:.3f}); per-a best T: "
            f"median {q[1]:.3f}, quartiles {q[0]:.3f}-{q[2]:.3f} ({self.n_rows} amplitudes)"
        )


def peak_T(S, a_values, T_values, valid=None) -> PeakSummary:
    """Peaks of a phase-aggregated map S (len(a), len(T)), see :class:`PeakSummary`.

    ``valid`` (same shape, bool) restricts the search (e.g. to postures that do
    not cross themselves); rows with no valid positive entry are left out.
    Raises :class:`ParameterError` on shape mismatch or when nothing is valid.
    """
    S = np.asarray(S, dtype=np.float64)
    a = _as_grid("a_values", a_values)
    T = _as_grid("T_values", T_values)
    if S.shape != (a.size, T.size):
        raise ParameterError(f"S must have shape {(a.size, T.size)}, got {S.shape}")
    ok = np.isfinite(S) if valid is None else (np.asarray(valid, dtype=bool) & np.isfinite(S))
    if ok.shape != S.shape:
        raise ParameterError(f"valid must have shape {S.shape}, got {ok.shape}")
    Sm = np.where(ok, S, -np.inf)
    if not np.isfinite(Sm).any():
        raise ParameterError("peak_T: no valid grid point")
    ia, it = np.unravel_index(int(np.argmax(Sm)), S.shape)
    row_max = Sm.max(axis=1)
    rows = np.isfinite(row_max) & (row_max > 0)
    T_per_a = np.full(a.size, np.nan)
    T_per_a[rows] = T[np.argmax(Sm[rows], axis=1)]
    if rows.any():
        norm = np.where(ok[rows], S[rows], 0.0) / row_max[rows, None]
        profile = norm.mean(axis=0)
        jt = int(np.argmax(profile))
        T_profile, profile_value = float(T[jt]), float(profile[jt])
    else:
        T_profile, profile_value = math.nan, math.nan
    return PeakSummary(
        a_best=float(a[ia]), T_best=float(T[it]), value_best=float(S[ia, it]),
        T_profile=T_profile, profile_value=profile_value, T_per_a=T_per_a,
        n_rows=int(rows.sum()),
    )
