"""DcmMpcController alone: its outputs for a known state, and its hold on a bad state."""

import numpy as np
from pydrake.systems.analysis import Simulator

from drake_dcm.model.gait import distance_outside
from drake_dcm.systems.dcm_mpc_controller import DcmMpcController
from drake_dcm.mpc.tick import BAD_STATE, OK, MpcTick



def test_dcm_mpc_controller_alone(comparison):
    ctrl = DcmMpcController(MpcTick(comparison))
    ctx = ctrl.CreateDefaultContext()
    ctrl.GetInputPort("com_state").FixValue(ctx, [0.0, 0.0, 0.85, 0.0, 0.0, 0.0])
    sim = Simulator(ctrl, ctx)
    sim.AdvanceTo(0.05)
    status = ctrl.GetOutputPort("status").Eval(ctx)
    assert status[0] == OK and status[1] > 0
    cop = ctrl.GetOutputPort("desired_cop").Eval(ctx)
    plan = ctrl.tick.plan
    assert distance_outside(plan.support_polygon(0.05), cop) < 1e-4
    steps = ctrl.GetOutputPort("footsteps").Eval(ctx).reshape(-1, 3)
    assert steps.shape == (3, 3) and np.all(np.isfinite(steps))
    for name in ("desired_dcm", "desired_com", "desired_cmp", "desired_hdot", "desired_h"):
        assert np.all(np.isfinite(ctrl.GetOutputPort(name).Eval(ctx)))


def test_dcm_mpc_controller_holds_on_nan_state(comparison):
    ctrl = DcmMpcController(MpcTick(comparison))
    ctx = ctrl.CreateDefaultContext()
    port = ctrl.GetInputPort("com_state")
    port.FixValue(ctx, [0.0, 0.0, 0.85, 0.0, 0.0, 0.0])
    sim = Simulator(ctrl, ctx)
    sim.AdvanceTo(0.03)
    before = ctrl.GetOutputPort("desired_cop").Eval(ctx).copy()
    port.FixValue(ctx, [np.nan, 0.0, 0.85, 0.0, np.inf, 0.0])
    sim.AdvanceTo(0.06)
    status = ctrl.GetOutputPort("status").Eval(ctx)
    assert status[0] == BAD_STATE and status[4] >= 3
    assert np.allclose(ctrl.GetOutputPort("desired_cop").Eval(ctx), before)
    for name in ("desired_dcm", "desired_com", "desired_cop", "desired_cmp", "desired_hdot", "footsteps"):
        assert np.all(np.isfinite(ctrl.GetOutputPort(name).Eval(ctx)))
