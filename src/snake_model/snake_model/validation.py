"""Shape and finiteness checks shared by the public functions."""

from __future__ import annotations

import numpy as np

from .errors import StateError

__all__ = ["as_vector"]


def as_vector(name: str, value, length: int) -> np.ndarray:
    """Return ``value`` as a C-contiguous float64 vector of ``length``.

    Raises :class:`StateError` naming ``name`` when the shape is wrong or an
    entry is NaN or infinite.
    """
    arr = np.ascontiguousarray(value, dtype=np.float64)
    if arr.shape != (length,):
        raise StateError(f"{name} must have shape ({length},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise StateError(f"{name} holds NaN or inf: {arr}")
    return arr
