"""The closed loop on the full humanoid: MPC -> swing feet + whole-body QP -> MultibodyPlant.

::

  plant_state ─▶ CentroidalStateEstimator ─com_state─▶ DcmMpcController
                        │ sole_positions               │ desired_dcm, desired_cmp, desired_hdot,
                        ▼                              │ desired_h, footsteps
                 SwingFootTrajectory ◀─footsteps───────┤
                        │ swing_foot_target,           ▼
                        │ contact_schedule       DcmTrackingLaw (Englsberger 2015)
                        ▼                              │ desired_com(_vel,_acc)
                 WholeBodyController ◀─────────────────┘ (+ desired_hdot, desired_h:
                        │ joint_torques                    Hdot_cmd = Hdot_des + k (H_des - H))
                        ▼
  PushDisturbance ─▶ PushToSpatialForce ─▶ MultibodyPlant (1 ms, SAP) ◀── ground

``build_humanoid(scenario, meshcat=None)`` returns (diagram, parts);
``run_humanoid(scenario, meshcat=None, html=None)`` simulates to the end of
the plan plus the settle time, stops at a fall (pelvis below
:data:`FALL_PELVIS_HEIGHT` or torso tilt above :data:`FALL_TILT_DEG`) and
returns the log (the LIPM log keys of :mod:`drake_dcm.results` plus q, v,
tau, angular_momentum (3), wbc_solve_s, ...). ``run_humanoid_verdict(scenario)``
is the lean (no probe, no loggers) ``(recovered, fell_at)`` of one run, for
``drake-dcm sweep --model humanoid``. ``run_humanoid_cli`` is the
``drake-dcm simulate --model humanoid`` back end.

Rates: plant 1 kHz (``sim.plant_period``), whole-body QP and swing-foot latch
:data:`WBC_PERIOD` (500 Hz), MPC ``mpc.period``. A limited contact surface
(``gait.contact_size``) is respected by the WBC: its contact forces act at the
corners of the patch centred under each sole, so the measured CoP stays in the
patch (reported as ``measured_cop_outside_patch_m``) and the CMP offset the
MPC plans beyond it must come from the upper body (centroidal Hdot). The
posture reference follows the CoM height plan (deep knee bend in paper_fig2).

Humanoid-specific values that the scenario does not carry are module constants:
:data:`GROUND_FRICTION` (mu 0.8), :data:`HUMANOID_MAX_COM_HEIGHT` (the model's
legs are 0.88 m from hip to sole: a standing CoM above 0.82 m needs straight
knees, so a scenario asking for more is run at this height; the summary says so).
Only the 8 sole-corner spheres of the model have collision geometry, so no other
body can touch the ground: a fall is detected from the pelvis height and tilt.
"""
from __future__ import annotations

import copy
import dataclasses
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import (AddMultibodyPlantSceneGraph, ContactModel,
                                     DiscreteContactApproximation,
                                     ExternallyAppliedSpatialForce)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem, ValueProducer
from pydrake.systems.primitives import LogVectorOutput

from .. import robot
from ..gait import FootstepPlan, convex_hull, depth_inside, distance_outside, foot_corners
from ..height import HeightPlan
from ..scenario import Scenario
from ..systems.dcm_mpc import DcmMpcController
from ..systems.push import PushDisturbance
from ..systems.whole_body_controller import (WbcParams,
                                             dcm_tracking_com_acc)
from ..tick import MpcTick

GROUND_FRICTION = 0.8           # the scenario has no friction field: mu of the ground
WBC_FRICTION = 0.7              # friction pyramid mu used inside the QP (margin)
HUMANOID_MAX_COM_HEIGHT = 0.80  # CoM height used when the scenario asks for more
# The early-capture rule of the LIPM sweep (diagrams/lipm.py), checked from this long after
# the last touchdown: the multibody touchdown transient (impact, weight transfer) lasts
# longer than the reduced model's, and the humanoid sweep was validated with 0.3 s.
HUMANOID_CAPTURE_DELAY = 0.3    # s
FALL_PELVIS_HEIGHT = 0.45       # m
FALL_TILT_DEG = 45.0            # torso (or pelvis) tilt from vertical
DCM_GAIN = 3.0                  # k of r_cmp = cmp_des + k (xi - xi_des)
SWING_APEX = 0.06               # m
CAPTURE_TOLERANCE = 0.03        # m, final DCM distance to the support polygon
CAPTURE_SPEED = 0.10            # m/s, final CoM speed
LOG_PERIOD = 0.002              # s, plant-side loggers
WBC_PERIOD = 0.002              # s, whole-body QP (500 Hz; the plant steps at 1 kHz)


@dataclasses.dataclass
class HumanoidOptions:
    """Tuning of the humanoid loop (defaults are what the reports use)."""
    dcm_gain: float = DCM_GAIN
    swing_apex: float = SWING_APEX
    touchdown_depth: float = 0.005
    ground_mu: float = GROUND_FRICTION
    wbc: WbcParams | None = None    # None: humanoid_wbc_params()
    log_period: float = LOG_PERIOD
    use_hdot: bool = True           # feed the MPC's Hdot to the WBC (else 0)
    use_desired_h: bool = True      # the WBC tracks the MPC's planned H (x, y):
                                    # Hdot_cmd = Hdot_des + k (H_des - H); else it
                                    # damps H towards 0 (H_des = 0)
    retarget_until: float = 0.8     # swing phase after which the swing end point is frozen
    pin_landed_feet: bool = True    # the MPC's landed footholds = measured landing
    wbc_period: float = WBC_PERIOD  # s, whole-body QP update period
    lean: bool = False              # no probe, no loggers (verdict-only runs)
    respect_contact_size: bool = True  # WBC contact points at the corners of
                                       # gait.contact_size (limited contact surface)


