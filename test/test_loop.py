"""The control loop's policy (snake_sim.loop), with a fake clock: no DDS, no waiting."""

from __future__ import annotations

import numpy as np
import pytest

import snake_model as sm
from snake_controller.factory import make_controller
from snake_sim.core import SimConfig, SimConfigError, Simulator
from snake_sim.loop import FREE_RUNNING, LOCKSTEP, ControlLoop

PARAMS = sm.SnakeParams()
N = PARAMS.n_links
PERIOD_NS = 10_000_000


class FakeClock:
    """A wall clock the test moves by hand [s]."""

    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def make_loop(mode=LOCKSTEP, **kw):
    clock = kw.pop("clock", FakeClock())
    sim = Simulator(PARAMS, kw.pop("config", SimConfig()))
    loop = ControlLoop(sim, mode=mode, clock=clock, **kw)
    return loop, clock


def tau(value: float) -> np.ndarray:
    return np.full(N - 1, value)


def test_lockstep_steps_on_the_answer_to_the_current_state_only():
    loop, _ = make_loop()
    loop.start()
    assert loop.service() == 0  # no answer yet, and no timeout before the first command
    assert loop.submit(PERIOD_NS, tau(0.1)) == "future"
    assert loop.service() == 0 and loop.counters["future"] == 1
    assert loop.submit(0, tau(0.1)) == "accepted"
    assert loop.submit(0, tau(0.2)) == "stale"  # one answer per state
    assert loop.service() == 1
    assert loop.stamp_ns == PERIOD_NS and loop.counters["steps"] == 1
    np.testing.assert_array_equal(loop.report.tau_Nm, tau(0.1))
    assert loop.submit(0, tau(0.1)) == "stale"  # answers a state already stepped
    assert loop.counters == dict(loop.counters, commands=1, stale=2, future=1, rejected=0)


def test_a_command_before_the_loop_starts_answers_nothing():
    loop, _ = make_loop()
    assert loop.submit(0, tau(0.1)) == "stale"
    loop.start()
    assert loop.service() == 0 and loop.counters["steps"] == 0


def test_lockstep_gives_zero_torque_after_the_timeout_once_commands_flow():
    loop, clock = make_loop(lockstep_timeout_s=0.5)
    loop.start()
    clock.t += 10.0
    assert loop.service() == 0  # before the first command the loop waits indefinitely
    loop.submit(0, tau(0.3))
    loop.service()
    clock.t += 0.49
    assert loop.service() == 0
    clock.t += 0.02
    assert loop.service() == 1
    assert loop.counters["timeouts"] == 1 and loop.counters["zero_torque_steps"] == 1
    np.testing.assert_array_equal(loop.report.tau_Nm, np.zeros(N - 1))


def test_a_bad_command_is_counted_and_answered_with_zero_torque():
    loop, _ = make_loop()
    loop.start()
    assert loop.submit(0, None, "joint names differ") == "rejected"
    loop.service()
    assert loop.submit(PERIOD_NS, np.array([np.nan] * (N - 1))) == "rejected"
    loop.service()
    assert loop.submit(2 * PERIOD_NS, np.ones(N)) == "rejected"  # wrong length
    loop.service()
    loop.reject_unreadable()
    c = loop.counters
    assert (c["rejected"], c["commands"], c["steps"], c["zero_torque_steps"]) == (4, 3, 3, 3)


def test_an_answer_that_comes_while_paused_is_stepped_on_resume():
    loop, _ = make_loop()
    loop.start()
    loop.pause(True)
    assert loop.submit(0, tau(0.1)) == "accepted"
    assert loop.service() == 0 and loop.stamp_ns == 0
    loop.pause(False)
    assert loop.service() == 1 and loop.stamp_ns == PERIOD_NS


def test_reset_goes_back_to_the_start_while_sim_time_goes_on():
    seen = []
    loop, _ = make_loop(on_state=lambda lp: seen.append((lp.stamp_ns, lp.report.r.copy())))
    x0 = loop.report.x.copy()
    loop.start()
    for k in range(3):
        loop.submit(k * PERIOD_NS, tau(0.5))
        loop.service()
    assert not np.array_equal(loop.report.x, x0)
    loop.reset()
    assert loop.stamp_ns == 4 * PERIOD_NS  # one period after the state it replaced
    np.testing.assert_array_equal(loop.report.x, x0)
    assert [s for s, _ in seen] == [PERIOD_NS * k for k in (1, 2, 3, 4)]
    assert loop.submit(3 * PERIOD_NS, tau(0.1)) == "stale"  # answers the replaced state
    assert loop.counters["resets"] == 1


def test_free_running_steps_what_is_due_and_drops_a_long_lag():
    loop, clock = make_loop(FREE_RUNNING, max_lag_s=0.05)
    loop.start()
    assert loop.service() == 0
    clock.t += 0.0101
    assert loop.service() == 1
    clock.t += 0.03
    assert loop.service() == 3  # a short stall is caught up
    assert loop.counters["late_periods"] == 0
    clock.t += 1.0  # 100 periods behind: at most 1 + 5 are stepped, the rest dropped
    assert loop.service() == 6
    assert loop.counters["late_periods"] == 94
    assert loop.stamp_ns == 10 * PERIOD_NS


def test_free_running_real_time_factor_scales_the_schedule():
    loop, clock = make_loop(FREE_RUNNING, real_time_factor=2.0)
    loop.start()
    clock.t += 0.05  # 0.1 s of sim time at 2x
    assert loop.service() == 10


