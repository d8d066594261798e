"""RobotStateDecoder: robot_state_t (LCM) -> plant state, validated, with a watchdog."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_dcm.lcm_io.joint_map import JointMap
from drake_dcm.lcm_io.raw import RawLcmMessage, evolve, shared_deepcopy
from drake_dcm.lcm_io.validation import (N_KINDS, DecoderMixin, Rejected, check_finite, check_seq, logger,
    parse)
from drake_dcm.lcm_io.wire import STATE


@dataclass(frozen=True)
class _StateMemory:
    x: np.ndarray
    tau: np.ndarray
    wrenches: np.ndarray
    utime: int = 0
    seq: int | None = None
    key: object = None
    has_state: bool = False
    last_valid_time: float = 0.0
    tripped: bool = False
    rearm_prev: float = 0.0
    accepted: int = 0
    counts: tuple = (0,) * N_KINDS
    preloaded_seq: int | None = None
    trips: int = 0
    last_trip_time: float | None = None
    # the first accepted state's utime and the context time it was accepted at: the
    # robot's clock on the controller's
    utime0: int | None = None
    t0: float = 0.0
    __deepcopy__ = shared_deepcopy


class RobotStateDecoder(DecoderMixin, LeafSystem):
    """robot_state_t (LCM) -> plant state, with validation and a watchdog.

    .. pydrake_system::

        name: RobotStateDecoder
        input_ports: [lcm_message, rearm]
        output_ports: [plant_state, state_utime, fresh, watchdog_tripped,
                       measured_joint_torques, foot_wrenches, rejection_counts,
                       accepted_count]

    Input ports
      ``lcm_message``   abstract: :class:`RawLcmMessage` from :func:`make_raw_subscriber`
                        (preferred), raw ``bytes``, or a decoded ``robot_state_t``.
      ``rearm``         (1, optional) a rising edge through 0.5 re-arms the watchdog.
    Output ports
      ``plant_state``      (nq + nv) last valid state, plant order [q, v]; the plant's
                           default state (zero velocity) until the first valid message.
      ``state_utime``      (1) utime (us) of that state, 0 before the first one.
      ``fresh``            (1) 1 if a valid state was accepted within ``timeout``.
      ``watchdog_tripped`` (1) 1 once no valid state was accepted for longer than
                           ``timeout`` (counted from the start, the last valid state or
                           the last re-arm); latched until :meth:`rearm` or ``rearm``.
                           A valid state counts from its receipt or, if later, from its
                           own time on the robot's clock (its utime, counted from the
                           first state's, which is taken as received when accepted), at
                           most ``timeout`` past its receipt: a controller catching up
                           behind the robot's clock covers several periods of its own
                           time between two messages, on a stream that is fresh.
      ``measured_joint_torques`` (nu) actuator order.
      ``foot_wrenches``    (12) left [fx fy fz tx ty tz], then right.
      ``rejection_counts`` (6) rejected messages per kind, :data:`REJECT_KINDS` order.
      ``accepted_count``   (1) valid messages accepted.

    Parameters: ``plant`` (finalized MultibodyPlant of the humanoid, used only for the
    index maps), ``timeout`` (s, default 0.02), ``period`` (s, polling / watchdog
    period, default 0.001), ``quaternion_tolerance`` (|‖q‖ - 1| above it is malformed;
    accepted quaternions are normalised), ``model_instance``. State: the last valid
    state, the watchdog and the rejection counts (one abstract value); :meth:`preload`
    and :meth:`rearm` change it in a given Context.
    """

    _what = "robot_state_t"

    def __init__(self, plant, timeout: float = 0.02, period: float = 0.001,
                 quaternion_tolerance: float = 0.05, model_instance=None, joint_names=None):
        super().__init__()
        self.set_name("robot_state_decoder")
        self.jmap = jm = JointMap(plant, model_instance, joint_names)
        self.timeout, self.period, self.quat_tol = float(timeout), float(period), \
            float(quaternion_tolerance)
        self._msg_port = self.DeclareAbstractInputPort("lcm_message",
                                                       AbstractValue.Make(RawLcmMessage()))
        self._rearm_port = self.DeclareVectorInputPort("rearm", 1)
        self.DeclareAbstractState(AbstractValue.Make(self._initial_memory()))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._on_init)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, 0.0, self._on_tick)
        st = {self.all_state_ticket()}
        stt = {self.all_state_ticket(), self.time_ticket()}
        self.DeclareVectorOutputPort("plant_state", jm.nx,
                                     lambda c, o: o.SetFromVector(self._mem(c).x), st)
        self.DeclareVectorOutputPort("state_utime", 1,
                                     lambda c, o: o.SetFromVector([self._mem(c).utime]), st)
        self.DeclareVectorOutputPort("fresh", 1, self._calc_fresh, stt)
        self.DeclareVectorOutputPort(
            "watchdog_tripped", 1,
            lambda c, o: o.SetFromVector([float(self._mem(c).tripped)]), st)
        self.DeclareVectorOutputPort("measured_joint_torques", jm.nu,
                                     lambda c, o: o.SetFromVector(self._mem(c).tau), st)
        self.DeclareVectorOutputPort("foot_wrenches", 12,
                                     lambda c, o: o.SetFromVector(self._mem(c).wrenches), st)
        self.DeclareVectorOutputPort(
            "rejection_counts", N_KINDS,
            lambda c, o: o.SetFromVector(np.array(self._mem(c).counts, float)), st)
        self.DeclareVectorOutputPort(
            "accepted_count", 1, lambda c, o: o.SetFromVector([self._mem(c).accepted]), st)

    def _initial_memory(self):
        return _StateMemory(x=self.jmap.default_x.copy(), tau=np.zeros(self.jmap.nu),
                            wrenches=np.zeros(12))

    # -- events ---------------------------------------------------------------------
    def _ignored(self, mem, rej) -> bool:
        # the preloaded first message arrives once more through the subscriber
        return (rej.kind == "duplicate" and mem.preloaded_seq is not None
                and mem.seq == mem.preloaded_seq)

    def _on_tick(self, context, state):
        t = context.get_time()
        mem = self._receive(context, self._mem(context), t)
        rearm_in = float(self._optional(self._rearm_port, context, [0.0])[0])
        if rearm_in > 0.5 >= mem.rearm_prev:
            mem = self._rearmed(mem, t)
        if rearm_in != mem.rearm_prev:
            mem = evolve(mem, rearm_prev=rearm_in)
        if not mem.tripped and t - mem.last_valid_time > self.timeout + 1e-9:
            logger.warning("%s: watchdog tripped at t=%.4f: no valid robot state for "
                           "%.4f s (timeout %.4f s)", self.get_name(), t,
                           t - mem.last_valid_time, self.timeout)
            mem = evolve(mem, tripped=True, trips=mem.trips + 1, last_trip_time=t)
        state.get_mutable_abstract_state(0).set_value(mem)

    def _accept(self, mem: _StateMemory, payload, t) -> _StateMemory:
        jm = self.jmap
        (utime, seq), n, block, val, _ = parse(STATE, payload)
        qi, vi, ui = jm.wire_order(n, block)
        check_finite(STATE, val, n)
        quat = val[3 * n + 3:3 * n + 7]
        norm = math.sqrt(quat.dot(quat))        # what np.linalg.norm computes
        if jm.base_q is not None and abs(norm - 1.0) > self.quat_tol:
            raise Rejected("malformed", f"base_orientation norm {norm:.3g} is not 1")
        check_seq(seq, mem.seq)
        x = jm.default_x.copy()
        x[qi] = val[:n]
        x[vi] = val[n:2 * n]
        tau = np.zeros(jm.nu)
        tau[ui] = val[2 * n:3 * n]
        base = val[3 * n:]
        if jm.base_q is not None:
            # normalise (a unit quaternion is copied bit-exactly)
            x[jm.base_q:jm.base_q + 4] = quat / norm if abs(norm - 1.0) > 1e-12 else quat
            x[jm.base_q + 4:jm.base_q + 7] = base[0:3]
            x[jm.base_v:jm.base_v + 3] = base[10:13]
            x[jm.base_v + 3:jm.base_v + 6] = base[7:10]
        if mem.utime0 is None:
            mem = evolve(mem, utime0=utime, t0=t)
        # (a robot clock that jumps ahead extends the freshness by one timeout at most)
        stamp = min(max(t, mem.t0 + (utime - mem.utime0) * 1e-6), t + self.timeout)
        return evolve(
            mem, x=x, tau=tau, wrenches=base[13:25].copy(), utime=utime, seq=seq,
            has_state=True, last_valid_time=max(mem.last_valid_time, stamp),
            accepted=mem.accepted + 1)

    @staticmethod
    def _rearmed(mem, t):
        if mem.tripped:
            logger.warning("robot_state_decoder: watchdog re-armed at t=%.4f", t)
        return evolve(mem, tripped=False, last_valid_time=t)

    def _calc_fresh(self, context, out):
        mem = self._mem(context)
        ok = mem.has_state and not mem.tripped and \
            context.get_time() - mem.last_valid_time <= self.timeout + 1e-9
        out.SetFromVector([float(ok)])

    # -- API ------------------------------------------------------------------------
    def preload(self, context, payload) -> bool:
        """Accept ``payload`` (encoded robot_state_t bytes or a message) into the
        decoder's state in ``context`` (root or own) as if received at the context's
        current time, e.g. the first state a controller waited for before its clock
        started. Returns False (and counts it) if the message is rejected."""
        try:
            ctx = self.GetMyMutableContextFromRoot(context)
        except RuntimeError:
            ctx = context
        t = ctx.get_time()
        mem = self._mem(ctx)
        try:
            mem = self._accept(mem, payload, t)
            mem = evolve(mem, preloaded_seq=mem.seq)
            ok = True
        except Rejected as rej:
            mem = evolve(mem, counts=self._count(mem.counts, rej, t))
            ok = False
        ctx.get_mutable_abstract_state(0).set_value(mem)
        return ok

    def rearm(self, context):
        """Clear a tripped watchdog now (``context``: the root context of the diagram,
        or this system's own context). The timeout restarts from the current time:
        it trips again unless valid states arrive within ``timeout``."""
        try:
            ctx = self.GetMyMutableContextFromRoot(context)
        except RuntimeError:
            ctx = context
        mem = self._rearmed(self._mem(ctx), ctx.get_time())
        ctx.get_mutable_abstract_state(0).set_value(mem)

    def is_tripped(self, context) -> bool:
        return bool(self._mem(self.GetMyContextFromRoot(context)).tripped)


