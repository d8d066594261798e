"""DcmMpcController: the paper's single MPC (eqs. 8-15) as a Drake LeafSystem.

.. pydrake_system::

    name: DcmMpcController
    input_ports:
    - com_state
    - feet_measured (with pin_landed_feet)
    output_ports:
    - desired_dcm
    - desired_com
    - desired_cop
    - desired_cmp
    - desired_hdot
    - desired_h
    - footsteps
    - status
    - timing

Input ports:
    com_state      (6)  CoM position and velocity, world [x, y, z, xd, yd, zd]
    feet_measured  (6)  sole centres [left xyz, right xyz] (only with ``pin_landed_feet``)
Output ports:
    desired_dcm    (3)  planned DCM at the end of the tick
    desired_com    (3)  planned CoM at the end of the tick
    desired_cop    (2)  CoP commanded over the tick
    desired_cmp    (2)  CMP commanded over the tick (eq. 7)
    desired_hdot   (2)  centroidal angular-momentum rate (Hdot_x, Hdot_y), N.m
    desired_h      (2)  planned upper-body angular momentum (H_x, H_y), N.m.s
    footsteps      (3 n) adjusted footstep plan, [x, y, z] per footstep
    status         (6)  [code (0 ok, 1 solver failed: previous plan used, 2 bad state held),
                         solve time s, solver iterations (active-set factorisations plus
                         ADMM iterations), solver failures, bad states, overruns (solves
                         longer than ``mpc.solver.time_limit``, when it is set: the whole
                         solve, its values' assembly included, while the limit stops the
                         QP only; a tick whose QP the limit cuts short also counts as a
                         failure)]
    timing         (2 n) the timeline [liftoff, touchdown] per footstep, s: the plan's, or
                         as adapted by the MPC in the modes with timing (``mpc.timing``)
"""
from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_dcm.mpc.tick import MpcState, MpcTick, TickOutput

_FIELDS = (("desired_dcm", 3), ("desired_com", 3), ("desired_cop", 2), ("desired_cmp", 2),
           ("desired_hdot", 2), ("desired_h", 2))
#: The ``status`` port's entries.
STATUS_FIELDS = ("code", "solve_time", "iterations", "failures", "bad_states", "overruns")
STATUS_INDEX = {name: i for i, name in enumerate(STATUS_FIELDS)}
STATUS_SIZE = len(STATUS_FIELDS)
_INPUTS = 13        # the latched inputs of a tick: t, com_state (6), feet_measured (6)


def pack(out: TickOutput) -> np.ndarray:
    status = [out.status, out.solve_time, out.iterations, out.failures, out.bad_states,
              out.overruns]
    return np.concatenate([out.dcm, out.com, out.cop, out.cmp, out.hdot, out.h,
                           out.footsteps.ravel(), status, out.timing])


