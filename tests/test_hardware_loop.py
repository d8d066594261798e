"""The controller subdiagram behind LCM: robot-sim and controller in ONE process on one
``memq://`` DrakeLcm, two Simulators stepped alternately by 1 ms (lock-step), the same
start-up as the two processes (robot holds, controller starts on the first state).

* the LCM walk of paper_comparison (shortened) follows the in-process run_humanoid CoM
  path within 2 cm at every touchdown;
* a 100 ms cut of the state stream trips the watchdog within its timeout; the commands
  go to damping (finite, within the effort limits), latched until re-armed;
* 10 % dropped states + 5 ms latency: the walk still completes.
"""
import numpy as np
import pytest
from pydrake.lcm import DrakeLcm

from drake_dcm.robots import load_robot
from drake_dcm.errors import UserError
from drake_dcm.config.humanoid import humanoid_scenario
from drake_dcm.simulation.humanoid import run_humanoid
from drake_dcm.model.gait import FootstepPlan
from drake_dcm.apps.controller_process import ControllerProcess
from drake_dcm.lcm_io.bus import open_lcm
from drake_dcm.simulation.lockstep import run_lockstep
from drake_dcm.lcmtypes import robot_command_t
from drake_dcm.config.load import load_scenario
from drake_dcm.lcm_io import faults
from drake_dcm.lcm_io.faults import StreamFaults
from drake_dcm.lcm_io.joint_map import JointMap, state_message

robot = load_robot()     # the shipped humanoid


def _short():
    s = load_scenario("paper_comparison")
    s.gait.final_dsp = 0.8
    s.sim.settle_time = 0.4
    s.push.force = [0.0, 0.0]
    return s


def _plan(s):
    s_run, _ = humanoid_scenario(s)
    return s_run, FootstepPlan.from_scenario(s_run)


def _com_at(log, t):
    return np.array([np.interp(t, log["t"], log["com"][:, k]) for k in range(3)])


def _touchdown_diffs(ref, log, plan):
    return np.array([np.linalg.norm(_com_at(ref, td)[:2] - _com_at(log, td)[:2])
                     for td in plan.touchdown])


@pytest.fixture(scope="module")
def reference():
    return run_humanoid(_short())


def test_controller_subdiagram_has_one_input():
    from drake_dcm.stations.hardware_station import build_hardware
    diagram, parts = build_hardware(_short(), DrakeLcm("memq://"))
    ctl = parts["controller_diagram"]
    assert ctl.num_input_ports() == 1 and ctl.get_input_port(0).get_name() == "plant_state"
    outs = {ctl.get_output_port(i).get_name() for i in range(ctl.num_output_ports())}
    assert {"joint_torques", "mpc_status", "wbc_status", "footsteps"} <= outs


def test_lcm_walk_matches_in_process(reference):
    s = _short()
    s_run, plan = _plan(s)
    rob, ctl = run_lockstep(s, plan.duration + s_run.sim.settle_time)
    log = rob.log()
    c = ctl.counters()
    assert rob.fell_at is None and not bool(reference["fell"])
    d = _touchdown_diffs(reference, log, plan)
    final = np.linalg.norm(log["com"][-1, :2] - reference["com"][-1, :2])
    print(f"\nCoM difference at touchdowns [mm]: {np.round(1e3 * d, 1)}, at the end "
          f"{1e3 * final:.1f} mm; round trip (sim) "
          f"median {1e3 * np.median(log['command_latency'][log['command_latency'] > 0]):.1f}"
          f" ms; counters {dict((k, c[k]) for k in ('states_accepted', 'dropped', 'watchdog_trips', 'commands_sent'))}")
    assert np.all(d < 0.02), d
    assert c["watchdog_trips"] == 0 and sum(c["rejected"].values()) == 0
    assert final < 0.02
    assert np.all(np.isfinite(log["tau"]))


def test_watchdog_trips_on_state_cut_and_damps():
    s = _short()
    cut_start, cut = 0.5, 0.1
    timeout = 0.02
    s.lcm.watchdog_timeout = timeout
    trips, modes = [], []

    def on_step(t, rob, ctl):
        if ctl.tripped() and not trips:
            trips.append(t)
        enc = ctl.parts["encoder"]
        modes.append((round(t, 3), enc._mem(enc.GetMyContextFromRoot(ctl.root)).msg.mode))

    rob, ctl = run_lockstep(s, 0.75, faults=StreamFaults(cut_start=cut_start,
                                                         cut_duration=cut),
                            on_step=on_step)
    assert trips, "watchdog did not trip"
    # the last state before the cut left at cut_start - 1 ms, arrives ~1 ms later; the
    # watchdog is checked at the WBC's ticks
    assert cut_start < trips[0] <= cut_start + timeout + s.humanoid.wbc_period + 0.003, trips
    m = dict(modes)
    assert m[round(trips[0] + 0.002, 3)] == robot_command_t.MODE_DAMPING
    # latched after the stream is back ...
    assert ctl.tripped() and m[0.74] == robot_command_t.MODE_DAMPING
    log = rob.log()
    lim = JointMap(rob.parts["plant"]).limits
    assert np.all(np.isfinite(log["tau"])) and np.all(np.abs(log["tau"]) <= lim + 1e-9)
    # the robot applied damping after the trip (commands in mode DAMPING)
    i = np.searchsorted(log["t"], trips[0] + 0.01)
    assert np.all(log["command_mode"][i:] == robot_command_t.MODE_DAMPING)
    # ... until re-armed (a message on CONTROLLER_REARM): then the commands are normal
    ctl.lcm.Publish("CONTROLLER_REARM", b"")
    ctl.lcm.HandleSubscriptions(0)
    ctl.advance_to(ctl.root.get_time() + 0.013)
    enc = ctl.parts["encoder"]
    assert not ctl.tripped()
    assert enc._mem(enc.GetMyContextFromRoot(ctl.root)).msg.mode == robot_command_t.MODE_NORMAL
    c = ctl.counters()
    assert c["watchdog_trips"] == 1 and c["rearms"] == 1 and c["nan_commands"] == 0
    # the decoder's own trip time (its 1 ms tick; seen by the loop at the next step)
    assert c["trip_times"][0] == pytest.approx(trips[0], abs=1.5e-3)


