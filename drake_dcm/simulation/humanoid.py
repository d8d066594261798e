"""Humanoid runs: simulate the closed loop to its end or its fall, and the sweep's lean run.

The run-time checks live here, not in the diagram: the fall monitor (base-body height and
torso / base tilt, ``humanoid.verdict``) and the sweep's early capture (the DCM
``sim.capture_depth`` inside the feet, checked every MPC tick from
``humanoid.verdict.capture_delay`` after the last touchdown, on the timeline the swing
trajectory walks: the MPC's in the modes with step timing). The end-of-run verdict is
:func:`drake_dcm.evaluation.humanoid_metrics.captured` (``humanoid.verdict``).
"""
from __future__ import annotations

import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from drake_dcm.config.scenario import Scenario
from drake_dcm.evaluation import verdict as rules
from drake_dcm.stations.humanoid_station import build_humanoid
from drake_dcm.evaluation.humanoid_log import make_humanoid_log
from drake_dcm.evaluation.humanoid_metrics import captured, soles_polygon


def _fallen(plant, pctx, pelvis, torso, verdict, ground: float = 0.0) -> bool:
    """``verdict``: :class:`~drake_dcm.config.humanoid.HumanoidVerdict`; ``ground``: the
    support's height, which the pelvis height is measured from (uneven terrain)."""
    z = pelvis.EvalPoseInWorld(pctx).translation()[2] - ground
    cos_lim = np.cos(np.radians(verdict.fall_tilt_deg))
    tilt = min(pelvis.EvalPoseInWorld(pctx).rotation().matrix()[2, 2],
               torso.EvalPoseInWorld(pctx).rotation().matrix()[2, 2])
    return bool(z < verdict.fall_pelvis_height or tilt < cos_lim or not np.isfinite(z))


def run_humanoid(s: Scenario, meshcat=None, html: str | None = None, t_end: float | None = None,
                 mpc_factory=None) -> dict:
    """Simulate the humanoid loop; returns the log dict (see the module docstring)."""
    diagram, parts = build_humanoid(s, meshcat, mpc_factory)
    ctx, fell_at, wall, t_stop = _simulate(diagram, parts, t_end, html, meshcat)
    logs = {k: lg.FindLog(ctx) for k, lg in parts["loggers"].items()}
    return make_humanoid_log(parts, logs, wall, ctx.get_time(), fell_at, t_stop)


def _walked_plan(parts, root):
    """The plan on the timeline the swing trajectory walks (the plan in the fixed-timing
    modes)."""
    swing = parts["swing"]
    return swing.plan_of(swing.GetMyContextFromRoot(root))


def _last_touchdown(parts, root) -> float:
    plan = _walked_plan(parts, root)
    return float(plan.touchdown[-1]) if plan.n_steps else 0.0


def _measured_capture(parts, pctx, t):
    """(DCM, CoM velocity, [left sole, right sole] positions) measured on the plant at t."""
    plant = parts["plant"]
    c = plant.CalcCenterOfMassPositionInWorld(pctx)
    cd = plant.CalcCenterOfMassTranslationalVelocityInWorld(pctx)
    w = float(parts["height"].omega(t))
    soles = [f.CalcPoseInWorld(pctx).translation() for f in parts["robot"].sole_frames(plant)]
    return c + cd / w, cd, soles


def _simulate(diagram, parts, t_end=None, html=None, meshcat=None, early_capture=False):
    """Initialize, run to the end of the plan plus the settle time (or ``t_end``),
    stopping at a fall, or (``early_capture``) once captured in the final stance by the
    rule of :func:`drake_dcm.simulation.lipm.run_lipm_verdict`, on the measured DCM and
    soles. Returns (context, fell_at, wall time, t_stop); parts["captured_at"]."""
    s_run, plant, plan = parts["scenario"], parts["plant"], parts["plan"]
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    robot = parts["robot"]
    robot.standing_posture(plant, pctx, com_height=s_run.height.com_height,
                           feet_x=s_run.gait.left_foot[0], feet_z=float(plan.heights[0]))
    uneven = plan.uneven
    pelvis = robot.base_body(plant)
    torso = robot.torso_body(plant)
    fell_at = [None]
    verdict = s_run.humanoid.verdict
    check = dict(next=(plan.touchdown[-1] if plan.n_steps else 0.0) + verdict.capture_delay)
    parts["captured_at"] = None
    period = s_run.mpc.period

    def monitor(root):
        ground = _walked_plan(parts, root).support_height(root.get_time()) if uneven else 0.0
        if _fallen(plant, pctx, pelvis, torso, verdict, ground):
            fell_at[0] = root.get_time()
            return EventStatus.ReachedTermination(diagram, "fell")
        t = root.get_time()
        if early_capture and t >= check["next"] - 1e-12:
            due = _last_touchdown(parts, root) + verdict.capture_delay
            if t < due - 1e-12:         # the last touchdown moved later
                check["next"] = due
                return EventStatus.Succeeded()
            check["next"] = t + period
            dcm, _, soles = _measured_capture(parts, pctx, t)
            if rules.early_capture(soles_polygon(plan, *soles), dcm, s_run.sim.capture_depth):
                parts["captured_at"] = t
                return EventStatus.ReachedTermination(diagram, "captured")
        return EventStatus.Succeeded()

    sim.set_monitor(monitor)
    vis = parts["visualizer"]
    if vis is not None and html:
        vis.StartRecording()
    sim.Initialize()
    t_stop = plan.duration + s_run.sim.settle_time if t_end is None else t_end
    wall, cpu = time.perf_counter(), time.process_time()
    sim.AdvanceTo(t_stop)
    if t_end is None and ctx.get_time() >= t_stop - 1e-9:
        # a timeline walked later than the plan's: its end plus the settle time
        t_walked = _walked_plan(parts, ctx).duration + s_run.sim.settle_time
        if t_walked > t_stop + 1e-9:
            t_stop = t_walked
            sim.AdvanceTo(t_stop)
    wall = time.perf_counter() - wall
    parts["cpu_time"] = time.process_time() - cpu
    if vis is not None and html:
        vis.StopRecording()
        vis.PublishRecording()
        with open(html, "w") as f:
            f.write(meshcat.StaticHtml())
    return ctx, fell_at[0], wall, t_stop


def run_humanoid_verdict(s: Scenario, early_stop: bool = False) -> tuple[bool, float | None]:
    """(recovered, fell_at) of one humanoid run, lean (no Meshcat, no loggers):
    the ``drake-dcm sweep --model humanoid`` back end. Recovered = did not fall,
    reached the end of the plan plus the settle time, and ends captured
    (:func:`captured`); with ``early_stop``, or captured in the final stance before
    (see :func:`_simulate`)."""
    diagram, parts = build_humanoid(s, None, lean=True)
    ctx, fell_at, _, t_stop = _simulate(diagram, parts, early_capture=early_stop)
    if fell_at is not None:
        return False, float(fell_at)
    if parts["captured_at"] is not None:
        return True, None
    if ctx.get_time() < t_stop - 1e-6:
        return False, None
    plant = parts["plant"]
    pctx = plant.GetMyContextFromRoot(ctx)
    dcm, cd, soles = _measured_capture(parts, pctx, ctx.get_time())
    ok, _, _ = captured(parts["plan"], soles[0], soles[1], dcm, cd, parts["scenario"].humanoid.verdict)
    return ok, None