def test_free_running_holds_the_newest_command_until_it_is_too_old():
    loop, clock = make_loop(FREE_RUNNING, command_timeout_s=0.025)
    loop.start()
    clock.t += 0.01
    loop.service()  # no command yet: zero torque, not a timeout
    assert loop.counters["timeouts"] == 0 and loop.counters["zero_torque_steps"] == 1
    assert loop.submit(PERIOD_NS, tau(0.2)) == "accepted"
    assert loop.submit(0, tau(0.9)) == "stale"  # older than the held one
    clock.t += 0.03
    loop.service()  # periods at 10, 20, 30 ms hold the command (age 0, 10, 20 ms)
    np.testing.assert_array_equal(loop.report.tau_Nm, tau(0.2))
    clock.t += 0.01
    loop.service()  # age 30 ms > 25 ms
    assert loop.counters["timeouts"] == 1
    np.testing.assert_array_equal(loop.report.tau_Nm, np.zeros(N - 1))


def test_free_running_future_command_gives_zero_torque():
    loop, clock = make_loop(FREE_RUNNING)
    loop.start()
    loop.submit(0, tau(0.2))
    assert loop.submit(5 * PERIOD_NS, tau(0.2)) == "future"
    clock.t += 0.01
    loop.service()
    np.testing.assert_array_equal(loop.report.tau_Nm, np.zeros(N - 1))


def test_free_running_resume_after_pause_does_not_burst():
    loop, clock = make_loop(FREE_RUNNING)
    loop.start()
    loop.pause(True)
    clock.t += 5.0
    assert loop.service() == 0
    loop.pause(False)
    clock.t += 0.0101
    assert loop.service() == 1 and loop.counters["late_periods"] == 0


def test_in_process_controller_matches_the_hand_written_loop_bit_for_bit():
    cfg = sm.SnakeParams()
    ctl_a = make_controller("proposed", cfg)
    ctl_b = make_controller("proposed", cfg)
    commands = []
    loop, _ = make_loop(controller=ctl_a,
                        on_command=lambda s, t, o: commands.append((s, t.copy(), o)))
    loop.start()
    for _ in range(20):
        assert loop.service() == 1
    sim = Simulator(PARAMS, SimConfig())
    rep = sim.reset()
    for k in range(20):
        out = ctl_b.compute(rep.t_s, rep.theta, rep.r, rep.r_dot)
        stamp, applied, out_a = commands[k]
        assert stamp == k * PERIOD_NS
        np.testing.assert_array_equal(applied, out.tau_Nm)
        assert out_a.sigma2 == out.sigma2
        rep = sim.step(out.tau_Nm)
    np.testing.assert_array_equal(loop.report.x, rep.x)
    assert loop.t_s == rep.t_s


class _Bad:
    def __init__(self, result):
        self.result = result

    def compute(self, t_s, theta, r, r_dot):
        if isinstance(self.result, Exception):
            raise self.result
        return self.result


class _Out:
    def __init__(self, tau_Nm):
        self.tau_Nm = tau_Nm


def test_bad_in_process_output_becomes_zero_torque_and_is_counted():
    loop, _ = make_loop(controller=_Bad(_Out(np.full(N - 1, np.inf))))
    loop.start()
    loop.service()
    assert loop.counters["bad_torques"] == 1 and loop.counters["zero_torque_steps"] == 1
    loop2, _ = make_loop(controller=_Bad(sm.StateError("bad state")))
    loop2.start()
    loop2.service()
    assert loop2.counters["control_errors"] == 1 and loop2.counters["steps"] == 1
    strict, _ = make_loop(controller=_Bad(sm.StateError("bad state")), strict=True)
    strict.start()
    with pytest.raises(sm.StateError, match="bad state"):
        strict.service()


def test_absurd_torque_is_repeated_with_zero_and_a_diverging_state_starts_over():
    loop, _ = make_loop()
    loop.start()
    loop.submit(0, tau(1e12))
    loop.service()
    assert loop.counters["unstable"] == 1
    assert np.isfinite(loop.report.x).all()
    x0 = Simulator(PARAMS, SimConfig()).x

    def diverging(tau_Nm):
        raise sm.StateError("non-finite (test)")

    loop.sim.step = diverging
    loop.submit(PERIOD_NS, tau(0.5))
    loop.service()
    assert loop.counters["diverged"] == 1 and loop.counters["unstable"] == 2
    np.testing.assert_array_equal(loop.report.x, x0)
    assert loop.stamp_ns == 2 * PERIOD_NS


def test_settings_are_checked_by_name():
    sim = Simulator(PARAMS, SimConfig())
    with pytest.raises(SimConfigError, match="mode"):
        ControlLoop(sim, mode="fast")
    with pytest.raises(SimConfigError, match="real_time_factor"):
        ControlLoop(sim, real_time_factor=0.0)
    with pytest.raises(SimConfigError, match="command_timeout_s"):
        ControlLoop(sim, command_timeout_s=float("nan"))
    with pytest.raises(TypeError, match="Simulator"):
        ControlLoop("sim")


def test_service_steps_no_more_than_its_limit():
    loop, clock = make_loop(FREE_RUNNING, max_lag_s=1.0)
    loop.start()
    clock.t += 0.1  # 10 periods due
    assert loop.service(limit=4) == 4
    assert loop.service(limit=0) == 0
    assert loop.service() == 6  # the rest stay due
