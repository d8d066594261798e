"""The robot-side joint servo (``humanoid.servo``): the PD law, the JointServo system, the
WBC's desired joint motion it servos around, its wiring in process and over LCM, and the
loop it keeps upright at a quarter of the plant's rate."""
import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from drake_dcm.config.load import load_scenario, with_settings
from drake_dcm.robots import load_robot
from drake_dcm.systems.joint_servo import JointServo, servo_torque
from drake_dcm.systems.whole_body_controller import NF, STATUS_SIZE, WholeBodyController

robot = load_robot()
# torque control: no servo gain
TORQUE = [f"humanoid.servo.{g}=0" for g in ("kp_leg", "kd_leg", "kp_upper", "kd_upper")]
# a damping-only servo
SERVO = TORQUE + ["humanoid.servo.kd_leg=20", "humanoid.servo.kd_upper=5"]


@pytest.fixture(scope="module")
def plant_ctx():
    plant = MultibodyPlant(1e-3)
    robot.add_to(plant)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    robot.standing_posture(plant, ctx)
    return plant, ctx


def test_servo_torque_law_clips_and_drops_non_finite_joints():
    ff, qd, vd = np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    q, v = np.zeros(3), np.array([0.0, 0.0, 0.5])
    tau = servo_torque(ff, qd, vd, np.full(3, 100.0), np.full(3, 10.0), q, v, np.full(3, 50.0))
    assert np.allclose(tau, [1.0 + 10.0, 2.0 + 10.0, 3.0 - 5.0])
    tau = servo_torque(ff, qd, vd, np.full(3, 1e4), np.zeros(3), q, v, np.full(3, 50.0))
    assert tau[0] == 50.0                             # 1 + 1e3 clipped to the limit
    v[1] = np.nan
    tau = servo_torque(ff, qd, vd, np.zeros(3), np.full(3, 10.0), q, v, np.full(3, 50.0))
    assert np.isfinite(tau).all() and tau[1] == 0.0 and tau[0] == 1.0


def test_joint_servo_system_applies_the_law_in_actuator_order(plant_ctx):
    plant, ctx = plant_ctx
    nu = plant.num_actuators()
    kp, kd = np.linspace(0.0, 50.0, nu), np.linspace(1.0, 30.0, nu)
    js = JointServo(plant, kp, kd)
    sctx = js.CreateDefaultContext()
    x = plant.GetPositionsAndVelocities(ctx).copy()
    rng = np.random.default_rng(3)
    x[plant.num_positions():] = rng.standard_normal(plant.num_velocities())
    ff = rng.standard_normal(nu)
    des = rng.standard_normal(2 * nu) * 0.1
    js.GetInputPort("plant_state").FixValue(sctx, x)
    js.GetInputPort("joint_torques").FixValue(sctx, ff)
    js.GetInputPort("desired_joint_state").FixValue(sctx, des)
    out = js.get_output_port().Eval(sctx)
    acts = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
    q = np.array([x[a.joint().position_start()] for a in acts])
    v = np.array([x[plant.num_positions() + a.joint().velocity_start()] for a in acts])
    lim = np.array([a.effort_limit() for a in acts])
    assert np.allclose(out, np.clip(ff + kp * (des[:nu] - q) + kd * (des[nu:] - v), -lim, lim))
    with pytest.raises(ValueError, match="gains"):
        JointServo(plant, -1.0, 0.0)


