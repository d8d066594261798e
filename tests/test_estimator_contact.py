"""The estimator's kinematic contact: a foot is in contact when its lowest sole corner is
near the ground, so a foot rolled onto its heel, its toe or one corner still is."""
import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant

from drake_dcm.robots import load_robot
from drake_dcm.systems.centroidal_estimator import CentroidalStateEstimator

robot = load_robot()     # the shipped humanoid

THRESHOLD = 0.005      # m, humanoid.sensing.contact_height's default


@pytest.fixture(scope="module")
def humanoid():
    plant = MultibodyPlant(1e-3)
    robot.add_to(plant)
    plant.Finalize()
    return plant, CentroidalStateEstimator(plant, contact_height_threshold=THRESHOLD)


def _corner_heights(plant, ctx, foot: int) -> np.ndarray:
    frame = robot.sole_frames(plant)[foot]
    return plant.CalcPointsPositions(ctx, frame, robot.contact_points(), plant.world_frame())[2]


def _tilted(plant, pitch, roll, lowest):
    """The standing robot with its left ankle turned by (pitch, roll) and the whole robot
    shifted up or down so that the left sole's lowest corner is at height ``lowest``."""
    ctx = plant.CreateDefaultContext()
    robot.standing_posture(plant, ctx, com_height=0.80)
    for name, angle in (("l_ankle_pitch", pitch), ("l_ankle_roll", roll)):
        j = plant.GetJointByName(name)
        j.set_angle(ctx, j.get_angle(ctx) + angle)
    pelvis = robot.base_body(plant)
    X = plant.GetFreeBodyPose(ctx, pelvis)
    dz = lowest - _corner_heights(plant, ctx, 0).min()
    plant.SetFreeBodyPose(ctx, pelvis, RigidTransform(X.rotation(), X.translation() + [0, 0, dz]))
    return ctx


def _contact(est, plant, ctx):
    c = est.CreateDefaultContext()
    est.get_input_port(0).FixValue(c, plant.GetPositionsAndVelocities(ctx))
    return est.GetOutputPort("contact_state").Eval(c)


@pytest.mark.parametrize("pitch,roll,corners_down", [
    (0.25, 0.0, 2),       # on the heel or on the toe (one edge down, the other up)
    (-0.25, 0.0, 2),
    (0.2, 0.15, 1),       # on one corner
    (-0.2, -0.15, 1),
])
def test_foot_on_one_edge_or_corner_is_in_contact(humanoid, pitch, roll, corners_down):
    plant, est = humanoid
    ctx = _tilted(plant, pitch, roll, lowest=0.001)
    z = _corner_heights(plant, ctx, 0)
    assert np.sum(z < THRESHOLD) == corners_down and z.max() > 0.02, z   # the pose meant
    right = _corner_heights(plant, ctx, 1)
    assert right.min() > THRESHOLD                # the flat right foot is lifted off
    contact = _contact(est, plant, ctx)
    assert contact[0] == 1.0, (
        f"left foot tilted (pitch {pitch}, roll {roll} rad) with its lowest corner 1 mm "
        f"above the ground and its highest {z.max() * 1e3:.0f} mm: not in contact")
    assert contact[1] == 0.0, f"right foot {right.min() * 1e3:.0f} mm up: in contact"


@pytest.mark.parametrize("pitch,roll", [(0.25, 0.0), (0.2, 0.15)])
def test_tilted_foot_above_the_threshold_is_not_in_contact(humanoid, pitch, roll):
    plant, est = humanoid
    ctx = _tilted(plant, pitch, roll, lowest=2 * THRESHOLD)
    assert _contact(est, plant, ctx)[0] == 0.0, \
        f"left foot whose lowest corner is {2 * THRESHOLD * 1e3:.0f} mm up: in contact"
