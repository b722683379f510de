"""The learned gait's policy family: a serpenoid wave with a steering bias, tracked by PD.

A policy is a pure function of a parameter vector p, the observation o of
:mod:`snake_gym.layout` and the time t [s] since the episode began; it returns the joint
torques tau (n-1,) [N m]:

    psi_g    = atan2(g_left, g_fwd)                               heading error to the goal point
    phase_j  = omega t + 2 pi T (j - 1) / n,                      j = 1 .. n-1
    phi_ref_j     = a sin(phase_j) + k_steer psi_g                (eq. 21 plus a uniform bias)
    phi_ref_dot_j = a omega cos(phase_j)
    tau_j    = clip(Kp (phi_ref_j - phi_j) + Kd (phi_ref_dot_j - phi_dot_j), -tau_max, tau_max)

with phi_j, phi_dot_j, g_fwd, g_left read from o. The bias k_steer psi_g bends every joint
alike, which curves the body toward the goal; its own rate is left out of phi_ref_dot (the
observation carries no rate of psi_g, and the bias moves slowly next to the wave).

The parameters, in order (:data:`PARAM_NAMES`):

    a_rad            joint amplitude a [rad]
    omega_radps      wave frequency omega [rad/s] (< 0 sends the wave tailward: head first)
    T_waves          body waves T along the n links [-]
    kp_Nm_per_rad    Kp [N m/rad]
    kd_Nms_per_rad   Kd [N m s/rad]
    k_steer          steering gain k_steer [rad/rad]

With k_steer = 0 the policy is the serpenoid baseline
(:class:`snake_controller.baselines.SerpenoidController`, phase0 = 0) with its torque clipped
at tau_max, which makes the baseline a point of the family and the search's natural start.

The policy reads time and the current state only (no memory), so it runs at any control
period: 10 ms in the env, 1 ms in the 1 kHz real-time loop.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "GaitError",
    "GaitPolicy",
    "PARAM_NAMES",
    "POLICY_FAMILY",
    "gait_torques",
    "load_policy",
    "n_links_of_observation",
    "params_from_mapping",
    "save_policy",
]

#: Names of the parameter vector's entries, in order (module docstring).
PARAM_NAMES = ("a_rad", "omega_radps", "T_waves", "kp_Nm_per_rad", "kd_Nms_per_rad", "k_steer")
#: The family's name, written in every policy file.
POLICY_FAMILY = "serpenoid_pd_steer"


class GaitError(ValueError):
    """A bad parameter vector, observation or policy file (the message names it)."""


def n_links_of_observation(size: int) -> int:
    """n from the observation's length 2(n-1) + 4. Raises :class:`GaitError`."""
    if size < 6 or (size - 4) % 2:
        raise GaitError(f"an observation has 2(n-1)+4 entries with n >= 2, got {size}")
    return (size - 4) // 2 + 1


def gait_torques(params: np.ndarray, obs: np.ndarray, t_s: float, tau_max_Nm: float,
                 out: np.ndarray | None = None) -> np.ndarray:
    """tau (n-1,) [N m] of the module docstring for parameters ``params`` (6,), observation
    ``obs`` (2(n-1)+4,) and time ``t_s`` [s]; written into ``out`` when given.

    Shapes are checked; values are not (the search's hot path): a non-finite parameter gives
    non-finite torques, which the env refuses.
    """
    if params.shape != (len(PARAM_NAMES),):
        raise GaitError(f"params must have shape ({len(PARAM_NAMES)},) {PARAM_NAMES}, "
                        f"got {params.shape}")
    n = n_links_of_observation(obs.shape[0])
    a, omega, waves, kp, kd, k_steer = (float(v) for v in params)
    m = n - 1
    phase = omega * t_s + (2.0 * math.pi * waves / n) * np.arange(m)
    psi_g = math.atan2(float(obs[2 * m + 3]), float(obs[2 * m + 2]))
    tau = kp * (a * np.sin(phase) + k_steer * psi_g - obs[:m]) \
        + kd * (a * omega * np.cos(phase) - obs[m:2 * m])
    return np.clip(tau, -tau_max_Nm, tau_max_Nm, out=out)


