"""WholeBodyController: static QP, fallback, closed-loop standing, one-leg balance,
tracking of the planned angular momentum (desired_h), the controller subdiagram's wiring,
its state in the Context (a cloned Context branches exactly) and its status port."""
import time

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_dcm.robots import load_robot
from drake_dcm.config.wbc import WbcParams, walking_wbc_params
from drake_dcm.systems.whole_body_controller import STATUS_SIZE, WholeBodyController
from standing_wbc import standing_wbc

robot = load_robot()     # the shipped humanoid

G = 9.81


@pytest.fixture(scope="module")
def standing():
    plant = MultibodyPlant(1e-3)
    robot.add_to(plant)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    robot.standing_posture(plant, ctx)
    wbc = WholeBodyController(plant, mu=0.7)
    return plant, ctx, wbc


def _fix_inputs(wbc, context, x, com, sched=(1.0, 1.0), swing=None, h=None):
    z = np.zeros(3)
    wbc.GetInputPort("plant_state").FixValue(context, x)
    wbc.GetInputPort("desired_com").FixValue(context, com)
    wbc.GetInputPort("desired_com_vel").FixValue(context, z)
    wbc.GetInputPort("desired_com_acc").FixValue(context, z)
    wbc.GetInputPort("desired_hdot").FixValue(context, z)
    if h is not None:       # else left unconnected: zero
        wbc.GetInputPort("desired_h").FixValue(context, np.asarray(h, dtype=float))
    wbc.GetInputPort("contact_schedule").FixValue(context, np.array(sched))
    wbc.GetInputPort("swing_foot_target").FixValue(
        context, np.zeros(12) if swing is None else swing)


def _tick(wbc, context):
    context.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(context))
    return (wbc.GetOutputPort("joint_torques").Eval(context),
            wbc.GetOutputPort("contact_forces").Eval(context),
            wbc.GetOutputPort("status").Eval(context))


def test_ports(standing):
    _, _, wbc = standing
    for name in ("plant_state", "desired_com", "desired_com_vel", "desired_com_acc",
                 "desired_hdot", "desired_h", "contact_schedule", "swing_foot_target"):
        assert wbc.HasInputPort(name)
    assert wbc.GetInputPort("desired_h").size() == 3
    assert wbc.GetOutputPort("joint_torques").size() == robot.num_joints
    assert wbc.GetOutputPort("status").size() == STATUS_SIZE == 5
    assert wbc.GetOutputPort("contact_forces").size() == 24


def test_static_equilibrium(standing):
    plant, ctx, wbc = standing
    x = plant.GetPositionsAndVelocities(ctx)
    c = plant.CalcCenterOfMassPositionInWorld(ctx)
    context = wbc.CreateDefaultContext()
    _fix_inputs(wbc, context, x, c)
    tau, f, status = _tick(wbc, context)
    assert status[0] == 1.0 and status[2] == 0.0
    m = plant.CalcTotalMass(ctx)
    F = f.reshape(8, 3)
    total = F.sum(axis=0)
    assert abs(total[2] - m * G) < 0.01 * m * G
    assert np.linalg.norm(total[:2]) < 1e-3 * m * G
    assert np.all(F[:, 2] > 0.0)
    # symmetric stance: each foot carries half the weight
    np.testing.assert_allclose(F[:4, 2].sum(), F[4:, 2].sum(), rtol=0.02)
    # independent check of static equilibrium: C - tau_g - B tau - sum J^T f = 0
    sol = wbc.solve(x, c, np.zeros(3), np.zeros(3), np.zeros(3), [1, 1], np.zeros(12))
    assert np.max(np.abs(sol.vdot)) < 1e-2
    pc = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(pc, x)
    M = plant.CalcMassMatrix(pc)
    Cv = plant.CalcBiasTerm(pc)
    tau_g = plant.CalcGravityGeneralizedForces(pc)
    B = plant.MakeActuationMatrix()
    JtF = np.zeros(plant.num_velocities())
    for i, frame in enumerate(robot.sole_frames(plant)):
        J = plant.CalcJacobianTranslationalVelocity(
            pc, JacobianWrtVariable.kV, frame, robot.contact_points(),
            plant.world_frame(), plant.world_frame())
        JtF += J.T @ f[12 * i:12 * i + 12]
    residual = M @ sol.vdot + Cv - tau_g - B @ tau - JtF
    assert np.max(np.abs(residual)) < 1e-3 * m * G, residual
    # with vdot = 0 the torques are the gravity-compensating ones for these forces
    tau_static = B.T @ (Cv - tau_g - JtF)
    np.testing.assert_allclose(tau, tau_static, atol=0.5)
    # left/right symmetric torques (same sign convention on both legs for pitch)
    for j in ("hip_pitch", "knee", "ankle_pitch"):
        a = tau[robot.joint_names.index("l_" + j)]
        b = tau[robot.joint_names.index("r_" + j)]
        assert abs(a - b) < 0.5
    knee = tau[robot.joint_names.index("l_knee")]
    assert -80.0 < knee < -10.0   # extensor torque holds the bent knee


