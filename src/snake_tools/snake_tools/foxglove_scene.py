"""The 3D scene of the Foxglove bridge: a ``foxglove.SceneUpdate`` in frame ``odom`` (no rclpy).

Entities (ids; every update replaces the entities of the same id). A robot in a namespace
has its ids prefixed like its frames (:func:`snake_msgs_py.names.frame_prefix`:
``snake1/link_1``, ...), so the scenes of several robots share one channel and one world
frame without replacing each other's entities; in the root namespace the ids are as below.

* ``link_1`` .. ``link_n``: link i as a box of length 2 l from joint i-1 to joint i along
  theta_i, with its wheel (a cylinder whose axis is the wheel's axle, normal to the link)
  at the link's centre p_i. So a scene of an n-link robot has n ``link_*`` entities.
* ``side_force_1`` .. ``side_force_n``: an arrow at wheel i along the wheel's lateral
  direction (-sin theta_i, cos theta_i) times the sign of f_i, ``force_scale_m_per_N``
  metres per newton long; blue while |f_i| <= ``force_warn_fraction`` f_max, red beyond
  (the no-sideslip condition of eq. (18) needs |f_i| <= f_max).
* ``force_scale``: a text at the tail giving the arrows' scale (``1 m = X N``);
  :func:`auto_force_scale_m_per_N` picks a scale from the forces of the run.
* ``manipulability``: the manipulability ellipse at the head (the points the manipulability
  node draws, ``markers`` namespace ``ellipse``), the alpha_m arrow from the head
  (``alpha_m_scale_m_per_mps2`` metres per m/s^2) and a text with alpha_m and sigma2.
* ``goal_path``: the goal's points, first and last segments extended by ``goal_ray_m``.
* ``head_trail``: the head's recent positions.

The numbers come in as arrays; :func:`scene_update` only draws them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    CylinderPrimitive,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from snake_model import SnakeParams, joint_positions, wheel_positions
from snake_msgs_py.names import Frames, frames

__all__ = ["SceneInput", "SceneStyle", "scene_update", "extended_goal", "LINK_PREFIX",
           "auto_force_scale_m_per_N", "force_scale_text"]

#: Id prefix of the link entities (``link_1`` .. ``link_n``).
LINK_PREFIX = "link_"

_BLUE = (0.2, 0.4, 0.9, 1.0)
_DARK = (0.1, 0.1, 0.1, 1.0)
_FORCE_OK = (0.1, 0.5, 0.9, 0.9)
_FORCE_HIGH = (0.9, 0.1, 0.1, 1.0)
_GREEN = (0.1, 0.7, 0.2, 1.0)
_ORANGE = (0.9, 0.5, 0.1, 0.8)
_GOAL = (0.5, 0.5, 0.5, 0.8)
_HALF = math.sqrt(0.5)


@dataclass(frozen=True)
class SceneStyle:
    """How the scene is drawn (the bridge's parameters of the same names)."""

    force_scale_m_per_N: float = 0.2
    force_warn_fraction: float = 0.8
    alpha_m_scale_m_per_mps2: float = 0.5
    goal_ray_m: float = 50.0


@dataclass(frozen=True)
class SceneInput:
    """What one scene shows; None or empty = not known yet (that part is not drawn).

    Shapes and units: ``theta`` (n,) [rad] link angles; ``r`` (2,) head [m]; ``side_forces``
    (n,) [N]; ``ellipse_xy`` (k, 2) [m]; ``alpha_m`` (2,) [m/s^2]; ``sigma2`` [m/s^2];
    ``goal_xy`` (k, 2) [m]; ``trail_xy`` (k, 2) [m]; ``t_ns`` the stamp [ns]; ``sliding``
    (n,) bool, the wheels that slide sideways (coulomb contact mode: drawn in red).
    """

    t_ns: int
    theta: np.ndarray | None = None
    r: np.ndarray | None = None
    side_forces: np.ndarray | None = None
    ellipse_xy: np.ndarray | None = None
    alpha_m: np.ndarray | None = None
    sigma2: float | None = None
    goal_xy: np.ndarray | None = None
    trail_xy: Sequence = ()
    sliding: np.ndarray | None = None


def _color(rgba) -> Color:
    return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _yaw(yaw_rad: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw_rad), w=math.cos(0.5 * yaw_rad))


