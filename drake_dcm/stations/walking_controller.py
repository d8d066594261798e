"""The walking controller subdiagram, identical for simulation and hardware.

::

  plant_state ─▶ CentroidalStateEstimator ─com_state─▶ DcmMpcController (pin_landed_feet)
                        │ sole_positions                │ desired_dcm, desired_cmp,
                        ▼                               │ desired_hdot, desired_h, footsteps
                 SwingFootTrajectory ◀─footsteps────────┤
                        │                               ▼
                        │                        DcmTrackingLaw ─▶ desired_com(_vel,_acc)
                        ▼                               │
                 WholeBodyController ◀──────────────────┘ (+ MatrixGain (x, y) -> (x, y, 0) for desired_hdot
                        │                                  and for desired_h)
                        ▼ joint_torques

The WBC's angular-momentum task tracks the MPC's plan: ``Hdot_cmd = desired_hdot +
k_ang_momentum (desired_h - L)`` with ``desired_hdot``, ``desired_h`` the MPC's
(x, y) and 0 in z (so L_z is damped towards 0). ``humanoid.use_desired_h``
False feeds ``desired_h = 0`` (pure damping of L), ``use_hdot`` False ``desired_hdot = 0``.

In the modes with step timing (``timing`` in ``mpc.mode``) the swing trajectory follows
the MPC's ``timing`` (its phases, so the WBC's contact schedule too); the estimator's
contact state is measured, not scheduled, and follows by itself.

:func:`add_walking_controller` adds one ``Diagram`` named ``controller`` to a builder
(the HardwareStation pattern: the same subdiagram is fed by the MultibodyPlant in
:mod:`drake_dcm.stations.humanoid_station` and by the LCM interface in
:mod:`drake_dcm.stations.hardware_station`).

Ports of the subdiagram
  input   ``plant_state``          (nq + nv) the robot's [q, v], plant order.
  outputs ``joint_torques``        (nu) WBC efforts, actuator order.
          ``contact_forces``       (24) WBC corner forces (world).
          ``wbc_status``           (5) the WholeBodyController's ``status``:
                                   [solve_ok, solve_time_s, failures, solve_cpu_time_s,
                                   iterations].
          ``desired_joint_state`` (2 nu) the WBC's [q_des, v_des] for a robot-side joint
                                   servo (``humanoid.servo``).
          ``desired_dcm`` (3), ``desired_com`` (3), ``desired_cop`` (2),
          ``desired_cmp`` (2), ``desired_hdot`` (2), ``desired_h`` (2),
          ``footsteps`` (3 n_steps),
          ``mpc_status`` (6), ``mpc_timing`` (2 n_steps: [liftoff, touchdown]):
                                   the MPC's outputs.
          ``cmp_command`` (3), ``contact_schedule`` (2), ``swing_foot_target`` (12),
          ``com_state`` (6), ``sole_positions`` (6).
"""
from __future__ import annotations

import copy

from pydrake.systems.framework import DiagramBuilder
import numpy as np
from pydrake.systems.primitives import MatrixGain, PassThrough

from drake_dcm.systems.centroidal_estimator import CentroidalStateEstimator
from drake_dcm.systems.dcm_tracking_law import DcmTrackingLaw
from drake_dcm.systems.dcm_mpc_controller import DcmMpcController
from drake_dcm.systems.swing_foot_trajectory import SwingFootTrajectory
from drake_dcm.systems.whole_body_controller import WholeBodyController
from drake_dcm.mpc.tick import MpcTick
from drake_dcm.model.swing_reach import SwingLimits
from drake_dcm.robots import load_robot

#: exported outputs: name -> (system key, port name)
_OUTPUTS = (
    ("joint_torques", "wbc", "joint_torques"),
    ("contact_forces", "wbc", "contact_forces"),
    ("wbc_status", "wbc", "status"),
    ("desired_joint_state", "wbc", "desired_joint_state"),
    ("desired_dcm", "mpc", "desired_dcm"),
    ("desired_com", "mpc", "desired_com"),
    ("desired_cop", "mpc", "desired_cop"),
    ("desired_cmp", "mpc", "desired_cmp"),
    ("desired_hdot", "mpc", "desired_hdot"),
    ("desired_h", "mpc", "desired_h"),
    ("footsteps", "mpc", "footsteps"),
    ("mpc_status", "mpc", "status"),
    ("mpc_timing", "mpc", "timing"),
    ("cmp_command", "law", "cmp_command"),
    ("contact_schedule", "swing", "contact_schedule"),
    ("swing_foot_target", "swing", "swing_foot_target"),
    ("com_state", "estimator", "com_state"),
    ("sole_positions", "estimator", "sole_positions"),
)


def _xy_to_xyz(gain: float) -> np.ndarray:
    return gain * np.eye(3, 2)


