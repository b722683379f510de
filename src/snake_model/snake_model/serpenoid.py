"""Serpenoid postures (Hirose), eq. (21).

    phi_i = a sin(omega t + 2 pi T (i - 1) / n),   i = 1 .. n-1   (erratum 10)

a [rad] is the joint amplitude, T the number of body waves along the n links
(dimensionless), omega t [rad] the phase.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import ParameterError

__all__ = ["serpenoid_angles", "serpenoid_theta"]


def serpenoid_angles(n_links: int, a: float, T: float, omega_t: float) -> np.ndarray:
    """Joint angles phi (n_links - 1,) [rad] of eq. (21)."""
    if isinstance(n_links, bool) or not isinstance(n_links, (int, np.integer)) or n_links < 3:
        raise ParameterError(f"n_links must be an integer >= 3, got {n_links!r}")
    for name, v in (("a", a), ("T", T), ("omega_t", omega_t)):
        if not math.isfinite(v):
            raise ParameterError(f"{name} must be finite, got {v!r}")
    i = np.arange(n_links - 1)
    return a * np.sin(omega_t + 2.0 * math.pi * T * i / n_links)


def serpenoid_theta(
    n_links: int, a: float, T: float, omega_t: float, heading_rad: float = 0.0
) -> np.ndarray:
    """Absolute link angles (n_links,) [rad] of the serpenoid posture.

    The angles are shifted so that their mean equals ``heading_rad``: the body
    as a whole points along ``heading_rad`` whatever the phase.
    """
    phi = serpenoid_angles(n_links, a, T, omega_t)
    theta = np.concatenate(([0.0], np.cumsum(phi)))
    return theta - theta.mean() + heading_rad
