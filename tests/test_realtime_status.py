"""The real-time mode's counters: MPC ticks over their time limit (MpcTick, the
DcmMpcController's status), and a controller loop behind real time, both on the status
channel (controller_status_t) while the controller keeps sending."""
import copy

import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from drake_dcm.apps.controller_process import ControllerProcess, next_stop
from drake_dcm.apps.process_common import UPDATE_LEAD
from drake_dcm.config.load import load_scenario
from drake_dcm.lcm_io.joint_map import JointMap, state_bytes
from drake_dcm.lcmtypes import controller_status_t
from drake_dcm.mpc.tick import OK, MpcTick
from drake_dcm.systems.dcm_mpc_controller import STATUS_INDEX, DcmMpcController


def _standing(s):
    """A CoM state standing between the feet at the scenario's height."""
    return np.array([0.0, 0.0, s.height.com_height, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("limit, over", [(0.0, False), (1e-7, True), (10.0, False)])
def test_mpc_ticks_over_the_time_limit_are_counted(limit, over):
    s = load_scenario("paper_comparison")
    s.mpc.solver.time_limit = limit
    tick = MpcTick(s)
    state = tick.initial_state()
    for k in range(4):
        state, out = tick.step(state, 0.01 * k, _standing(s))
    assert out.overruns == state.overruns == (4 if over else 0)
    if not over:
        assert out.status == OK and out.failures == 0


def test_mpc_status_port_carries_the_overruns():
    s = load_scenario("paper_comparison")
    s.mpc.solver.time_limit = 1e-7
    mpc = DcmMpcController(MpcTick(s))
    sim = Simulator(mpc)
    ctx = sim.get_mutable_context()
    mpc.GetInputPort("com_state").FixValue(ctx, _standing(s))
    sim.AdvanceTo(0.035)                         # ticks at 0, 10, 20, 30 ms
    status = mpc.GetOutputPort("status").Eval(ctx)
    assert status[STATUS_INDEX["overruns"]] == 4
    assert np.all(np.isfinite(mpc.GetOutputPort("desired_cop").Eval(ctx)))


def _start_standing(ctl, lcm):
    """Send the controller one standing state (t = 0) and start it on it."""
    plant = ctl.parts["plant"]
    pctx = plant.CreateDefaultContext()
    ctl.parts["robot"].standing_posture(plant, pctx,
                                        com_height=ctl.parts["scenario"].height.com_height)
    x = np.concatenate([plant.GetPositions(pctx), np.zeros(plant.num_velocities())])
    lcm.Publish(ctl.config.state_channel, state_bytes(JointMap(plant), x, 0, 1))
    ctl.wait_first_state(timeout=2.0)


def test_a_loop_behind_real_time_says_so_on_the_status_channel():
    s = load_scenario("paper_comparison")
    s.lcm.loop_lag_limit = 0.004
    lcm = DrakeLcm("memq://")
    status = []
    lcm.Subscribe(s.lcm.status_channel, status.append)
    ctl = ControllerProcess(copy.deepcopy(s), lcm, realtime_rate=1.0, pace_to_robot=False)
    _start_standing(ctl, lcm)
    ctl.advance_to(0.03)          # (the first ticks, cold, may be late already)
    n0 = ctl.loop_overruns
    ctl.wall_start -= 0.5                        # the loop falls half a second behind
    ctl.advance_to(0.08)
    assert ctl.loop_overruns - n0 == 5           # every 10 ms step since
    lcm.HandleSubscriptions(0)
    m = controller_status_t.decode(status[-1])
    assert m.loop_overruns >= n0 + 3 and 0.4 < m.loop_lag < 1.0
    c = ctl.counters()
    assert c["loop_overruns"] == ctl.loop_overruns >= m.loop_overruns
    assert c["loop_lag_max_s"] > 0.4 and c["mpc_overruns"] >= 0 and c["wbc_overruns"] >= 0
    # it kept sending, one command per WBC period
    assert c["commands_sent"] >= round(0.08 / s.humanoid.wbc_period) - 1


def test_a_slow_wbc_sends_its_first_command_while_the_robot_holds():
    """At any WBC period (here 8 ms) a command goes out one controller step after its
    update, so the controller paced to the robot reaches its first command within
    ``lcm.max_lead`` of the robot's clock, which stands at 0 while robot-sim holds for that
    command (published half a period after the update, it came 4 ms in, and the two
    processes waited for each other)."""
    s = load_scenario("paper_comparison")
    s.humanoid.wbc_period = s.humanoid.log_period = 0.008
    s.lcm.start_grace = 5.0
    lcm = DrakeLcm("memq://")
    commands = []
    lcm.Subscribe(s.lcm.command_channel, commands.append)
    ctl = ControllerProcess(copy.deepcopy(s), lcm, realtime_rate=1.0)
    assert ctl.pace_to_robot and ctl.first_command_time() <= s.lcm.max_lead
    _start_standing(ctl, lcm)
    ctl.advance_to(ctl.first_command_time())
    lcm.HandleSubscriptions(0)
    assert len(commands) == 1 and ctl.paced_wall < 0.5 * s.lcm.start_grace


@pytest.mark.parametrize("period, offset", [(0.008, 0.001), (0.002, 0.001), (0.001, 0.0005)])
def test_the_paced_loop_stops_before_each_state_update_and_at_each_command(period, offset):
    """The paced controller loop's stops: its last stop before a state update at k period
    is UPDATE_LEAD before it (the step from there reads the bus: the update uses the newest
    state that has arrived by then), each command's publication (k period + offset) is a
    stop, and there are no others."""
    stops, t = [], 0.0
    while t < 0.1:
        t = next_stop(t, period, offset)
        stops.append(t)
    stops = np.array(stops)
    assert np.all(np.diff(stops) > 1e-9)
    for k in range(1, int(round(0.09 / period))):
        update = k * period
        assert update - stops[stops < update - 1e-12].max() == pytest.approx(UPDATE_LEAD)
        assert np.isclose(stops, update + offset).any()
    publication = np.isclose(((stops - offset) / period + 0.5) % 1.0, 0.5)
    before_update = np.isclose(((stops + UPDATE_LEAD) / period + 0.5) % 1.0, 0.5)
    assert np.all(publication | before_update)
    # (the 1 ms steps it replaces: 8 per 8 ms period)
    assert len(stops) <= 2 * 0.1 / period + 2
