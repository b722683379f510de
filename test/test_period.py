"""The period record (snake_sim.period) and the loop's streams (snake_sim.streams): one shape,
read by name, the same bytes whichever host encodes them."""

from __future__ import annotations

import numpy as np
import pytest

from snake_controller import contract
from snake_controller.factory import ControllerFactory
from snake_model import SnakeParams
from snake_msgs_py import cdr, names
from snake_sim.core import SimConfig, Simulator
from snake_sim.loop import LOCKSTEP, ControlLoop
from snake_sim.period import STATUS_NAMES, PeriodRecord, layout_for
from snake_sim.streams import Every, PeriodMessages, StateMessages


def records(n_periods: int = 30, kind: str = "proposed") -> tuple[list[PeriodRecord], list]:
    params = SnakeParams()
    states = []
    recs: list[PeriodRecord] = []
    loop = ControlLoop(Simulator(params, SimConfig()), mode=LOCKSTEP,
                       controller=ControllerFactory(kind, params)(), on_period=recs.append,
                       on_state=lambda lp: states.append(lp.report))
    loop.start()
    states.append(loop.report)
    for _ in range(n_periods):
        loop.service()
    return recs, states


def test_a_record_is_state_k_the_command_over_the_period_and_its_slip_steps():
    recs, states = records()
    assert len(recs) == 30
    for k, rec in enumerate(recs):
        state, after = states[k], states[k + 1]
        assert rec.stamp_ns == k * 10_000_000 and rec.t_s == state.t_s
        np.testing.assert_array_equal(rec.theta, state.theta)
        np.testing.assert_array_equal(rec.phi, state.phi)
        np.testing.assert_array_equal(rec.effort_Nm, state.tau_Nm)  # what led to state k
        np.testing.assert_array_equal(rec.tau_Nm, after.tau_Nm)  # what state k + 1 came from
        assert rec.slip_steps == after.slip_steps_in_period
        assert rec.has_output and rec.status in STATUS_NAMES and np.isfinite(rec.sigma2)
        assert np.isnan(rec.wall_s)  # no paced host marked the timing


def test_the_flat_form_round_trips_and_a_record_is_its_own_copy():
    recs, _ = records(5)
    data = recs[3].to_bytes()
    back = layout_for(10).unpack(data)
    assert back.to_bytes() == data
    np.testing.assert_array_equal(back.r_dot, recs[3].r_dot)
    assert back.status == recs[3].status and back.stamp_ns == recs[3].stamp_ns
    # each period gets a new record: the earlier ones keep their values
    assert recs[2].stamp_ns == 20_000_000 and not np.array_equal(recs[2].theta, recs[3].theta)


def test_every_status_of_the_controller_contract_has_a_code():
    statuses = {v for k, v in vars(contract).items() if k.startswith("STATUS_")}
    assert statuses and statuses <= set(STATUS_NAMES)
    blank = PeriodRecord.blank(4)
    assert blank.status == "none" and not blank.has_output and np.isnan(blank.sigma2)


def test_the_streams_give_the_same_bytes_from_a_state_and_from_its_record():
    recs, states = records(10)
    frames = names.frames("/snake1")
    from_state = StateMessages(10, frames)
    from_record = PeriodMessages(10, frames)
    for rec, state in zip(recs, states, strict=False):
        t = rec.stamp_ns
        for stream in ("joint_states", "head_pose", "head_twist", "tf"):
            assert getattr(from_state, stream)(t, state) == getattr(from_record, stream)(t, rec)
        assert from_state.side_forces(state) == from_record.side_forces(rec)
        # /tf made from the values is what the recorder's rule makes of the pose's bytes
        pose = from_record.head_pose(t, rec)
        assert cdr.tf_from_head_pose(pose, cdr.head_transform_encoder(frames)) == \
            from_record.tf(t, rec)
    cmd = cdr.decode_joint_state(from_record.joint_commands(recs[4]))
    assert cmd.stamp_ns == recs[4].stamp_ns
    np.testing.assert_array_equal(cmd.effort, recs[4].tau_Nm)


@pytest.mark.parametrize("period_s, due", [(0.0, 10), (0.02, 5), (0.025, 4)])
def test_a_decimated_stream_is_due_on_the_sim_clock(period_s, due):
    every = Every(period_s)
    stamps = [k * 10_000_000 for k in range(10)]
    assert sum(every.due(s) for s in stamps) == due


def test_a_new_period_counts_from_the_last_message():
    every = Every(0.05)
    assert every.due(0) and not every.due(40_000_000)
    every.retime(0.02)  # next due 0.02 s after the last one (at 0), so now
    assert every.due(40_000_000) and not every.due(50_000_000) and every.due(60_000_000)