def test_nan_fallback(standing):
    plant, ctx, wbc = standing
    x = plant.GetPositionsAndVelocities(ctx)
    context = wbc.CreateDefaultContext()
    _fix_inputs(wbc, context, x, np.array([np.nan, 0.0, 0.8]))
    tau, f, status = _tick(wbc, context)
    assert status[0] == 0.0 and status[2] == 1.0
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(f))
    tau_g = plant.CalcGravityGeneralizedForces(ctx)
    limits = np.array([plant.get_joint_actuator(i).effort_limit()
                       for i in plant.GetJointActuatorIndices()])
    expected = np.clip(-plant.MakeActuationMatrix().T @ tau_g, -limits, limits)
    np.testing.assert_allclose(tau, expected, atol=1e-9)
    # a second failure is counted, and a NaN state yields zero torques
    xbad = x.copy()
    xbad[10] = np.nan
    _fix_inputs(wbc, context, xbad, np.array([0.0, 0.0, 0.8]))
    tau, f, status = _tick(wbc, context)
    assert status[0] == 0.0 and status[2] == 2.0
    np.testing.assert_array_equal(tau, 0.0)
    # recovers when inputs are good again
    _fix_inputs(wbc, context, x, plant.CalcCenterOfMassPositionInWorld(ctx))
    tau, f, status = _tick(wbc, context)
    assert status[0] == 1.0 and status[2] == 2.0


def _closed_loop(com_offset, params=None):
    builder = DiagramBuilder()
    plant, wbc, c0 = standing_wbc(builder, robot, params)
    sources = {}
    for name, val in (("desired_com", c0 + com_offset), ("desired_com_vel", np.zeros(3)),
                      ("desired_com_acc", np.zeros(3)), ("desired_hdot", np.zeros(3)),
                      ("contact_schedule", np.ones(2)), ("swing_foot_target", np.zeros(12))):
        sources[name] = builder.AddSystem(ConstantVectorSource(val))
        builder.Connect(sources[name].get_output_port(), wbc.GetInputPort(name))
    diagram = builder.Build()
    sim = Simulator(diagram)
    pctx = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    robot.standing_posture(plant, pctx)
    return sim, plant, wbc, pctx, c0, sources


def _set_source(sim, source, value):
    ctx = source.GetMyMutableContextFromRoot(sim.get_mutable_context())
    source.get_mutable_source_value(ctx).SetFromVector(value)


def _feet_flat(plant, pctx, tol=3e-3):
    for frame in robot.sole_frames(plant):
        p = plant.CalcPointsPositions(pctx, frame, robot.contact_points(), plant.world_frame())
        if not np.all(np.abs(p[2]) < tol):
            return False
    return True


def test_closed_loop_standing_com_shift():
    sim, plant, wbc, pctx, c0, _ = _closed_loop(np.array([0.02, 0.0, 0.0]))
    pelvis = plant.GetBodyByName(robot.base_body_name)
    z0 = pelvis.EvalPoseInWorld(pctx).translation()[2]
    t0 = time.perf_counter()
    sim.AdvanceTo(2.0)
    wall = time.perf_counter() - t0
    c = plant.CalcCenterOfMassPositionInWorld(pctx)
    status = wbc.GetOutputPort("status").Eval(wbc.GetMyContextFromRoot(sim.get_context()))
    print(f"\nstanding 2 s: real-time factor {2.0 / wall:.2f}, last WBC solve "
          f"{1e3 * status[1]:.2f} ms ({status[4]:.0f} iterations), CoM shift {c - c0}")
    assert status[2] == 0.0
    assert abs(c[0] - (c0[0] + 0.02)) < 0.01
    assert abs(c[1] - c0[1]) < 0.005 and abs(c[2] - c0[2]) < 0.02
    assert abs(pelvis.EvalPoseInWorld(pctx).translation()[2] - z0) < 0.03
    assert _feet_flat(plant, pctx)


