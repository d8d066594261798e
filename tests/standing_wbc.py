"""The standing humanoid on the ground with a whole-body controller wired to it: the
closed loop the WBC tests feed with their own commands."""
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, DiscreteContactApproximation

from drake_dcm.robots import add_ground
from drake_dcm.systems.whole_body_controller import WholeBodyController


def standing_wbc(builder, robot, params=None):
    """(plant, wbc, CoM of the standing posture) added to ``builder``: ``robot`` on the
    ground (friction 1), the WBC (friction 0.7, ``params``) reading the plant's state and
    driving its actuation; the WBC's command inputs are left to the caller."""
    plant, sg = AddMultibodyPlantSceneGraph(builder, 1e-3)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    robot.add_to(plant)
    add_ground(plant, mu=1.0, scene_graph=sg)
    plant.Finalize()
    ctx0 = plant.CreateDefaultContext()
    robot.standing_posture(plant, ctx0)
    com = plant.CalcCenterOfMassPositionInWorld(ctx0)
    wbc = builder.AddSystem(WholeBodyController(plant, mu=0.7, params=params))
    builder.Connect(plant.get_state_output_port(), wbc.GetInputPort("plant_state"))
    builder.Connect(wbc.GetOutputPort("joint_torques"), plant.get_actuation_input_port())
    return plant, wbc, com