def humanoid_wbc_params() -> WbcParams:
    """The WBC weights/gains tuned for walking (differences from WbcParams defaults)."""
    # w_hdot: at WbcParams' 1e-3 the QP realised the CoM acceleration through whatever
    # momentum rate was cheapest: on paper_fig2's 10 x 8 cm contact patches the CoP
    # lagged the weight transfer, the upper body took up to 17 N.m.s the MPC did not plan,
    # the MPC's problem became infeasible and the unpushed walk fell at 3.6 s. 1 tracks
    # the planned Hdot (measured: no fallback with or without the push; 0.1 still fell,
    # 10 lost the 400 N pushes on paper_comparison). With the earlier symmetric swing
    # bump, w_hdot 3 with k_ang_momentum 3 tolerated more LCM latency on fig2 but lost
    # paper_comparison pushes; compare tunings with tools/robustness_score.py.
    # swing_knee_min: after fig2's push the trailing knee left double support straight
    # (0.001 rad over LCM, 0.04 in process) and stayed at its stop through the swing; the
    # foot dipped to 5 mm and the CoM at the next touchdown was 2.2 cm from the in-process
    # run. 0.15 / 0.2 / 0.3 rad all gave 0.7 cm and the robustness score stays 21 of 21.
    return WbcParams(stance_damping=20.0, kp_swing=1600.0, kd_swing=80.0, polish=False,
                     w_com=1e4, w_torso=5.0, w_hdot=1.0, swing_knee_min=0.2,
                     eps=1e-4, check_termination=10, scaling=0)


def humanoid_scenario(s: Scenario) -> tuple[Scenario, list[str]]:
    """A copy of ``s`` the humanoid can run, and notes on what was changed."""
    s = copy.deepcopy(s)
    notes = []
    if s.height.com_height > HUMANOID_MAX_COM_HEIGHT + 1e-9:
        notes.append(f"height.com_height {s.height.com_height} m is not reachable with bent "
                     f"knees by the humanoid model; run at {HUMANOID_MAX_COM_HEIGHT} m")
        s.height.com_height = HUMANOID_MAX_COM_HEIGHT
    return s, notes


class PushToSpatialForce(LeafSystem):
    """Input ``force`` (3, world) -> output ``spatial_forces`` (abstract list of one
    ExternallyAppliedSpatialForce on ``body`` at its centre of mass).

    The plant evaluates the output every step and the force is piecewise constant
    (zero, then the push): the list is built once per distinct force value."""

    def __init__(self, plant, body):
        super().__init__()
        self._body = body
        self._p_BoBcm = body.default_com()
        self._made = {}
        self.DeclareVectorInputPort("force", 3)
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc)

    def _forces(self, force: np.ndarray) -> list:
        key = force.tobytes()
        made = self._made.get(key)
        if made is None:
            if len(self._made) > 16:
                self._made.clear()
            f = ExternallyAppliedSpatialForce()
            f.body_index = self._body.index()
            f.p_BoBq_B = self._p_BoBcm
            f.F_Bq_W = SpatialForce(np.zeros(3), force.copy())
            made = self._made[key] = [f]
        return made

    def _calc(self, context, output):
        output.set_value(self._forces(self.get_input_port(0).Eval(context)))