def test_single_leg_balance():
    """Shift the CoM over the right foot (1.5 s), then lift the left foot 5 cm (1 s)."""
    sim, plant, wbc, pctx, c0, src = _closed_loop(np.array([0.0, -0.10, 0.0]))
    sim.AdvanceTo(1.5)
    lf, rf = robot.sole_frames(plant)
    p_l0 = lf.CalcPoseInWorld(pctx).translation().copy()
    target = np.zeros(12)
    target[:3] = p_l0 + [0.0, 0.0, 0.05]
    _set_source(sim, src["swing_foot_target"], target)
    _set_source(sim, src["contact_schedule"], np.array([0.0, 1.0]))
    sim.AdvanceTo(2.5)
    status = wbc.GetOutputPort("status").Eval(wbc.GetMyContextFromRoot(sim.get_context()))
    assert status[2] == 0.0
    p_l = lf.CalcPoseInWorld(pctx).translation()
    X_r = rf.CalcPoseInWorld(pctx)
    c = plant.CalcCenterOfMassPositionInWorld(pctx)
    assert abs(p_l[2] - 0.05) < 0.01, p_l
    assert np.linalg.norm(p_l[:2] - p_l0[:2]) < 0.01
    assert abs(X_r.translation()[2]) < 3e-3 and X_r.rotation().matrix()[2, 2] > 0.999
    assert abs(c[1] - X_r.translation()[1]) < 0.02   # CoM over the stance foot
    assert abs(c[2] - c0[2]) < 0.03


def test_contact_patch_keeps_cop_inside(standing):
    """With a limited contact patch the QP forces act at the patch corners: asking for a
    CMP 8 cm behind the CoM (outside the 5 cm patch) saturates the CoP at the patch's
    rear edge; the sole corners outside the patch carry no force in the QP."""
    plant, ctx, _ = standing
    half = (0.05, 0.04)
    wbc = WholeBodyController(plant, mu=0.7, params=WbcParams(contact_half_size=half,
                                                              w_com=1000.0))
    np.testing.assert_allclose(wbc.contact_points()[:2, 0], half)
    x = plant.GetPositionsAndVelocities(ctx)
    c = plant.CalcCenterOfMassPositionInWorld(ctx)
    m = plant.CalcTotalMass(ctx)
    acc = np.array([0.08 * G / c[2], 0.0, 0.0])
    hdot = np.array([0.0, -(0.08 - half[0]) * m * G, 0.0])   # consistent with the CMP
    sol = wbc.solve(x, c, np.zeros(3), acc, hdot, [1, 1], np.zeros(12))
    assert sol.ok
    F = sol.forces.reshape(8, 3)
    pts = np.concatenate([plant.CalcPointsPositions(ctx, fr, wbc.contact_points(),
                                                    plant.world_frame()).T
                          for fr in robot.sole_frames(plant)])
    assert np.all(np.abs(pts[:, 0]) <= half[0] + 1e-6)
    cop_x = float(F[:, 2] @ pts[:, 0] / F[:, 2].sum())
    assert -half[0] - 1e-3 <= cop_x < -0.045          # at the patch's rear edge
    assert F.sum(axis=0)[0] / m > 0.4 * acc[0]         # a good part of the acceleration


def test_posture_reference_follows_height(standing):
    plant, ctx, wbc = standing
    knee = robot.joint_names.index("l_knee")
    q80 = wbc.posture_reference(0.80)
    np.testing.assert_allclose(q80, wbc.q_nominal, atol=1e-6)
    q65 = wbc.posture_reference(0.65)
    pc = plant.CreateDefaultContext()
    ref = robot.standing_posture(plant, pc, com_height=0.65)
    assert abs(q65[knee] - ref[knee]) < 5e-3
    assert q65[knee] > q80[knee] + 0.3         # a deeper knee bend


def _momentum_rate(plant, wbc, x, forces):
    """Rate of centroidal angular momentum of the QP's corner forces (about the CoM)."""
    pc = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(pc, x)
    c = plant.CalcCenterOfMassPositionInWorld(pc)
    F = np.asarray(forces).reshape(2, 4, 3)
    out = np.zeros(3)
    for i, frame in enumerate(robot.sole_frames(plant)):
        pts = plant.CalcPointsPositions(pc, frame, wbc.contact_points(), plant.world_frame()).T
        out += np.cross(pts - c, F[i]).sum(axis=0)
    return out


