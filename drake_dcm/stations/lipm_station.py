"""The closed loop on the reduced model: DcmMpcController -> LipmPlant <- PushDisturbance.

::

    PushDisturbance ─force─▶ LipmPlant ─com_state─▶ DcmMpcController
                               ▲   ▲                  │ desired_cop, desired_hdot,
                               │   └──────────────────┘ footsteps
                               └ (block mode: the push is a plant parameter)

``build_lipm(scenario)`` wires the diagram and its loggers; the runs are in
:mod:`drake_dcm.simulation.lipm`.
"""
from __future__ import annotations

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drake_dcm.model.gait import FootstepPlan
from drake_dcm.model.height import HeightPlan
from drake_dcm.config.scenario import Scenario
from drake_dcm.systems.dcm_mpc_controller import DcmMpcController
from drake_dcm.systems.lipm_plant import LipmPlant
from drake_dcm.systems.push_disturbance import PushDisturbance
from drake_dcm.mpc.tick import MpcTick


def build_lipm(s: Scenario, mpc_factory=None, log: bool = True, block: int = 1,
               plan: FootstepPlan | None = None, memoise: bool = False):
    """``block`` > 1: the plant in block mode (see :class:`LipmPlant`), with the push
    as its parameter and no PushDisturbance (parts["push"] is None); no loggers.
    ``plan``: the scenario's FootstepPlan, where the caller has it already.
    ``mpc_factory``, ``memoise``: see :class:`~drake_dcm.mpc.tick.MpcTick`."""
    plan = FootstepPlan.from_scenario(s) if plan is None else plan
    height = HeightPlan.from_scenario(s, plan)
    b = DiagramBuilder()
    tick = MpcTick(s, plan, height, mpc_factory, memoise=memoise)
    ctrl = b.AddNamedSystem("mpc", DcmMpcController(tick))
    timing = tick.timing_on
    plant = b.AddNamedSystem("lipm", LipmPlant(s, plan, height, block=block, timing=timing))
    b.Connect(plant.GetOutputPort("com_state"), ctrl.GetInputPort("com_state"))
    for name in ("desired_cop", "desired_hdot"):
        b.Connect(ctrl.GetOutputPort(name), plant.GetInputPort(name))
    b.Connect(ctrl.GetOutputPort("footsteps"), plant.GetInputPort("footsteps"))
    if timing:
        b.Connect(ctrl.GetOutputPort("timing"), plant.GetInputPort("timing"))
    push = None
    if block == 1:
        push = b.AddNamedSystem("push", PushDisturbance(s.push.force, s.push.start, s.push.duration))
        b.Connect(push.get_output_port(), plant.GetInputPort("external_force"))
    dt, period = s.sim.plant_period, s.mpc.period
    loggers = {}
    if log and block == 1:
        for name in ("com_state", "cop", "cmp", "hdot", "angular_momentum", "feet", "fallen"):
            loggers[name] = LogVectorOutput(plant.GetOutputPort(name), b, dt)
        loggers["force"] = LogVectorOutput(push.get_output_port(), b, dt)
        for name in ("desired_dcm", "desired_cop", "desired_cmp", "desired_hdot", "footsteps",
                     "status", "timing"):
            loggers["mpc_" + name] = LogVectorOutput(ctrl.GetOutputPort(name), b, period)
    diagram = b.Build()
    return diagram, dict(plan=plan, height=height, controller=ctrl, plant=plant, push=push,
                         loggers=loggers)