def params_from_mapping(values: Mapping[str, Any], *, source: str = "params") -> np.ndarray:
    """The parameter vector (6,) from a mapping name -> number holding every name of
    :data:`PARAM_NAMES`. Raises :class:`GaitError` naming a missing, unknown or non-finite one.
    """
    if not isinstance(values, Mapping):
        raise GaitError(f"{source} must be a mapping of {list(PARAM_NAMES)}, got {values!r}")
    unknown = sorted(set(values) - set(PARAM_NAMES))
    missing = [k for k in PARAM_NAMES if k not in values]
    if unknown or missing:
        raise GaitError(f"{source}: unknown {unknown}, missing {missing} "
                        f"(the parameters are {list(PARAM_NAMES)})")
    out = np.empty(len(PARAM_NAMES))
    for i, k in enumerate(PARAM_NAMES):
        v = values[k]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise GaitError(f"{source}.{k} must be a finite number, got {v!r}")
        out[i] = float(v)
    return out


@dataclass(frozen=True, eq=False)
class GaitPolicy:
    """A policy of the family: its parameters, the torque bound, the robot size and the goal
    point's look-ahead L [m] of the env it was learned in (a policy file's content,
    :func:`load_policy`)."""

    params: np.ndarray
    tau_max_Nm: float
    n_links: int
    lookahead_m: float = 0.5

    def __post_init__(self) -> None:
        p = np.array(self.params, dtype=np.float64)
        if p.shape != (len(PARAM_NAMES),) or not np.isfinite(p).all():
            raise GaitError(f"params must be {len(PARAM_NAMES)} finite numbers {PARAM_NAMES}, "
                            f"got {self.params!r}")
        p.flags.writeable = False
        object.__setattr__(self, "params", p)
        for name in ("tau_max_Nm", "lookahead_m"):
            t = getattr(self, name)
            if isinstance(t, bool) or not isinstance(t, int | float) \
                    or not (math.isfinite(t) and t > 0):
                raise GaitError(f"{name} must be a finite number > 0, got {t!r}")
        if isinstance(self.n_links, bool) or not isinstance(self.n_links, int) \
                or self.n_links < 2:
            raise GaitError(f"n_links must be an integer >= 2, got {self.n_links!r}")

    def torques(self, obs: np.ndarray, t_s: float) -> np.ndarray:
        """:func:`gait_torques` of this policy."""
        return gait_torques(self.params, obs, t_s, self.tau_max_Nm)

    def as_mapping(self) -> dict[str, float]:
        """name -> value of the parameters."""
        return {k: float(v) for k, v in zip(PARAM_NAMES, self.params, strict=True)}


def save_policy(path: str | Path, policy: GaitPolicy, extra: Mapping[str, Any]) -> None:
    """Write ``policy`` as a YAML policy file (family, n_links, tau_max_Nm, lookahead_m, params,
    then the entries of ``extra``: what the search and its config were)."""
    import yaml

    doc = {"family": POLICY_FAMILY, "n_links": policy.n_links,
           "tau_max_Nm": float(policy.tau_max_Nm), "lookahead_m": float(policy.lookahead_m),
           "params": policy.as_mapping(), **extra}
    Path(path).write_text(yaml.safe_dump(doc, sort_keys=False))


def load_policy(path: str | Path) -> GaitPolicy:
    """The policy of a policy file (:func:`save_policy`). Raises :class:`GaitError` naming
    the file and what is wrong in it."""
    import yaml

    try:
        doc = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise GaitError(f"cannot read the policy file {str(path)!r}: {exc}") from exc
    if not isinstance(doc, Mapping):
        raise GaitError(f"policy file {str(path)!r}: expected a mapping, got {doc!r}")
    if doc.get("family") != POLICY_FAMILY:
        raise GaitError(f"policy file {str(path)!r}: family must be {POLICY_FAMILY!r}, "
                        f"got {doc.get('family')!r}")
    try:
        return GaitPolicy(params_from_mapping(doc.get("params"), source="params"),
                          doc.get("tau_max_Nm"), doc.get("n_links"), doc.get("lookahead_m", 0.5))
    except GaitError as exc:
        raise GaitError(f"policy file {str(path)!r}: {exc}") from exc