def test_desired_h_drives_momentum_rate(standing):
    """Hdot_cmd = desired_hdot + k (desired_h - L): at rest (L = 0) a planned momentum
    along +x / +y / -y makes the QP's contact wrench turn the robot that way, by about
    k * desired_h (the momentum-rate task is weighted up here so that it dominates);
    an unconnected desired_h port is zero (pure damping)."""
    plant, ctx, _ = standing
    P = WbcParams(w_hdot=1.0)
    wbc = WholeBodyController(plant, mu=0.7, params=P)
    x = plant.GetPositionsAndVelocities(ctx)
    c = plant.CalcCenterOfMassPositionInWorld(ctx)
    context = wbc.CreateDefaultContext()
    _fix_inputs(wbc, context, x, c)                     # desired_h unconnected
    _, f, status = _tick(wbc, context)
    assert status[0] == 1.0
    hd_free = _momentum_rate(plant, wbc, x, f)
    _fix_inputs(wbc, context, x, c, h=np.zeros(3))
    _, f, _ = _tick(wbc, context)
    hd0 = _momentum_rate(plant, wbc, x, f)
    np.testing.assert_allclose(hd0, hd_free, atol=1e-6)
    assert np.linalg.norm(hd0) < 0.1
    H = 5.0
    for axis, sign in ((0, 1.0), (1, 1.0), (1, -1.0)):
        h = np.zeros(3)
        h[axis] = sign * H
        _fix_inputs(wbc, context, x, c, h=h)
        _, f, status = _tick(wbc, context)
        assert status[0] == 1.0
        hd = _momentum_rate(plant, wbc, x, f) - hd0
        cmd = P.k_ang_momentum * sign * H
        assert sign * hd[axis] > 0.5 * abs(cmd), (axis, sign, hd)   # the right way
        assert sign * hd[axis] < 1.2 * abs(cmd), (axis, sign, hd)
        other = [k for k in range(3) if k != axis]
        assert np.all(np.abs(hd[other]) < 0.2 * abs(cmd)), (axis, sign, hd)


def test_desired_h_equal_to_measured_momentum_stops_the_damping(standing):
    """With momentum in the state (arms and torso pitching: L_y > 0), desired_h = 0
    damps it (commanded Hdot_y = -k L_y) and desired_h = L cancels that damping:
    the commanded momentum rate rises by about k L_y."""
    plant, ctx, _ = standing
    P = WbcParams(w_hdot=1.0)
    wbc = WholeBodyController(plant, mu=0.7, params=P)
    pc = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(pc, plant.GetPositionsAndVelocities(ctx))
    v = np.zeros(plant.num_velocities())
    for name, rate in (("l_shoulder_pitch", 1.0), ("r_shoulder_pitch", 1.0),
                       ("torso_pitch", 0.3)):
        v[plant.GetJointByName(name).velocity_start()] = rate
    plant.SetVelocities(pc, v)
    c = plant.CalcCenterOfMassPositionInWorld(pc)
    L = plant.CalcSpatialMomentumInWorldAboutPoint(pc, c).rotational()
    assert L[1] > 0.5
    x = plant.GetPositionsAndVelocities(pc)
    z = np.zeros(3)
    rates = []
    for h in (z, L):
        sol = wbc.solve(x, c, z, z, z, [1, 1], np.zeros(12), h_des=h)
        assert sol.ok
        rates.append(_momentum_rate(plant, wbc, x, sol.forces))
    # h_des = None is h_des = 0
    sol = wbc.solve(x, c, z, z, z, [1, 1], np.zeros(12))
    np.testing.assert_allclose(_momentum_rate(plant, wbc, x, sol.forces), rates[0], atol=1e-6)
    rise = rates[1][1] - rates[0][1]
    assert 0.5 * P.k_ang_momentum * L[1] < rise < 1.2 * P.k_ang_momentum * L[1], (rates, L)


def test_controller_subdiagram_feeds_desired_h():
    """The shared controller subdiagram wires the MPC's desired_h (H_x, H_y) as
    (H_x, H_y, 0) to the WBC's desired_h (gain 0 with use_desired_h False)."""
    from drake_dcm.stations.walking_controller import add_walking_controller
    from drake_dcm.config.humanoid import humanoid_scenario
    from drake_dcm.model.gait import FootstepPlan
    from drake_dcm.model.height import HeightPlan
    from drake_dcm.config.load import load_scenario
    s, _ = humanoid_scenario(load_scenario("paper_comparison"))
    plan = FootstepPlan.from_scenario(s)
    height = HeightPlan.from_scenario(s, plan)
    plant = MultibodyPlant(1e-3)
    robot.add_to(plant)
    plant.Finalize()
    for use, gain in ((True, 1.0), (False, 0.0)):
        s.humanoid.use_desired_h = use
        ctl, parts = add_walking_controller(DiagramBuilder(), s, plant, plan, height)
        mpc, h3, wbc = parts["controller"], parts["h3"], parts["wbc"]
        assert ctl.AreConnected(mpc.GetOutputPort("desired_h"), h3.get_input_port())
        assert ctl.AreConnected(h3.get_output_port(), wbc.GetInputPort("desired_h"))
        assert ctl.HasOutputPort("desired_h")
        hc = h3.CreateDefaultContext()
        h3.get_input_port().FixValue(hc, [3.0, -4.0])
        np.testing.assert_allclose(h3.get_output_port().Eval(hc), [3.0 * gain, -4.0 * gain, 0.0])