class DcmTrackingLaw(LeafSystem):
    """Englsberger 2015 DCM tracking on the MPC's DCM and CMP, plus the height plan.

    Inputs ``com_state`` (6), ``desired_dcm`` (3), ``desired_cmp`` (2).
    Outputs ``desired_com`` (3), ``desired_com_vel`` (3), ``desired_com_acc`` (3),
    ``cmp_command`` (3): x, y follow the measured CoM (the DCM law is the only
    horizontal feedback, through the acceleration), z follows the height plan
    (the WBC's CoM PD acts on z only). The MPC's desired DCM (for the end of
    its tick) is propagated back to the current time with the DCM dynamics
    ``xi_des(t) = cmp + (xi_{k+1} - cmp) exp(-omega (t_{k+1} - t))``.
    """

    def __init__(self, height: HeightPlan, mpc_period: float, k_dcm: float = DCM_GAIN):
        super().__init__()
        self.h, self.T, self.k = height, float(mpc_period), float(k_dcm)
        self._cs = self.DeclareVectorInputPort("com_state", 6)
        self._dcm = self.DeclareVectorInputPort("desired_dcm", 3)
        self._cmp = self.DeclareVectorInputPort("desired_cmp", 2)
        # the four outputs come from one evaluation (time and the three inputs)
        self._entry = self.DeclareCacheEntry(
            "dcm tracking law", ValueProducer(allocate=lambda: AbstractValue.Make(()),
                                              calc=self._calc_law))
        for name, i in (("desired_com", 0), ("desired_com_vel", 1), ("desired_com_acc", 2),
                        ("cmp_command", 3)):
            self.DeclareVectorOutputPort(
                name, 3, lambda c, o, i=i: o.SetFromVector(self._entry.Eval(c)[i]),
                prerequisites_of_calc={self._entry.ticket()})

    def law(self, context):
        """(desired_com, desired_com_vel, desired_com_acc, cmp_command) at ``context``."""
        return self._entry.Eval(context)

    def _calc_law(self, context, value):
        value.set_value(self._law(context.get_time(), np.asarray(self._cs.Eval(context)),
                                  np.asarray(self._cmp.Eval(context)),
                                  np.asarray(self._dcm.Eval(context))))

    def _law(self, t, x, cmp, xi1):
        c, cd = x[:3], x[3:]
        h = self.h
        w = float(h.omega(t))
        lam2 = float(h.stiffness(t))
        t_next = (np.floor(t / self.T + 1e-6) + 1.0) * self.T
        xi = xi1.copy()
        xi[:2] = cmp + (xi1[:2] - cmp) * np.exp(-w * (t_next - t))
        _, cmp_cmd = dcm_tracking_com_acc(c, cd, w, xi, cmp, self.k)
        acc = np.zeros(3)
        acc[:2] = lam2 * (c[:2] - cmp_cmd[:2])
        acc[2] = float(h.zdd(t))
        com_des = np.array([c[0], c[1], float(h.z(t))])
        vel_des = np.array([cd[0], cd[1], float(h.zd(t))])
        out = (com_des, vel_des, acc, cmp_cmd)
        if not np.isfinite(np.concatenate(out)).all():
            z = np.zeros(3)
            return (np.nan_to_num(com_des), z, z, z)
        return out


class HumanoidMpcController(DcmMpcController):
    """DcmMpcController with the landed footholds pinned to where the feet landed.

    Extra input ``feet_measured`` (6: left, right sole centres). At the first MPC
    tick at or after each footstep's touchdown the tick's foothold of that step
    (the MPC's fixed foothold from then on) is set to the measured sole position,
    so the CoP plan uses the real foot. ``landed`` keeps (t, planned, measured).
    """

    def __init__(self, tick: MpcTick):
        super().__init__(tick)
        self._feet = self.DeclareVectorInputPort("feet_measured", 6)
        self.landed: dict[int, tuple] = {}
        self.commanded: dict[int, np.ndarray] = {}
        self.cop_clamps = 0

    def _update(self, context, discrete_state):
        t = context.get_time()
        plan = self.tick.plan
        feet = np.asarray(self._feet.Eval(context)).reshape(2, 3)
        for j in range(plan.n_steps):
            if j in self.landed or t < plan.touchdown[j] - 1e-9:
                if t < plan.touchdown[j] - 1e-9:
                    self.commanded[j] = self.tick.footholds[2 + j].copy()
                continue
            side = 0 if plan.sides[2 + j] == "left" else 1
            if np.all(np.isfinite(feet[side])):
                self.landed[j] = (t, self.commanded.get(j, self.tick.footholds[2 + j]).copy(),
                                  feet[side, :2].copy())
                self.tick.set_landed_footstep(j, feet[side, :2])
        self._clamp_cop_memory(t)
        super()._update(context, discrete_state)

    def _clamp_cop_memory(self, t, margin: float = 1e-3):
        """Keep the MPC's own CoP state inside the support box of this tick and the
        next one. Pinning a landed foot to its measured position moves the support
        box by the landing error (~1 cm), and a CoP state left outside it makes the
        MPC infeasible from then on (its memory is then propagated from the stale
        plan, which stays outside)."""
        tick = self.tick
        if tick.memory is None:
            return
        plan = tick.plan
        t1 = t + float(tick.builder.Tk[0])
        lo0, hi0 = plan.support_box(t, tick.footholds)
        lo1, hi1 = plan.support_box(t1, tick.footholds)
        lo, hi = np.maximum(lo0, lo1) + margin, np.minimum(hi0, hi1) - margin
        bad = lo > hi
        lo[bad], hi[bad] = lo1[bad] + margin, hi1[bad] - margin
        mem = tick.memory
        before = mem[:, 1].copy()
        mem[:, 1] = np.clip(mem[:, 1], lo, hi)
        if np.any(np.abs(mem[:, 1] - before) > 1e-9):
            self.cop_clamps += 1


class HdotTo3(LeafSystem):
    """(Hdot_x, Hdot_y) -> gain * (Hdot_x, Hdot_y, 0).

    ``name`` names the ports (input ``name`` (2), output ``name + "3"`` (3)): the
    default converts the MPC's ``desired_hdot``; ``HdotTo3(name="desired_h")``
    converts its planned momentum (H_x, H_y) the same way."""

    def __init__(self, gain: float = 1.0, name: str = "desired_hdot"):
        super().__init__()
        self.g = gain
        u = self.DeclareVectorInputPort(name, 2)
        self.DeclareVectorOutputPort(
            name + "3", 3, lambda c, o: o.SetFromVector(
                self.g * np.append(u.Eval(c), 0.0)), prerequisites_of_calc={u.ticket()})