def add_walking_controller(builder, scenario, plant, plan, height, mpc_factory=None,
                           name: str = "controller"):
    """Add the controller subdiagram to ``builder``; returns (controller, parts).

    ``scenario`` must already be the humanoid-adjusted one
    (:func:`~drake_dcm.config.humanoid.humanoid_scenario`), ``plan`` /
    ``height`` its FootstepPlan and HeightPlan; ``plant`` a finalized MultibodyPlant
    of the robot (``humanoid.robot``) used for kinematics and dynamics only (it may or
    may not be in ``builder``); its settings are ``scenario.humanoid``.
    ``parts`` holds the inner systems (estimator, controller (the MPC), tick, swing,
    law, hdot3, h3, wbc).
    """
    s = scenario
    opt = s.humanoid
    robot = load_robot(opt.robot)
    b = DiagramBuilder()
    x_in = b.AddNamedSystem("plant_state", PassThrough(plant.num_positions()
                                                       + plant.num_velocities()))
    est = b.AddNamedSystem("estimator", CentroidalStateEstimator(
        plant, contact_height_threshold=opt.sensing.contact_height, robot=robot))
    tick = MpcTick(s, plan, height, mpc_factory)
    mpc = b.AddNamedSystem("mpc", DcmMpcController(tick, pin_landed_feet=opt.pin_landed_feet))
    swing = b.AddNamedSystem("swing_foot", SwingFootTrajectory(
        plan, ground=s.height.ground, apex=opt.swing.apex, period=opt.wbc_period,
        touchdown_depth=opt.swing.touchdown_depth, retarget_until=opt.swing.retarget_until,
        clearance=opt.swing.edge_clearance, limits=SwingLimits.from_scenario(s),
        timing=tick.timing_on))
    law = b.AddNamedSystem("dcm_tracking", DcmTrackingLaw(height, s.mpc.period, opt.dcm_gain))
    # (x, y) -> (x, y, 0): the MPC plans the horizontal momentum, the WBC damps L_z to 0
    hd3 = b.AddNamedSystem("hdot3", MatrixGain(_xy_to_xyz(1.0 if opt.use_hdot else 0.0)))
    h3 = b.AddNamedSystem("h3", MatrixGain(_xy_to_xyz(1.0 if opt.use_desired_h else 0.0)))
    wp = copy.deepcopy(opt.wbc)
    wp.nominal_com_height = s.height.com_height
    wp.period = opt.wbc_period
    if opt.respect_contact_size and min(s.gait.contact_size) > 0:
        wp.contact_half_size = [float(h) for h in plan.foot_half]
    wbc = b.AddNamedSystem("wbc", WholeBodyController(plant, mu=opt.wbc_friction, params=wp,
                                                      robot=robot, terrain=plan.uneven))

    state = x_in.get_output_port()
    b.Connect(state, est.GetInputPort("plant_state"))
    b.Connect(state, wbc.GetInputPort("plant_state"))
    b.Connect(est.GetOutputPort("com_state"), mpc.GetInputPort("com_state"))
    b.Connect(est.GetOutputPort("com_state"), law.GetInputPort("com_state"))
    b.Connect(est.GetOutputPort("sole_positions"), swing.GetInputPort("feet_measured"))
    if opt.pin_landed_feet:
        b.Connect(est.GetOutputPort("sole_positions"), mpc.GetInputPort("feet_measured"))
    b.Connect(mpc.GetOutputPort("footsteps"), swing.GetInputPort("footsteps"))
    if tick.timing_on:
        b.Connect(mpc.GetOutputPort("timing"), swing.GetInputPort("timing"))
    b.Connect(mpc.GetOutputPort("desired_dcm"), law.GetInputPort("desired_dcm"))
    b.Connect(mpc.GetOutputPort("desired_cmp"), law.GetInputPort("desired_cmp"))
    b.Connect(mpc.GetOutputPort("desired_hdot"), hd3.get_input_port())
    b.Connect(mpc.GetOutputPort("desired_h"), h3.get_input_port())
    for n in ("desired_com", "desired_com_vel", "desired_com_acc"):
        b.Connect(law.GetOutputPort(n), wbc.GetInputPort(n))
    b.Connect(hd3.get_output_port(), wbc.GetInputPort("desired_hdot"))
    b.Connect(h3.get_output_port(), wbc.GetInputPort("desired_h"))
    b.Connect(swing.GetOutputPort("swing_foot_target"), wbc.GetInputPort("swing_foot_target"))
    b.Connect(swing.GetOutputPort("contact_schedule"), wbc.GetInputPort("contact_schedule"))
    if plan.clipped:     # feet partly on their surfaces: the WBC's forces on those parts
        b.Connect(swing.GetOutputPort("contact_patches"), wbc.GetInputPort("contact_patches"))

    systems = dict(estimator=est, mpc=mpc, swing=swing, law=law, hdot3=hd3, h3=h3, wbc=wbc)
    b.ExportInput(x_in.get_input_port(), "plant_state")
    for out, key, port in _OUTPUTS:
        b.ExportOutput(systems[key].GetOutputPort(port), out)
    diagram = b.Build()
    diagram.set_name(name)
    controller = builder.AddSystem(diagram)
    parts = dict(estimator=est, controller=mpc, tick=tick, swing=swing, law=law, hdot3=hd3,
                 h3=h3, wbc=wbc)
    return controller, parts
