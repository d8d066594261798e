"""Drake's rule on the whole closed loops: every system keeps its run-time state in the
Context, so a cloned Context is a branch of the simulation.

The original runs past the branch point first, so any state a system kept outside its
Context (a warm start, a counter, a queue) would have moved on; the branch, advanced
afterwards from the clone, must still arrive at exactly the original's state.
"""
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_dcm.robots import load_robot
from drake_dcm.config.load import load_scenario
from drake_dcm.stations.humanoid_station import build_humanoid
from drake_dcm.stations.lipm_station import build_lipm

robot = load_robot()     # the shipped humanoid


def _state(ports, context) -> np.ndarray:
    """The plant's state and the controller's commands (the solve times, which are
    measurements of the machine, left out)."""
    return np.concatenate([np.asarray(port.Eval(port.get_system().GetMyContextFromRoot(context)),
                                      dtype=float).ravel() for port in ports])


def _branch_matches(diagram, ports, prepare, t_branch, t_end):
    sim = Simulator(diagram)
    prepare(sim.get_mutable_context())
    sim.AdvanceTo(t_branch)
    branch = sim.get_context().Clone()
    sim.AdvanceTo(t_end)                      # the original goes on first
    original = _state(ports, sim.get_context())
    sim2 = Simulator(diagram, branch)
    sim2.AdvanceTo(t_end)
    return original, _state(ports, sim2.get_context())


@pytest.mark.parametrize("mode", ["cop+cmp", "cop+steps+cmp", "cop+steps+cmp+timing"])
def test_lipm_loop_branches_from_a_cloned_context(mode):
    s = load_scenario("paper_comparison")
    s.mpc.mode = mode
    s.mpc.horizon_samples = 50
    s.push.force = [300.0 if "timing" not in mode else 600.0, 0.0]
    diagram, parts = build_lipm(s, log=False)
    mpc, plant = parts["controller"], parts["plant"]
    ports = [plant.GetOutputPort(n) for n in ("com_state", "cop", "cmp", "angular_momentum", "feet")]
    ports += [mpc.GetOutputPort(n) for n in ("desired_cop", "desired_hdot", "desired_h", "footsteps",
                                             "timing")]
    original, branch = _branch_matches(diagram, ports, lambda ctx: None, 1.15, 1.6)
    np.testing.assert_array_equal(branch, original)


def test_humanoid_loop_branches_from_a_cloned_context():
    s = load_scenario("paper_comparison")
    s.mpc.horizon_samples = 50
    diagram, parts = build_humanoid(s, lean=True)
    plant = parts["plant"]

    def stand(ctx):
        robot.standing_posture(plant, plant.GetMyMutableContextFromRoot(ctx),
                               com_height=parts["scenario"].height.com_height)
    ports = [plant.get_state_output_port(), parts["wbc"].GetOutputPort("joint_torques"),
             parts["controller"].GetOutputPort("desired_cop"),
             parts["controller"].GetOutputPort("footsteps"), parts["swing"].GetOutputPort("swing_foot_target")]
    original, branch = _branch_matches(diagram, ports, stand, 1.12, 1.4)
    np.testing.assert_array_equal(branch, original)