class HumanoidProbe(LeafSystem):
    """Measured quantities for the log, from the plant state and contact results.

    Inputs ``plant_state``, ``contact_results`` (abstract), ``push_force`` (3).
    Output ``probe`` (:data:`PROBE_SIZE`): com (3), com_vel (3), centroidal L (3),
    cop (2), cmp (2), hdot (3: contact + push wrench about the CoM = dL/dt),
    left sole (3), right sole (3), left/right in contact (2), total normal
    force (1), pelvis z (1), torso tilt (1), pelvis tilt (1) [rad], the WBC's
    commanded Hdot (3: its QP corner forces ``qp_contact_forces`` about the CoM).
    """

    def __init__(self, plant, qp_corners=None):
        super().__init__()
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._feet = robot.foot_frames(plant)
        self._foot_bodies = [plant.GetBodyByName(n).index() for n in robot.FOOT_BODIES]
        self._pelvis = plant.GetBodyByName(robot.PELVIS_BODY)
        self._torso = plant.GetBodyByName(robot.TORSO_BODY)
        self._world = plant.world_body().index()
        nx = plant.num_positions() + plant.num_velocities()
        self._x = self.DeclareVectorInputPort("plant_state", nx)
        self._cr = self.DeclareAbstractInputPort("contact_results",
                                                 AbstractValue.Make(plant_contact_results()))
        self._push = self.DeclareVectorInputPort("push_force", 3)
        self._fqp = self.DeclareVectorInputPort("qp_contact_forces", 24)
        self._corners = robot.sole_corners() if qp_corners is None else np.asarray(qp_corners)
        self.DeclareVectorOutputPort("probe", PROBE_SIZE, self._calc)

    def _calc(self, context, output):
        p, ctx = self._plant, self._ctx
        p.SetPositionsAndVelocities(ctx, self._x.Eval(context))
        c = p.CalcCenterOfMassPositionInWorld(ctx)
        cd = p.CalcCenterOfMassTranslationalVelocityInWorld(ctx)
        L = p.CalcSpatialMomentumInWorldAboutPoint(ctx, c).rotational()
        cr = self._cr.Eval(context)
        n = cr.num_point_pair_contacts()
        fs = np.zeros((n, 3))
        pts = np.zeros((n, 3))
        bodies = np.zeros(n, dtype=int)
        for i in range(n):
            info = cr.point_pair_contact_info(i)
            f = info.contact_force()
            if info.bodyB_index() == self._world:
                fs[i], bodies[i] = -f, int(info.bodyA_index())
            else:
                fs[i], bodies[i] = f, int(info.bodyB_index())
            pts[i] = info.contact_point()
        F = fs.sum(axis=0)
        M = _cross(pts - c, fs).sum(axis=0)
        mz = (fs[:, 2:3] * pts[:, :2]).sum(axis=0)
        fz_foot = np.array([fs[bodies == int(b), 2].sum() for b in self._foot_bodies])
        fpush = np.asarray(self._push.Eval(context))
        ptorso = self._torso.EvalPoseInWorld(ctx).multiply(self._torso.default_com())
        M += _cross(ptorso - c, fpush)
        if F[2] > 1.0:
            cop = mz / F[2]
            cmp = c[:2] - F[:2] / F[2] * c[2]
        else:
            cop = cmp = c[:2].copy()
        soles = [f.CalcPoseInWorld(ctx).translation() for f in self._feet]
        Rp = self._pelvis.EvalPoseInWorld(ctx).rotation().matrix()
        Rt = self._torso.EvalPoseInWorld(ctx).rotation().matrix()
        tilt = lambda R: float(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))  # noqa: E731
        out = np.concatenate([c, cd, L, cop, cmp, M, soles[0], soles[1],
                              (fz_foot > 5.0).astype(float), [F[2]],
                              [self._pelvis.EvalPoseInWorld(ctx).translation()[2]],
                              [tilt(Rt)], [tilt(Rp)]])
        # the WBC's commanded centroidal Hdot (its QP corner forces about the CoM)
        fq = np.asarray(self._fqp.Eval(context)).reshape(2, 4, 3)
        hq = np.zeros(3)
        for i, fr in enumerate(self._feet):
            pts = p.CalcPointsPositions(ctx, fr, self._corners, p.world_frame()).T
            hq += _cross(pts - c, fq[i]).sum(axis=0)
        output.SetFromVector(np.concatenate([out, hq]))


PROBE_SIZE = 31