def _pose(x: float, y: float, q: Quaternion | None = None) -> Pose:
    return Pose(position=Vector3(x=float(x), y=float(y), z=0.0),
                orientation=q or Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))


def _line(points_xy, rgba, thickness_m: float, loop: bool = False) -> LinePrimitive:
    pts = [Point3(x=float(x), y=float(y), z=0.0) for x, y in points_xy]
    kind = LinePrimitiveLineType.LineLoop if loop else LinePrimitiveLineType.LineStrip
    return LinePrimitive(type=kind, pose=_pose(0.0, 0.0), thickness=thickness_m,
                         points=pts, color=_color(rgba))


def _arrow(x: float, y: float, dx: float, dy: float, rgba, diameter_m: float) -> ArrowPrimitive:
    """An arrow from (x, y) along (dx, dy) [m] (its length is |(dx, dy)|)."""
    length = math.hypot(dx, dy)
    head = min(0.3 * length, 2.0 * diameter_m)
    return ArrowPrimitive(pose=_pose(x, y, _yaw(math.atan2(dy, dx))),
                          shaft_length=max(length - head, 0.0), shaft_diameter=diameter_m,
                          head_length=head, head_diameter=2.0 * diameter_m, color=_color(rgba))


def auto_force_scale_m_per_N(peak_N: float, arrow_m: float) -> float:
    """A side-force scale [m/N] that draws a force of ``peak_N`` [N] at most ``arrow_m`` [m]
    long and at least 0.4 ``arrow_m``: newtons per metre rounded up to 1, 2 or 5 times a
    power of ten, so the scale reads well and changes only in steps. A peak of 0 (no force
    yet, or not finite) gives 1 m per newton.

    Raises:
        ValueError: ``arrow_m`` is not positive and finite.
    """
    if not (math.isfinite(arrow_m) and arrow_m > 0.0):
        raise ValueError(f"force arrow length must be positive and finite, got {arrow_m!r} m")
    if not (math.isfinite(peak_N) and peak_N > 0.0):
        return 1.0
    n_per_m = peak_N / arrow_m
    decade = 10.0 ** math.floor(math.log10(n_per_m))
    for step in (1.0, 2.0, 5.0, 10.0):
        if step * decade >= n_per_m * (1.0 - 1e-12):
            return 1.0 / (step * decade)
    return 1.0 / (10.0 * decade)  # not reached: 10 decade >= n_per_m always


def force_scale_text(force_scale_m_per_N: float) -> str:
    """How the scene labels the side-force scale: ``side force: 1 m = X N``."""
    return f"side force: 1 m = {1.0 / force_scale_m_per_N:.3g} N"


def extended_goal(goal_xy: np.ndarray, ray_m: float) -> np.ndarray:
    """The goal's points (k, 2) with the first point moved back and the last moved on by
    ``ray_m`` along their segments [m] (a segment of zero length is left as it is)."""
    pts = np.array(goal_xy, dtype=np.float64, copy=True)
    for end, other in ((0, 1), (-1, -2)):
        d = pts[end] - pts[other]
        n = float(np.hypot(d[0], d[1]))
        if n > 0.0:
            pts[end] = pts[end] + ray_m * d / n
    return pts


