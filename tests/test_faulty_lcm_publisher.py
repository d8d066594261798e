"""FaultyLcmPublisher: drops (seeded), latency and cuts of a state stream, its counters, and
its state (queue, generator, counters) in the Context."""
import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_dcm.lcm_io.faults import StreamFaults
from drake_dcm.lcm_io.wire import STATE
from drake_dcm.systems.lcm.faulty_lcm_publisher import COUNTER_NAMES, FaultyLcmPublisher
from drake_dcm.systems.lcm.robot_state_encoder import RobotStateEncoder

from lcm_helpers import humanoid_plant, make_x

H, PHASE = 0.001, 0.00005


@pytest.fixture(scope="module")
def plant():
    return humanoid_plant()


class Stream:
    """RobotStateEncoder (1 kHz) -> FaultyLcmPublisher on a private memq:// bus; records
    (utime, context time) of every message sent and every utime received."""

    def __init__(self, plant, faults):
        self.lcm = DrakeLcm("memq://")
        self.received = []
        self.lcm.Subscribe("ROBOT_STATE", lambda d: self.received.append(STATE.header(d)[0]))
        self.sent = []
        b = DiagramBuilder()
        x = b.AddSystem(ConstantVectorSource(make_x(plant, 2)))
        enc = b.AddSystem(RobotStateEncoder(plant, period=H))
        self.pub = b.AddSystem(FaultyLcmPublisher("ROBOT_STATE", self.lcm, H, faults,
                                                  offset=PHASE, on_send=self._on_send))
        b.Connect(x.get_output_port(), enc.GetInputPort("plant_state"))
        b.Connect(enc.GetOutputPort("raw_message"), self.pub.get_input_port())
        self.diagram = b.Build()
        self.sim = Simulator(self.diagram)
        self.root = self.sim.get_mutable_context()

    def _on_send(self, utime):
        self.sent.append((utime, self.sim.get_context().get_time()))

    def run_to(self, t):
        while self.sim.get_context().get_time() < t - 1e-9:
            self.sim.AdvanceTo(self.sim.get_context().get_time() + H)
            self.lcm.HandleSubscriptions(0)

    def counters_port(self):
        return self.pub.get_output_port().Eval(self.pub.GetMyContextFromRoot(
            self.sim.get_context()))


def test_no_faults_sends_every_state_in_its_period(plant):
    s = Stream(plant, StreamFaults())
    s.run_to(0.05)
    assert s.pub.counters(s.root) == dict(sent=50, dropped=0, cut=0, delayed=0)
    assert s.received == [1000 * k for k in range(50)]
    # the state of time k h goes out at k h + phase, in the simulator step that made it
    assert all(t == pytest.approx(u * 1e-6 + PHASE, abs=1e-9) for u, t in s.sent)


def test_cut_window_and_latency(plant):
    s = Stream(plant, StreamFaults(latency=0.003, cut_start=0.02, cut_duration=0.01))
    s.run_to(0.06)
    got = set(s.received)
    assert not got & set(range(20000, 30000))                # nothing from the window
    assert {19000, 30000} <= got
    c = s.pub.counters(s.root)
    assert c["cut"] == 10 and c["dropped"] == 0 and c["delayed"] == 50
    assert c["sent"] == c["delayed"] - 3                      # three still held back
    assert all(t == pytest.approx(u * 1e-6 + PHASE + 0.003, abs=1e-9) for u, t in s.sent)
    np.testing.assert_array_equal(s.counters_port(), [c[k] for k in COUNTER_NAMES])


def test_drops_follow_the_seeded_generator(plant):
    f = StreamFaults(drop=0.2, seed=5)
    s = Stream(plant, f)
    s.run_to(0.5)
    draws = np.random.default_rng(5).random(500)
    expect = [1000 * k for k in range(500) if draws[k] >= 0.2]
    assert s.received == expect
    c = s.pub.counters(s.root)
    assert c["dropped"] == 500 - len(expect) and c["sent"] == len(expect)
    assert 0.13 < c["dropped"] / 500 < 0.27


def test_a_cloned_context_continues_the_same_stream(plant):
    """Queue, generator and counters are the Context's: two branches from one clone
    drop, delay and count exactly alike."""
    f = StreamFaults(drop=0.3, latency=0.002, seed=11)
    s = Stream(plant, f)
    s.run_to(0.1)
    saved = s.root.Clone()
    s.sent.clear()
    s.run_to(0.2)
    first, c1 = list(s.sent), s.pub.counters(s.root)
    s.sim.reset_context(saved)
    s.sent.clear()
    s.run_to(0.2)
    assert s.sent == first and s.pub.counters(s.sim.get_context()) == c1
    assert c1["dropped"] > 0 and c1["sent"] > 0