def _cross(a, b):
    """Row-wise cross product (np.cross is slow for small arrays)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def plant_contact_results():
    from pydrake.multibody.plant import ContactResults
    return ContactResults()


def add_humanoid_plant(b, s: Scenario, opt: HumanoidOptions):
    """The simulated robot: the humanoid on a ground, discrete (the scenario's plant
    period) with SAP point contact. Returns (plant, scene_graph), finalized."""
    plant, scene_graph = AddMultibodyPlantSceneGraph(b, s.sim.plant_period)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    plant.set_contact_model(ContactModel.kPoint)
    robot.add_humanoid(plant)
    robot.add_ground(plant, mu=opt.ground_mu)
    plant.Finalize()
    plant.set_name("plant")
    return plant, scene_graph


def build_humanoid(s: Scenario, meshcat=None, options: HumanoidOptions | None = None,
                   mpc_factory=None):
    """Wire the humanoid closed loop. Returns (diagram, parts)."""
    opt = options or HumanoidOptions()
    s, notes = humanoid_scenario(s)
    plan = FootstepPlan.from_scenario(s)
    height = HeightPlan.from_scenario(s, plan)
    b = DiagramBuilder()
    plant, scene_graph = add_humanoid_plant(b, s, opt)

    # The controller subdiagram: the same one build_hardware puts behind LCM.
    from .controller import add_walking_controller
    ctl, cparts = add_walking_controller(b, s, plant, plan, height, opt, mpc_factory)
    wbc = cparts["wbc"]
    push = b.AddNamedSystem("push", PushDisturbance(s.push.force, s.push.start, s.push.duration))
    p2f = b.AddNamedSystem("push_wrench", PushToSpatialForce(plant, plant.GetBodyByName(robot.TORSO_BODY)))
    probe = None if opt.lean else b.AddNamedSystem(
        "probe", HumanoidProbe(plant, wbc.contact_points()))

    state = plant.get_state_output_port()
    b.Connect(state, ctl.GetInputPort("plant_state"))
    b.Connect(ctl.GetOutputPort("joint_torques"), plant.get_actuation_input_port())
    b.Connect(push.get_output_port(), p2f.get_input_port())
    b.Connect(p2f.get_output_port(), plant.get_applied_spatial_force_input_port())
    if probe is not None:
        b.Connect(state, probe.GetInputPort("plant_state"))
        b.Connect(plant.get_contact_results_output_port(), probe.GetInputPort("contact_results"))
        b.Connect(push.get_output_port(), probe.GetInputPort("push_force"))
        b.Connect(ctl.GetOutputPort("contact_forces"), probe.GetInputPort("qp_contact_forces"))

    visualizer = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
        visualizer = MeshcatVisualizer.AddToBuilder(b, scene_graph, meshcat,
                                                    MeshcatVisualizerParams(publish_period=1 / 32))

    loggers = {} if opt.lean else _add_loggers(b, opt, s, state, probe, ctl, push)
    diagram = b.Build()
    return diagram, dict(scenario=s, notes=notes, plan=plan, height=height, plant=plant,
                         scene_graph=scene_graph, estimator=cparts["estimator"],
                         controller=cparts["controller"], tick=cparts["tick"],
                         swing=cparts["swing"], law=cparts["law"], wbc=wbc,
                         controller_diagram=ctl, push=push, probe=probe,
                         loggers=loggers, visualizer=visualizer, options=opt)


def _add_loggers(b, opt, s, state, probe, ctl, push) -> dict:
    """Loggers on the plant side and on the controller subdiagram's exported ports."""
    lp, period = opt.log_period, s.mpc.period
    loggers = {
        "probe": LogVectorOutput(probe.get_output_port(), b, lp),
        "state": LogVectorOutput(state, b, lp),
        "tau": LogVectorOutput(ctl.GetOutputPort("joint_torques"), b, lp),
        "wbc_status": LogVectorOutput(ctl.GetOutputPort("wbc_status"), b, opt.wbc_period),
        "force": LogVectorOutput(push.get_output_port(), b, lp),
        "cmp_command": LogVectorOutput(ctl.GetOutputPort("cmp_command"), b, lp),
        "schedule": LogVectorOutput(ctl.GetOutputPort("contact_schedule"), b, lp),
        "swing_target": LogVectorOutput(ctl.GetOutputPort("swing_foot_target"), b, lp),
    }
    for name in ("desired_dcm", "desired_cop", "desired_cmp", "desired_hdot", "desired_h",
                 "footsteps"):
        loggers["mpc_" + name] = LogVectorOutput(ctl.GetOutputPort(name), b, period)
    loggers["mpc_status"] = LogVectorOutput(ctl.GetOutputPort("mpc_status"), b, period)
    return loggers


def _fallen(plant, pctx, pelvis, torso) -> bool:
    z = pelvis.EvalPoseInWorld(pctx).translation()[2]
    cos_lim = np.cos(np.radians(FALL_TILT_DEG))
    tilt = min(pelvis.EvalPoseInWorld(pctx).rotation().matrix()[2, 2],
               torso.EvalPoseInWorld(pctx).rotation().matrix()[2, 2])
    return bool(z < FALL_PELVIS_HEIGHT or tilt < cos_lim or not np.isfinite(z))


def run_humanoid(s: Scenario, meshcat=None, html: str | None = None,
                 options: HumanoidOptions | None = None, t_end: float | None = None,
                 mpc_factory=None) -> dict:
    """Simulate the humanoid loop; returns the log dict (see the module docstring)."""
    diagram, parts = build_humanoid(s, meshcat, options, mpc_factory)
    ctx, fell_at, wall, t_stop = _simulate(diagram, parts, t_end, html, meshcat)
    logs = {k: lg.FindLog(ctx) for k, lg in parts["loggers"].items()}
    return make_humanoid_log(parts, logs, wall, ctx.get_time(), fell_at, t_stop)


