"""RViz / Foxglove markers of the robot and its manipulability, in the robot's world frame
(``frame_id``, default ``odom``: :func:`snake_msgs_py.names.frames`).

Namespaces: ``links`` (a line strip through head, joints and tail tip),
``wheels`` (spheres at the wheels), ``trail`` (the head's recent path),
``ellipse`` (the manipulability ellipse at the head, scaled to
``ellipse_scale_m`` for its major semi-axis) and ``alpha_m`` (an arrow of the
manipulability acceleration, ``arrow_scale_m_per_mps2`` metres per m/s^2).
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from snake_model import SnakeParams, joint_positions, wheel_positions
from snake_msgs_py.conventions import FRAME_ODOM
from snake_msgs_py.conversions import time_msg

__all__ = ["RobotMarkers", "robot_markers", "manipulability_markers"]


def _marker(t_ns: int, ns: str, mid: int, kind: int, rgba, frame_id: str) -> Marker:
    m = Marker()
    m.header.stamp = time_msg(t_ns)
    m.header.frame_id = frame_id
    m.ns = ns
    m.id = mid
    m.type = kind
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.color = ColorRGBA(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))
    return m


def _points(xy) -> list[Point]:
    """Points from (x, y) pairs; Point objects are taken as they are (a caller that keeps
    them across messages, like the simulator's trail, makes each only once)."""
    return [p if isinstance(p, Point) else Point(x=float(p[0]), y=float(p[1]), z=0.0)
            for p in xy]


#: Colour of a wheel that sticks, and of one that slides sideways (coulomb contact mode).
WHEEL_RGBA = (0.1, 0.1, 0.1, 1.0)
SLIDING_WHEEL_RGBA = (0.95, 0.15, 0.1, 1.0)


def robot_markers(params: SnakeParams, theta, r, t_ns: int, trail_xy=(),
                  sliding=None, *, frame_id: str = FRAME_ODOM) -> MarkerArray:
    """Links, wheels and head trail of the robot at (theta, r); ``trail_xy``: (x, y) pairs
    or geometry_msgs/Point; ``sliding`` (n,) bool: those wheels are drawn in
    :data:`SLIDING_WHEEL_RGBA` (one colour per wheel), the others in :data:`WHEEL_RGBA`."""
    links = _marker(t_ns, "links", 0, Marker.LINE_STRIP, (0.2, 0.4, 0.9, 1.0), frame_id)
    links.scale.x = 0.1 * params.l
    links.points = _points(joint_positions(params, theta, r))
    wheels = _marker(t_ns, "wheels", 0, Marker.SPHERE_LIST, WHEEL_RGBA, frame_id)
    wheels.scale.x = wheels.scale.y = wheels.scale.z = 0.25 * params.l
    wheels.points = _points(wheel_positions(params, theta, r))
    if sliding is not None:
        stick, slide = (ColorRGBA(r=c[0], g=c[1], b=c[2], a=c[3])
                        for c in (WHEEL_RGBA, SLIDING_WHEEL_RGBA))
        wheels.colors = [slide if s else stick for s in np.asarray(sliding, dtype=bool)]
    out = MarkerArray()
    out.markers = [links, wheels]
    if len(trail_xy) >= 2:
        trail = _marker(t_ns, "trail", 0, Marker.LINE_STRIP, (0.9, 0.5, 0.1, 0.8), frame_id)
        trail.scale.x = 0.04 * params.l
        trail.points = _points(trail_xy)
        out.markers.append(trail)
    return out


def manipulability_markers(
    t_ns: int,
    head_xy,
    sigma1: float,
    sigma2: float,
    major_axis,
    alpha_m_xy,
    *,
    ellipse_scale_m: float = 0.5,
    arrow_scale_m_per_mps2: float = 0.5,
    segments: int = 48,
    frame_id: str = FRAME_ODOM,
) -> MarkerArray:
    """The manipulability ellipse (shape sigma1 : sigma2 along major_axis) and alpha_m arrow."""
    hx, hy = float(head_xy[0]), float(head_xy[1])
    ell = _marker(t_ns, "ellipse", 0, Marker.LINE_STRIP, (0.1, 0.7, 0.2, 1.0), frame_id)
    ell.scale.x = 0.02
    a = ellipse_scale_m
    b = ellipse_scale_m * (sigma2 / sigma1) if sigma1 > 0.0 and math.isfinite(sigma1) else 0.0
    ux, uy = float(major_axis[0]), float(major_axis[1])
    t = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    xs = hx + a * np.cos(t) * ux - b * np.sin(t) * uy
    ys = hy + a * np.cos(t) * uy + b * np.sin(t) * ux
    ell.points = _points(zip(xs, ys, strict=True))
    arrow = _marker(t_ns, "alpha_m", 0, Marker.ARROW, (0.9, 0.1, 0.1, 1.0), frame_id)
    arrow.scale.x = 0.03  # shaft diameter
    arrow.scale.y = 0.06  # head diameter
    arrow.scale.z = 0.08  # head length
    ax, ay = float(alpha_m_xy[0]), float(alpha_m_xy[1])
    arrow.points = _points(
        [(hx, hy), (hx + arrow_scale_m_per_mps2 * ax, hy + arrow_scale_m_per_mps2 * ay)]
    )
    out = MarkerArray()
    out.markers = [ell, arrow]
    return out


class RobotMarkers:
    """The ``markers`` stream of one robot: the robot every ``period_s`` of sim time (0: none)
    with the head's trail, one point per marker (so the trail spans ``trail_length`` x
    ``period_s`` at any control rate, and each point is made once). What the simulator node
    and the real-time edge publish.

    ``state`` is any object with ``theta``, ``r`` and ``sliding`` (a SimReport, a period
    record); ``coulomb`` marks the sliding wheels.
    """

    def __init__(self, params: SnakeParams, *, period_s: float, trail_length: int,
                 frame_id: str = FRAME_ODOM, coulomb: bool = False) -> None:
        from collections import deque

        self._params = params
        self.period_ns = int(round(period_s * 1e9))
        self.next_ns = 0
        self._trail: deque = deque(maxlen=max(1, int(trail_length)))
        self._frame_id = frame_id
        self._coulomb = bool(coulomb)

    def due(self, t_ns: int, state) -> MarkerArray | None:
        """The markers at ``t_ns`` if due (on the sim clock, which never restarts: markers
        go on after a reset), else None."""
        if self.period_ns <= 0 or t_ns < self.next_ns:
            return None
        self.next_ns = t_ns + self.period_ns
        r = state.r
        self._trail.append(Point(x=float(r[0]), y=float(r[1]), z=0.0))
        return robot_markers(self._params, state.theta, r, t_ns, list(self._trail),
                             sliding=state.sliding if self._coulomb else None,
                             frame_id=self._frame_id)

    def clear(self) -> None:
        """Forget the trail (a reset)."""
        self._trail.clear()

    def retime(self, period_s: float) -> None:
        """A new period: the next markers are due one new period after the last ones."""
        new_ns = int(round(period_s * 1e9))
        self.next_ns += new_ns - self.period_ns
        self.period_ns = new_ns
