"""Desired paths of the head and the look-ahead guidance law that gives v_t of eq. (22).

Every path is a curve with an arc-length parameter s [m] and a direction of
travel. The guidance law used by the head-tracking controller is

    p*(r)  = closest point of the path to the head r              [m]
    s*(r)  = arc length of p*
    q(r)   = point_at(s* + L)        (L = look-ahead distance, lookahead_m)
    v_t    = v * (q - r) / |q - r|   (eq. 22: |v_t| = v, "toward the desired trajectory")

so far from the path the head aims almost straight at it, and on the path it
aims a distance L ahead along it (a pure-pursuit style law; a longer L gives
a gentler, slower convergence). ``guidance(r, L)`` returns the unit vector
(q - r)/|q - r| and the controller multiplies it by v.

The signed cross-track error is the distance from the head to p*, positive
when the head is to the LEFT of the path's direction of travel [m].

Paths:

* :class:`LinePath` ``(start, direction)``: the infinite straight line through
  ``start`` travelled along ``direction`` (the paper: the x axis toward +x is
  ``LinePath((0, 0), (1, 0))``).
* :class:`PolylinePath` ``(points)``: the waypoints joined by straight
  segments, travelled from the first to the last. The first segment is
  extended backward and the last one forward as rays, so a head behind the
  start is led onto the first segment and after the last waypoint the head
  keeps going along the last segment. The closest point is the global one
  over all segments (a path that comes back close to itself may make the
  closest point jump to the later part).
* :class:`CirclePath` ``(center, radius, ccw)``: a circle travelled
  counter-clockwise (``ccw=True``) or clockwise.

:func:`path_from_points` is the path of a list of waypoints, as a goal message
carries them (``nav_msgs/Path``, read by ``snake_msgs_py.conversions.path_points``):
two points give the line through them, more give the polyline.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from snake_model import StateError

from .errors import PathError

__all__ = [
    "DEFAULT_LOOKAHEAD_M",
    "DesiredPath",
    "LinePath",
    "PolylinePath",
    "CirclePath",
    "ClosestPoint",
    "path_from_points",
]

#: Default look-ahead distance L of the guidance law [m] (two link lengths of the paper's robot).
DEFAULT_LOOKAHEAD_M = 2.0

# Below this distance [m] the look-ahead point is taken as "at the head" and the
# path tangent is used as the guidance direction (never 0/0).
_TINY_M = 1e-12


def _point(name: str, value, error=PathError) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (2,):
        raise error(f"{name} must be a 2-vector [m], got shape {arr.shape}: {value!r}")
    if not np.isfinite(arr).all():
        raise error(f"{name} must be finite, got {value!r}")
    return arr


def _head(r) -> np.ndarray:
    try:
        return _point("r (head position)", r, error=StateError)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, StateError):
            raise
        raise StateError(f"r (head position) must be a 2-vector [m], got {r!r}") from exc


class ClosestPoint:
    """Closest point of a path to a query point.

    Attributes:
        point: (2,) closest point p* [m].
        s_m: its arc length along the path [m].
        tangent: (2,) unit direction of travel at p*.
        offset_m: signed distance from p* to the query point, positive to the left [m].
    """

    __slots__ = ("point", "s_m", "tangent", "offset_m")

    def __init__(self, point: np.ndarray, s_m: float, tangent: np.ndarray, offset_m: float):
        self.point = point
        self.s_m = s_m
        self.tangent = tangent
        self.offset_m = offset_m

    def __repr__(self) -> str:
        return (
            f"ClosestPoint(point={self.point.tolist()}, s_m={self.s_m:.6g}, "
            f"tangent={self.tangent.tolist()}, offset_m={self.offset_m:.6g})"
        )


class DesiredPath(ABC):
    """A desired head path with arc length s [m] and a direction of travel."""

    @abstractmethod
    def closest(self, r) -> ClosestPoint:
        """The closest point of the path to r (2,) [m]."""

    @abstractmethod
    def point_at(self, s_m: float) -> np.ndarray:
        """The point (2,) [m] at arc length s_m (extrapolated beyond the ends where defined)."""

    def lookahead_point(self, r, lookahead_m: float = DEFAULT_LOOKAHEAD_M) -> np.ndarray:
        """q = point_at(s*(r) + L) (2,) [m], the point the head aims at."""
        _check_lookahead(lookahead_m)
        cp = self.closest(r)
        return self.point_at(cp.s_m + lookahead_m)

    def guidance(self, r, lookahead_m: float = DEFAULT_LOOKAHEAD_M) -> np.ndarray:
        """Unit direction (2,) of the desired head velocity v_t / v (see module docstring).

        Raises :class:`snake_model.StateError` for a malformed or non-finite r and
        :class:`PathError` for a look-ahead that is not a finite number > 0.
        """
        return self.guidance_and_cross_track(r, lookahead_m)[0]

    def guidance_and_cross_track(self, r, lookahead_m: float = DEFAULT_LOOKAHEAD_M
                                 ) -> tuple[np.ndarray, float]:
        """``(guidance(r, lookahead_m), cross_track_error(r))`` from one closest-point query
        (what a control step needs; same errors as :meth:`guidance`)."""
        _check_lookahead(lookahead_m)
        r = _head(r)
        cp = self.closest(r)
        d = self.point_at(cp.s_m + lookahead_m) - r
        nd = math.hypot(d[0], d[1])
        if nd <= _TINY_M:
            return cp.tangent.copy(), cp.offset_m
        return d / nd, cp.offset_m

    def cross_track_error(self, r) -> float:
        """Signed distance [m] from the path to r, positive left of the direction of travel."""
        return self.closest(r).offset_m


def _check_lookahead(lookahead_m) -> None:
    if (
        isinstance(lookahead_m, bool)
        or not isinstance(lookahead_m, (int, float))
        or not math.isfinite(lookahead_m)
        or lookahead_m <= 0.0
    ):
        raise PathError(f"lookahead_m must be a finite number > 0 [m], got {lookahead_m!r}")


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


class LinePath(DesiredPath):
    """The straight line through ``start`` travelled along ``direction`` (normalised).

    Arc length s = (r - start) . d; offset = d x (r - start).
    """

    def __init__(self, start=(0.0, 0.0), direction=(1.0, 0.0)):
        self.start = _point("LinePath start", start)
        d = _point("LinePath direction", direction)
        nd = math.hypot(d[0], d[1])
        if nd <= 1e-12:
            raise PathError(f"LinePath direction must be non-zero, got {direction!r}")
        self.direction = d / nd

    def closest(self, r) -> ClosestPoint:
        r = _head(r)
        rel = r - self.start
        s = float(rel @ self.direction)
        return ClosestPoint(
            self.start + s * self.direction, s, self.direction.copy(), _cross(self.direction, rel)
        )

    def point_at(self, s_m: float) -> np.ndarray:
        return self.start + float(s_m) * self.direction

    def __repr__(self) -> str:
        return f"LinePath(start={self.start.tolist()}, direction={self.direction.tolist()})"


class PolylinePath(DesiredPath):
    """Waypoints (k, 2), k >= 2, joined by straight segments (first and last extended as rays).

    Raises :class:`PathError` for fewer than two points, non-finite points or
    two consecutive equal points (a zero-length segment has no direction).
    """

    def __init__(self, points):
        try:
            pts = np.asarray(points, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise PathError(f"PolylinePath points must be a (k, 2) array, got {points!r}") from exc
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise PathError(f"PolylinePath points must have shape (k, 2), got {pts.shape}")
        if pts.shape[0] < 2:
            raise PathError(
                f"PolylinePath needs at least 2 points, got {pts.shape[0]}: {pts.tolist()}"
            )
        if not np.isfinite(pts).all():
            raise PathError(f"PolylinePath points must be finite, got {pts.tolist()}")
        seg = np.diff(pts, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        bad = np.flatnonzero(seg_len <= 1e-12)
        if bad.size:
            i = int(bad[0])
            raise PathError(
                f"PolylinePath points {i} and {i + 1} coincide ({pts[i].tolist()}): "
                "zero-length segment"
            )
        self.points = pts
        self._seg_len = seg_len
        self._tangent = seg / seg_len[:, None]
        self._s0 = np.concatenate(([0.0], np.cumsum(seg_len)))  # arc length at each point
        self.length_m = float(self._s0[-1])

    def closest(self, r) -> ClosestPoint:
        r = _head(r)
        rel = r - self.points[:-1]  # (k-1, 2)
        t = np.einsum("ij,ij->i", rel, self._tangent)  # along each segment [m]
        lo = np.zeros_like(t)
        hi = self._seg_len.copy()
        lo[0] = -np.inf  # first segment extended backward
        hi[-1] = np.inf  # last segment extended forward
        t = np.clip(t, lo, hi)
        foot = self.points[:-1] + t[:, None] * self._tangent
        d = r - foot
        dist2 = np.einsum("ij,ij->i", d, d)
        i = int(np.argmin(dist2))
        tan = self._tangent[i]
        side = _cross(tan, d[i])
        dist = math.sqrt(float(dist2[i]))
        offset = dist if side >= 0.0 else -dist
        return ClosestPoint(foot[i].copy(), float(self._s0[i] + t[i]), tan.copy(), offset)

    def point_at(self, s_m: float) -> np.ndarray:
        s = float(s_m)
        i = int(np.searchsorted(self._s0, s, side="right")) - 1
        i = min(max(i, 0), len(self._seg_len) - 1)
        return self.points[i] + (s - self._s0[i]) * self._tangent[i]

    def __repr__(self) -> str:
        return f"PolylinePath(points={self.points.tolist()})"


class CirclePath(DesiredPath):
    """A circle of ``radius`` [m] about ``center`` travelled counter-clockwise (ccw) or clockwise.

    Arc length s = R * angle (ccw) or -R * angle (cw), angle measured from +x
    (so s is defined modulo 2 pi R). The closest point of the centre itself is
    taken at angle 0. Offset (left positive): R - |r - c| for ccw, |r - c| - R for cw.
    """

    def __init__(self, center=(0.0, 0.0), radius: float = 5.0, ccw: bool = True):
        self.center = _point("CirclePath center", center)
        if (
            isinstance(radius, bool)
            or not isinstance(radius, (int, float, np.floating, np.integer))
            or not math.isfinite(radius)
            or radius <= 0.0
        ):
            raise PathError(f"CirclePath radius must be a finite number > 0 [m], got {radius!r}")
        if not isinstance(ccw, (bool, np.bool_)):
            raise PathError(f"CirclePath ccw must be a bool, got {ccw!r}")
        self.radius = float(radius)
        self.ccw = bool(ccw)

    def closest(self, r) -> ClosestPoint:
        r = _head(r)
        rel = r - self.center
        dist = math.hypot(rel[0], rel[1])
        u = rel / dist if dist > _TINY_M else np.array([1.0, 0.0])
        ang = math.atan2(u[1], u[0])
        if self.ccw:
            tan = np.array([-u[1], u[0]])
            s = self.radius * ang
            offset = self.radius - dist
        else:
            tan = np.array([u[1], -u[0]])
            s = -self.radius * ang
            offset = dist - self.radius
        return ClosestPoint(self.center + self.radius * u, s, tan, offset)

    def point_at(self, s_m: float) -> np.ndarray:
        ang = float(s_m) / self.radius
        if not self.ccw:
            ang = -ang
        return self.center + self.radius * np.array([math.cos(ang), math.sin(ang)])

    def __repr__(self) -> str:
        return (
            f"CirclePath(center={self.center.tolist()}, radius={self.radius}, ccw={self.ccw})"
        )


def path_from_points(points_xy_m) -> DesiredPath:
    """The desired path through waypoints ((k, 2) array [m], k >= 2), in order of travel.

    Two points give the :class:`LinePath` through them, travelled from the first to the
    second; more give the :class:`PolylinePath`. Raises :class:`PathError` naming the
    problem (fewer than 2 points, NaN/inf, repeated points, ...).
    """
    pts = np.asarray(points_xy_m, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
        raise PathError(f"a path needs at least 2 waypoints (k, 2) [m], got shape {pts.shape}")
    if len(pts) == 2:
        return LinePath(tuple(pts[0]), tuple(pts[1] - pts[0]))
    return PolylinePath([tuple(p) for p in pts])