def probe_log(plan, height, plant, L) -> dict:
    """The plant-side log keys shared by the in-process and the LCM robot-sim runs,
    decoded from the probe, state, torque and push loggers."""
    pr = L["probe"].data().T
    t = L["probe"].sample_times()
    omega = np.asarray(height.omega(t), dtype=float) + 0.0 * t
    com, com_vel = pr[:, 0:3], pr[:, 3:6]
    lf, rf = pr[:, 16:19].copy(), pr[:, 19:22].copy()
    lf[pr[:, 22] < 0.5] = np.nan
    rf[pr[:, 23] < 0.5] = np.nan
    planned = np.zeros((plan.n_steps, 3))
    planned[:, :2] = plan.nominal[2:]
    planned[:, 2] = height.ground
    x = L["state"].data().T
    nq = plant.num_positions()
    return dict(
        t=t, com=com, com_vel=com_vel, dcm=com + com_vel / omega[:, None],
        cop=pr[:, 9:11], cmp=pr[:, 11:13], hdot_measured=pr[:, 13:16],
        angular_momentum=pr[:, 6:9], force=L["force"].data().T, omega=omega,
        left_foot=lf, right_foot=rf, left_sole=pr[:, 16:19], right_sole=pr[:, 19:22],
        foot_half_size=plan.foot_half.copy(), footsteps_planned=planned,
        q=x[:, :nq], v=x[:, nq:], tau=L["tau"].data().T,
        pelvis_z=pr[:, 25], torso_tilt=pr[:, 26], pelvis_tilt=pr[:, 27], normal_force=pr[:, 24])


def make_humanoid_log(parts, L, wall, t_end, fell_at, t_stop) -> dict:
    plan, height, plant = parts["plan"], parts["height"], parts["plant"]
    pr = L["probe"].data().T
    st = L["mpc_status"].data().T
    wst = L["wbc_status"].data().T
    final = (L["mpc_footsteps"].data().T[-1].reshape(-1, 3) if plan.n_steps
             else np.zeros((0, 3)))
    ok = wst[:, 0] > 0.5
    return dict(
        **probe_log(plan, height, plant, L),
        hdot=pr[:, 28:30], hdot3=pr[:, 28:31], swing_foot_target=L["swing_target"].data().T,
        footsteps_final=final,
        mass=np.array(plant.CalcTotalMass(plant.CreateDefaultContext())),
        mpc_t=L["mpc_status"].sample_times(), mpc_solve_s=st[:, 1], mpc_status=st[:, 0],
        mpc_iterations=st[:, 2],
        mpc_desired_dcm=L["mpc_desired_dcm"].data().T, mpc_desired_cop=L["mpc_desired_cop"].data().T,
        mpc_desired_cmp=L["mpc_desired_cmp"].data().T, mpc_desired_hdot=L["mpc_desired_hdot"].data().T,
        mpc_desired_h=L["mpc_desired_h"].data().T,
        mpc_footsteps=L["mpc_footsteps"].data().T,
        wbc_t=L["wbc_status"].sample_times(), wbc_solve_s=wst[:, 1], wbc_ok=ok.astype(float),
        wbc_failures=np.array(wst[-1, 2] if len(wst) else 0.0),
        cmp_command=L["cmp_command"].data().T, contact_schedule=L["schedule"].data().T,
        fell=np.array(fell_at is not None), fell_at=np.array(np.nan if fell_at is None else fell_at),
        wall_time=np.array(wall), t_end=np.array(t_end), t_stop=np.array(t_stop),
        plan_end=np.array(plan.duration), realtime_factor=np.array(t_end / max(wall, 1e-9)),
        cpu_time=np.array(parts.get("cpu_time", np.nan)),
        wbc_cpu_s=np.array(parts["wbc"].cpu_times, dtype=float),
        retarget_until=np.array(parts["options"].retarget_until),
    )


def soles_polygon(plan, left_sole, right_sole) -> np.ndarray:
    """The support polygon of both soles (foot_half of the plan), counter-clockwise."""
    return convex_hull(np.concatenate([foot_corners(np.asarray(f)[:2], plan.foot_half)
                                       for f in (left_sole, right_sole)]))


def captured(plan, left_sole, right_sole, dcm, com_vel) -> tuple[bool, float, float]:
    """The end-of-run verdict: (captured, DCM distance outside the two feet's support
    polygon (foot_half of the plan), horizontal CoM speed)."""
    dcm_out = float(distance_outside(soles_polygon(plan, left_sole, right_sole),
                                     np.asarray(dcm)[:2]))
    speed = float(np.linalg.norm(np.asarray(com_vel)[:2]))
    return bool(dcm_out <= CAPTURE_TOLERANCE and speed <= CAPTURE_SPEED), dcm_out, speed


def _measured_capture(parts, pctx, t):
    """(DCM, CoM velocity, [left sole, right sole] positions) measured on the plant at t."""
    plant = parts["plant"]
    c = plant.CalcCenterOfMassPositionInWorld(pctx)
    cd = plant.CalcCenterOfMassTranslationalVelocityInWorld(pctx)
    w = float(parts["height"].omega(t))
    soles = [f.CalcPoseInWorld(pctx).translation() for f in robot.foot_frames(plant)]
    return c + cd / w, cd, soles


