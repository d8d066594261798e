"""ControllerStatusEncoder: telemetry -> controller_status_t, finite, counts mapped."""
import numpy as np
from pydrake.systems.analysis import Simulator

from drake_dcm.lcm_io.validation import KIND_INDEX, REJECT_KINDS
from drake_dcm.lcmtypes import controller_status_t
from drake_dcm.systems.dcm_mpc_controller import STATUS_INDEX as MPC_INDEX
from drake_dcm.systems.lcm.controller_status_encoder import ControllerStatusEncoder


def test_status_encoder_defaults_are_finite():
    st = ControllerStatusEncoder(n_footsteps=1)
    sim = Simulator(st)
    ctx = sim.get_mutable_context()
    st.GetInputPort("cop").FixValue(ctx, [np.nan, 0.2])
    st.GetInputPort("rejection_counts").FixValue(ctx, [1, 2, 3, 4, 5, 6, 7, 8, 9])
    sim.AdvanceTo(0.011)
    m = st.get_output_port().Eval(ctx)
    assert list(m.cop) == [0.0, 0.2] and m.wbc_status == 0 and m.seq == 2
    assert REJECT_KINDS[:6] == ("out_of_order", "duplicate", "malformed", "non_finite",
                                "joint_count", "unknown_joint")   # the old order kept
    # rejected_malformed: every payload that does not decode (malformed, wrong type,
    # truncated, oversized); the new fields break it down
    assert (m.dropped_out_of_order, m.rejected_malformed, m.rejected_nan,
            m.rejected_joint_mismatch) == (3, 3 + 7 + 8 + 9, 4, 11)
    assert (m.rejected_wrong_type, m.rejected_truncated, m.rejected_oversized) == (7, 8, 9)
    assert (m.mpc_overruns, m.wbc_overruns, m.loop_overruns, m.loop_lag) == (0, 0, 0, 0.0)


def test_status_encoder_overruns_and_saturation():
    st = ControllerStatusEncoder(n_footsteps=0)
    sim = Simulator(st)
    ctx = sim.get_mutable_context()
    mpc = np.zeros(st.GetInputPort("mpc_status").size())
    mpc[MPC_INDEX["overruns"]] = 12
    st.GetInputPort("mpc_status").FixValue(ctx, mpc)
    st.GetInputPort("wbc_overruns").FixValue(ctx, [5.0])
    st.GetInputPort("loop_status").FixValue(ctx, [3.0, 0.0071])
    counts = np.zeros(len(REJECT_KINDS))
    counts[KIND_INDEX["oversized"]] = 1e12            # saturates, never wraps
    counts[KIND_INDEX["truncated"]] = np.nan          # sent as 0
    st.GetInputPort("rejection_counts").FixValue(ctx, counts)
    sim.AdvanceTo(0.001)
    m = st.get_output_port().Eval(ctx)
    assert (m.mpc_overruns, m.wbc_overruns, m.loop_overruns) == (12, 5, 3)
    assert m.loop_lag == 0.0071
    assert m.rejected_oversized == 2 ** 31 - 1 and m.rejected_malformed == 2 ** 31 - 1
    assert m.rejected_truncated == 0
    controller_status_t.decode(m.encode())           # encodable (int32 fields in range)


def test_status_encoder_known_inputs():
    st = ControllerStatusEncoder(n_footsteps=2, period=0.02)
    sim = Simulator(st)
    ctx = sim.get_mutable_context()
    st.GetInputPort("dcm").FixValue(ctx, [0.1, -0.2, 0.8])
    st.GetInputPort("footsteps").FixValue(ctx, [0.3, 0.1, 0.0, 0.6, -0.1, 0.05])
    mpc = np.zeros(st.GetInputPort("mpc_status").size())
    mpc[:3] = [-3.0, 0.0012, 9.0]
    st.GetInputPort("mpc_status").FixValue(ctx, mpc)
    wbc = np.zeros(st.GetInputPort("wbc_status").size())
    wbc[:3] = [0.0, 0.0004, 2.0]                    # a failed solve
    st.GetInputPort("wbc_status").FixValue(ctx, wbc)
    st.GetInputPort("watchdog_tripped").FixValue(ctx, [1.0])
    counts = np.zeros(len(REJECT_KINDS))
    counts[KIND_INDEX["duplicate"]] = 7
    st.GetInputPort("rejection_counts").FixValue(ctx, counts)
    sim.AdvanceTo(0.041)                            # updates at 0, 20, 40 ms
    m = st.get_output_port().Eval(ctx)
    assert m.seq == 3 and m.utime == 40000 and m.num_footsteps == 2
    assert list(m.dcm) == [0.1, -0.2, 0.8] and [list(f) for f in m.footsteps] == \
        [[0.3, 0.1, 0.0], [0.6, -0.1, 0.05]]
    assert (m.mpc_status, m.mpc_solve_time) == (-3, 0.0012)
    assert (m.wbc_status, m.wbc_solve_time) == (1, 0.0004)
    assert m.watchdog_state == 1 and m.dropped_out_of_order == 7 and m.rejected_nan == 0
