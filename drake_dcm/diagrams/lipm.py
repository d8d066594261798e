"""The closed loop on the reduced model: DcmMpcController -> LipmPlant <- PushDisturbance.

``build_lipm(scenario)`` wires the diagram and its loggers; ``run_lipm`` simulates
it to the end of the plan plus the settle time (or until a fall) and returns the
log (see :mod:`drake_dcm.results` for the keys and the verdict). ``run_lipm_verdict``
is the sweep's lean run: no loggers, and it may stop early once the robot is
captured for good (see there).
"""
from __future__ import annotations

import time

import numpy as np

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import LogVectorOutput

from ..gait import FootstepPlan, depth_inside, distance_outside
from ..height import HeightPlan
from ..scenario import Scenario
from ..systems.dcm_mpc import DcmMpcController
from ..systems.lipm_plant import LipmPlant
from ..systems.push import PushDisturbance
from ..tick import MpcTick


def build_lipm(s: Scenario, mpc_factory=None, log: bool = True):
    plan = FootstepPlan.from_scenario(s)
    height = HeightPlan.from_scenario(s, plan)
    b = DiagramBuilder()
    ctrl = b.AddNamedSystem("mpc", DcmMpcController(MpcTick(s, plan, height, mpc_factory)))
    plant = b.AddNamedSystem("lipm", LipmPlant(s, plan, height))
    push = b.AddNamedSystem("push", PushDisturbance(s.push.force, s.push.start, s.push.duration))
    b.Connect(plant.GetOutputPort("com_state"), ctrl.GetInputPort("com_state"))
    for name in ("desired_cop", "desired_hdot"):
        b.Connect(ctrl.GetOutputPort(name), plant.GetInputPort(name))
    b.Connect(ctrl.GetOutputPort("footsteps"), plant.GetInputPort("footsteps"))
    b.Connect(push.get_output_port(), plant.GetInputPort("external_force"))
    dt, period = s.sim.plant_period, s.mpc.period
    loggers = {}
    if log:
        for name in ("com_state", "cop", "cmp", "hdot", "angular_momentum", "feet", "fallen"):
            loggers[name] = LogVectorOutput(plant.GetOutputPort(name), b, dt)
        loggers["force"] = LogVectorOutput(push.get_output_port(), b, dt)
        for name in ("desired_dcm", "desired_cop", "desired_cmp", "desired_hdot", "footsteps",
                     "status"):
            loggers["mpc_" + name] = LogVectorOutput(ctrl.GetOutputPort(name), b, period)
    diagram = b.Build()
    return diagram, dict(plan=plan, height=height, controller=ctrl, plant=plant, loggers=loggers)


def run_lipm(s: Scenario, mpc_factory=None) -> dict:
    diagram, parts = build_lipm(s, mpc_factory)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant, plan = parts["plant"], parts["plan"]
    pctx = plant.GetMyContextFromRoot(ctx)

    def monitor(root):
        if plant.GetOutputPort("fallen").Eval(pctx)[0] > 0.5:
            return EventStatus.ReachedTermination(plant, "fell")
        return EventStatus.Succeeded()

    sim.set_monitor(monitor)
    sim.Initialize()
    t_end = plan.duration + s.sim.settle_time
    wall = time.perf_counter()
    sim.AdvanceTo(t_end)
    wall = time.perf_counter() - wall
    logs = {k: lg.FindLog(ctx) for k, lg in parts["loggers"].items()}
    return dict(scenario=s, plan=plan, height=parts["height"], logs=logs,
                tick=parts["controller"].tick, wall_time=wall, t_end=ctx.get_time())


# Early capture (the sweep's stopping rule, ours): once every footstep has landed, the
# DCM lying this far inside the final support polygon means the CoP alone can hold it
# (0-step capturability, Koolen 2012), so the rest of the run cannot fall. Checked
# from CAPTURE_DELAY after the last touchdown, when the touchdown transient is over.
CAPTURE_DEPTH = 0.02      # m
CAPTURE_DELAY = 0.3       # s


def run_lipm_verdict(s: Scenario, early_stop: bool = True) -> dict:
    """(recovered, fell_at, t_end, stopped_early) of one run, without loggers.

    Without ``early_stop`` it is the verdict of :func:`drake_dcm.results.summarize`:
    no fall until the end of the plan plus the settle time, and then the DCM within
    ``capture_tolerance`` of the support polygon and the CoM slower than
    ``capture_speed``. With it the run also ends, recovered, as soon as the early
    capture rule above holds (tests check both give the same verdicts)."""
    diagram, parts = build_lipm(s, log=False)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant, plan, height = parts["plant"], parts["plan"], parts["height"]
    pctx = plant.GetMyContextFromRoot(ctx)
    t_check = (plan.touchdown[-1] if plan.n_steps else 0.0) + CAPTURE_DELAY
    state = dict(captured=False, next=t_check)

    def dcm_and_polygon(t):
        com = plant.GetOutputPort("com_state").Eval(pctx)
        w = float(height.omega(t))
        x = plant._xv(pctx)
        return com[:2] + com[3:5] / w, float(np.hypot(com[3], com[4])), plant.polygon(t, x)

    def monitor(root):
        if plant.GetOutputPort("fallen").Eval(pctx)[0] > 0.5:
            return EventStatus.ReachedTermination(plant, "fell")
        t = root.get_time()
        if early_stop and t >= state["next"] - 1e-12:
            state["next"] = t + s.mpc.period
            dcm, _, poly = dcm_and_polygon(t)
            if depth_inside(poly, dcm) >= CAPTURE_DEPTH:
                state["captured"] = True
                return EventStatus.ReachedTermination(plant, "captured")
        return EventStatus.Succeeded()

    sim.set_monitor(monitor)
    sim.Initialize()
    t_end = plan.duration + s.sim.settle_time
    sim.AdvanceTo(t_end)
    t = ctx.get_time()
    fallen = plant.GetOutputPort("fallen").Eval(pctx)
    out = dict(t_end=t, stopped_early=state["captured"])
    if fallen[0] > 0.5:
        return dict(out, recovered=False, fell_at=float(fallen[1]))
    if state["captured"]:
        return dict(out, recovered=True, fell_at=None)
    dcm, speed, poly = dcm_and_polygon(t)
    ok = (t >= t_end - 1e-6 and distance_outside(poly, dcm) <= s.sim.capture_tolerance
          and speed <= s.sim.capture_speed)
    return dict(out, recovered=bool(ok), fell_at=None)