def _simulate(diagram, parts, t_end=None, html=None, meshcat=None, early_capture=False):
    """Initialize, run to the end of the plan plus the settle time (or ``t_end``),
    stopping at a fall, or (``early_capture``) once captured in the final stance by the
    rule of :func:`drake_dcm.diagrams.lipm.run_lipm_verdict`, on the measured DCM and
    soles. Returns (context, fell_at, wall time, t_stop); parts["captured_at"]."""
    s_run, plant, plan = parts["scenario"], parts["plant"], parts["plan"]
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    robot.standing_posture(plant, pctx, com_height=s_run.height.com_height)
    pelvis = plant.GetBodyByName(robot.PELVIS_BODY)
    torso = plant.GetBodyByName(robot.TORSO_BODY)
    fell_at = [None]
    from .lipm import CAPTURE_DEPTH
    check = dict(next=(plan.touchdown[-1] if plan.n_steps else 0.0) + HUMANOID_CAPTURE_DELAY)
    parts["captured_at"] = None
    period = s_run.mpc.period

    def monitor(root):
        if _fallen(plant, pctx, pelvis, torso):
            fell_at[0] = root.get_time()
            return EventStatus.ReachedTermination(diagram, "fell")
        t = root.get_time()
        if early_capture and t >= check["next"] - 1e-12:
            check["next"] = t + period
            dcm, _, soles = _measured_capture(parts, pctx, t)
            if depth_inside(soles_polygon(plan, *soles), dcm) >= CAPTURE_DEPTH:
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
    wall = time.perf_counter() - wall
    parts["cpu_time"] = time.process_time() - cpu
    if vis is not None and html:
        vis.StopRecording()
        vis.PublishRecording()
        with open(html, "w") as f:
            f.write(meshcat.StaticHtml())
    return ctx, fell_at[0], wall, t_stop


def run_humanoid_verdict(s: Scenario, options: HumanoidOptions | None = None,
                         early_stop: bool = False) -> tuple[bool, float | None]:
    """(recovered, fell_at) of one humanoid run, lean (no Meshcat, no loggers):
    the ``drake-dcm sweep --model humanoid`` back end. Recovered = did not fall,
    reached the end of the plan plus the settle time, and ends captured
    (:func:`captured`); with ``early_stop``, or captured in the final stance before
    (see :func:`_simulate`)."""
    opt = dataclasses.replace(options or HumanoidOptions(), lean=True)
    diagram, parts = build_humanoid(s, None, opt)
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
    ok, _, _ = captured(parts["plan"], soles[0], soles[1], dcm, cd)
    return ok, None


def touchdown_errors(log: dict, plan, commit: float | None = None) -> np.ndarray:
    """Per footstep: horizontal distance between the measured sole centre in the middle
    of the following double support and the MPC's footstep at its last tick before
    the touchdown (``commit`` None) or before ``liftoff + commit * ssp`` (the swing
    end point is frozen at that phase); NaN if not reached."""
    t = log["t"]
    out = np.full(plan.n_steps, np.nan)
    mt = log["mpc_t"]
    for j in range(plan.n_steps):
        tq = plan.touchdown[j] + 0.5 * plan.middle_dsp
        if tq > t[-1]:
            continue
        i = min(int(np.searchsorted(t, tq)), len(t) - 1)
        side = plan.sides[2 + j]
        sole = (log["left_sole"] if side == "left" else log["right_sole"])[i]
        t_ref = plan.touchdown[j] if commit is None else plan.liftoff[j] + commit * plan.ssp
        k = max(int(np.searchsorted(mt, t_ref - 1e-9)) - 1, 0)
        target = log["mpc_footsteps"][k].reshape(-1, 3)[j]
        out[j] = float(np.linalg.norm(sole[:2] - target[:2]))
    return out


def _stats_ms(x) -> dict:
    ms = 1e3 * np.asarray(x, dtype=float)
    ms = ms if len(ms) else np.zeros(1)
    return {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)),
            "max": float(np.max(ms))}


def measured_cop_outside(log: dict, plan) -> np.ndarray:
    """Per log sample with a foot on the ground: distance of the measured CoP outside
    the hull of the contact patches (``plan.foot_half``: gait.contact_size, or the
    sole) centred under the feet in contact."""
    out = []
    for cop, lf, rf in zip(log["cop"], log["left_foot"], log["right_foot"]):
        feet = [f for f in (lf, rf) if np.all(np.isfinite(f))]
        if not feet:
            continue
        corners = np.concatenate([foot_corners(f[:2], plan.foot_half) for f in feet])
        out.append(distance_outside(convex_hull(corners), cop))
    return np.asarray(out)


def h_tracking_error(log: dict) -> dict | None:
    """|L_xy - H_des| over the run [N m s]: the measured centroidal angular momentum
    (x, y) against the MPC's planned ``desired_h`` (held between MPC ticks); None
    without the MPC's desired_h in the log."""
    if "mpc_desired_h" not in log or not len(log["mpc_desired_h"]):
        return None
    mt, hd = np.asarray(log["mpc_t"]), np.asarray(log["mpc_desired_h"])
    k = np.clip(np.searchsorted(mt, np.asarray(log["t"]), side="right") - 1, 0, len(mt) - 1)
    e = np.linalg.norm(np.asarray(log["angular_momentum"])[:, :2] - hd[k], axis=1)
    return {"rms": float(np.sqrt(np.mean(e ** 2))), "max": float(np.max(e)),
            "peak_desired": float(np.max(np.linalg.norm(hd, axis=1)))}