class DcmMpcController(LeafSystem):
    """The MPC, ticking at ``mpc.period``: :meth:`drake_dcm.mpc.tick.MpcTick.step` on the
    state in the Context.

    State (all of it in the Context, so a cloned Context branches the controller):

    * abstract: the :class:`~drake_dcm.mpc.tick.MpcState` (immutable; Drake's copy of
      it on every update is the object itself);
    * discrete: the packed outputs of the last tick, which the output ports read, so
      every output is piecewise constant over a tick and never NaN;
    * discrete: the inputs of the last tick [t, com_state, feet_measured] (t NaN when
      there is none), whose step the abstract state does not hold yet.

    The tick at t_k = k period is a periodic discrete update: it reads the inputs at
    t_k, runs the step and latches the outputs, at the same point of Drake's event
    order as every other discrete system (after all unrestricted updates at t_k, such
    as a sampled MultibodyPlant's step or an LCM decoder's, and simultaneously with the
    discrete ones: a discrete plant updating at t_k reads the previous command). A
    discrete update cannot write abstract state, so the tick also latches its inputs,
    and a periodic unrestricted update at the next tick (which Drake runs before that
    tick's discrete updates) writes the new MpcState: the step of the latched inputs
    from the held state. That step is memoised (the last one), so the commit costs a
    lookup; a Context cloned in between recomputes it, bit for bit, from the Context
    alone. :meth:`mpc_state` is the state with the latched tick applied.

    ``pin_landed_feet`` (the humanoid): adds the ``feet_measured`` input; at the first
    tick at or after each footstep's touchdown its foothold is pinned to the measured
    sole, and the MPC's CoP memory is kept inside the new support box
    (:meth:`~drake_dcm.mpc.tick.MpcTick.pin_landings`).

    The system holds no run-time state: ``tick`` holds the problem builder, the QP
    solver and their caches, each a function of the state it is given (see
    :class:`~drake_dcm.mpc.qp_solver.TickQpSolver` and
    :class:`~drake_dcm.mpc.sparse_qp.SparseDcmMpc`), and the memo of the last step is
    keyed by the state and inputs it was computed from.
    """

    def __init__(self, tick: MpcTick, pin_landed_feet: bool = False):
        super().__init__()
        self.tick = tick
        self.period = tick.period
        n_steps = tick.plan.n_steps
        self._com = self.DeclareVectorInputPort("com_state", 6)
        self._feet = self.DeclareVectorInputPort("feet_measured", 6) if pin_landed_feet else None
        s0 = tick.initial_state()
        self._mpc_state = self.DeclareAbstractState(AbstractValue.Make(s0))
        self._state = self.DeclareDiscreteState(pack(s0.output))
        self._latched = self.DeclareDiscreteState(np.full(_INPUTS, np.nan))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, 0.0, self._commit)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._tick)
        self._memo = None            # (state, inputs bytes, step result) of the last step
        offset = 0
        deps = {self.discrete_state_ticket(self._state)}
        for name, size in _FIELDS + (("footsteps", 3 * n_steps), ("status", STATUS_SIZE),
                                     ("timing", 2 * n_steps)):
            sl = slice(offset, offset + size)
            self.DeclareVectorOutputPort(
                name, size, lambda ctx, out, sl=sl: out.SetFromVector(
                    ctx.get_discrete_state(self._state).value()[sl]),
                prerequisites_of_calc=deps)
            offset += size

    def mpc_state(self, context) -> MpcState:
        """The MPC's state in this system's ``context`` (after its last tick)."""
        held = context.get_abstract_state(self._mpc_state).get_value()
        inputs = context.get_discrete_state(self._latched).value()
        return held if math.isnan(inputs[0]) else self._step(held, inputs)[0]

    def _step(self, state: MpcState, inputs: np.ndarray):
        """MpcTick.step of the latched ``inputs`` [t, com_state, feet] from ``state``."""
        key = inputs.tobytes()
        memo = self._memo
        if memo is not None and memo[0] is state and memo[1] == key:
            return memo[2]
        feet = None if self._feet is None else inputs[7:13]
        result = self.tick.step(state, float(inputs[0]), inputs[1:7], feet)
        self._memo = (state, key, result)
        return result

    def _tick(self, context, discrete_state):
        inputs = np.empty(_INPUTS)
        inputs[0] = context.get_time()
        inputs[1:7] = self._com.Eval(context)
        inputs[7:13] = np.nan if self._feet is None else self._feet.Eval(context)
        _, out = self._step(self.mpc_state(context), inputs)
        discrete_state.get_mutable_vector(self._state).SetFromVector(pack(out))
        discrete_state.get_mutable_vector(self._latched).SetFromVector(inputs)

    def _commit(self, context, state):
        inputs = context.get_discrete_state(self._latched).value()
        if math.isnan(inputs[0]):
            return
        held = context.get_abstract_state(self._mpc_state).get_value()
        state.get_mutable_abstract_state(self._mpc_state).set_value(self._step(held, inputs)[0])
        state.get_mutable_discrete_state().get_mutable_vector(self._latched).SetFromVector(
            np.full(_INPUTS, np.nan))