def scene_update(params: SnakeParams, scene: SceneInput, style: SceneStyle,
                 robot_frames: Frames | None = None, id_prefix: str = "") -> SceneUpdate:
    """The ``foxglove.SceneUpdate`` of one moment (entities as in the module docstring), in
    the robot's world frame (``robot_frames``, default the root namespace's: ``odom``), each
    entity id prefixed by ``id_prefix`` (``snake_msgs_py.names.frame_prefix`` of the robot's
    namespace: ``snake1/``).

    Raises:
        snake_model.StateError: ``theta`` or ``r`` has the wrong shape.
    """
    stamp = Timestamp(sec=scene.t_ns // 1_000_000_000, nsec=scene.t_ns % 1_000_000_000)
    world = (robot_frames or frames()).world

    def entity(eid: str, **primitives) -> SceneEntity:
        return SceneEntity(timestamp=stamp, frame_id=world, id=id_prefix + eid, **primitives)

    out: list[SceneEntity] = []
    l = params.l  # noqa: E741 - the paper's symbol (half link length)
    if scene.theta is not None and scene.r is not None:
        theta = np.asarray(scene.theta, dtype=np.float64)
        wheels = wheel_positions(params, theta, scene.r)
        sliding = (np.zeros(len(theta), dtype=bool) if scene.sliding is None
                   or len(scene.sliding) != len(theta) else np.asarray(scene.sliding, bool))
        for i, (th, (x, y)) in enumerate(zip(theta, wheels, strict=True), start=1):
            body = CubePrimitive(pose=_pose(x, y, _yaw(th)),
                                 size=Vector3(x=1.8 * l, y=0.25 * l, z=0.15 * l),
                                 color=_color(_BLUE))
            # a cylinder's axis is its z axis: yaw(theta_i) * (90 deg about x) puts it on
            # the link's lateral axis, the wheel's axle
            c, s = _HALF * math.cos(0.5 * th), _HALF * math.sin(0.5 * th)
            axle = Quaternion(x=c, y=s, z=s, w=c)
            wheel = CylinderPrimitive(pose=_pose(x, y, axle),
                                      size=Vector3(x=0.5 * l, y=0.5 * l, z=0.1 * l),
                                      bottom_scale=1.0, top_scale=1.0,
                                      color=_color(_FORCE_HIGH if sliding[i - 1] else _DARK))
            out.append(entity(f"{LINK_PREFIX}{i}", cubes=[body], cylinders=[wheel]))
        if scene.side_forces is not None and len(scene.side_forces) == len(theta):
            limit = style.force_warn_fraction * params.f_max
            for i, (th, f, (x, y)) in enumerate(
                    zip(theta, scene.side_forces, wheels, strict=True), start=1):
                f = float(f)
                length = style.force_scale_m_per_N * f
                rgba = _FORCE_HIGH if abs(f) > limit else _FORCE_OK
                arrow = _arrow(x, y, -math.sin(th) * length, math.cos(th) * length, rgba,
                               0.05 * l)
                out.append(entity(f"side_force_{i}", arrows=[arrow]))
            tail = joint_positions(params, theta, scene.r)[-1]
            out.append(entity("force_scale", texts=[TextPrimitive(
                pose=_pose(tail[0], tail[1] - 0.4 * l), billboard=True, font_size=14.0,
                scale_invariant=True, color=_color(_DARK),
                text=force_scale_text(style.force_scale_m_per_N))]))
        head = joint_positions(params, theta, scene.r)[0]
        parts: dict[str, list] = {"lines": [], "arrows": [], "texts": []}
        if scene.ellipse_xy is not None and len(scene.ellipse_xy) >= 3:
            parts["lines"].append(_line(scene.ellipse_xy, _GREEN, 0.02, loop=True))
        label = []
        if scene.alpha_m is not None:
            ax, ay = float(scene.alpha_m[0]), float(scene.alpha_m[1])
            s = style.alpha_m_scale_m_per_mps2
            parts["arrows"].append(_arrow(head[0], head[1], s * ax, s * ay, _FORCE_HIGH, 0.015))
            label.append(f"alpha_m = ({ax:.3f}, {ay:.3f}) m/s^2")
        if scene.sigma2 is not None:
            label.append(f"sigma2 = {scene.sigma2:.4g} m/s^2")
        if label:
            parts["texts"].append(TextPrimitive(pose=_pose(head[0], head[1] + 0.4 * l),
                                                billboard=True, font_size=14.0,
                                                scale_invariant=True, color=_color(_DARK),
                                                text="\n".join(label)))
        if any(parts.values()):
            out.append(entity("manipulability", **{k: v for k, v in parts.items() if v}))
    if scene.goal_xy is not None and len(scene.goal_xy) >= 2:
        pts = extended_goal(scene.goal_xy, style.goal_ray_m)
        out.append(entity("goal_path", lines=[_line(pts, _GOAL, 0.03)]))
    if len(scene.trail_xy) >= 2:
        out.append(entity("head_trail", lines=[_line(scene.trail_xy, _ORANGE, 0.02)]))
    return SceneUpdate(entities=out)