def test_swing_knee_is_not_driven_through_its_limit(standing):
    """A straight swing knee (at its 0 limit) still extending at 2 rad/s, the foot
    target ahead: without the joint-limit rows the QP decelerates the knee too late to
    stop at the limit (the joint stop then blocks it and the foot no longer moves as
    planned: the straight trailing knee kept the swing foot on the ground); with them
    the knee acceleration is at least the stop-in-time bound 2 (0 - q - T v) / T^2."""
    plant, ctx, _ = standing
    pc = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(pc, plant.GetPositionsAndVelocities(ctx))
    knee = plant.GetJointByName("l_knee")
    plant.GetJointByName("l_hip_pitch").set_angle(pc, 0.4)
    plant.GetJointByName("l_ankle_pitch").set_angle(pc, -0.4)
    knee.set_angle(pc, 0.0)
    knee.set_angular_rate(pc, -2.0)
    x = plant.GetPositionsAndVelocities(pc)
    c = plant.CalcCenterOfMassPositionInWorld(pc)
    target = np.zeros(12)
    target[:3] = robot.sole_frames(plant)[0].CalcPoseInWorld(pc).translation() + [0.1, 0.0, 0.0]
    T = 0.05
    bound = 2.0 * (0.0 - 0.0 - T * -2.0) / T ** 2
    acc = {}
    for horizon in (0.0, T):
        wbc = WholeBodyController(plant, mu=0.7, params=WbcParams(joint_limit_horizon=horizon))
        sol = wbc.solve(x, c, np.zeros(3), np.zeros(3), np.zeros(3), [0, 1], target)
        assert sol.ok
        acc[horizon] = sol.vdot[knee.velocity_start()]
    assert acc[0.0] < bound - 10.0, acc
    assert acc[T] > bound - 0.1, acc


def test_swing_knee_bends_while_its_foot_rises(standing):
    """A straight, still swing knee (at its 0 stop) with the foot target above and
    rising: bending the knee there moves the foot back, not up, so without the
    lift-phase bound the QP keeps the knee straight; with ``swing_knee_min`` the knee
    accelerates at least 2 (q_min - q - T v) / T^2 towards the bend. With the target
    descending the bound is off (the leg may reach out straight before touchdown)."""
    plant, ctx, _ = standing
    pc = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(pc, plant.GetPositionsAndVelocities(ctx))
    knee = plant.GetJointByName("l_knee")
    plant.GetJointByName("l_hip_pitch").set_angle(pc, -0.3)
    plant.GetJointByName("l_ankle_pitch").set_angle(pc, 0.3)
    knee.set_angle(pc, 0.0)
    x = plant.GetPositionsAndVelocities(pc)
    c = plant.CalcCenterOfMassPositionInWorld(pc)
    target = np.zeros(12)
    target[:3] = robot.sole_frames(plant)[0].CalcPoseInWorld(pc).translation() + [0.02, 0.0, 0.01]
    kmin, Tk = 0.2, 0.1
    bound = 2.0 * kmin / Tk ** 2
    acc = {}
    for name, k, vz in (("off", 0.0, 0.2), ("rising", kmin, 0.2), ("falling", kmin, -0.2)):
        target[5] = vz
        wbc = WholeBodyController(plant, mu=0.7, params=WbcParams(
            swing_knee_min=k, swing_knee_horizon=Tk))
        sol = wbc.solve(x, c, np.zeros(3), np.zeros(3), np.zeros(3), [0, 1], target)
        assert sol.ok
        acc[name] = sol.vdot[knee.velocity_start()]
    assert acc["off"] < bound - 5.0, acc
    assert acc["rising"] > bound - 0.1, acc
    assert acc["falling"] < bound - 5.0, acc