def test_walk_with_drops_and_latency(reference):
    s = _short()
    s_run, plan = _plan(s)
    rob, ctl = run_lockstep(s, plan.duration + s_run.sim.settle_time,
                            faults=StreamFaults(drop=0.1, latency=0.005, seed=3))
    log = rob.log()
    pub = rob.counters()["published"]
    assert rob.fell_at is None
    assert 0.07 < pub["dropped"] / (pub["sent"] + pub["dropped"]) < 0.13
    d = _touchdown_diffs(reference, log, plan)
    print(f"\n10 % drops + 5 ms: CoM difference at touchdowns [mm] {np.round(1e3 * d, 1)}, "
          f"dropped {pub['dropped']}, trips {ctl.counters()['watchdog_trips']}")
    assert ctl.counters()["watchdog_trips"] == 0
    assert np.all(d < 0.03), d
    # the states the controller used were at least the added 5 ms old (its clock and the
    # robot's both count from the first state), and not much more
    age = ctl.counters()["state_age"]
    print(f"age of the state used: median {1e3 * np.median(age):.1f} ms, max {1e3 * age.max():.1f} ms")
    assert 0.005 - 1e-9 <= np.median(age) <= 0.012 and age.min() >= -1e-9, age
    assert np.nanmean(log["left_foot"][-10:, 0]) > 0.5


def test_joint_name_mismatch_is_a_user_error():
    s = _short()
    lcm = DrakeLcm("memq://")
    ctl = ControllerProcess(s, lcm)
    jm = JointMap(ctl.parts["plant"])
    msg = faults.rename_joint(state_message(jm, jm.default_x, 0, 1), 0, "tail_joint")
    lcm.Publish("ROBOT_STATE", msg.encode())
    with pytest.raises(UserError, match="joints do not match"):
        ctl.wait_first_state(timeout=1.0)


@pytest.mark.parametrize("url", ["udpm://999.1.1.1:1", "nosuch://x", "udpm://239.1.1.1:99999"])
def test_bad_lcm_url_is_a_user_error(url):
    with pytest.raises(UserError, match="cannot open LCM URL"):
        open_lcm(url)


def test_robot_joint_names_are_the_model_joints():
    from pydrake.multibody.plant import MultibodyPlant
    p = MultibodyPlant(0.001)
    robot.add_to(p)
    p.Finalize()
    assert JointMap(p).names == tuple(robot.joint_names)


def test_step_timing_over_lcm():
    """The timing mode over the LCM link: a 450 N forward push, which the humanoid's
    fixed-timing mode does not recover (tests/test_timing_humanoid.py), is recovered, and
    the controller lands the first footstep earlier than planned."""
    s = _short()
    s.mpc.mode = "cop+steps+cmp+timing"
    s.push.force = [450.0, 0.0]
    s_run, plan = _plan(s)
    rob, ctl = run_lockstep(s, plan.duration + s_run.sim.settle_time)
    assert rob.fell_at is None
    assert ctl.counters()["watchdog_trips"] == 0
    mpc = ctl.parts["controller"]
    st = mpc.mpc_state(mpc.GetMyContextFromRoot(ctl.root))
    n = plan.n_steps
    assert st.searches > 0 and st.timing[n] < plan.touchdown[0] - 0.05


@pytest.mark.parametrize("period", [0.002, 0.008])
def test_the_wbc_uses_the_newest_state_at_any_period(period):
    """In lock-step without faults the state each WBC tick uses is 1 ms old (the robot's
    clock starts with the first command, one controller step after the controller's),
    whatever the WBC period: the decoder takes the newest state at the tick."""
    s = _short()
    s.humanoid.wbc_period = s.humanoid.log_period = period
    _, ctl = run_lockstep(s, 0.2)
    age = ctl.counters()["state_age"]
    assert len(age) > 10 and np.allclose(age, 0.001, atol=1e-9), age
