"""LCM robot interface: the hardware counterpart of the simulated MultibodyPlant.

The controller diagram is the same for simulation and hardware (ARCHITECTURE.md,
"Data flow"): :func:`add_robot_lcm_interface` adds blocks that export the *same* port
names the simulated plant side uses (``plant_state`` out, ``joint_torques`` in), plus
``watchdog_tripped``. The wire format is ``lcmtypes/*.lcm`` (Python bindings in
:mod:`drake_dcm.lcmtypes`).

Controller side
    ROBOT_STATE ─▶ LcmSubscriberSystem(RawLcmSerializer) ─▶ RobotStateDecoder ─▶ plant_state
    joint_torques ─▶ RobotCommandEncoder ─▶ LcmPublisherSystem ─▶ ROBOT_COMMAND
    ControllerStatusEncoder ─▶ LcmPublisherSystem ─▶ CONTROLLER_STATUS
Robot-driver side (:func:`add_robot_lcm_driver`, e.g. a simulated robot behind LCM)
    ROBOT_COMMAND ─▶ RobotCommandDecoder (joint PD) ─▶ actuation
    plant_state ─▶ RobotStateEncoder ─▶ LcmPublisherSystem (1 kHz) ─▶ ROBOT_STATE

Wire format. The encoders write, and the decoders read, the bytes of
robot_state_t / robot_command_t directly (:mod:`drake_dcm.systems.lcm_wire`, identical
to the generated ``encode()``); the encoders' ``raw_message`` ports feed
:func:`make_raw_publisher`, their ``lcm_message`` ports give the message objects.

Validation. Subscribers use :class:`RawLcmSerializer`, so the decoders receive the
raw bytes and decode them themselves: a message of the wrong type on a channel
(fingerprint mismatch), a truncated one, a wrong joint count, an unknown or repeated
joint name, a NaN or inf anywhere, an invalid quaternion, or an out-of-order /
duplicate ``seq`` is *rejected*: not forwarded (the last valid value is held),
counted per kind (output ``rejection_counts``, order :data:`REJECT_KINDS`) and logged
once per kind (python ``logging``, logger ``drake_dcm.systems.lcm_robot_interface``).
The decoders also accept a decoded message object (``LcmSubscriberSystem.Make(...,
lcm_type=robot_state_t)``) or plain ``bytes`` on their ``lcm_message`` input; then a
new message is recognised by its content changing, so an exact re-send is not seen
(and not counted as a duplicate): prefer the raw serializer.

Timing. The decoders poll their input in a periodic unrestricted update (``period``).
Drake's LcmSubscriberSystem keeps only the newest message, so ``period`` should not
exceed the message period. All timeouts use the *context time*; in real-time
operation (``Simulator.set_target_realtime_rate(1)`` or a hardware loop driven by
``LcmInterfaceSystem``) it equals wall time, in simulation it is simulated time. The
DrakeLcm must be pumped: add ``LcmInterfaceSystem(lcm)`` to the diagram
(:func:`add_robot_lcm_interface` does) or call ``lcm.HandleSubscriptions(0)``.

Frames. ``robot_state_t`` carries the floating base in Drake's QuaternionFloatingJoint
convention: pelvis position, quaternion [w x y z], linear velocity of the pelvis
origin and angular velocity, all in the world frame. Joint arrays are named, so any
joint order is accepted on the wire; inside the diagram the vectors follow the plant:
``plant_state`` = [q (nq), v (nv)] in plant order, torques in actuator order
(== ``robot.JOINT_NAMES``).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import PassThrough
from pydrake.systems.lcm import (LcmInterfaceSystem, LcmPublisherSystem,
                                 LcmSubscriberSystem, SerializerInterface)

from drake_dcm import robot
from drake_dcm.lcmtypes import controller_status_t, robot_command_t, robot_state_t
from drake_dcm.systems.lcm_wire import COMMAND, STATE, WireError, block_names, name_block

logger = logging.getLogger(__name__)

#: Kinds of rejected messages, the order of every ``rejection_counts`` port.
REJECT_KINDS = ("out_of_order", "duplicate", "malformed", "non_finite",
                "joint_count", "unknown_joint")
N_KINDS = len(REJECT_KINDS)
_K = {k: i for i, k in enumerate(REJECT_KINDS)}

MODE_NORMAL = robot_command_t.MODE_NORMAL
MODE_DAMPING = robot_command_t.MODE_DAMPING
MODE_HOLD = robot_command_t.MODE_HOLD
_MODES = (MODE_NORMAL, MODE_DAMPING, MODE_HOLD)


def _shared_deepcopy(self, memo):
    """Immutable values: a copy is the value itself. Drake clones every abstract
    state on each unrestricted update (pydrake: ``copy.deepcopy``); the frozen
    memories below are never mutated in place, so sharing them is safe and saves
    most of the Python time of a 1 kHz LCM loop."""
    return self


def _evolve(mem, **changes):
    """``dataclasses.replace`` for the frozen memories below, without re-running
    ``__init__`` (they have no ``__post_init__``): it costs a tenth, and the decoders
    call it several times per message."""
    new = object.__new__(type(mem))
    new.__dict__.update(mem.__dict__)
    new.__dict__.update(changes)
    return new


@dataclass(frozen=True)
class _Held:
    """An LCM message held in abstract state, treated as immutable."""
    msg: object
    __deepcopy__ = _shared_deepcopy


def to_utime(t: float) -> int:
    """Context time in s -> LCM utime (integer microseconds)."""
    return int(round(t * 1e6))


# ---------------------------------------------------------------------------------
# raw-bytes subscription
# ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class RawLcmMessage:
    """A received LCM payload. ``count`` increases with every received message (0:
    nothing received yet), so a decoder can tell a new message, even an exact
    re-send, from the held one."""
    count: int = 0
    data: bytes = b""
    __deepcopy__ = _shared_deepcopy


class RawLcmSerializer(SerializerInterface):
    """Serializer for Drake's LcmSubscriberSystem / LcmPublisherSystem that does not
    decode: the subscriber's output is a :class:`RawLcmMessage`. Used so that a
    message of the wrong type is rejected and counted by the decoder instead of
    raising inside the subscriber."""

    def __init__(self):
        SerializerInterface.__init__(self)
        self._count = 0

    def __repr__(self):
        return "RawLcmSerializer()"

    def CreateDefaultValue(self):
        return AbstractValue.Make(RawLcmMessage())

    def Deserialize(self, buffer, abstract_value):
        self._count += 1
        abstract_value.set_value(RawLcmMessage(self._count, bytes(buffer)))

    def Serialize(self, abstract_value):
        value = abstract_value.get_value()
        return value.data if isinstance(value, RawLcmMessage) else bytes(value)


def make_raw_subscriber(channel: str, lcm) -> LcmSubscriberSystem:
    """LcmSubscriberSystem on ``channel`` whose output is a :class:`RawLcmMessage`."""
    return LcmSubscriberSystem(channel, RawLcmSerializer(), lcm)


def make_raw_publisher(channel: str, lcm, period: float, offset: float = 0.0
                       ) -> LcmPublisherSystem:
    """LcmPublisherSystem on ``channel`` publishing a :class:`RawLcmMessage` input (the
    encoders' ``raw_message``) every ``period``, from ``offset``."""
    return LcmPublisherSystem(channel, RawLcmSerializer(), lcm, period, offset)


def _as_drake_lcm(lcm):
    return DrakeLcm(lcm) if isinstance(lcm, str) else lcm


# ---------------------------------------------------------------------------------
# joint-name <-> plant-index map
# ---------------------------------------------------------------------------------
class JointMap:
    """Index maps between the named joint arrays of the messages and the plant.

    For ``names[i]``: ``q_index[i]`` / ``v_index[i]`` its position / velocity index in
    the plant's q / v, ``u_index[i]`` its actuator index. ``limits`` are the effort
    limits in actuator order. ``base_q`` / ``base_v`` are the first indices of the
    floating base (pelvis) in q / v, or None for a fixed-base plant.
    """

    def __init__(self, plant, model_instance=None, joint_names=None,
                 base_body: str = robot.PELVIS_BODY):
        self.names = tuple(joint_names if joint_names is not None else robot.JOINT_NAMES)
        self.name_set = frozenset(self.names)
        if len(self.name_set) != len(self.names):
            raise ValueError("repeated joint name in joint_names")
        self.n = len(self.names)
        self.nq, self.nv, self.nu = (plant.num_positions(), plant.num_velocities(),
                                     plant.num_actuators())
        self.nx = self.nq + self.nv

        def get(fn, name):
            return fn(name) if model_instance is None else fn(name, model_instance)

        joints = [get(plant.GetJointByName, n) for n in self.names]
        acts = [get(plant.GetJointActuatorByName, n) for n in self.names]
        for j in joints:
            if j.num_positions() != 1 or j.num_velocities() != 1:
                raise ValueError(f"joint {j.name()} is not a 1-dof joint")
        self.q_index = np.array([j.position_start() for j in joints])
        self.v_index = np.array([j.velocity_start() for j in joints])
        self.u_index = np.array([a.input_start() for a in acts])
        if sorted(self.u_index) != list(range(self.nu)):
            raise ValueError("joint_names must cover every actuator exactly once")
        self.index_of = {n: i for i, n in enumerate(self.names)}
        self.name_block = name_block(self.names)     # the names as encoded on the wire
        self._orders = {}
        self.limits = np.asarray(plant.GetEffortUpperLimits(), dtype=float)
        self.limits = np.where(np.isfinite(self.limits), self.limits, np.inf)
        body = get(plant.GetBodyByName, base_body)
        if body.is_floating_base_body():
            self.base_q = body.floating_positions_start()
            self.base_v = self.nq + body.floating_velocities_start_in_v()
        else:
            self.base_q = self.base_v = None
        ctx = plant.CreateDefaultContext()
        self.default_x = np.concatenate([plant.GetPositions(ctx), np.zeros(self.nv)])

    # message arrays (message order given by `order`, indices into self.names) <-> plant
    def order_of(self, joint_names) -> np.ndarray:
        return np.array([self.index_of[n] for n in joint_names], dtype=int)

    def to_actuator_order(self, values, order) -> np.ndarray:
        out = np.zeros(self.nu)
        out[self.u_index[order]] = values
        return out

    def wire_order(self, n: int, block: bytes):
        """(q index, v index into [q, v], actuator index) of each joint of a message
        with the encoded name ``block`` of ``n`` names; _Rejected if the names are
        not utf-8 (malformed), not ``self.n`` (joint_count) or not exactly the model's
        joints (unknown_joint). Cached by block: the names of a stream never change."""
        hit = self._orders.get(block)
        if hit is None:
            if len(self._orders) > 64:
                self._orders.clear()
            hit = self._orders[block] = self._wire_order(n, block)
        if isinstance(hit[0], str):
            raise _Rejected(*hit)
        return hit

    def _wire_order(self, n, block):
        try:
            names = block_names(block, n)
        except UnicodeDecodeError:
            return ("malformed", "joint name is not utf-8")
        if n != self.n:
            return ("joint_count", f"{n} joints, expected {self.n}")
        if set(names) != self.name_set or len(set(names)) != self.n:
            bad = sorted(set(names) - self.name_set) or ["(repeated name)"]
            return ("unknown_joint", f"unknown joint names {bad}")
        order = self.order_of(names)
        return (self.q_index[order], self.nq + self.v_index[order], self.u_index[order])


def default_damping_gains(joint_names=None, leg: float = 20.0, upper: float = 5.0):
    """Damping gains (N.m.s/rad) of the safe DAMPING mode, in ``joint_names`` order."""
    names = joint_names if joint_names is not None else robot.JOINT_NAMES
    return np.array([leg if n[2:] in robot.LEG_JOINTS else upper for n in names])


def state_bytes(jmap: JointMap, x, utime: int, seq: int, joint_torques=None,
                left_foot_wrench=None, right_foot_wrench=None) -> bytes:
    """The encoded robot_state_t of a plant state ``x`` (joints in ``jmap.names``
    order, ``joint_torques`` in actuator order; missing torques / wrenches are 0)."""
    x = np.asarray(x, dtype=float)
    n, nq = jmap.n, jmap.nq
    vals = np.zeros(3 * n + 25)
    vals[:n] = x[jmap.q_index]
    vals[n:2 * n] = x[nq + jmap.v_index]
    if joint_torques is not None:
        vals[2 * n:3 * n] = np.asarray(joint_torques, float)[jmap.u_index]
    base = vals[3 * n:]
    if jmap.base_q is not None:
        base[0:3] = x[jmap.base_q + 4:jmap.base_q + 7]
        base[3:7] = x[jmap.base_q:jmap.base_q + 4]
        base[7:10] = x[jmap.base_v + 3:jmap.base_v + 6]
        base[10:13] = x[jmap.base_v:jmap.base_v + 3]
    else:
        base[3] = 1.0
    if left_foot_wrench is not None:
        base[13:19] = left_foot_wrench
    if right_foot_wrench is not None:
        base[19:25] = right_foot_wrench
    return STATE.join((int(utime), int(seq)), n, jmap.name_block, vals)


def state_message(jmap: JointMap, x, utime: int, seq: int, joint_torques=None,
                  left_foot_wrench=None, right_foot_wrench=None) -> robot_state_t:
    """:func:`state_bytes` as a robot_state_t object."""
    return robot_state_t.decode(state_bytes(jmap, x, utime, seq, joint_torques,
                                            left_foot_wrench, right_foot_wrench))


# ---------------------------------------------------------------------------------
# common validation machinery
# ---------------------------------------------------------------------------------
class _Rejected(Exception):
    def __init__(self, kind, detail):
        super().__init__(detail)
        self.kind = kind


def _unwrap(value):
    """(key, payload) of an ``lcm_message`` input value; key identifies the message."""
    if isinstance(value, RawLcmMessage):
        return (value.count if value.count > 0 else None), value.data
    if isinstance(value, (bytes, bytearray)):
        return (bytes(value) if len(value) else None), bytes(value)
    if value is None:
        return None, None
    try:
        data = value.encode()
        return data, data
    except Exception:  # noqa: BLE001 - any foreign object: identify it by identity
        return id(value), value


def _parse(layout, payload):
    """``layout.parse`` of an encoded payload (or of a message object of the layout's
    type); any failure is a _Rejected malformed."""
    if isinstance(payload, layout.lcm_type):
        try:
            payload = payload.encode()
        except Exception as e:  # noqa: BLE001 - inconsistent array lengths, bad types
            raise _Rejected("malformed", f"cannot encode ({type(e).__name__}: {e})") from None
    if not isinstance(payload, (bytes, bytearray)):
        raise _Rejected("malformed", f"expected {layout.lcm_type.__name__}, "
                                     f"got {type(payload).__name__}")
    try:
        return layout.parse(payload)
    except WireError as e:
        raise _Rejected("malformed", f"cannot decode as {layout.lcm_type.__name__} "
                                     f"({e})") from None


def _check_finite(layout, values, n):
    if not np.isfinite(values).all():
        i = int(np.flatnonzero(~np.isfinite(values))[0])
        raise _Rejected("non_finite", f"non-finite value in {layout.field_of(i, n)}")


def _check_seq(seq, last_seq):
    if last_seq is not None:
        if seq == last_seq:
            raise _Rejected("duplicate", f"duplicate seq {seq}")
        if seq < last_seq:
            raise _Rejected("out_of_order", f"seq {seq} after {last_seq}")


class _ValidatingSystem(LeafSystem):
    """Shared: one abstract state (a frozen dataclass), per-kind counting, log-once."""

    _what = "message"

    def __init__(self):
        super().__init__()
        self._logged = set()

    def _count(self, counts, rej: _Rejected, t: float):
        if rej.kind not in self._logged:
            self._logged.add(rej.kind)
            logger.warning("%s: rejected %s at t=%.4f: %s (kind '%s'; further rejections "
                           "of this kind are only counted)", self.get_name() or
                           type(self).__name__, self._what, t, rej, rej.kind)
        counts = list(counts)
        counts[_K[rej.kind]] += 1
        return tuple(counts)

    def _mem(self, context):
        return context.get_abstract_state(0).get_value()

    def _optional(self, port, context, default):
        return port.Eval(context) if port.HasValue(context) else default


class _Decoder(_ValidatingSystem):
    """Shared by the two decoders: their memories carry ``key`` (the message last seen),
    ``counts`` and ``last_valid_time``; subclasses provide ``_msg_port`` and ``_accept``."""

    def _on_init(self, context, state):
        mem = _evolve(self._mem(context), last_valid_time=context.get_time())
        state.get_mutable_abstract_state(0).set_value(mem)

    def _ignored(self, mem, rej) -> bool:
        """A rejection that is not counted (default: none)."""
        return False

    def rejection_counts(self, context) -> dict:
        """{kind: count} of this system in ``context`` (root or own context)."""
        try:
            ctx = self.GetMyContextFromRoot(context)
        except RuntimeError:
            ctx = context
        return dict(zip(REJECT_KINDS, self._mem(ctx).counts))

    def _receive(self, context, mem, t):
        """The memory after the message on the input port, each message handled once:
        accepted by ``_accept``, or its rejection counted by kind."""
        key, payload = _unwrap(self._msg_port.Eval(context)) \
            if self._msg_port.HasValue(context) else (None, None)
        if key is None or key == mem.key:
            return mem
        mem = _evolve(mem, key=key)
        try:
            return self._accept(mem, payload, t)
        except _Rejected as rej:
            if self._ignored(mem, rej):
                return mem
            return _evolve(mem, counts=self._count(mem.counts, rej, t))


# ---------------------------------------------------------------------------------
# controller side: state decoder with watchdog
# ---------------------------------------------------------------------------------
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
    __deepcopy__ = _shared_deepcopy


class RobotStateDecoder(_Decoder):
    """robot_state_t (LCM) -> plant state, with validation and a watchdog.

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
      ``measured_joint_torques`` (nu) actuator order.
      ``foot_wrenches``    (12) left [fx fy fz tx ty tz], then right.
      ``rejection_counts`` (6) rejected messages per kind, :data:`REJECT_KINDS` order.
      ``accepted_count``   (1) valid messages accepted.

    Parameters: ``plant`` (finalized MultibodyPlant of the humanoid, used only for the
    index maps), ``timeout`` (s, default 0.02), ``period`` (s, polling / watchdog
    period, default 0.001), ``quaternion_tolerance`` (|‖q‖ - 1| above it is malformed;
    accepted quaternions are normalised), ``model_instance``.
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
            mem = _evolve(mem, rearm_prev=rearm_in)
        if not mem.tripped and t - mem.last_valid_time > self.timeout + 1e-9:
            logger.warning("%s: watchdog tripped at t=%.4f: no valid robot state for "
                           "%.4f s (timeout %.4f s)", self.get_name(), t,
                           t - mem.last_valid_time, self.timeout)
            mem = _evolve(mem, tripped=True, trips=mem.trips + 1, last_trip_time=t)
        state.get_mutable_abstract_state(0).set_value(mem)

    def _accept(self, mem: _StateMemory, payload, t) -> _StateMemory:
        jm = self.jmap
        (utime, seq), n, block, val, _ = _parse(STATE, payload)
        qi, vi, ui = jm.wire_order(n, block)
        _check_finite(STATE, val, n)
        quat = val[3 * n + 3:3 * n + 7]
        norm = math.sqrt(quat.dot(quat))        # what np.linalg.norm computes
        if jm.base_q is not None and abs(norm - 1.0) > self.quat_tol:
            raise _Rejected("malformed", f"base_orientation norm {norm:.3g} is not 1")
        _check_seq(seq, mem.seq)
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
        return _evolve(
            mem, x=x, tau=tau, wrenches=base[13:25].copy(), utime=utime, seq=seq,
            has_state=True, last_valid_time=t, accepted=mem.accepted + 1)

    @staticmethod
    def _rearmed(mem, t):
        if mem.tripped:
            logger.warning("robot_state_decoder: watchdog re-armed at t=%.4f", t)
        return _evolve(mem, tripped=False, last_valid_time=t)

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
            mem = _evolve(mem, preloaded_seq=mem.seq)
            ok = True
        except _Rejected as rej:
            mem = _evolve(mem, counts=self._count(mem.counts, rej, t))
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



# ---------------------------------------------------------------------------------
# controller side: command encoder
# ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class _EncoderMemory:
    data: bytes                 # the encoded robot_command_t
    mode: int = MODE_DAMPING
    seq: int = 0
    nan_count: int = 0
    clip_count: int = 0
    __deepcopy__ = _shared_deepcopy

    @property
    def msg(self) -> robot_command_t:
        """The message as an object (decoded on demand; not used on the wire path)."""
        return robot_command_t.decode(self.data)


class RobotCommandEncoder(_ValidatingSystem):
    """Controller outputs -> robot_command_t (LCM), never NaN, torques clipped.

    Input ports (vectors in actuator order, n = nu)
      ``joint_torques``       (n) feed-forward torques (the WholeBodyController output).
      ``desired_positions``   (n, optional, default 0) rad.
      ``desired_velocities``  (n, optional, default 0) rad/s.
      ``stiffness``           (n, optional, default 0: pure torque control) N.m/rad.
      ``damping``             (n, optional, default 0) N.m.s/rad.
      ``watchdog_tripped``    (1, optional, default 0) from the RobotStateDecoder.
      ``state_utime``         (1, optional, default 0) utime of the state answered.
    Output ports
      ``raw_message``   abstract :class:`RawLcmMessage`, the encoded robot_command_t,
                        rebuilt every ``period`` (seq increments, utime = context
                        time), for ``LcmPublisherSystem(channel, RawLcmSerializer(),
                        lcm, period)``.
      ``lcm_message``   the same as a robot_command_t object (decoded when evaluated,
                        for ``LcmPublisherSystem.Make(..., lcm_type=robot_command_t)``).
      ``command_mode``  (1) mode of the current message.
      ``nan_count``     (1) number of messages turned into DAMPING by a non-finite input.
      ``clip_count``    (1) number of messages in which a torque was clipped.

    Mode NORMAL, or DAMPING (feed-forward 0, stiffness 0, desired velocity 0,
    damping = ``damping_gains``) while the watchdog is tripped or when any input is
    NaN/inf (counted in ``nan_count``; that message only). Feed-forward torques are
    clipped to the model's effort limits; negative gains are clipped to 0.
    """

    def __init__(self, plant, period: float = 0.001, damping_gains=None,
                 model_instance=None, joint_names=None, offset: float = 0.0):
        super().__init__()
        self.set_name("robot_command_encoder")
        self.jmap = jm = JointMap(plant, model_instance, joint_names)
        self.period, self.offset = float(period), float(offset)
        kd = default_damping_gains(jm.names) if damping_gains is None else \
            np.broadcast_to(np.asarray(damping_gains, float), (jm.n,))
        self.damping_gains = jm.to_actuator_order(kd, np.arange(jm.n))  # actuator order
        n = jm.nu
        self._tau = self.DeclareVectorInputPort("joint_torques", n)
        self._qd = self.DeclareVectorInputPort("desired_positions", n)
        self._vd = self.DeclareVectorInputPort("desired_velocities", n)
        self._kp = self.DeclareVectorInputPort("stiffness", n)
        self._kd = self.DeclareVectorInputPort("damping", n)
        self._trip = self.DeclareVectorInputPort("watchdog_tripped", 1)
        self._utime = self.DeclareVectorInputPort("state_utime", 1)
        self._zero = np.zeros(n)
        init = self.build_bytes(*(self._zero,) * 5, MODE_DAMPING, 0, 0, 0)
        self.DeclareAbstractState(AbstractValue.Make(_EncoderMemory(init)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, self.offset, self._on_tick)
        st = {self.all_state_ticket()}
        self.DeclareAbstractOutputPort("lcm_message", lambda: AbstractValue.Make(
            robot_command_t()), lambda c, o: o.set_value(self._mem(c).msg), st)
        self.DeclareAbstractOutputPort(
            "raw_message", lambda: AbstractValue.Make(RawLcmMessage()),
            lambda c, o: o.set_value(RawLcmMessage(self._mem(c).seq, self._mem(c).data)), st)
        self.DeclareVectorOutputPort("command_mode", 1, lambda c, o: o.SetFromVector(
            [self._mem(c).mode]), st)
        self.DeclareVectorOutputPort("nan_count", 1, lambda c, o: o.SetFromVector(
            [self._mem(c).nan_count]), st)
        self.DeclareVectorOutputPort("clip_count", 1, lambda c, o: o.SetFromVector(
            [self._mem(c).clip_count]), st)

    def build_bytes(self, tau, qd, vd, kp, kd, mode, utime, seq, state_utime) -> bytes:
        """The encoded robot_command_t of actuator-order arrays (DAMPING overrides the
        fields)."""
        jm = self.jmap
        if mode == MODE_DAMPING:
            tau, vd, kp, kd = self._zero, self._zero, self._zero, self.damping_gains
        vals = np.concatenate([np.asarray(a, float)[jm.u_index] for a in (tau, qd, vd, kp, kd)])
        return COMMAND.join((int(utime), int(seq), int(state_utime)), jm.n, jm.name_block,
                            vals, int(mode))

    def build(self, *args) -> robot_command_t:
        """:meth:`build_bytes` as a robot_command_t object."""
        return robot_command_t.decode(self.build_bytes(*args))

    def _on_tick(self, context, state):
        t = context.get_time()
        mem = self._mem(context)
        zero = self._zero
        tau = np.array(self._tau.Eval(context), float)
        qd = np.array(self._optional(self._qd, context, zero), float)
        vd = np.array(self._optional(self._vd, context, zero), float)
        kp = np.array(self._optional(self._kp, context, zero), float)
        kd = np.array(self._optional(self._kd, context, zero), float)
        tripped = float(self._optional(self._trip, context, [0.0])[0])
        su = float(self._optional(self._utime, context, [0.0])[0])
        state_utime = int(su) if math.isfinite(su) else 0
        mode = MODE_NORMAL
        nan_count, clip_count = mem.nan_count, mem.clip_count
        if not np.isfinite(np.concatenate([tau, qd, vd, kp, kd])).all() \
                or not math.isfinite(tripped):
            if nan_count == 0:
                logger.warning("%s: non-finite controller output at t=%.4f: command "
                               "sent in DAMPING mode (further occurrences only counted)",
                               self.get_name(), t)
            nan_count += 1
            mode = MODE_DAMPING
        elif tripped > 0.5:
            mode = MODE_DAMPING
        else:
            lim = self.jmap.limits
            if np.any(np.abs(tau) > lim):
                clip_count += 1
                tau = np.clip(tau, -lim, lim)
            kp, kd = np.maximum(kp, 0.0), np.maximum(kd, 0.0)
        seq = mem.seq + 1
        data = self.build_bytes(tau, qd, vd, kp, kd, mode, to_utime(t), seq, state_utime)
        state.get_mutable_abstract_state(0).set_value(
            _EncoderMemory(data, mode, seq, nan_count, clip_count))


# ---------------------------------------------------------------------------------
# controller side: status encoder
# ---------------------------------------------------------------------------------
class ControllerStatusEncoder(_ValidatingSystem):
    """Controller telemetry -> controller_status_t (LCM). Every input is optional
    (unconnected: zeros / ok); non-finite values are sent as 0.

    Input ports
      ``dcm`` (3), ``cop`` (2), ``cmp`` (2), ``hdot`` (2; a 3-vector port may be
      sliced by the caller), ``footsteps`` (3 n_footsteps, [x y z] per step),
      ``mpc_status`` (5, the DcmMpcController ``status`` layout: code, solve time, ...),
      ``wbc_status`` (3, the WholeBodyController ``status`` layout: solve_ok, solve
      time, failures; sent as 0 ok / 1 failed), ``watchdog_tripped`` (1),
      ``rejection_counts`` (6, RobotStateDecoder).
    Output port ``lcm_message``: abstract controller_status_t, rebuilt every ``period``.
    """

    def __init__(self, n_footsteps: int = 0, period: float = 0.01):
        super().__init__()
        self.set_name("controller_status_encoder")
        self.n_footsteps, self.period = int(n_footsteps), float(period)
        self._ports = {name: self.DeclareVectorInputPort(name, size) for name, size in (
            ("dcm", 3), ("cop", 2), ("cmp", 2), ("hdot", 2),
            ("footsteps", 3 * self.n_footsteps), ("mpc_status", 5), ("wbc_status", 3),
            ("watchdog_tripped", 1), ("rejection_counts", N_KINDS))}
        self.DeclareAbstractState(AbstractValue.Make(_Held(controller_status_t())))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, 0.0, self._on_tick)
        self.DeclareAbstractOutputPort(
            "lcm_message", lambda: AbstractValue.Make(controller_status_t()),
            lambda c, o: o.set_value(self._mem(c).msg), {self.all_state_ticket()})

    def _in(self, context, name, default):
        port = self._ports[name]
        v = np.array(self._optional(port, context, default), float)
        return np.where(np.isfinite(v), v, 0.0)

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
        mpc = self._in(context, "mpc_status", np.zeros(5))
        m.mpc_status, m.mpc_solve_time = int(np.clip(mpc[0], -128, 127)), float(mpc[1])
        wbc = self._in(context, "wbc_status", np.array([1.0, 0.0, 0.0]))
        m.wbc_status, m.wbc_solve_time = (0 if wbc[0] > 0.5 else 1), float(wbc[1])
        m.watchdog_state = int(self._in(context, "watchdog_tripped", [0.0])[0] > 0.5)
        c = self._in(context, "rejection_counts", np.zeros(N_KINDS)).astype(np.int64)
        cap = 2 ** 31 - 1
        m.dropped_out_of_order = int(min(c[_K["out_of_order"]] + c[_K["duplicate"]], cap))
        m.rejected_malformed = int(min(c[_K["malformed"]], cap))
        m.rejected_nan = int(min(c[_K["non_finite"]], cap))
        m.rejected_joint_mismatch = int(min(c[_K["joint_count"]] + c[_K["unknown_joint"]],
                                            cap))
        state.get_mutable_abstract_state(0).set_value(_Held(m))


# ---------------------------------------------------------------------------------
# robot-driver side
# ---------------------------------------------------------------------------------
class RobotStateEncoder(_ValidatingSystem):
    """Plant state (+ measured torques, foot wrenches) -> robot_state_t (LCM).

    Input ports
      ``plant_state``             (nq + nv) plant order.
      ``measured_joint_torques``  (nu, optional, default 0) actuator order.
      ``left_foot_wrench``, ``right_foot_wrench`` (6 each, optional, default 0).
    Output ports
      ``raw_message``  abstract :class:`RawLcmMessage` (count = seq), the encoded
                       robot_state_t, rebuilt every ``period`` (default 0.001 s = 1 kHz;
                       seq increments, utime = context time), for
                       ``LcmPublisherSystem(channel, RawLcmSerializer(), lcm, period)``.
      ``lcm_message``  the same as a robot_state_t object (decoded when evaluated,
                       for ``LcmPublisherSystem.Make(..., lcm_type=robot_state_t)``).
    The memory is the RawLcmMessage itself (set it to continue another stream's seq).
    """

    def __init__(self, plant, period: float = 0.001, model_instance=None, joint_names=None):
        super().__init__()
        self.set_name("robot_state_encoder")
        self.jmap = jm = JointMap(plant, model_instance, joint_names)
        self.period = float(period)
        self._x = self.DeclareVectorInputPort("plant_state", jm.nx)
        self._tau = self.DeclareVectorInputPort("measured_joint_torques", jm.nu)
        self._lw = self.DeclareVectorInputPort("left_foot_wrench", 6)
        self._rw = self.DeclareVectorInputPort("right_foot_wrench", 6)
        self.DeclareAbstractState(AbstractValue.Make(
            RawLcmMessage(0, state_bytes(jm, jm.default_x, 0, 0))))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, 0.0, self._on_tick)
        st = {self.all_state_ticket()}
        self.DeclareAbstractOutputPort(
            "lcm_message", lambda: AbstractValue.Make(robot_state_t()),
            lambda c, o: o.set_value(robot_state_t.decode(self._mem(c).data)), st)
        self.DeclareAbstractOutputPort(
            "raw_message", lambda: AbstractValue.Make(RawLcmMessage()),
            lambda c, o: o.set_value(self._mem(c)), st)

    def _on_tick(self, context, state):
        seq = self._mem(context).count + 1
        data = state_bytes(self.jmap, self._x.Eval(context), to_utime(context.get_time()),
                           seq, self._optional(self._tau, context, None),
                           self._optional(self._lw, context, None),
                           self._optional(self._rw, context, None))
        state.get_mutable_abstract_state(0).set_value(RawLcmMessage(seq, data))


@dataclass(frozen=True)
class _CommandMemory:
    ff: np.ndarray
    qd: np.ndarray
    vd: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    mode: int = MODE_DAMPING
    seq: int | None = None
    key: object = None
    has_command: bool = False
    last_valid_time: float = 0.0
    state_utime: int = 0
    accepted: int = 0
    counts: tuple = (0,) * N_KINDS
    __deepcopy__ = _shared_deepcopy


class RobotCommandDecoder(_Decoder):
    """robot_command_t (LCM) -> actuation: the joint-level PD a real driver runs.

    ``tau = ff + kp (q_des - q) + kd (qd_des - qd)``, clipped to the effort limits,
    from the last valid command (held between messages) and the current measured
    joint state. MODE_DAMPING: ``tau = -kd qd`` with the message's damping gains;
    MODE_HOLD: the PD without feed-forward and with ``qd_des = 0``. Before the first
    valid command, or when none was accepted for longer than ``timeout``: damping
    ``tau = -damping_gains * qd`` (not latched: a new valid command resumes).
    Commands are validated like states (malformed / wrong type, joint count, unknown
    names, NaN/inf, out-of-order / duplicate seq; a mode outside {0, 1, 2} or a
    negative gain counts as malformed).

    Input ports
      ``lcm_message``  abstract, as for :class:`RobotStateDecoder`.
      ``plant_state``  (nq + nv) measured state of the robot, plant order.
    Output ports
      ``actuation``          (nu) actuator order (to the plant's actuation input).
      ``command_timed_out``  (1) 1 while the damping fallback is active.
      ``command_mode``       (1) mode being applied (MODE_DAMPING when timed out).
      ``rejection_counts``   (6) :data:`REJECT_KINDS` order.
      ``command_latency``    (1) s, round trip: time the last valid command was
                             accepted minus its ``state_utime`` (0 before the first).
    """

    _what = "robot_command_t"

    def __init__(self, plant, timeout: float = 0.05, period: float = 0.001,
                 damping_gains=None, model_instance=None, joint_names=None):
        super().__init__()
        self.set_name("robot_command_decoder")
        self.jmap = jm = JointMap(plant, model_instance, joint_names)
        self.timeout, self.period = float(timeout), float(period)
        kd = default_damping_gains(jm.names) if damping_gains is None else \
            np.broadcast_to(np.asarray(damping_gains, float), (jm.n,))
        self.damping_gains = jm.to_actuator_order(kd, np.arange(jm.n))
        # actuator index -> q / v index
        self._q_of_u = np.zeros(jm.nu, int)
        self._v_of_u = np.zeros(jm.nu, int)
        self._q_of_u[jm.u_index] = jm.q_index
        self._v_of_u[jm.u_index] = jm.nq + jm.v_index
        self._lo = -jm.limits
        self._msg_port = self.DeclareAbstractInputPort("lcm_message",
                                                       AbstractValue.Make(RawLcmMessage()))
        self._x = self.DeclareVectorInputPort("plant_state", jm.nx)
        z = np.zeros(jm.nu)
        self.DeclareAbstractState(AbstractValue.Make(_CommandMemory(z, z, z, z, z)))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._on_init)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, 0.0, self._on_tick)
        stt = {self.all_state_ticket(), self.time_ticket()}
        self.DeclareVectorOutputPort("actuation", jm.nu, self._calc_actuation,
                                     stt | {self._x.ticket()})
        self.DeclareVectorOutputPort("command_timed_out", 1, lambda c, o: o.SetFromVector(
            [float(self._timed_out(c))]), stt)
        self.DeclareVectorOutputPort("command_mode", 1, lambda c, o: o.SetFromVector(
            [MODE_DAMPING if self._timed_out(c) else self._mem(c).mode]), stt)
        self.DeclareVectorOutputPort(
            "rejection_counts", N_KINDS,
            lambda c, o: o.SetFromVector(np.array(self._mem(c).counts, float)),
            {self.all_state_ticket()})
        self.DeclareVectorOutputPort("command_latency", 1, self._calc_latency,
                                     stt)

    def _on_tick(self, context, state):
        mem = self._mem(context)
        new = self._receive(context, mem, context.get_time())
        if new is not mem:
            state.get_mutable_abstract_state(0).set_value(new)

    def _accept(self, mem, payload, t):
        jm = self.jmap
        (utime, seq, state_utime), n, block, val, mode = _parse(COMMAND, payload)
        _, _, ui = jm.wire_order(n, block)
        _check_finite(COMMAND, val, n)
        if mode not in _MODES:
            raise _Rejected("malformed", f"unknown mode {mode}")
        if n and val[3 * n:].min() < 0:
            raise _Rejected("malformed", "negative gain")
        _check_seq(seq, mem.seq)
        a = np.zeros((5, jm.nu))
        a[:, ui] = val.reshape(5, n)
        return _evolve(
            mem, ff=a[0], qd=a[1], vd=a[2], kp=a[3], kd=a[4], mode=mode, seq=seq,
            has_command=True, last_valid_time=t, state_utime=state_utime,
            accepted=mem.accepted + 1)

    def _timed_out(self, context):
        mem = self._mem(context)
        return (not mem.has_command) or \
            context.get_time() - mem.last_valid_time > self.timeout + 1e-9

    def _calc_actuation(self, context, out):
        mem = self._mem(context)
        x = self._x.Eval(context)
        q, qd = x[self._q_of_u], x[self._v_of_u]
        timed_out = self._timed_out(context)
        if timed_out or mem.mode == MODE_DAMPING:
            kd = self.damping_gains if timed_out else mem.kd
            tau = -kd * np.where(np.isfinite(qd), qd, 0.0)
        elif mem.mode == MODE_HOLD:
            tau = mem.kp * (mem.qd - q) - mem.kd * qd
        else:
            tau = mem.ff + mem.kp * (mem.qd - q) + mem.kd * (mem.vd - qd)
        if not np.isfinite(tau).all():
            tau = np.where(np.isfinite(tau), tau, 0.0)
        out.SetFromVector(np.clip(tau, self._lo, self.jmap.limits, out=tau))

    def _calc_latency(self, context, out):
        mem = self._mem(context)
        lat = mem.last_valid_time - mem.state_utime * 1e-6 if mem.has_command else 0.0
        out.SetFromVector([max(0.0, lat)])



# ---------------------------------------------------------------------------------
# builders
# ---------------------------------------------------------------------------------
COMMAND_PHASE = 0.05   # the command encoder's offset, as a fraction of its period


def add_robot_lcm_interface(builder, plant, lcm, state_channel: str = "ROBOT_STATE",
                            command_channel: str = "ROBOT_COMMAND",
                            status_channel: str | None = "CONTROLLER_STATUS",
                            timeout: float = 0.02, publish_period: float = 0.001,
                            status_period: float = 0.01, n_footsteps: int = 0,
                            damping_gains=None, model_instance=None,
                            add_interface_system: bool = True) -> dict:
    """Add the controller-side LCM blocks to ``builder`` (the hardware row of the data
    flow) and return their ports under the names the simulated side uses.

    ``plant`` is a finalized MultibodyPlant of the humanoid used only for index maps
    and effort limits (it is *not* added to ``builder``). ``lcm`` is a
    ``pydrake.lcm.DrakeLcm`` or its URL (``"memq://"`` in-process, ``"udpm://..."``
    on the network). With ``add_interface_system`` an ``LcmInterfaceSystem(lcm)`` is
    added so the Simulator pumps the subscriptions; pass False if the diagram has one.

    Returns a dict of ports (of systems inside ``builder``; connect them or
    ``builder.ExportInput/ExportOutput`` them):
      outputs ``plant_state``, ``state_utime``, ``fresh``, ``watchdog_tripped``,
              ``measured_joint_torques``, ``foot_wrenches``, ``rejection_counts``,
              ``command_mode``;
      inputs  ``joint_torques``, ``desired_positions``, ``desired_velocities``,
              ``stiffness``, ``damping``, ``rearm`` and, with a status channel,
              ``status_dcm``, ``status_cop``, ``status_cmp``, ``status_hdot``,
              ``status_footsteps``, ``status_mpc_status``, ``status_wbc_status``;
    and under ``"systems"`` a dict of the added systems (``decoder`` has
    :meth:`RobotStateDecoder.rearm`), ``"lcm"`` the DrakeLcm.
    """
    lcm = _as_drake_lcm(lcm)
    systems = {}
    if add_interface_system:
        systems["lcm_interface"] = builder.AddSystem(LcmInterfaceSystem(lcm))
    sub = builder.AddNamedSystem("robot_state_subscriber", make_raw_subscriber(state_channel,
                                                                               lcm))
    dec = builder.AddSystem(RobotStateDecoder(plant, timeout=timeout, period=publish_period,
                                              model_instance=model_instance))
    # The encoder runs just after the controller's own update at the same period: at
    # the same instant, unrestricted updates (the encoder) precede discrete ones (the
    # WBC), so at offset 0 each command carried the torques of one period earlier.
    offset = COMMAND_PHASE * publish_period
    enc = builder.AddSystem(RobotCommandEncoder(plant, period=publish_period,
                                                damping_gains=damping_gains,
                                                model_instance=model_instance, offset=offset))
    pub = builder.AddNamedSystem("robot_command_publisher", make_raw_publisher(
        command_channel, lcm, publish_period, offset))
    builder.Connect(sub.get_output_port(), dec.GetInputPort("lcm_message"))
    builder.Connect(dec.GetOutputPort("watchdog_tripped"), enc.GetInputPort("watchdog_tripped"))
    builder.Connect(dec.GetOutputPort("state_utime"), enc.GetInputPort("state_utime"))
    builder.Connect(enc.GetOutputPort("raw_message"), pub.get_input_port())
    systems.update(subscriber=sub, decoder=dec, command_encoder=enc, command_publisher=pub)
    ports = {name: dec.GetOutputPort(name) for name in (
        "plant_state", "state_utime", "fresh", "watchdog_tripped", "measured_joint_torques",
        "foot_wrenches", "rejection_counts")}
    ports["rearm"] = dec.GetInputPort("rearm")
    for name in ("joint_torques", "desired_positions", "desired_velocities", "stiffness",
                 "damping"):
        ports[name] = enc.GetInputPort(name)
    ports["command_mode"] = enc.GetOutputPort("command_mode")
    if status_channel:
        st = builder.AddSystem(ControllerStatusEncoder(n_footsteps, period=status_period))
        spub = builder.AddNamedSystem("controller_status_publisher", LcmPublisherSystem.Make(
            channel=status_channel, lcm_type=controller_status_t, lcm=lcm,
            publish_period=status_period))
        builder.Connect(dec.GetOutputPort("watchdog_tripped"),
                        st.GetInputPort("watchdog_tripped"))
        builder.Connect(dec.GetOutputPort("rejection_counts"),
                        st.GetInputPort("rejection_counts"))
        builder.Connect(st.get_output_port(), spub.get_input_port())
        for name in ("dcm", "cop", "cmp", "hdot", "footsteps", "mpc_status", "wbc_status"):
            ports[f"status_{name}"] = st.GetInputPort(name)
        systems.update(status_encoder=st, status_publisher=spub)
    ports["systems"] = systems
    ports["lcm"] = lcm
    return ports


def add_robot_lcm_driver(builder, plant, lcm, state_channel: str = "ROBOT_STATE",
                         command_channel: str = "ROBOT_COMMAND", timeout: float = 0.05,
                         publish_period: float = 0.001, damping_gains=None,
                         model_instance=None, add_interface_system: bool = True,
                         state_faults=None) -> dict:
    """Add the robot-driver side (e.g. a simulated robot behind LCM): commands ->
    :class:`RobotCommandDecoder` -> ``actuation``; ``plant_state`` ->
    :class:`RobotStateEncoder` -> ROBOT_STATE at 1/``publish_period``. The applied
    actuation is reported as the measured joint torque. ``state_faults``
    (:class:`drake_dcm.systems.lcm_faults.StreamFaults`, default None) replaces the
    state publisher by a :class:`~drake_dcm.systems.lcm_faults.FaultyLcmPublisher`
    that drops, delays or cuts the state stream (fault drills).

    Returns ports: input ``plant_state``, ``left_foot_wrench``, ``right_foot_wrench``;
    outputs ``actuation``, ``command_timed_out``, ``command_mode``,
    ``rejection_counts``; and ``"systems"``, ``"lcm"``.
    """
    lcm = _as_drake_lcm(lcm)
    systems = {}
    if add_interface_system:
        systems["lcm_interface"] = builder.AddSystem(LcmInterfaceSystem(lcm))
    sub = builder.AddNamedSystem("robot_command_subscriber",
                                 make_raw_subscriber(command_channel, lcm))
    dec = builder.AddSystem(RobotCommandDecoder(plant, timeout=timeout, period=publish_period,
                                                damping_gains=damping_gains,
                                                model_instance=model_instance))
    enc = builder.AddSystem(RobotStateEncoder(plant, period=publish_period,
                                              model_instance=model_instance))
    if state_faults is not None:
        from drake_dcm.systems.lcm_faults import FaultyLcmPublisher
        pub = builder.AddNamedSystem("robot_state_publisher", FaultyLcmPublisher(
            state_channel, lcm, publish_period, state_faults))
    else:
        pub = builder.AddNamedSystem("robot_state_publisher", make_raw_publisher(
            state_channel, lcm, publish_period))
    x_in = builder.AddNamedSystem("robot_driver_plant_state", PassThrough(dec.jmap.nx))
    builder.Connect(x_in.get_output_port(), dec.GetInputPort("plant_state"))
    builder.Connect(x_in.get_output_port(), enc.GetInputPort("plant_state"))
    builder.Connect(sub.get_output_port(), dec.GetInputPort("lcm_message"))
    builder.Connect(dec.GetOutputPort("actuation"), enc.GetInputPort("measured_joint_torques"))
    builder.Connect(enc.GetOutputPort("raw_message"), pub.get_input_port())
    systems.update(subscriber=sub, command_decoder=dec, state_encoder=enc,
                   state_publisher=pub)
    return {"plant_state": x_in.get_input_port(),
            "left_foot_wrench": enc.GetInputPort("left_foot_wrench"),
            "right_foot_wrench": enc.GetInputPort("right_foot_wrench"),
            "actuation": dec.GetOutputPort("actuation"),
            "command_timed_out": dec.GetOutputPort("command_timed_out"),
            "command_mode": dec.GetOutputPort("command_mode"),
            "rejection_counts": dec.GetOutputPort("rejection_counts"),
            "systems": systems, "lcm": lcm}
