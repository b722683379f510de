"""The pure core of the friction study (bench/slip_study.py, docs/slip.md): constants, the
``--config`` document of a grid cell, the metrics of a run and the paper's three claims.

No simulation and no files here: functions of documents, arrays and rows (formulas in the
docstring of bench/slip_study.py).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from snake_study.metrics import sliding_metrics

ROOT = Path(__file__).resolve().parents[1]
#: The point of docs/robustness.md that reproduces all three claims.
CLAIMS_CONFIG = ROOT / "config" / "experiments" / "section4_paper_claims.yaml"
MUS = (0.3, 0.5, 1.0, 2.0)
KINDS = ("proposed", "ordinary")
POINTS = ("defaults", "claims")
DURATION_S = 60.0
#: The torque limit of the study [N m], both controllers alike (docs/slip.md says why).
TAU_MAX_NM = 1.0
#: A row is saturated when some |tau_j| >= (1 - SAT_RTOL) tau_max.
SAT_RTOL = 1e-9
WINDOWS = ("start", "paper", "late")
#: The start-up transient [s]: the largest torque after it is reported on its own.
START_TRANSIENT_S = 1.0
#: The claims of docs/robustness.md: W_p/W_o >= 5, F_o/F_p >= 2, 1/2 <= T_p/T_o <= 2.
WINDING_RATIO_MIN = 5.0
FORCE_RATIO_MIN = 2.0
TORQUE_RATIO_BAND = (0.5, 2.0)



def window_bounds(duration_s: float) -> dict[str, tuple[float, float]]:
    """The three windows [a, b] (closed) of a run of ``duration_s`` [s]."""
    d = float(duration_s)
    return {"start": (0.0, d / 4), "paper": (d / 4, d / 2), "late": (d / 2, d),
            "gait": (d / 4, d)}


def merged(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` merged in, nested mappings key by key (neither is changed)."""
    out = copy.deepcopy(dict(base))
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merged(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def point_document(point: str, claims_doc: Mapping[str, Any], *, mu: float | None,
                   tau_max_Nm: float | None, dt_s: float | None = None,
                   phase_rad: float = 0.0) -> dict[str, Any]:
    """The ``--config`` document of one run: the point, the contact mode and the torque limit.

    ``mu`` None: the exact contact mode; otherwise coulomb with that (static = kinetic) mu.
    ``tau_max_Nm`` None: no torque limit. ``dt_s`` None: the shipped physics step.
    ``phase_rad`` != 0: the start posture at that phase omega t of its serpenoid
    (``sim.initial.serpenoid_omega_t_rad``; 0 is the shipped start and the point's own).
    """
    if point not in POINTS:
        raise ValueError(f"point must be one of {POINTS}, got {point!r}")
    if mu is not None and not (math.isfinite(mu) and mu > 0.0):
        raise ValueError(f"mu must be a finite number > 0, got {mu!r}")
    if tau_max_Nm is not None and not (math.isfinite(tau_max_Nm) and tau_max_Nm > 0.0):
        raise ValueError(f"tau_max_Nm must be a finite number > 0 [N m] or None, "
                         f"got {tau_max_Nm!r}")
    doc = merged(claims_doc, {}) if point == "claims" else {}
    contact = {"model": "exact"} if mu is None else {"model": "coulomb", "mu": float(mu)}
    over: dict[str, Any] = {"sim": {"contact": contact},
                            "controller": {"tau_max_Nm": tau_max_Nm}}
    if dt_s is not None:
        over["sim"]["dt_s"] = float(dt_s)
    if phase_rad != 0.0:
        over["sim"]["initial"] = {"serpenoid_omega_t_rad": float(phase_rad)}
    return merged(doc, over)


def window_metrics(t, r, cross_track_m, tau, f, sliding, lateral_velocity_mps,
                   bounds: tuple[float, float], weight_N: float = 1.0) -> dict[str, Any]:
    """Metrics of the rows with a <= t <= b (``bounds`` = (a, b) [s]); formulas: module doc.

    ``sliding`` / ``lateral_velocity_mps`` None (the exact mode): no wheel slides, every row
    counts for mean |f|. ``weight_N`` = m g, the normal load of a wheel [N]: the friction
    coefficient a wheel needs on a stuck row is max_i |f_i| / (m g); ``mu_needed_max`` and
    ``mu_needed_p99`` are its maximum and 99th percentile over the stuck rows.
    """
    t = np.asarray(t, dtype=np.float64)
    a, b = bounds
    rows = (t >= a) & (t <= b)
    if not rows.any():
        raise ValueError(f"no row in the window [{a}, {b}] s (rows from {t[0]} to {t[-1]} s)")
    c = np.asarray(cross_track_m, dtype=np.float64)[rows]
    tau_n = np.linalg.norm(np.asarray(tau, dtype=np.float64)[rows], axis=1)
    f_n = np.linalg.norm(np.asarray(f, dtype=np.float64)[rows], axis=1)
    if sliding is None:
        s = np.zeros((int(rows.sum()), np.asarray(f).shape[1]), dtype=bool)
        v = np.zeros(s.shape)
    else:
        s = np.asarray(sliding, dtype=bool)[rows]
        v = np.abs(np.asarray(lateral_velocity_mps, dtype=np.float64)[rows])
    stuck = ~s.any(axis=1)
    need = np.abs(np.asarray(f, dtype=np.float64)[rows][stuck]).max(axis=1) / weight_N
    tw = t[rows]
    dt = np.diff(tw)
    return {
        "sliding_fraction": float(s.mean()),
        "slip_distance_m": float((v[:-1] * dt[:, None]).sum()) if tw.size > 1 else 0.0,
        "winding_m": float(np.ptp(c)),
        "mean_side_force_stuck_N": float(f_n[stuck].mean()) if stuck.any() else None,
        "mu_needed_max": float(need.max()) if need.size else None,
        "mu_needed_p99": float(np.percentile(need, 99.0)) if need.size else None,
        "stuck_rows": int(stuck.sum()),
        "rows": int(rows.sum()),
        "mean_torque_Nm": float(tau_n.mean()),
        "distance_x_m": float(np.asarray(r)[rows][-1, 0] - np.asarray(r)[rows][0, 0]),
    }


def run_metrics(record, duration_s: float, tau_max_Nm: float | None) -> dict[str, Any]:
    """The study's metrics of one :class:`snake_study.record.RunRecord` (module doc)."""
    t = record.t
    sliding, v_lat = record.sliding, record.lateral_velocity_mps
    whole = sliding_metrics(t, sliding, v_lat)
    out: dict[str, Any] = {"distance_x_m": float(record.r[-1, 0] - record.r[0, 0])}
    if sliding is None:
        out.update(sliding_fraction=None, slip_distance_m=None, slip_distance_max_m=None,
                   first_slide_s=None, last_slide_s=None, lock_in_s=None,
                   max_lateral_speed_mps=None)
    else:
        any_slide = sliding.any(axis=1)
        slid = np.nonzero(any_slide)[0]
        dist = whole["slip_distance_m"]
        out.update(
            sliding_fraction=whole["sliding_fraction"], slip_distance_m=float(sum(dist)),
            slip_distance_max_m=float(max(dist)),
            first_slide_s=float(t[slid[0]]) if slid.size else None,
            last_slide_s=float(t[slid[-1]]) if slid.size else None,
            lock_in_s=whole["lock_in_s"],
            max_lateral_speed_mps=float(np.abs(v_lat).max()),
        )
    if tau_max_Nm is None:
        out["saturated_fraction"] = 0.0
    else:
        sat = np.abs(record.tau).max(axis=1) >= (1.0 - SAT_RTOL) * tau_max_Nm
        out["saturated_fraction"] = float(sat.mean())
    out["max_abs_torque_Nm"] = float(np.abs(record.tau).max())
    after = t >= t[0] + START_TRANSIENT_S
    out["max_abs_torque_after_start_Nm"] = (float(np.abs(record.tau[after]).max())
                                            if after.any() else None)
    weight_N = record.params.m * record.setup.sim.contact.g_mps2
    for name, bounds in window_bounds(duration_s).items():
        w = window_metrics(t, record.r, record.cross_track_m, record.tau, record.f, sliding,
                           v_lat, bounds, weight_N)
        for key, value in w.items():
            out[f"{name}.{key}"] = value
    return out


def ratio(num: float | None, den: float | None) -> float | None:
    """num / den, or None when either is missing or den is 0."""
    if num is None or den is None or den == 0.0:
        return None
    return float(num) / float(den)


def claims(proposed: Mapping[str, Any], ordinary: Mapping[str, Any],
           window: str) -> dict[str, Any]:
    """The three ratios of docs/robustness.md in ``window`` and whether each claim holds.

    Mean |f| is over the rows where every wheel sticks (module doc).
    """
    w = ratio(proposed.get(f"{window}.winding_m"), ordinary.get(f"{window}.winding_m"))
    f = ratio(ordinary.get(f"{window}.mean_side_force_stuck_N"),
              proposed.get(f"{window}.mean_side_force_stuck_N"))
    t = ratio(proposed.get(f"{window}.mean_torque_Nm"), ordinary.get(f"{window}.mean_torque_Nm"))
    lo, hi = TORQUE_RATIO_BAND
    held = {"winding": w is not None and w >= WINDING_RATIO_MIN,
            "side_force": f is not None and f >= FORCE_RATIO_MIN,
            "torque": t is not None and lo <= t <= hi}
    return {"W_p/W_o": w, "F_o/F_p": f, "T_p/T_o": t, **{f"holds.{k}": v for k, v in held.items()},
            "holds.all": all(held.values())}


def cell_key(row: Mapping[str, Any]) -> tuple:
    """(tau_max, dt, point, mu, phase) of a row: the runs that are compared with each other."""
    return (row["tau_max_Nm"], row["dt_s"], row["point"], row["mu"], row.get("phase_rad", 0.0))


def claims_table(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The claims of every (tau_max, dt, point, mu) with a finished run of both controllers."""
    by: dict[tuple, dict[str, Mapping[str, Any]]] = {}
    for row in rows:
        if row["status"] == "ok":
            by.setdefault(cell_key(row), {})[row["kind"]] = row
    out = []
    for key, runs in by.items():
        if set(KINDS) <= set(runs):
            tau_max, dt, point, mu, phase = key
            for window in ("paper", "late"):
                out.append({"tau_max_Nm": tau_max, "dt_s": dt, "point": point, "mu": mu,
                            "phase_rad": phase, "window": window,
                            "duration_s": runs["proposed"]["duration_s"],
                            **claims(runs["proposed"], runs["ordinary"], window)})
    return out



def start_phases(k: int) -> list[float]:
    """K start phases pi j / K, j = 0..K-1 [rad] (j = 0: the shipped start).

    Over [0, pi) only: the phase pi + x gives the mirror image of the posture at x (T = 1,
    phi_i = a sin(omega t + 2 pi (i-1)/n)), and a mirrored start gives the mirrored run.
    """
    if k < 1:
        raise ValueError(f"the number of start phases must be >= 1, got {k!r}")
    return [math.pi * j / k for j in range(k)]
