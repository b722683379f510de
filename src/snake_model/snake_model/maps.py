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

Log colour scale: sigma2 spans decades and is 0 at the singular postures
(straight body, single arc), so maps whose positive values span more than
:data:`LOG_SCALE_RATIO` are drawn on a log scale floored at
max(smallest positive value, max * 10**-LOG_FLOOR_DECADES); cells below the floor
(zeros included) take the floor colour and the colour bar gets a "min" arrow.

The pure computation (:func:`compute_map`, :func:`evaluate_map`,
:func:`phase_aggregate`, :func:`peak_T`, :func:`self_crossing`) is separate from
the plotting and the command line (:func:`main`, console script ``snake-maps``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import kernels as K
from .errors import ParameterError
from .manipulability import DEFAULT_PINV_RCOND, FAST_PATH_TOL, MEASURES
from .params import SnakeParams, load_params

__all__ = [
    "CSV_COLUMNS",
    "DEFAULT_SPEED_MPS",
    "LOG_FLOOR_DECADES",
    "AGGREGATES",
    "PHASE_AGGREGATE",
    "MapResult",
    "MapValues",
    "PeakSummary",
    "compute_map",
    "evaluate_map",
    "main",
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
#: On a log colour scale, values below max * 10**-LOG_FLOOR_DECADES (zeros included)
#: are drawn in the colour of that floor.
LOG_FLOOR_DECADES = 4.0
#: A map gets a log colour scale when its positive values span more than this ratio.
LOG_SCALE_RATIO = 100.0

UNITS = {"ordinary": "m/s$^2$ per N m", "proposed": "m/s$^2$"}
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


# --------------------------------------------------------------------------- plotting


@dataclass(frozen=True)
class MapResult:
    """What the plots need for one (n_links, measure): aggregate S (len(a), len(T)),
    self-crossing cells (same shape, bool) and the peaks."""

    S: np.ndarray
    crossing: np.ndarray
    peak: PeakSummary


def _colour_norm(S: np.ndarray):
    """(norm, note, clipped) for a map S: linear, or log with an explicit floor.

    Log when the positive values span more than LOG_SCALE_RATIO; the floor is
    max(smallest positive value, max * 10**-LOG_FLOOR_DECADES), and cells below it
    (exact zeros of singular postures included) are drawn in the floor colour.
    """
    from matplotlib.colors import LogNorm, Normalize

    vmax = float(np.max(S))
    pos = S[S > 0]
    if vmax <= 0 or pos.size == 0:
        return Normalize(0.0, 1.0), "all values 0", False
    vmin_pos = float(pos.min())
    if vmax / vmin_pos <= LOG_SCALE_RATIO:
        return Normalize(0.0, vmax), "linear colour scale", False
    floor = max(vmin_pos, vmax * 10.0 ** (-LOG_FLOOR_DECADES))
    n_below = int(np.count_nonzero(S < floor))
    note = f"log scale, floor {floor:.2g}"
    if n_below:
        note += f" ({n_below} cells below it, zeros incl., drawn at floor)"
    return LogNorm(vmin=floor, vmax=vmax), note, n_below > 0


def _draw_map(fig, ax, res: MapResult, a, T, n_links, measure, info, normalised=False):
    from matplotlib.colors import LogNorm, Normalize

    S, peak = res.S, res.peak
    if normalised:
        row_max = S.max(axis=1, keepdims=True)
        S = np.divide(S, row_max, out=np.zeros_like(S), where=row_max > 0)
        norm, note, clipped = Normalize(0.0, 1.0), "each row divided by its max", False
        label = f"{info['aggregate']} sigma2 / its max over T at that a"
    else:
        norm, note, clipped = _colour_norm(S)
        label = f"{info['aggregate']} sigma2 [{UNITS[measure]}]"
    Sd = np.maximum(S, norm.vmin) if isinstance(norm, LogNorm) else S
    mesh = ax.pcolormesh(T, a, Sd, norm=norm, cmap="viridis", shading="nearest")
    cb = fig.colorbar(mesh, ax=ax, extend="min" if clipped else "neither")
    cb.set_label(label)
    if res.crossing.any():
        z = res.crossing.astype(float)
        ax.contourf(T, a, z, levels=[0.5, 1.5], colors="none", hatches=["///"])
        ax.contour(T, a, z, levels=[0.5], colors="w", linewidths=0.8)
        ax.fill_between([], [], facecolor="none", edgecolor="k", hatch="///",
                        label="body crosses itself at some phase")
    ok = np.isfinite(peak.T_per_a)
    ax.plot(peak.T_per_a[ok], a[ok], ".", color="orange", ms=3, label="best T for each a")
    ax.plot([peak.T_best], [peak.a_best], marker="*", color="red", ms=12, mec="k",
            ls="none", label=f"max {peak.value_best:.3g} at T={peak.T_best:.2f}")
    ax.axvline(peak.T_profile, color="red", ls=":", lw=1.2,
               label=f"a-averaged best T={peak.T_profile:.2f}")
    if T[0] <= n_links / 2 <= T[-1]:
        ax.axvline(n_links / 2, color="w", ls="--", lw=0.8,
                   label="T = n/2 (zigzag; mirror axis)")
    ax.set_xlabel("undulation period T [body waves over n links, dimensionless]")
    ax.set_ylabel("amplitude a [rad]")
    ax.set_title(f"{measure} manipulability, {n_links} links: {info['aggregate']} over "
                 f"{info['n_phases']} phases of eq. (21)\n|r_dot| = {info['speed']:g} m/s along "
                 f"e_1; {note}", fontsize=8)
    ax.legend(loc="lower right", fontsize=6, framealpha=0.7)


def write_plots(out_dir: Path, results: dict, a, T, info: dict) -> list[Path]:
    """Write one PNG per (n_links, measure), ``maps.png`` (all of them) and
    ``maps_normalised.png`` (each amplitude row divided by its maximum over T).

    ``results[(n_links, measure)]`` is a :class:`MapResult`; ``info`` holds
    ``aggregate``, ``n_phases`` and ``speed`` for the titles. Uses the Agg
    backend (no display). Returns the written paths.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    keys = sorted(results)
    for n, measure in keys:
        fig, ax = plt.subplots(figsize=(7.0, 5.0), layout="constrained")
        _draw_map(fig, ax, results[(n, measure)], a, T, n, measure, info)
        path = out_dir / f"map_{n}links_{measure}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    links = sorted({n for n, _ in keys})
    measures = [m for m in MEASURES_ORDER if any(k[1] == m for k in keys)]
    for name, normalised in (("maps.png", False), ("maps_normalised.png", True)):
        fig, axes = plt.subplots(len(links), len(measures), squeeze=False, layout="constrained",
                                 figsize=(6.5 * len(measures), 4.6 * len(links)))
        for r, n in enumerate(links):
            for c, measure in enumerate(measures):
                _draw_map(fig, axes[r][c], results[(n, measure)], a, T, n, measure, info,
                          normalised=normalised)
        what = "normalised per amplitude" if normalised else ""
        fig.suptitle(f"Manipulability sigma2 of serpenoid postures {what} (cf. Figs. 3-6); "
                     "hatched: body centreline crosses itself at some phase", fontsize=10)
        path = out_dir / name
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


# --------------------------------------------------------------------------- CLI

MEASURES_ORDER = ("ordinary", "proposed")


def _finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


def _int_at_least(minimum: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {text!r}")
        return v

    return parse


def build_parser() -> argparse.ArgumentParser:
    """The ``snake-maps`` argument parser (defaults: the demo grid)."""
    p = argparse.ArgumentParser(
        prog="snake-maps",
        description="Manipulability maps sigma2(a, T) of serpenoid postures (paper Figs. 3-6): "
        "ordinary and proposed measures; writes maps.csv and PNG heat maps, prints the peaks.",
    )
    p.add_argument("--out", required=True, type=Path, help="output folder (created)")
    p.add_argument("--links", type=_int_at_least(3), nargs="+", default=[4, 10],
                   help="numbers of links (default: 4 10)")
    p.add_argument("--a-min", type=_finite_float, default=0.05,
                   help="min amplitude a [rad] (default 0.05)")
    p.add_argument("--a-max", type=_finite_float, default=1.5,
                   help="max amplitude a [rad] (default 1.5)")
    p.add_argument("--a-steps", type=_int_at_least(2), default=59,
                   help="amplitude grid points (default 59: step 0.025 rad)")
    p.add_argument("--T-min", type=_finite_float, default=0.1, help="min period T (default 0.1)")
    p.add_argument("--T-max", type=_finite_float, default=3.0, help="max period T (default 3)")
    p.add_argument("--T-steps", type=_int_at_least(2), default=117,
                   help="period grid points (default 117: step 0.025)")
    p.add_argument("--phases", type=_int_at_least(1), default=9,
                   help="number K of phases omega t = 2 pi k / K [rad] (default 9; an odd K "
                   "samples the cycle like 2K, since omega t + pi is the mirror posture)")
    p.add_argument("--aggregate", choices=AGGREGATES, default=PHASE_AGGREGATE,
                   help="phase aggregate shown in the heat maps (default mean)")
    p.add_argument("--speed", type=_finite_float, default=DEFAULT_SPEED_MPS,
                   help="head speed [m/s] along the head link e_1, used for Y (eqs. 16, 18); "
                   "default 0.35")
    p.add_argument("--config", type=Path, default=None,
                   help="robot YAML (key robot:); its n_links is overridden by --links")
    p.add_argument("--no-plots", action="store_true", help="write only maps.csv")
    return p


def _check_args(parser: argparse.ArgumentParser, args) -> None:
    if args.a_min < 0:
        parser.error(f"--a-min must be >= 0 rad, got {args.a_min!r}")
    if not args.a_min < args.a_max:
        parser.error(f"--a-min ({args.a_min!r}) must be < --a-max ({args.a_max!r})")
    if args.T_min < 0:
        parser.error(f"--T-min must be >= 0, got {args.T_min!r}")
    if not args.T_min < args.T_max:
        parser.error(f"--T-min ({args.T_min!r}) must be < --T-max ({args.T_max!r})")
    if args.speed < 0:
        parser.error(f"--speed must be >= 0 m/s, got {args.speed!r}")
    if len(set(args.links)) != len(args.links):
        dup = sorted({n for n in args.links if args.links.count(n) > 1})
        parser.error(f"--links: value(s) {dup} given more than once")
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {str(args.out)!r} exists and is not a folder")


class _Progress:
    """A one-line progress report on stderr, refreshed at most every 0.5 s."""

    def __init__(self, total_rows: int, stream=None):
        self.total = total_rows
        self.done = 0
        self.stream = sys.stderr if stream is None else stream
        self.t0 = time.perf_counter()
        self.last = -math.inf

    def start(self, label: str) -> ProgressFn:
        base = self.done

        def report(done: int, total: int) -> None:
            self.done = base + done
            now = time.perf_counter() - self.t0
            if now - self.last >= 0.5 or self.done == self.total:
                self.last = now
                pct = 100.0 * self.done / self.total
                self.stream.write(f"\r[snake-maps] {label:<22s} {pct:5.1f}% of all maps, "
                                  f"{now:6.1f} s ")
                self.stream.flush()

        return report

    def finish(self) -> None:
        self.stream.write("\n")
        self.stream.flush()


def _write_csv(path: Path, rows: list[np.ndarray]) -> None:
    data = np.concatenate(rows, axis=0)
    fmt = ["%d"] + ["%.10g"] * (len(CSV_COLUMNS) - 1)
    with open(path, "w", encoding="ascii") as fh:
        np.savetxt(fh, data, delimiter=",", fmt=fmt, header=",".join(CSV_COLUMNS), comments="")


def _indent(text: str, prefix: str) -> str:
    return prefix + text.replace("\n", "\n" + prefix)


def main(argv: Sequence[str] | None = None) -> int:
    """``snake-maps``: compute, write and summarise the maps. Returns 0 on success.

    Bad arguments end in ``SystemExit(2)`` with an argparse message naming the value.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    _check_args(parser, args)
    try:
        base = load_params(args.config) if args.config is not None else SnakeParams()
        params_by_n = {n: base.replace(n_links=n) for n in args.links}
    except ParameterError as exc:
        parser.error(str(exc))
    if not args.no_plots:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            parser.error("matplotlib is needed for the PNG maps; install it or pass --no-plots")

    a = np.linspace(args.a_min, args.a_max, args.a_steps)
    T = np.linspace(args.T_min, args.T_max, args.T_steps)
    w = phase_values(args.phases)
    args.out.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    progress = _Progress(len(args.links) * len(MEASURES_ORDER) * a.size)
    values = {}
    for n in args.links:
        for measure in MEASURES_ORDER:
            report = progress.start(f"{n} links, {measure}")
            values[(n, measure)] = evaluate_map(params_by_n[n], a, T, w, measure, args.speed,
                                                progress=report)
    progress.finish()
    t_compute = time.perf_counter() - t0

    grid_a, grid_T, grid_w = np.meshgrid(a, T, w, indexing="ij")
    rows = [np.column_stack((
        np.full(grid_a.size, n), grid_a.ravel(), grid_T.ravel(), grid_w.ravel(),
        values[(n, "ordinary")].sigma2.ravel(), values[(n, "proposed")].sigma2.ravel(),
    )) for n in args.links]
    csv_path = args.out / "maps.csv"
    _write_csv(csv_path, rows)

    print(f"snake-maps: a in [{a[0]:g}, {a[-1]:g}] rad ({a.size} points), T in [{T[0]:g}, "
          f"{T[-1]:g}] ({T.size} points), {w.size} phases omega t = 2 pi k/{w.size}; head "
          f"velocity {args.speed:g} m/s along e_1; {t_compute:.1f} s for "
          f"{len(values) * grid_a.size} evaluations")
    print(f"heat-map value S(a, T) = {args.aggregate} of sigma2 over the phases. Peaks: grid max "
          "of S; the T maximising the a-average of S(a, T)/max_T S(a, T); the best T per a.")
    results = {}
    for n in args.links:
        crossing = self_crossing(n, a, T, w).any(axis=-1)
        # T and n - T give mirror-image posture sets over a cycle: search T <= n/2 only.
        in_T = np.broadcast_to(T[None, :] <= n / 2 + 1e-12, crossing.shape)
        window = f"T <= {n / 2:g} (n/2)" if T[-1] > n / 2 else "the whole T range"
        for measure in MEASURES_ORDER:
            mv = values[(n, measure)]
            S = phase_aggregate(mv.sigma2, args.aggregate)
            units = UNITS_TEXT[measure]
            peak = peak_T(S, a, T, valid=in_T)
            print(f"\n[{n} links, {measure}] peaks searched in {window}")
            print(_indent(peak.describe(units), "  "))
            n_cross = int((crossing & in_T).sum())
            if n_cross and (~crossing & in_T).any():
                pk = peak_T(S, a, T, valid=in_T & ~crossing)
                print(f"  leaving out the {n_cross} cells whose body crosses itself at some "
                      "phase:")
                print(_indent(pk.describe(units), "    "))
            flags = []
            if mv.near_x_rank_loss.any():
                flags.append(f"{int(mv.near_x_rank_loss.sum())} of {mv.sigma2.size} postures "
                             "near rank loss of X (pinv used)")
            if mv.n_clamped.any():
                flags.append(f"{int((mv.n_clamped > 0).sum())} postures with a margin "
                             "f_max - |Y_i| <= 0 clamped at 0")
            if flags:
                print("  note: " + "; ".join(flags))
            results[(n, measure)] = MapResult(S, crossing, peak)

    written = [csv_path]
    if not args.no_plots:
        info = {"aggregate": args.aggregate, "n_phases": w.size, "speed": args.speed}
        written += write_plots(args.out, results, a, T, info)
    print("\nwrote " + ", ".join(str(p) for p in written))
    print(f"total {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