def humanoid_summary(log: dict, plan, s: Scenario, notes=()) -> dict:
    from ..results import summarize
    sm = summarize(log, plan, s)
    fell = bool(log["fell"])
    recovered = False
    dcm_out = speed = None
    if not fell and float(log["t_end"]) >= float(log["t_stop"]) - 1e-6:
        recovered, dcm_out, speed = captured(plan, log["left_sole"][-1], log["right_sole"][-1],
                                             log["dcm"][-1], log["com_vel"][-1])
    cop_out = measured_cop_outside(log, plan)
    ms = 1e3 * np.asarray(log["wbc_solve_s"])[np.asarray(log["wbc_ok"]) > 0.5]
    ms = ms if len(ms) else np.zeros(1)
    td = touchdown_errors(log, plan, commit=float(log.get("retarget_until", 1.0)))
    td_last = touchdown_errors(log, plan)
    sm.update({
        "model": "humanoid", "recovered": bool(recovered),
        "fell_at": float(log["fell_at"]) if fell else None,
        "final_dcm_outside_m": dcm_out, "final_com_speed_mps": speed,
        "com_height_m": s.height.com_height,
        "peak_centroidal_angular_momentum": float(np.max(np.linalg.norm(
            log["angular_momentum"], axis=1))),
        "realtime_factor": float(log["realtime_factor"]),
        # on process CPU time (insensitive to other processes sharing the cores)
        "realtime_factor_cpu": float(log["t_end"]) / max(float(log.get("cpu_time", np.nan)), 1e-9),
        # the same with the MPC's solve time taken out (the MPC is tuned elsewhere)
        "realtime_factor_without_mpc_solve": float(log["t_end"]) / max(
            float(log["wall_time"]) - float(np.sum(log["mpc_solve_s"])), 1e-9),
        "wbc_solve_ms": {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)),
                         "max": float(np.max(ms))},
        "wbc_solve_cpu_ms": _stats_ms(log.get("wbc_cpu_s", np.zeros(1))),
        "wbc_failures": int(log["wbc_failures"]),
        "touchdown_error_m": [None if not np.isfinite(e) else round(float(e), 4) for e in td],
        "touchdown_error_vs_last_mpc_step_m": [None if not np.isfinite(e) else round(float(e), 4)
                                               for e in td_last],
        "contact_patch_half_m": [float(v) for v in plan.foot_half],
        "measured_cop_outside_patch_m": {"max": float(np.max(cop_out)) if len(cop_out) else 0.0,
                                         "p95": float(np.percentile(cop_out, 95)) if len(cop_out) else 0.0},
        "peak_hdot_measured_Nm": float(np.max(np.linalg.norm(log["hdot_measured"][:, :2], axis=1))),
        "angular_momentum_tracking_error_Nms": h_tracking_error(log),
        "notes": list(notes),
    })
    return sm


def run_humanoid_cli(s: Scenario, args) -> int:
    from ..results import dumps, human_summary, save_log
    meshcat = None
    if getattr(args, "meshcat", False) or getattr(args, "html", None):
        from pydrake.geometry import StartMeshcat
        meshcat = StartMeshcat()
    log = run_humanoid(s, meshcat=meshcat, html=getattr(args, "html", None))
    s_run, notes = humanoid_scenario(s)
    plan = FootstepPlan.from_scenario(s_run)
    sm = humanoid_summary(log, plan, s_run, notes)
    if args.log:
        save_log(args.log, log)
    if args.plot:
        from ..plots import plot_run
        plot_run(log, plan, args.plot, title=f"{s.name} [humanoid, {s.mpc.mode}] push {s.push.force} N")
    if args.json:
        print(dumps(sm))
    else:
        print(human_summary(sm))
        w = sm["wbc_solve_ms"]
        print(f"  humanoid: real-time factor {sm['realtime_factor']:.2f} (on CPU time "
              f"{sm['realtime_factor_cpu']:.2f}; {sm['realtime_factor_without_mpc_solve']:.2f} "
              f"without the MPC solves), WBC solve median "
              f"{w['median']:.2f} ms, p95 {w['p95']:.2f} ms, max {w['max']:.2f} ms, "
              f"failures {sm['wbc_failures']}; peak centroidal L "
              f"{sm['peak_centroidal_angular_momentum']:.1f} N.m.s; touchdown errors "
              f"{sm['touchdown_error_m']} m")
        wc = sm["wbc_solve_cpu_ms"]
        print(f"  WBC solve on thread CPU time: median {wc['median']:.2f} ms, p95 {wc['p95']:.2f} ms")
        co = sm["measured_cop_outside_patch_m"]
        print(f"  measured CoP outside the contact patches (half {sm['contact_patch_half_m']} m): "
              f"max {1e3 * co['max']:.1f} mm, p95 {1e3 * co['p95']:.1f} mm")
        for n in notes:
            print("  note: " + n)
    return 0
