"""The MPC plans the humanoid's hip strategy with its robot's own upper-body budget: for
each shipped robot, the scenario the humanoid runs (humanoid_scenario) bounds the MPC's
Hdot and H by the robot description's ``upper_body`` (given, or computed from the
model's inertias and joint limits, drake_dcm.robots.budget), and a hard push drives the
MPC's commanded Hdot to that bound per axis, not beyond it."""
import numpy as np
import pytest

from drake_dcm.config.humanoid import humanoid_scenario
from drake_dcm.config.load import load_scenario
from drake_dcm.mpc.tick import MpcTick
from drake_dcm.robots import load_robot


@pytest.mark.parametrize("name", ["humanoid", "talos", "g1"])
def test_mpc_plans_with_the_robots_budget(name):
    robot = load_robot(name)
    hdot_max, h_max = robot.upper_body_budget()
    if not (robot.description.upper_body.hdot_max > 0 and robot.description.upper_body.h_max > 0):
        computed = robot.computed_budget()
        assert (hdot_max, h_max) == (computed["hdot_max"], computed["h_max"])
    s, _ = humanoid_scenario(load_scenario("paper_comparison", robot=name))
    assert s.robot.hdot_max == pytest.approx(min(90.0, hdot_max))
    assert s.robot.h_max == pytest.approx(min(12.0, h_max))
    s.mpc.mode = "cop+steps+cmp"
    tick = MpcTick(s)
    plan, state = tick.plan, tick.initial_state()
    hdot, h = [], []
    for k in range(int(round(1.6 / s.mpc.period))):
        t = k * s.mpc.period
        ref = plan.cop_reference(t)
        v = 0.0 if t < 1.1 else 0.6           # the CoM thrown forward from 1.1 s
        com = np.array([ref[0] + max(0.0, t - 1.1) * v, ref[1], s.height.com_height,
                        v, 0.0, 0.0])
        state, out = tick.step(state, t, com)
        hdot.append(out.hdot)
        h.append(out.h)
    hdot, h = np.abs(hdot), np.abs(h)
    bound = s.robot.hdot_max
    # (the solver meets its bounds to its tolerance: 0.06 N.m on g1's 17.5)
    assert np.all(hdot <= bound * 1.01), hdot.max(axis=0)
    assert hdot[:, 1].max() >= bound * 0.999           # the push asks for all of it
    assert h[:, 1].max() >= 0.99 * s.robot.h_max
