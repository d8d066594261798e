"""Named joint arrays of the LCM messages <-> the plant's q, v and actuator order."""
from __future__ import annotations

import numpy as np

from drake_dcm.config.lcm import LcmConfig
from drake_dcm.lcmtypes import robot_state_t
from drake_dcm.lcm_io.validation import Rejected
from drake_dcm.lcm_io.wire import STATE, block_names, name_block


class JointMap:
    """Index maps between the named joint arrays of the messages and the plant.

    For ``names[i]``: ``q_index[i]`` / ``v_index[i]`` its position / velocity index in
    the plant's q / v, ``u_index[i]`` its actuator index; ``joint_names`` None: the
    joints of the plant's actuators, in actuator order (the robot description's
    ``joint_names``). ``limits`` are the effort limits in actuator order. ``base_q`` /
    ``base_v`` are the first indices of the floating base (``base_body``; None: the
    plant's one floating body) in q / v, or None for a fixed-base plant.

    Immutable after construction except for a cache: :meth:`wire_order` remembers the
    index maps of the joint-name blocks it has seen (a pure function of the block).
    """

    def __init__(self, plant, model_instance=None, joint_names=None,
                 base_body: str | None = None):
        if joint_names is None:
            idx = plant.GetJointActuatorIndices() if model_instance is None else \
                plant.GetJointActuatorIndices(model_instance)
            joint_names = [plant.get_joint_actuator(i).joint().name() for i in idx]
        self.names = tuple(joint_names)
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
        # actuator index -> its joint's index in q, and in [q, v]
        self.q_of_u = np.zeros(self.nu, int)
        self.v_of_u = np.zeros(self.nu, int)
        self.q_of_u[self.u_index] = self.q_index
        self.v_of_u[self.u_index] = self.nq + self.v_index
        self.index_of = {n: i for i, n in enumerate(self.names)}
        self.name_block = name_block(self.names)     # the names as encoded on the wire
        self._orders = {}       # cache: name block -> wire_order's result
        self.limits = np.asarray(plant.GetEffortUpperLimits(), dtype=float)
        self.limits = np.where(np.isfinite(self.limits), self.limits, np.inf)
        if base_body is not None:
            body = get(plant.GetBodyByName, base_body)
        else:
            floating = sorted(plant.GetFloatingBaseBodies())
            body = plant.get_body(floating[0]) if len(floating) == 1 else None
        if body is not None and body.is_floating_base_body():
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
        with the encoded name ``block`` of ``n`` names; Rejected if the names are
        not utf-8 (malformed), not ``self.n`` (joint_count) or not exactly the model's
        joints (unknown_joint). Cached by block: the names of a stream never change."""
        hit = self._orders.get(block)
        if hit is None:
            if len(self._orders) > 64:
                self._orders.clear()
            hit = self._orders[block] = self._wire_order(n, block)
        if isinstance(hit[0], str):
            raise Rejected(*hit)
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


def default_damping_gains(config=None, joint_names=None, robot=None):
    """Damping gains (N.m.s/rad) of the safe DAMPING mode, in ``joint_names`` order
    (default: the robot's ``joint_names``): ``config.damping_leg`` on the robot's leg
    joints, ``config.damping_upper`` on the others (``config``: the scenario's
    :class:`~drake_dcm.config.lcm.LcmConfig`, default its defaults, which the robot
    description sets; ``robot``: a :class:`~drake_dcm.robots.robot.Robot`, default the
    shipped humanoid)."""
    from drake_dcm.robots import load_robot
    c = config if config is not None else LcmConfig()
    robot = robot if robot is not None else load_robot()
    names = joint_names if joint_names is not None else robot.joint_names
    return leg_upper_gains(robot, names, c.damping_leg, c.damping_upper)


def leg_upper_gains(robot, names, leg: float, upper: float) -> np.ndarray:
    """``leg`` on ``robot``'s leg joints, ``upper`` on the others, in ``names`` order."""
    return np.array([leg if robot.is_leg_joint(n) else upper for n in names])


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

