"""The period record: what the control loop produces once per period, in one shape (no rclpy).

Period k of a :class:`snake_sim.loop.ControlLoop` runs from the state at ``t_k = k P`` to the
state at ``t_{k+1}``. Its record holds

* **the state k**: stamp [ns] (= sim time), controller time ``t_s`` (``k K dt_s``), theta,
  phi, phi_dot, r, r_dot, the yaw rate, the joint effort of the state (the torque of the
  period that led to it, as ``joint_states.effort`` carries it), the side forces of eq. (16)
  as the simulator reports them, and the slip state (the wheels' lateral velocities and which
  wheels slide: zeros and False in the exact contact mode);
* **the command**: ``tau_Nm`` held over [t_k, t_{k+1}) (zero-order hold), whichever source it
  came from (the in-process controller, the ``joint_commands`` inbox, zero torque);
* **the controller's output** for state k when it ran inside the period: sigma2, alpha_m
  [m/s^2], the cross-track error [m] and the status (``"none"`` and NaN/zeros otherwise);
* **the period's outcome**: ``slip_steps``, physics steps of [t_k, t_{k+1}) whose end state
  had some |f_i| > f_max;
* **the timing** set by a paced host (:func:`snake_sim.realtime.run_loop`): the wall time at
  which the period's work started, its lateness behind the deadline and the work done before
  the physics [s] (NaN elsewhere).

It is one float64 vector in a :class:`PeriodLayout` (the flat form that crosses into another
process as bytes, unchanged) read through :class:`PeriodRecord`'s named views, so a host that
only hands records on never repacks them, and a consumer reads the fields by name. Every host
of the loop consumes it: the real-time edge (publisher, bag), the offline run record.
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["STATUS_CODES", "STATUS_NAMES", "PeriodLayout", "PeriodRecord", "layout_for"]

#: Controller status, in the order of the codes a record stores ("none": no output).
STATUS_NAMES = ("none", "ok", "saturated", "singular", "search_failed", "invalid_torque")
#: Controller status -> the code stored in a record (an unknown status is stored as 0).
STATUS_CODES = {s: i for i, s in enumerate(STATUS_NAMES)}


class PeriodLayout:
    """Where each value of a period record sits in its float64 vector, for ``n_links`` links.

    Attributes:
        n: links.
        slices: field name -> slice of the vector.
        size: values per record (``8 * size`` bytes).
    """

    __slots__ = ("n", "slices", "size")

    def __init__(self, n_links: int) -> None:
        n = int(n_links)
        if n < 2:
            raise ValueError(f"a period record needs n_links >= 2, got {n_links!r}")
        self.n = n
        fields = (("stamp_ns", 1), ("t_s", 1), ("wall_s", 1), ("lateness_s", 1), ("work_s", 1),
                  ("theta", n), ("phi", n - 1), ("phi_dot", n - 1), ("r", 2), ("r_dot", 2),
                  ("yaw_rate_radps", 1), ("effort_Nm", n - 1), ("side_force_N", n),
                  ("lateral_velocity_mps", n), ("sliding", n), ("tau_Nm", n - 1),
                  ("slip_steps", 1), ("sigma2", 1), ("alpha_m", 2), ("cross_track_m", 1),
                  ("status", 1))
        self.slices: dict[str, slice] = {}
        at = 0
        for name, size in fields:
            self.slices[name] = slice(at, at + size)
            at += size
        self.size = at

    def unpack(self, data) -> PeriodRecord:
        """The record in ``data`` (bytes of one record, as :meth:`PeriodRecord.to_bytes`)."""
        values = np.frombuffer(data, dtype=np.float64)
        if values.size != self.size:
            raise ValueError(f"a record of {self.n} links has {self.size} values, "
                             f"got {values.size}")
        return PeriodRecord(self, values)


@functools.lru_cache(maxsize=64)
def layout_for(n_links: int) -> PeriodLayout:
    """The (shared) layout of ``n_links`` links."""
    return PeriodLayout(n_links)


def _scalar(name: str):
    def get(self) -> float:
        return float(self.values[self.layout.slices[name].start])
    get.__name__ = name
    return property(get)


def _vector(name: str, doc: str):
    def get(self) -> np.ndarray:
        return self.values[self.layout.slices[name]]
    get.__name__ = name
    get.__doc__ = doc
    return property(get)


class PeriodRecord:
    """A read-only view of one period record (module docstring); the vectors are views.

    Build one with :meth:`blank` and :meth:`fill` (the loop does), or from bytes with
    :meth:`PeriodLayout.unpack`.
    """

    __slots__ = ("layout", "values")

    def __init__(self, layout: PeriodLayout, values: np.ndarray) -> None:
        self.layout = layout
        self.values = values

    @classmethod
    def blank(cls, n_links: int) -> PeriodRecord:
        """A writable record of ``n_links`` links, NaN timing, no controller output."""
        layout = layout_for(n_links)
        values = np.zeros(layout.size)
        sl = layout.slices
        for name in ("wall_s", "lateness_s", "work_s", "sigma2", "cross_track_m"):
            values[sl[name]] = math.nan
        return cls(layout, values)

    def to_bytes(self) -> bytes:
        """The flat form (``8 * layout.size`` bytes) for a hand-off to another process."""
        return self.values.tobytes()

    def copy(self) -> PeriodRecord:
        return PeriodRecord(self.layout, self.values.copy())

    # ------------------------------------------------------------ the fields
    @property
    def stamp_ns(self) -> int:
        """Stamp of state k [ns] = its sim time (integer-valued, exact below 2^53 ns)."""
        return int(self.values[0])

    t_s = _scalar("t_s")
    wall_s = _scalar("wall_s")
    lateness_s = _scalar("lateness_s")
    work_s = _scalar("work_s")
    yaw_rate_radps = _scalar("yaw_rate_radps")
    sigma2 = _scalar("sigma2")
    cross_track_m = _scalar("cross_track_m")
    theta = _vector("theta", "(n,) absolute link angles of state k [rad].")
    phi = _vector("phi", "(n-1,) joint angles theta_{i+1} - theta_i of state k [rad].")
    phi_dot = _vector("phi_dot", "(n-1,) joint rates of state k [rad/s].")
    r = _vector("r", "(2,) head position of state k [m].")
    r_dot = _vector("r_dot", "(2,) head velocity of state k [m/s].")
    effort_Nm = _vector("effort_Nm", "(n-1,) the torque that led to state k [N m] "
                                     "(joint_states.effort).")
    side_force_N = _vector("side_force_N", "(n,) side forces of state k as the simulator "
                                           "reports them [N].")
    lateral_velocity_mps = _vector("lateral_velocity_mps", "(n,) lateral wheel velocities of "
                                                           "state k [m/s] (coulomb mode).")
    tau_Nm = _vector("tau_Nm", "(n-1,) torque held over [t_k, t_k+1) [N m].")
    alpha_m = _vector("alpha_m", "(2,) the controller's manipulability acceleration [m/s^2].")

    @property
    def yaw_rad(self) -> float:
        """Head yaw theta_1 of state k [rad]."""
        return float(self.values[self.layout.slices["theta"].start])

    @property
    def sliding(self) -> np.ndarray:
        """(n,) bool: wheel i slides sideways at state k (all False in the exact mode)."""
        return self.values[self.layout.slices["sliding"]] != 0.0

    @property
    def slip_steps(self) -> int:
        """Physics steps of [t_k, t_k+1) whose end state had some |f_i| > f_max."""
        return int(self.values[self.layout.slices["slip_steps"].start])

    @property
    def status(self) -> str:
        """The controller's status for state k (``"none"``: no output in this period)."""
        code = int(self.values[self.layout.slices["status"].start])
        return STATUS_NAMES[code] if 0 <= code < len(STATUS_NAMES) else "none"

    @property
    def has_output(self) -> bool:
        """Whether a controller output was recorded for this period."""
        return self.values[self.layout.slices["status"].start] != 0.0

    # ------------------------------------------------------------ filling
    def fill(self, stamp_ns: int, t_s: float, state, tau_Nm: np.ndarray, output, *,
             slip_steps: int = 0, timing: tuple[float, float, float] | None = None) -> None:
        """Write period k: ``state`` is the :class:`snake_sim.core.SimReport` of state k,
        ``output`` the controller's ControlOutput for it (or None), ``timing`` ``(wall_s,
        lateness_s, work_s)`` (None: left as it is)."""
        v = self.values
        sl = self.layout.slices
        v[0] = stamp_ns
        v[1] = t_s
        if timing is not None:
            v[2], v[3], v[4] = timing
        v[sl["theta"]] = state.theta
        v[sl["phi"]] = state.phi
        v[sl["phi_dot"]] = state.phi_dot
        v[sl["r"]] = state.r
        v[sl["r_dot"]] = state.r_dot
        v[sl["yaw_rate_radps"]] = state.yaw_rate_radps
        v[sl["effort_Nm"]] = state.tau_Nm
        v[sl["side_force_N"]] = state.side_force_N
        if state.sliding is not None:
            v[sl["lateral_velocity_mps"]] = state.lateral_velocity_mps
            v[sl["sliding"]] = state.sliding
        v[sl["tau_Nm"]] = tau_Nm
        v[sl["slip_steps"]] = slip_steps
        if output is None:
            v[sl["sigma2"]] = math.nan
            v[sl["alpha_m"]] = 0.0
            v[sl["cross_track_m"]] = math.nan
            v[sl["status"]] = 0
        else:
            v[sl["sigma2"]] = output.sigma2
            v[sl["alpha_m"]] = output.alpha_m
            v[sl["cross_track_m"]] = output.cross_track_m
            v[sl["status"]] = STATUS_CODES.get(output.status, 0)