def test_wbc_desired_joint_state_is_the_solved_motion_half_a_period_ahead(plant_ctx):
    plant, ctx = plant_ctx
    wbc = WholeBodyController(plant, mu=0.7)
    wctx = wbc.CreateDefaultContext()
    x = plant.GetPositionsAndVelocities(ctx).copy()
    x[plant.num_positions() + 6:] = 0.05      # joints moving
    com = plant.CalcCenterOfMassPositionInWorld(ctx)
    z = np.zeros(3)
    inputs = dict(plant_state=x, desired_com=com, desired_com_vel=z, desired_com_acc=z,
                  desired_hdot=z, contact_schedule=np.ones(2), swing_foot_target=np.zeros(12))
    for name, val in inputs.items():
        wbc.GetInputPort(name).FixValue(wctx, val)
    wctx.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(wctx))
    des = wbc.GetOutputPort("desired_joint_state").Eval(wctx)
    assert wbc.GetOutputPort("status").Eval(wctx)[0] == 1.0
    assert len(wbc.GetOutputPort("status").Eval(wctx)) == STATUS_SIZE
    sol = wbc.solve(x, com, z, z, z, np.ones(2), np.zeros(12))
    nu, h = plant.num_actuators(), 0.5 * wbc.params().period
    acts = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
    q = np.array([x[a.joint().position_start()] for a in acts])
    v = np.array([x[plant.num_positions() + a.joint().velocity_start()] for a in acts])
    a = sol.vdot[[a.joint().velocity_start() for a in acts]]
    assert np.abs(a).max() > 1e-3                  # the test sees the acceleration term
    assert np.allclose(des[nu:], v + h * a, atol=1e-9)
    assert np.allclose(des[:nu], q + h * v + 0.5 * h * h * a, atol=1e-12)
    # the fallback (here: a non-finite base pose): hold the measured joints, zero velocity
    bad = x.copy()
    bad[0] = np.nan
    wbc.GetInputPort("plant_state").FixValue(wctx, bad)
    wctx.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(wctx))
    assert wbc.GetOutputPort("status").Eval(wctx)[0] == 0.0
    assert np.array_equal(wbc.GetOutputPort("desired_joint_state").Eval(wctx),
                          np.concatenate([q, np.zeros(nu)]))
    # a non-finite joint: zeros out, never NaN
    bad = x.copy()
    bad[acts[0].joint().position_start()] = np.nan
    wbc.GetInputPort("plant_state").FixValue(wctx, bad)
    wctx.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(wctx))
    assert np.array_equal(wbc.GetOutputPort("desired_joint_state").Eval(wctx), np.zeros(2 * nu))
    assert len(wbc.GetOutputPort("contact_forces").Eval(wctx)) == NF


def test_servo_is_wired_in_process_and_sent_over_lcm():
    from drake_dcm.simulation.lockstep import run_lockstep
    from drake_dcm.stations.humanoid_station import build_humanoid
    s = with_settings(load_scenario("paper_fig2"), SERVO)
    diagram, _ = build_humanoid(s, lean=True)
    assert any(sys.get_name() == "joint_servo" for sys in diagram.GetSystems())
    off, _ = build_humanoid(with_settings(load_scenario("paper_fig2"), TORQUE), lean=True)
    assert not any(sys.get_name() == "joint_servo" for sys in off.GetSystems())
    rob, _ = run_lockstep(s, 0.05)
    dec = rob.parts["command_decoder"]
    mem = dec.GetMyContextFromRoot(rob.root).get_abstract_state(0).get_value()
    plant = rob.parts["plant"]
    leg = np.array([robot.is_leg_joint(plant.get_joint_actuator(i).joint().name())
                    for i in plant.GetJointActuatorIndices()])
    assert mem.has_command and np.allclose(mem.kd, np.where(leg, 20.0, 5.0))
    assert np.all(mem.kp == 0.0) and np.abs(mem.vd).max() > 0.0


def test_servo_keeps_the_quarter_rate_loop_upright_through_the_fig2_push():
    """At a 4 ms WBC the 300 N fig2 push is a fall under torque control (RESULTS 10.2);
    the driver's damping at the plant's 1 ms recovers it."""
    from drake_dcm.simulation.humanoid import run_humanoid_verdict
    base = ["humanoid.wbc_period=0.004", "humanoid.log_period=0.004", "push.force=[300, 0]"]
    recovered, fell_at = run_humanoid_verdict(
        with_settings(load_scenario("paper_fig2"), base + SERVO))
    assert fell_at is None and recovered


def test_torque_control_at_a_slow_wbc_gets_a_note():
    from drake_dcm.config.humanoid import humanoid_scenario

    def notes(settings):
        return [n for n in humanoid_scenario(with_settings(load_scenario("paper_fig2"),
                                                           settings))[1]
                if "torque control" in n]
    assert notes([]) == []                        # the default: the servo is on
    assert notes(TORQUE + ["humanoid.wbc_period=0.002"]) == []
    (n,) = notes(TORQUE)
    assert "humanoid.wbc_period 8 ms" in n