def _walking_inputs(plant, ctx, k, rng):
    """Tick k of a made-up walk: small random joint velocities, a moving CoM target,
    double support, right support, double support, left support."""
    x = plant.GetPositionsAndVelocities(ctx).copy()
    x[plant.num_positions():] = 0.05 * rng.standard_normal(plant.num_velocities())
    c = plant.CalcCenterOfMassPositionInWorld(ctx)
    sched = [(1, 1), (1, 1), (0, 1), (0, 1), (1, 1), (1, 0), (1, 1)][k % 7]
    swing = np.zeros(12)
    for i, frame in enumerate(robot.sole_frames(plant)):
        swing[6 * i:6 * i + 3] = frame.CalcPoseInWorld(ctx).translation() + [0.02, 0.0, 0.03]
    return x, c + [0.01 * np.sin(k), 0.005 * k, 0.0], np.array(sched, float), swing


def _tick_walk(wbc, context, inputs):
    x, com, sched, swing = inputs
    _fix_inputs(wbc, context, x, com, sched=sched, swing=swing)
    _, _, status = _tick(wbc, context)
    return np.concatenate([wbc.GetOutputPort("joint_torques").Eval(context),
                           wbc.GetOutputPort("contact_forces").Eval(context),
                           status[[0, 2, 4]]])     # (not the measured times)


@pytest.mark.parametrize("params", [walking_wbc_params(), WbcParams(),
                                    WbcParams(backend="osqp")],
                         ids=["walking", "default", "osqp"])
def test_a_cloned_context_branches_exactly(standing, params):
    """The warm start is in the Context and the solver workspaces are caches: a Context
    cloned mid-run continues exactly like the original, even with another Context's
    solves in between, and so does a copy of its state in a second controller (fresh
    workspaces). (With the OSQP iterates kept in the problems from solve to solve,
    the OSQP branches differ.)"""
    plant, ctx, _ = standing
    rng = np.random.default_rng(3)
    seq = [_walking_inputs(plant, ctx, k, rng) for k in range(14)]
    wbc = WholeBodyController(plant, mu=0.7, params=params)
    a = wbc.CreateDefaultContext()
    for k in range(5):
        _tick_walk(wbc, a, seq[k])
    b = a.Clone()
    out_a = [_tick_walk(wbc, a, seq[k]) for k in range(5, 14)]
    other = WholeBodyController(plant, mu=0.7, params=params)
    c = other.CreateDefaultContext()
    c.SetDiscreteState(b.get_discrete_state())
    d = wbc.CreateDefaultContext()
    for i, k in enumerate(range(5, 14)):
        _tick_walk(wbc, d, seq[(k + 3) % 14])       # another Context's solve in between
        np.testing.assert_array_equal(_tick_walk(wbc, b, seq[k]), out_a[i])
        np.testing.assert_array_equal(_tick_walk(other, c, seq[k]), out_a[i])
    assert all(o[-3] == 1.0 for o in out_a)          # every solve succeeded
    assert len({o[-1] for o in out_a}) > 1           # warm starts that differ


def test_status_reports_times_and_iterations(standing):
    plant, ctx, wbc = standing
    x = plant.GetPositionsAndVelocities(ctx)
    context = wbc.CreateDefaultContext()
    warm0 = wbc.warm_start(context)
    assert not warm0.x.any() and not warm0.dual.any()
    _fix_inputs(wbc, context, x, plant.CalcCenterOfMassPositionInWorld(ctx))
    _, f, status = _tick(wbc, context)
    ok, wall, failures, cpu, iterations = status
    assert ok == 1.0 and failures == 0.0
    assert 0.0 < cpu < 1.0 and 0.0 < wall < 1.0
    assert iterations >= 1 and iterations == int(iterations)
    # the tick's solution [vdot, f] is the next warm start
    warm = wbc.warm_start(context)
    np.testing.assert_allclose(warm.x[plant.num_velocities():], f, rtol=0, atol=1e-9)
    assert warm.dual[3].any() and not warm.dual[:3].any()    # double support only


def test_osqp_warm_start_saves_iterations(standing):
    """With the OSQP back end the warm start is the solve's start: the same QP again,
    from the solution and dual of the first solve, takes fewer iterations."""
    plant, ctx, _ = standing
    wbc = WholeBodyController(plant, mu=0.7, params=WbcParams(backend="osqp"))
    context = wbc.CreateDefaultContext()
    _fix_inputs(wbc, context, plant.GetPositionsAndVelocities(ctx),
                plant.CalcCenterOfMassPositionInWorld(ctx))
    _, _, status = _tick(wbc, context)
    _, _, status2 = _tick(wbc, context)
    assert status[0] == status2[0] == 1.0
    assert status2[4] < status[4]


