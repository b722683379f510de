"""Metrics of a run: :func:`summarize` (plain arrays), :func:`run_summary` (a RunRecord's
summary.json) and :func:`compare_summaries` (two runs side by side)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from snake_controller.paths import DesiredPath, LinePath

from .errors import ExperimentError
from .jsonutil import jsonable
from .record import RunRecord, goal_in_force

__all__ = ["LOCK_IN_HOLD_S", "as_array", "compare_summaries", "run_summary",
           "sliding_metrics", "slip_text", "steps_over_f_max_text", "summarize"]

#: A robot has locked into its gait once no wheel slides for this long [s] (or to the end).
LOCK_IN_HOLD_S = 1.0


def sliding_metrics(t, sliding, lateral_velocity_mps) -> dict[str, Any]:
    """How much the wheels slid (coulomb contact mode), from samples at times ``t`` (N,) [s].

    ``sliding`` (N, n) bool and ``lateral_velocity_mps`` (N, n) [m/s] at the samples; None
    (either) gives the three keys as None:

        sliding_fraction = sum_k sum_i sliding_ki / (N n)          (wheel-samples sliding)
        slip_distance_m  = [sum_{k<N-1} |v_ki| (t_{k+1} - t_k)]_i     per wheel [m]
        lock_in_s        = the first t_k from which no wheel slides for LOCK_IN_HOLD_S (or to
                           the last sample, if that comes first); t_0 when no wheel ever
                           slides, None when some wheel still slides at the last sample

    (The slip distance is the rectangle rule at the sample times: at 100 Hz samples of a
    1 ms physics step it is that sum, not the integral over the physics steps.)
    """
    if sliding is None or lateral_velocity_mps is None:
        return {"sliding_fraction": None, "slip_distance_m": None, "lock_in_s": None}
    t = np.asarray(t, dtype=np.float64)
    s = np.asarray(sliding, dtype=bool)
    v = np.abs(np.asarray(lateral_velocity_mps, dtype=np.float64))
    if s.ndim != 2 or s.shape != v.shape or s.shape[0] != t.size or t.size == 0:
        raise ValueError(f"sliding {s.shape} and lateral_velocity_mps {v.shape} must be "
                         f"(N, n) with N = {t.size} samples")
    dt = np.diff(t)
    distance = (v[:-1] * dt[:, None]).sum(axis=0) if t.size > 1 else np.zeros(s.shape[1])
    any_slide = s.any(axis=1)
    lock_in = None
    for k in range(t.size):
        if any_slide[k]:
            continue
        later = np.nonzero(any_slide[k:])[0]
        end = t[k + later[0]] if later.size else None
        if end is None or end - t[k] >= LOCK_IN_HOLD_S:
            lock_in = float(t[k])
            break
    return {"sliding_fraction": float(s.mean()),
            "slip_distance_m": [float(d) for d in distance], "lock_in_s": lock_in}


def steps_over_f_max_text(summary: Mapping[str, Any]) -> str:
    """The side-force-bound part of a run's one-line text: ``|f| > f_max in 3 physics steps``.

    It counts ``slip_steps``: the simulator's physics steps whose end state has some side force
    |f_i| above the paper's bound f_max (``robot.f_max``), where the no-sideslip constraint
    asks more of the ground than the bound; in the exact contact mode the wheels hold anyway.
    Not the sliding of the coulomb contact mode (:func:`slip_text`). ``"|f| > f_max: -"``
    when the summary has no count (a bag without the simulator's diagnostics).
    """
    steps = summary.get("slip_steps")
    if steps is None:
        return "|f| > f_max: -"
    return f"|f| > f_max in {steps} physics step{'s' if steps != 1 else ''}"


def slip_text(summary: Mapping[str, Any]) -> str:
    """The sliding part of a run's one-line text (``snake-experiment``, ``snake-report``).

    Empty when the summary has no sliding metrics (the exact contact mode, or a bag without
    ``wheel_slip``: ``sliding_fraction`` null); otherwise, from the keys of
    :func:`sliding_metrics` (the wheels that slide sideways in the coulomb contact mode),

        ", wheels sliding 2.31 % of wheel-steps, slide distance 0.412 m (all wheels, most
         0.101 m on wheel 1), lock-in at 1.23 s"

    with "never locked in" when ``lock_in_s`` is null (a wheel still slides at the end). The
    word is "sliding" throughout, so that it is not taken for the count of steps over the
    side-force bound (:func:`steps_over_f_max_text`) on the same line.
    """
    fraction = summary.get("sliding_fraction")
    if fraction is None:
        return ""
    text = f", wheels sliding {100.0 * fraction:.2f} % of wheel-steps"
    distance = summary.get("slip_distance_m") or []
    if distance:
        worst = max(range(len(distance)), key=lambda i: distance[i])
        text += (f", slide distance {sum(distance):.3f} m (all wheels, most "
                 f"{distance[worst]:.3f} m on wheel {worst + 1})")
    lock_in = summary.get("lock_in_s")
    text += ", never locked in" if lock_in is None else f", lock-in at {lock_in:.2f} s"
    return text


def summarize(t, r, r_dot, tau, f, *, sigma2=None, path: DesiredPath | None = None,
              f_max_N: float | None = None, slip_steps=None,
              wall_s: float | None = None,
              goals: Sequence[tuple[float, DesiredPath]] | None = None) -> dict[str, Any]:
    """Metrics of a run from plain arrays (every :class:`RunRecord` goes through it).

    Args:
        t: (N,) sample times [s], increasing.
        r: (N, 2) head position [m]; r_dot: (N, 2) head velocity [m/s].
        tau: (N, n-1) joint torques [N m]; f: (N, n) side forces [N] (sampled
            together, see :mod:`snake_study.run` for the pairing).
        sigma2: optional (N,) manipulability sigma2 (its mean/min are reported).
        path: the desired path (default the x axis toward +x, the paper's line).
        f_max_N: optional side-force bound [N]; samples with some |f_i| > f_max
            are counted as ``slip_samples``.
        slip_steps: optional slipping physics steps (an int, or per-sample counts
            that are summed); ``None`` gives ``slip_steps = None``.
        wall_s: optional wall-clock time of the run [s].
        goals: optional ((t_s, path), ...), the goals and when each took effect [s]
            (:func:`snake_study.record.goal_in_force`): the cross-track error of each
            sample is then taken from the goal in force at its time, and ``path`` is ignored.

    "Second half" = the samples with t >= t_0 + (t_end - t_0)/2; "first half" the others.
    With c(t) the signed cross-track error of the head (= y for the x-axis path):

        winding_amplitude_m   = max c - min c over the second half (peak-to-peak)
        mean_side_force_N     = mean ||f||_2 over the second half
        max_abs_side_force_N  = max_{k,i} |f_i(t_k)| over all samples
        mean_torque_Nm        = mean ||tau||_2 over the second half
        distance_x_m          = x(t_end) - x(t_0)
        rms_cross_track_m     = sqrt(mean c^2) over the second half
        mean_speed_mps        = mean ||r_dot|| over the second half
        real_time_factor      = (t_end - t_0) / wall_s
        *_first_half_*        = the same means / peak-to-peak over the first half

    Returns a JSON-ready dict (floats, ints, None). Raises :class:`ExperimentError`
    for mismatched shapes, fewer than 2 samples or non-increasing t.
    """
    t = as_array("t", t, 1)
    n_samples = t.shape[0]
    if n_samples < 2:
        raise ExperimentError(f"summarize needs at least 2 samples, got {n_samples}")
    if not np.all(np.diff(t) > 0.0):
        raise ExperimentError("t must be strictly increasing")
    r = as_array("r", r, 2, rows=n_samples, cols=2)
    r_dot = as_array("r_dot", r_dot, 2, rows=n_samples, cols=2)
    tau = as_array("tau", tau, 2, rows=n_samples)
    f = as_array("f", f, 2, rows=n_samples)
    c = _cross_track(t, r, path, goals)
    tau_n = np.linalg.norm(tau, axis=1)
    f_n = np.linalg.norm(f, axis=1)
    speed = np.linalg.norm(r_dot, axis=1)
    t_half = t[0] + 0.5 * (t[-1] - t[0])
    second = t >= t_half
    first = ~second
    span = float(t[-1] - t[0])

    out: dict[str, Any] = {
        **_half_metrics(second, "", c, f_n, tau_n, speed),
        "max_abs_side_force_N": float(np.abs(f).max()),
        "max_side_force_norm_N": float(f_n.max()),
        "max_abs_torque_Nm": float(np.abs(tau).max()),
        "distance_x_m": float(r[-1, 0] - r[0, 0]),
        "final_head_xy_m": [float(r[-1, 0]), float(r[-1, 1])],
        **_half_metrics(first, "_first_half", c, f_n, tau_n, speed),
        "second_half_start_s": float(t[second][0]),
        "simulated_s": span,
        "n_samples": int(n_samples),
    }
    if sigma2 is not None:
        s2 = as_array("sigma2", sigma2, 1, rows=n_samples)
        out["mean_sigma2"] = float(s2[second].mean())
        out["min_sigma2"] = float(s2[second].min())
        out["mean_sigma2_first_half"] = float(s2[first].mean())
    out["slip_steps"] = _total_slip_steps(slip_steps, n_samples)
    out["slip_samples"] = (None if f_max_N is None
                           else int(np.count_nonzero(np.abs(f).max(axis=1) > f_max_N)))
    out["wall_s"] = None if wall_s is None else float(wall_s)
    out["real_time_factor"] = (None if not wall_s or wall_s <= 0.0 else span / float(wall_s))
    return out


def _cross_track(t: np.ndarray, r: np.ndarray, path: DesiredPath | None,
                 goals: Sequence[tuple[float, DesiredPath]] | None) -> np.ndarray:
    """Signed cross-track error of each sample: from the goal in force at its time, or from
    ``path`` (default the x axis toward +x) without goals."""
    if goals:
        paths = [g for _, g in goals]
        which = goal_in_force(t, [t0 for t0, _ in goals])
        return np.array([paths[i].cross_track_error(p) for i, p in zip(which, r, strict=True)])
    path = LinePath((0.0, 0.0), (1.0, 0.0)) if path is None else path
    return np.array([path.cross_track_error(p) for p in r])


def _half_metrics(mask: np.ndarray, suffix: str, c: np.ndarray, f_n: np.ndarray,
                  tau_n: np.ndarray, speed: np.ndarray) -> dict[str, float]:
    """The metrics of :func:`summarize` taken over the samples of ``mask`` (one half)."""
    return {
        f"winding_amplitude{suffix}_m": float(np.ptp(c[mask])),
        f"mean_side_force{suffix}_N": float(f_n[mask].mean()),
        f"mean_torque{suffix}_Nm": float(tau_n[mask].mean()),
        f"rms_cross_track{suffix}_m": float(np.sqrt(np.mean(c[mask] ** 2))),
        f"mean_speed{suffix}_mps": float(speed[mask].mean()),
    }


def _total_slip_steps(slip_steps, n_samples: int) -> int | None:
    """``slip_steps`` of :func:`summarize` as one count (None stays None)."""
    if slip_steps is None:
        return None
    steps = np.asarray(slip_steps)
    if steps.ndim not in (0, 1) or (steps.ndim == 1 and steps.shape[0] != n_samples):
        raise ExperimentError(
            f"slip_steps must be an int or ({n_samples},) counts, got shape {steps.shape}"
        )
    return int(steps.sum())


def compare_summaries(summaries: Mapping[str, Mapping[str, Any]], numerator: str = "proposed",
                      denominator: str = "ordinary") -> dict[str, Any]:
    """Both summaries and the ratios numerator / denominator of their numeric metrics."""
    a, b = summaries[numerator], summaries[denominator]
    ratios = {}
    for key, va in a.items():
        vb = b.get(key)
        if (isinstance(va, (int, float)) and not isinstance(va, bool)
                and isinstance(vb, (int, float)) and not isinstance(vb, bool)):
            ratios[key] = float(va) / float(vb) if vb != 0 else None
    return jsonable({
        "runs": {k: dict(v) for k, v in summaries.items()},
        f"ratios_{numerator}_over_{denominator}": ratios,
    })


def as_array(name: str, value: Any, ndim: int, *, rows: int | None = None,
             cols: int | None = None) -> np.ndarray:
    """``value`` as a float64 array of ``ndim`` dimensions, ``rows`` rows and ``cols`` columns
    (None: any); :class:`ExperimentError` naming ``name`` and the shape otherwise."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ExperimentError(f"{name} must be a numeric array, got {value!r}") from exc
    if a.ndim != ndim or (rows is not None and a.shape[0] != rows) or (
            cols is not None and a.shape[1] != cols):
        want = ", ".join(str(x) if x is not None else "?" for x in (rows, cols)[:ndim])
        raise ExperimentError(f"{name} must have shape ({want}), got {a.shape}")
    return a


def run_summary(record: RunRecord) -> dict[str, Any]:
    """summary.json of a run: :func:`summarize` of its arrays plus its identity and parameters.

    The keys are the same for both sources; what a source cannot give is null
    (:class:`RunRecord`). A bag's summary also holds ``bag`` (where each array came from,
    ``record.provenance``) and ``problems``.
    """
    metrics = summarize(
        record.t, record.r, record.r_dot, record.tau, record.f, sigma2=record.sigma2,
        path=record.path, f_max_N=record.params.f_max, slip_steps=record.total_slip_steps,
        wall_s=record.wall_s, goals=record.goals or None,
    )
    metrics.update(sliding_metrics(record.t, record.sliding, record.lateral_velocity_mps)
                   if record.sliding_t is None else
                   sliding_metrics(record.sliding_t, record.sliding, record.lateral_velocity_mps))
    if record.status is None:
        counts = None
    else:
        statuses, n = np.unique(np.array(record.status), return_counts=True)
        counts = {str(s): int(c) for s, c in zip(statuses, n, strict=True)}
    out: dict[str, Any] = {
        "controller": record.kind,
        "n_links": record.n_links,
        "duration_s": float(record.duration_s),
        **metrics,
        "max_abs_side_force_physics_N": float(record.max_abs_side_force_physics_N),
        "joint_work_J": None if record.joint_work_J is None else float(record.joint_work_J),
        "dissipated_J": None if record.dissipated_J is None else float(record.dissipated_J),
        "kinetic_energy_start_J": float(record.kinetic_energy_J[0]),
        "kinetic_energy_end_J": float(record.kinetic_energy_J[1]),
        "controller_status_counts": counts,
        "conventions": dict(record.conventions),
        "parameters": record.parameters,
    }
    if record.provenance is not None:
        out["bag"] = record.provenance
        out["problems"] = list(record.problems)
    return jsonable(out)
