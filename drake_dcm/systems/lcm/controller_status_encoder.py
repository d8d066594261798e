"""ControllerStatusEncoder: controller telemetry -> controller_status_t (LCM)."""
from __future__ import annotations


import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_dcm.lcm_io.raw import Held, to_utime
from drake_dcm.lcm_io.validation import KIND_INDEX, N_KINDS, UNDECODABLE, ValidatingMixin
from drake_dcm.lcmtypes import controller_status_t
from drake_dcm.systems.dcm_mpc_controller import STATUS_INDEX as MPC_INDEX
from drake_dcm.systems.dcm_mpc_controller import STATUS_SIZE as MPC_STATUS_SIZE
from drake_dcm.systems.whole_body_controller import STATUS_SIZE as WBC_STATUS_SIZE

_INT32 = 2 ** 31 - 1


class ControllerStatusEncoder(ValidatingMixin, LeafSystem):
    """Controller telemetry -> controller_status_t (LCM), for monitors and ``plot-log``.

    .. pydrake_system::

        name: ControllerStatusEncoder
        input_ports: [dcm, cop, cmp, hdot, footsteps, timing, mpc_status, wbc_status,
                      watchdog_tripped, rejection_counts, wbc_overruns, loop_status]
        output_ports: [lcm_message]

    Input ports (every one optional: unconnected means zeros / ok; a non-finite value
    is sent as 0)
      ``dcm`` (3), ``cop`` (2), ``cmp`` (2), ``hdot`` (2; a 3-vector port may be
      sliced by the caller), ``footsteps`` (3 n_footsteps, [x y z] per step),
      ``timing`` (2 n_footsteps, the MPC's [liftoff, touchdown] per step, s; unconnected:
      zeros), sent as ``liftoff``, ``touchdown`` and ``next_touchdown`` = the first
      touchdown later than the message's time (-1: none),
      ``mpc_status`` (the DcmMpcController ``status`` layout: code, solve time, ...,
      overruns), ``wbc_status`` (the WholeBodyController ``status`` layout: solve_ok,
      solve time, ...; sent as 0 ok / 1 failed), ``watchdog_tripped`` (1),
      ``rejection_counts`` (:data:`~drake_dcm.lcm_io.validation.REJECT_KINDS`,
      RobotStateDecoder), ``wbc_overruns`` (1, RobotCommandEncoder), ``loop_status`` (2:
      loop overruns, lag in s; set by the process's real-time loop).
    Output port ``lcm_message``: abstract controller_status_t, rebuilt every ``period``
    (seq increments, utime = context time). Counters saturate at the int32 maximum.
    State: the message (abstract).
    """

    def __init__(self, n_footsteps: int = 0, period: float = 0.01):
        super().__init__()
        self.set_name("controller_status_encoder")
        self.n_footsteps, self.period = int(n_footsteps), float(period)
        self._ports = {name: self.DeclareVectorInputPort(name, size) for name, size in (
            ("dcm", 3), ("cop", 2), ("cmp", 2), ("hdot", 2),
            ("footsteps", 3 * self.n_footsteps), ("timing", 2 * self.n_footsteps),
            ("mpc_status", MPC_STATUS_SIZE),
            ("wbc_status", WBC_STATUS_SIZE),
            ("watchdog_tripped", 1), ("rejection_counts", N_KINDS), ("wbc_overruns", 1),
            ("loop_status", 2))}
        self.DeclareAbstractState(AbstractValue.Make(Held(controller_status_t())))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, 0.0, self._on_tick)
        self.DeclareAbstractOutputPort(
            "lcm_message", lambda: AbstractValue.Make(controller_status_t()),
            lambda c, o: o.set_value(self._mem(c).msg), {self.all_state_ticket()})

    def _in(self, context, name, default):
        port = self._ports[name]
        v = np.array(self._optional(port, context, default), float)
        return np.where(np.isfinite(v), v, 0.0)

    def _timeline(self, context) -> tuple[list, list, float]:
        """(liftoff, touchdown, next touchdown) of the ``timing`` input at the context's
        time; the next touchdown -1 without one ahead (or without the input)."""
        n = self.n_footsteps
        tau = self._in(context, "timing", np.zeros(2 * n))
        td = tau[n:]
        ahead = td[td > context.get_time() + 1e-9] if self._ports["timing"].HasValue(context) \
            else td[:0]
        return tau[:n].tolist(), td.tolist(), float(ahead.min()) if len(ahead) else -1.0

    def _on_tick(self, context, state):
        prev = self._mem(context).msg
        m = controller_status_t()
        m.utime, m.seq = to_utime(context.get_time()), prev.seq + 1
        m.dcm = self._in(context, "dcm", np.zeros(3)).tolist()
        m.cop = self._in(context, "cop", np.zeros(2)).tolist()
        m.cmp = self._in(context, "cmp", np.zeros(2)).tolist()
        m.hdot = self._in(context, "hdot", np.zeros(2)).tolist()
        steps = self._in(context, "footsteps", np.zeros(3 * self.n_footsteps))
        m.num_footsteps = self.n_footsteps
        m.footsteps = steps.reshape(self.n_footsteps, 3).tolist()
        m.liftoff, m.touchdown, m.next_touchdown = self._timeline(context)
        mpc = self._in(context, "mpc_status", np.zeros(MPC_STATUS_SIZE))
        m.mpc_status, m.mpc_solve_time = int(np.clip(mpc[0], -128, 127)), float(mpc[1])
        wbc = self._in(context, "wbc_status", np.eye(1, WBC_STATUS_SIZE)[0])   # solve_ok
        m.wbc_status, m.wbc_solve_time = (0 if wbc[0] > 0.5 else 1), float(wbc[1])
        m.watchdog_state = int(self._in(context, "watchdog_tripped", [0.0])[0] > 0.5)
        c = np.minimum(self._in(context, "rejection_counts", np.zeros(N_KINDS)), _INT32)
        c = c.astype(np.int64)
        k = KIND_INDEX

        def count(*kinds):
            return int(min(sum(int(c[k[n]]) for n in kinds), _INT32))
        m.dropped_out_of_order = count("out_of_order", "duplicate")
        m.rejected_malformed = count(*UNDECODABLE)
        m.rejected_nan = count("non_finite")
        m.rejected_joint_mismatch = count("joint_count", "unknown_joint")
        m.rejected_wrong_type = count("wrong_type")
        m.rejected_truncated = count("truncated")
        m.rejected_oversized = count("oversized")
        m.mpc_overruns = int(min(max(mpc[MPC_INDEX["overruns"]], 0.0), _INT32))
        m.wbc_overruns = int(min(max(self._in(context, "wbc_overruns", [0.0])[0], 0.0), _INT32))
        loop = self._in(context, "loop_status", np.zeros(2))
        m.loop_overruns = int(min(max(loop[0], 0.0), _INT32))
        m.loop_lag = float(max(loop[1], 0.0))
        state.get_mutable_abstract_state(0).set_value(Held(m))