@pytest.mark.parametrize("mu", [0.7, 1.5])
def test_daqp_and_tight_osqp_find_the_same_solution(standing, mu):
    """DAQP solves each QP exactly; OSQP at a tight tolerance converges to the same
    solution: over a made-up walk (double and single support) the torques, forces and
    accelerations agree (the cost is flat in some directions, hence the tolerances).
    DAQP's problem leaves out the tangential-force bounds only where the friction
    pyramids imply them (mu <= 1); OSQP's holds every row."""
    plant, ctx, _ = standing
    rng = np.random.default_rng(5)
    seq = [_walking_inputs(plant, ctx, k, rng) for k in range(7)]
    exact = WholeBodyController(plant, mu=mu, params=WbcParams(backend="daqp"))
    tight = WholeBodyController(plant, mu=mu, params=WbcParams(
        backend="osqp", eps=1e-9, max_iter=100000, check_termination=1))
    z = np.zeros(3)
    for x, com, sched, swing in seq:
        a = exact.solve(x, com, z, z, z, sched, swing)
        b = tight.solve(x, com, z, z, z, sched, swing)
        assert a.ok and b.ok
        assert a.iterations < 100
        np.testing.assert_allclose(a.tau, b.tau, atol=0.05)
        np.testing.assert_allclose(a.forces, b.forces, atol=0.05)
        np.testing.assert_allclose(a.vdot, b.vdot, atol=1e-3)
    for md in exact._modes.values():     # two tangential bounds per corner, 4 per foot
        stance_feet = int(np.sum(md["vi"] >= plant.num_velocities())) // 12
        assert len(md["ri"]) - len(md["rid"]) == (8 * stance_feet if mu <= 1.0 else 0)


def test_a_failed_daqp_solve_falls_back_to_osqp(standing):
    """Where DAQP reports no solution, the tick is OSQP's (warm-started from the
    Context), not the fallback torques."""
    plant, ctx, _ = standing
    x = plant.GetPositionsAndVelocities(ctx)
    c = plant.CalcCenterOfMassPositionInWorld(ctx)
    z = np.zeros(3)

    class Failing:
        @staticmethod
        def solve(H, f, A, bu, bl, sense, **kw):
            return np.zeros(len(f)), 0.0, -4, {"iterations": 7, "lam": np.zeros(len(bu))}

    wbc = WholeBodyController(plant, mu=0.7)
    wbc._daqp = Failing
    osqp = WholeBodyController(plant, mu=0.7, params=WbcParams(backend="osqp"))
    a = wbc.solve(x, c, z, z, z, [1, 1], np.zeros(12))
    b = osqp.solve(x, c, z, z, z, [1, 1], np.zeros(12))
    assert a.ok and b.ok
    np.testing.assert_array_equal(a.tau, b.tau)
    assert a.iterations == b.iterations


def test_drake_backend_agrees(standing):
    """The Drake OsqpSolver back end (the full problem, set up per solve) finds the same
    static forces as the default (DAQP on the contact mode's reduced problem)."""
    plant, ctx, wbc = standing
    x = plant.GetPositionsAndVelocities(ctx)
    c = plant.CalcCenterOfMassPositionInWorld(ctx)
    z = np.zeros(3)
    drake = WholeBodyController(plant, mu=0.7, params=WbcParams(backend="drake"))
    a = wbc.solve(x, c, z, z, z, [1, 1], np.zeros(12))
    b = drake.solve(x, c, z, z, z, [1, 1], np.zeros(12))
    assert a.ok and b.ok and b.iterations > 0
    np.testing.assert_allclose(b.forces.reshape(8, 3)[:, 2].sum(),
                               a.forces.reshape(8, 3)[:, 2].sum(), rtol=1e-3)
    np.testing.assert_allclose(b.tau, a.tau, atol=0.5)


def test_all_joint_limits_stop_an_arm_in_time(standing):
    """An elbow at its upper stop still moving into it at 2 rad/s, both feet in stance:
    by default only the swing leg has joint-limit rows and the weak posture task lets the
    elbow run on; with ``all_joint_limits`` every joint has them and the elbow's
    acceleration is at most the stop-in-time bound 2 (q_max - q - T v) / T^2 (the WBC's
    QP then also holds every actuator's torque limit)."""
    plant, ctx, _ = standing
    pc = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(pc, plant.GetPositionsAndVelocities(ctx))
    elbow = plant.GetJointByName("l_elbow")
    hi = elbow.position_upper_limits()[0]
    elbow.set_angle(pc, hi)
    elbow.set_angular_rate(pc, 2.0)
    x = plant.GetPositionsAndVelocities(pc)
    c = plant.CalcCenterOfMassPositionInWorld(pc)
    T = 0.05
    bound = 2.0 * (hi - hi - T * 2.0) / T ** 2
    acc, rows = {}, {}
    for flag in (False, True):
        wbc = WholeBodyController(plant, mu=0.7, params=WbcParams(joint_limit_horizon=T,
                                                                   all_joint_limits=flag))
        sol = wbc.solve(x, c, np.zeros(3), np.zeros(3), np.zeros(3), [1, 1], np.zeros(12))
        assert sol.ok
        acc[flag] = sol.vdot[elbow.velocity_start()]
        rows[flag] = (wbc._m, len(wbc._tau_rows))
    assert acc[False] > bound + 10.0, acc
    assert acc[True] < bound + 0.1, acc
    # 8 torso and arm rows more, and a torque row for each of the 6 arm actuators
    assert rows[True][0] - rows[False][0] == 8 + 6 and rows[True][1] == robot.num_joints


