"""The whole-body QP's friction pyramids: every stance corner's force keeps
|f_x| <= mu f_z and |f_y| <= mu f_z, standing and when a push asks for a large CoM
acceleration (where the pyramids bind)."""
import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from drake_dcm.robots import load_robot
from drake_dcm.config.wbc import WbcParams, walking_wbc_params
from drake_dcm.systems.whole_body_controller import WholeBodyController

robot = load_robot()     # the shipped humanoid

MU = 0.7
# OSQP's tolerance on a pyramid row, in N (the weight is ~880 N; a violated row is ~10 N+)
TOL = 0.1


@pytest.fixture(scope="module")
def standing():
    plant = MultibodyPlant(1e-3)
    robot.add_to(plant)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    robot.standing_posture(plant, ctx)
    return plant, plant.GetPositionsAndVelocities(ctx), plant.CalcCenterOfMassPositionInWorld(ctx)


@pytest.fixture(scope="module", params=["neutral", "walking"])
def wbc(request, standing):
    params = WbcParams() if request.param == "neutral" else walking_wbc_params()
    return request.param, WholeBodyController(standing[0], mu=MU, params=params)


def _check_pyramids(forces, stance, what):
    """The forces (24: 4 corners per foot, left then right) of the stance feet; returns the
    largest |f_t| / (mu f_z) over the corners."""
    F = np.asarray(forces).reshape(2, 4, 3)
    worst = 0.0
    for foot in range(2):
        if not stance[foot]:
            np.testing.assert_allclose(F[foot], 0.0, atol=1e-9,
                                       err_msg=f"{what}: force on the swing foot")
            continue
        for k, (fx, fy, fz) in enumerate(F[foot]):
            for axis, ft in (("x", fx), ("y", fy)):
                assert abs(ft) <= MU * fz + TOL, (
                    f"{what}: {'left' if foot == 0 else 'right'} corner {k} has |f_{axis}| = "
                    f"{abs(ft):.2f} N > mu f_z = {MU} x {fz:.2f} N (friction pyramid broken)")
            worst = max(worst, max(abs(fx), abs(fy)) / (MU * max(fz, 1e-9)))
    return worst


SOLVES = [
    ("standing on both feet", [0.0, 0.0, 0.0], (1, 1)),
    ("standing on the left foot", [0.0, 0.0, 0.0], (1, 0)),
    ("pushed forward", [12.0, 0.0, 0.0], (1, 1)),
    ("pushed sideways", [0.0, 12.0, 0.0], (1, 1)),
    ("pushed diagonally", [9.0, 9.0, 0.0], (1, 1)),
    ("pushed forward on the left foot", [12.0, 0.0, 0.0], (1, 0)),
    ("pushed sideways on the right foot", [0.0, -12.0, 0.0], (0, 1)),
]


@pytest.mark.parametrize("what,acc,stance", SOLVES)
def test_contact_forces_inside_the_friction_pyramids(standing, wbc, what, acc, stance):
    _, x, c = standing
    name, ctrl = wbc
    z = np.zeros(3)
    sol = ctrl.solve(x, c, z, np.array(acc), z, np.array(stance, float), np.zeros(12))
    assert sol.ok, f"{name} WBC, {what}: the QP failed"
    _check_pyramids(sol.forces, stance, f"{name} WBC, {what}")


@pytest.mark.parametrize("face,acc,stance", [
    ("+x", [12.0, 0.0, 0.0], (1, 0)), ("-x", [-12.0, 0.0, 0.0], (1, 0)),
    ("+y", [0.0, 40.0, 0.0], (1, 1)), ("-y", [0.0, -40.0, 0.0], (1, 1))])
def test_pyramids_bind_when_the_push_asks_more_than_friction_gives(standing, wbc, face, acc,
                                                                   stance):
    """A CoM acceleration of more than mu g: stance corners at the pyramid's face the push
    loads, f_t = mu f_z (so the test above can see a broken row), and none beyond it."""
    _, x, c = standing
    name, ctrl = wbc
    z = np.zeros(3)
    sol = ctrl.solve(x, c, z, np.array(acc), z, np.array(stance, float), np.zeros(12))
    _check_pyramids(sol.forces, stance, f"{name} WBC, pushed {face}")
    F = sol.forces.reshape(2, 4, 3)[np.flatnonzero(stance)].reshape(-1, 3)   # stance corners
    axis, sign = (0 if face[1] == "x" else 1), (1.0 if face[0] == "+" else -1.0)
    on_face = sign * F[:, axis] / (MU * F[:, 2])
    assert on_face.max() > 0.99, (f"{name} WBC, pushed {face}: no corner at the {face} face of "
                                  f"its pyramid (f_t / mu f_z up to {on_face.max():.3f})")


def test_pushed_tick_of_the_system_keeps_the_pyramids(standing):
    """The same through the system's contact_forces port after one discrete update."""
    plant, x, c = standing
    ctrl = WholeBodyController(plant, mu=MU, params=walking_wbc_params())
    ctx = ctrl.CreateDefaultContext()
    z = np.zeros(3)
    for name, value in (("plant_state", x), ("desired_com", c), ("desired_com_vel", z),
                        ("desired_com_acc", np.array([12.0, 0.0, 0.0])), ("desired_hdot", z),
                        ("contact_schedule", np.array([1.0, 0.0])),
                        ("swing_foot_target", np.zeros(12))):
        ctrl.GetInputPort(name).FixValue(ctx, value)
    ctx.SetDiscreteState(ctrl.EvalUniquePeriodicDiscreteUpdate(ctx))
    worst = _check_pyramids(ctrl.GetOutputPort("contact_forces").Eval(ctx), (1, 0),
                            "contact_forces port, pushed on the left foot")
    assert worst > 0.99, f"the pyramids do not bind ({worst:.3f})"
