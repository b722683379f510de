"""The loop's output streams: the encoders of its messages and their sim-time schedule (no rclpy).

What a host of the loop sends out is fixed here once: the simulator node publishes states
with it, the real-time edge publishes and records period records with it (the same bytes
for both). Every encoder is allocated once and rewritten in place for each message
(:mod:`snake_msgs_py.cdr`); a "state" is any object with the fields of a state
(:class:`snake_sim.core.SimReport` or :class:`snake_sim.period.PeriodRecord`: ``theta``,
``phi``, ``phi_dot``, ``effort_Nm``, ``r``, ``r_dot``, ``yaw_rad``, ``yaw_rate_radps``,
``side_force_N``, ``lateral_velocity_mps``, ``sliding``).

Streams and their messages:

=================  ======================================  ==================================
key                message                                 from
=================  ======================================  ==================================
``joint_states``   sensor_msgs/JointState (phi, phi_dot,   the state
                   effort)
``head_pose``      geometry_msgs/PoseStamped               the state
``tf``             tf2_msgs/TFMessage, world -> head       the state (the same pose)
``head_twist``     geometry_msgs/TwistStamped              the state
``side_forces``    std_msgs/Float64MultiArray              the state
``wheel_slip``     std_msgs/Float64MultiArray              the state (coulomb contact only)
``clock``          rosgraph_msgs/Clock                     the stamp
``joint_commands`` sensor_msgs/JointState (effort = tau)   a period record: the command
``manipulability`` std_msgs/Float64 (sigma2)               a period record: the controller
``alpha_m``        geometry_msgs/Vector3Stamped            a period record: the controller
=================  ======================================  ==================================

Decimated streams (``/clock``, ``side_forces``, markers, a publish rate) are due on the loop's
sim clock (:class:`Every`): at the first stamp at or after the next due stamp, then one period
later; the clock never restarts (a reset goes on in sim time), so neither do they.
"""

from __future__ import annotations

from snake_msgs_py import cdr
from snake_msgs_py import names as cv

__all__ = ["Every", "PeriodMessages", "StateMessages"]


class Every:
    """A stream due every ``period_s`` of sim time (0: every state), on stamps [ns]."""

    __slots__ = ("next_ns", "period_ns")

    def __init__(self, period_s: float) -> None:
        self.period_ns = int(round(period_s * 1e9))
        self.next_ns = 0

    def due(self, stamp_ns: int) -> bool:
        """Whether the stream is due at ``stamp_ns``; if so the next one is one period on."""
        if stamp_ns >= self.next_ns:
            self.next_ns = stamp_ns + self.period_ns
            return True
        return False

    def retime(self, period_s: float) -> None:
        """A new period (a run-time parameter change): the next message is due one new period
        after the last one."""
        new_ns = int(round(period_s * 1e9))
        self.next_ns += new_ns - self.period_ns
        self.period_ns = new_ns


class StateMessages:
    """The state streams of one robot (module docstring), in its frames
    (:func:`snake_msgs_py.names.frames`)."""

    def __init__(self, n_links: int, frames: cv.Frames) -> None:
        self.frames = frames
        self._js = cdr.JointStateEncoder(cv.joint_names(n_links))
        self._pose = cdr.PoseEncoder(frames.world)
        self._tf = cdr.head_transform_encoder(frames)
        self._twist = cdr.TwistEncoder(frames.world)
        self._clock = cdr.ClockEncoder()
        self._f = cdr.LabelledArrayEncoder.labelled("wheel", n_links)
        self._slip = cdr.WheelSlipEncoder(n_links)

    def joint_states(self, stamp_ns: int, s) -> bytes:
        return self._js.encode(stamp_ns, s.phi, s.phi_dot, s.effort_Nm)

    def head_pose(self, stamp_ns: int, s) -> bytes:
        r = s.r
        return self._pose.encode(stamp_ns, r[0], r[1], s.yaw_rad)

    def tf(self, stamp_ns: int, s) -> bytes:
        """``/tf`` of the head pose: byte for byte what ``cdr.tf_from_head_pose`` makes of
        :meth:`head_pose`'s message (the recorder's rule), without decoding it."""
        r = s.r
        return self._tf.encode_planar(stamp_ns, r[0], r[1], s.yaw_rad)

    def head_twist(self, stamp_ns: int, s) -> bytes:
        r_dot = s.r_dot
        return self._twist.encode(stamp_ns, r_dot[0], r_dot[1], s.yaw_rate_radps)

    def clock(self, stamp_ns: int) -> bytes:
        return self._clock.encode(stamp_ns)

    def side_forces(self, s) -> bytes:
        return self._f.encode(s.side_force_N)

    def wheel_slip(self, s) -> bytes:
        return self._slip.encode(s.lateral_velocity_mps, s.sliding)


class PeriodMessages(StateMessages):
    """:class:`StateMessages` and the streams of a period record: the command applied over
    the period and the controller's sigma2 and alpha_m."""

    def __init__(self, n_links: int, frames: cv.Frames) -> None:
        super().__init__(n_links, frames)
        self._cmd = cdr.JointStateEncoder(cv.joint_names(n_links), command=True)
        self._s2 = cdr.Float64Encoder()
        self._am = cdr.VectorEncoder(frames.world)

    def joint_commands(self, rec) -> bytes:
        return self._cmd.encode_command(rec.stamp_ns, rec.tau_Nm)

    def manipulability(self, rec) -> bytes:
        return self._s2.encode(rec.sigma2)

    def alpha_m(self, rec) -> bytes:
        am = rec.alpha_m
        return self._am.encode(rec.stamp_ns, am[0], am[1])
