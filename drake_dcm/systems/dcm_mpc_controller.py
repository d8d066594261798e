"""DcmMpcController: the paper's single MPC as a Drake LeafSystem.

A periodic discrete update at the MPC rate runs one :class:`drake_dcm.mpc.tick.MpcTick`
(eqs. 8-15) and latches its outputs in the discrete state, so every output is
piecewise constant over a tick and is never NaN.

Input port:
    com_state      (6)  CoM position and velocity, world [x, y, z, xd, yd, zd]
Output ports:
    desired_dcm    (3)  planned DCM at the end of the tick
    desired_com    (3)  planned CoM at the end of the tick
    desired_cop    (2)  CoP commanded over the tick
    desired_cmp    (2)  CMP commanded over the tick (eq. 7)
    desired_hdot   (2)  centroidal angular-momentum rate (Hdot_x, Hdot_y), N.m
    desired_h      (2)  planned upper-body angular momentum (H_x, H_y), N.m.s
    footsteps      (3 n) adjusted footstep plan, [x, y, z] per footstep
    status         (5)  [code (0 ok, 1 solver failed: previous plan used, 2 bad state held),
                         solve time s, solver iterations (active-set factorisations plus
                         ADMM iterations), solver failures, bad states]
"""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_dcm.mpc.tick import MpcTick, TickOutput

_FIELDS = (("desired_dcm", 3), ("desired_com", 3), ("desired_cop", 2), ("desired_cmp", 2),
           ("desired_hdot", 2), ("desired_h", 2))
STATUS_SIZE = 5


def pack(out: TickOutput) -> np.ndarray:
    status = [out.status, out.solve_time, out.iterations, out.failures, out.bad_states]
    return np.concatenate([out.dcm, out.com, out.cop, out.cmp, out.hdot, out.h,
                           out.footsteps.ravel(), status])


class DcmMpcController(LeafSystem):
    def __init__(self, tick: MpcTick):
        super().__init__()
        self.tick = tick
        self.period = tick.s.mpc.period
        n_steps = tick.plan.n_steps
        self.DeclareVectorInputPort("com_state", 6)
        x0 = pack(tick._hold(0))
        self._state = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._update)
        offset = 0
        for name, size in _FIELDS + (("footsteps", 3 * n_steps), ("status", STATUS_SIZE)):
            sl = slice(offset, offset + size)
            self.DeclareVectorOutputPort(
                name, size, lambda ctx, out, sl=sl: out.SetFromVector(
                    ctx.get_discrete_state(self._state).value()[sl]),
                prerequisites_of_calc={self.xd_ticket()})
            offset += size

    def _update(self, context, discrete_state):
        t = context.get_time()
        out = self.tick.step(t, self.get_input_port(0).Eval(context))
        discrete_state.get_mutable_vector(self._state).SetFromVector(pack(out))