@pytest.mark.parametrize("backend", ["daqp", "osqp"])
@pytest.mark.parametrize("sched", [(1.0, 1.0), (1.0, 0.0)])
def test_cost_is_the_weighted_least_squares_of_the_tasks(standing, sched, backend):
    """The QP's cost after a solve is the weighted sum of the task residuals and of the
    torque term: Q = 2 A^T W A + 2 w_tau (S A_dyn)^T (S A_dyn) + 2 diag(reg),
    lin = -2 A^T W b + 2 w_tau (S A_dyn)^T S h, from the task rows, weights and the
    dynamics rows the solve built (h = C v - tau_g + joint damping at the state), and the
    contact mode's problem (DAQP's dense cost, OSQP's upper triangle) is its entries in
    the scaled variables (``reg`` holds the factor 2)."""
    plant, ctx, _ = standing
    params = walking_wbc_params()
    params.backend = backend
    wbc = WholeBodyController(plant, mu=0.7, params=params)
    rng = np.random.default_rng(3)
    pc = plant.CreateDefaultContext()
    plant.SetPositions(pc, plant.GetPositions(ctx))
    plant.SetVelocities(pc, 0.2 * rng.standard_normal(plant.num_velocities()))
    x = plant.GetPositionsAndVelocities(pc)
    c = plant.CalcCenterOfMassPositionInWorld(pc)
    target = np.zeros(12)
    right = robot.sole_frames(plant)[1].CalcPoseInWorld(pc).translation()
    target[6:9] = right + [0.05, 0.0, 0.03]
    sol = wbc.solve(x, c + [0.01, 0.0, 0.0], np.zeros(3), np.zeros(3), np.zeros(3),
                    np.array(sched), target)
    assert sol.ok
    P = wbc.params()
    A, b, w = wbc._A_task, wbc._b_task, wbc._w_task
    if sched[1] == 0.0:
        assert w[12:18].min() > 0.0 and np.abs(A[12:18]).max() > 0.0     # the swing rows
    v = x[plant.num_positions():]
    damping = np.zeros(plant.num_velocities())
    for ji in plant.GetJointIndices():
        j = plant.get_joint(ji)
        if j.num_velocities() == 1:
            damping[j.velocity_start()] = j.default_damping()
    assert damping.any()
    h = plant.CalcBiasTerm(pc) - plant.CalcGravityGeneralizedForces(pc) + damping * v
    SA, Sh = wbc._A_dyn[wbc._v_act], h[wbc._v_act]
    Q = 2.0 * A.T @ (w[:, None] * A) + 2.0 * P.w_tau * SA.T @ SA + np.diag(wbc._reg)
    lin = -2.0 * A.T @ (w * b) + 2.0 * P.w_tau * SA.T @ Sh
    scale = np.abs(Q).max()
    assert np.abs(wbc._kbuf["Q"] - Q).max() < 1e-12 * scale
    assert np.abs(wbc._kbuf["lin"] - lin).max() < 1e-12 * max(np.abs(lin).max(), 1.0)
    md = wbc._modes[(sched[0] > 0.5, sched[1] > 0.5)]
    vi, d = md["vi"], md["d"]
    Qr = (d[:, None] * Q[np.ix_(vi, vi)] * d[None, :])
    if backend == "osqp":
        Pr = md["Pm"].copy()
        Pr.data = md["Px"]
        Pr = Pr.toarray()
        Qr = np.triu(Qr)
    else:
        Pr = md["H"]
    assert np.abs(Pr - Qr).max() < 1e-12 * np.abs(Qr).max()
    assert np.abs(md["q"] - d * lin[vi]).max() < 1e-12 * max(np.abs(lin).max(), 1.0)
