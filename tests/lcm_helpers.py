"""Shared by the LCM systems' tests: the humanoid model, test states and small rigs on a
private ``memq://`` bus."""
import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem
from pydrake.systems.primitives import ConstantVectorSource

from drake_dcm.robots import load_robot
from drake_dcm.lcm_io.raw import make_raw_subscriber
from drake_dcm.lcm_io.validation import MODE_NORMAL
from drake_dcm.lcmtypes import robot_command_t
from drake_dcm.systems.lcm.robot_command_decoder import RobotCommandDecoder
from drake_dcm.systems.lcm.robot_command_encoder import RobotCommandEncoder
from drake_dcm.systems.lcm.robot_state_decoder import RobotStateDecoder

robot = load_robot()     # the shipped humanoid

N = robot.num_joints


def humanoid_plant():
    p = MultibodyPlant(0.0)
    robot.add_to(p)
    p.Finalize()
    return p


def make_x(plant, seed=0):
    """A standing state with a tilted base and non-zero velocities everywhere."""
    rng = np.random.default_rng(seed)
    ctx = plant.CreateDefaultContext()
    robot.standing_posture(plant, ctx)
    q = plant.GetPositions(ctx)
    q[:4] = RotationMatrix(RollPitchYaw(0.05, -0.1, 0.3)).ToQuaternion().wxyz()
    q[4:7] += rng.normal(0, 0.01, 3)
    q[7:] += rng.normal(0, 0.05, N)
    return np.concatenate([q, rng.normal(0, 0.5, plant.num_velocities())])


def counts(d):
    return {k: int(v) for k, v in d.items() if v}


class StateRig:
    """LcmInterfaceSystem + raw subscriber + RobotStateDecoder (+ RobotCommandEncoder
    fed by the decoder's watchdog), on a private memq:// bus."""

    def __init__(self, plant, timeout=0.02):
        self.lcm = DrakeLcm("memq://")
        b = DiagramBuilder()
        b.AddSystem(LcmInterfaceSystem(self.lcm))
        sub = b.AddSystem(make_raw_subscriber("ROBOT_STATE", self.lcm))
        self.dec = b.AddSystem(RobotStateDecoder(plant, timeout=timeout))
        self.enc = b.AddSystem(RobotCommandEncoder(plant))
        tau = b.AddSystem(ConstantVectorSource(np.full(N, 10.0)))
        b.Connect(sub.get_output_port(), self.dec.GetInputPort("lcm_message"))
        b.Connect(self.dec.GetOutputPort("watchdog_tripped"),
                  self.enc.GetInputPort("watchdog_tripped"))
        b.Connect(self.dec.GetOutputPort("state_utime"), self.enc.GetInputPort("state_utime"))
        b.Connect(tau.get_output_port(), self.enc.GetInputPort("joint_torques"))
        self.sim = Simulator(b.Build())
        self.sim.Initialize()
        self.root = self.sim.get_mutable_context()

    @property
    def t(self):
        return self.root.get_time()

    def send(self, msg, dt=0.002):
        data = msg if isinstance(msg, bytes) else msg.encode()
        self.lcm.Publish("ROBOT_STATE", data, None)
        self.sim.AdvanceTo(self.t + dt)

    def out(self, name):
        return self.dec.GetOutputPort(name).Eval(self.dec.GetMyContextFromRoot(self.root))

    def command(self) -> robot_command_t:
        return self.enc.GetOutputPort("lcm_message").Eval(
            self.enc.GetMyContextFromRoot(self.root))

    def counts(self):
        return counts(self.dec.rejection_counts(self.root))


class DriverRig:
    """LcmInterfaceSystem + raw subscriber + RobotCommandDecoder fed a constant measured
    state ``x``, on a private memq:// bus."""

    def __init__(self, plant, x, timeout=0.01):
        self.lcm = DrakeLcm("memq://")
        b = DiagramBuilder()
        b.AddSystem(LcmInterfaceSystem(self.lcm))
        sub = b.AddSystem(make_raw_subscriber("ROBOT_COMMAND", self.lcm))
        self.dec = b.AddSystem(RobotCommandDecoder(plant, timeout=timeout))
        src = b.AddSystem(ConstantVectorSource(x))
        b.Connect(sub.get_output_port(), self.dec.GetInputPort("lcm_message"))
        b.Connect(src.get_output_port(), self.dec.GetInputPort("plant_state"))
        self.sim = Simulator(b.Build())
        self.sim.Initialize()
        self.root = self.sim.get_mutable_context()

    def send(self, msg, dt=0.002):
        self.lcm.Publish("ROBOT_COMMAND", msg if isinstance(msg, bytes) else msg.encode(),
                         None)
        self.sim.AdvanceTo(self.root.get_time() + dt)

    def out(self, name):
        return self.dec.GetOutputPort(name).Eval(self.dec.GetMyContextFromRoot(self.root))


def command_message(plant, seq, ff, qd, vd, kp, kd, mode=MODE_NORMAL):
    """A robot_command_t of actuator-order arrays (utime 1 ms per seq)."""
    enc = RobotCommandEncoder(plant)
    return enc.build(ff, qd, vd, kp, kd, mode, seq * 1000, seq, 0)
