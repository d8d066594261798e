"""The whole-body controller's fallback (a bad input): gravity compensation and joint
damping, inside the effort limits on both sides, whatever the joint velocities."""
import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from drake_dcm.robots import load_robot
from drake_dcm.config.wbc import WbcParams
from drake_dcm.systems.whole_body_controller import WholeBodyController

robot = load_robot()     # the shipped humanoid


@pytest.mark.parametrize("speed", [40.0, -40.0])
def test_fallback_torques_are_clipped_to_the_effort_limits(speed):
    plant = MultibodyPlant(1e-3)
    robot.add_to(plant)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    robot.standing_posture(plant, ctx)
    params = WbcParams()
    wbc = WholeBodyController(plant, params=params)
    x = plant.GetPositionsAndVelocities(ctx)
    nq = plant.num_positions()
    x[nq + 6:] = speed                     # every joint fast: the damping term is large
    z = np.zeros(3)
    sol = wbc.solve(x, np.array([np.nan, 0.0, 0.8]), z, z, z, [1.0, 1.0], np.zeros(12))
    assert not sol.ok
    limits = np.array([plant.get_joint_actuator(i).effort_limit()
                       for i in plant.GetJointActuatorIndices()])
    plant.SetPositionsAndVelocities(ctx, x)
    B = plant.MakeActuationMatrix()
    raw = -B.T @ plant.CalcGravityGeneralizedForces(ctx) - params.fallback_damping * (B.T @ x[nq:])
    assert np.any(np.abs(raw) > limits), "the case does not reach the limits"
    np.testing.assert_allclose(sol.tau, np.clip(raw, -limits, limits), atol=1e-9, err_msg=(
        "fallback torques are not gravity compensation + damping clipped to the limits"))


def test_failed_qp_falls_back_on_the_measured_state():
    """A QP that does not converge (one OSQP iteration allowed): the fallback torques of
    the measured state, finite and within the limits, and the failure reported."""
    plant = MultibodyPlant(1e-3)
    robot.add_to(plant)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    robot.standing_posture(plant, ctx)
    params = WbcParams(max_iter=1, eps=1e-9, polish=False)
    wbc = WholeBodyController(plant, params=params)
    x = plant.GetPositionsAndVelocities(ctx)
    nq = plant.num_positions()
    x[nq + 6:] = 0.5
    c = plant.CalcCenterOfMassPositionInWorld(ctx)
    z = np.zeros(3)
    sol = wbc.solve(x, c, z, z, z, [1.0, 1.0], np.zeros(12))
    assert not sol.ok and sol.iterations == 1
    limits = np.array([plant.get_joint_actuator(i).effort_limit()
                       for i in plant.GetJointActuatorIndices()])
    plant.SetPositionsAndVelocities(ctx, x)
    B = plant.MakeActuationMatrix()
    raw = -B.T @ plant.CalcGravityGeneralizedForces(ctx) - params.fallback_damping * (B.T @ x[nq:])
    np.testing.assert_allclose(sol.tau, np.clip(raw, -limits, limits), atol=1e-9)
    np.testing.assert_array_equal(sol.forces, 0.0)
