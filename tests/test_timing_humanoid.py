"""The swing trajectory, the humanoid and the LCM status follow the MPC's adapted step
timing (modes ``...+timing``)."""
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_dcm.config.load import load_scenario
from drake_dcm.model.gait import FootstepPlan
from drake_dcm.model.swing_reach import SwingLimits
from drake_dcm.mpc.timing import moved
from drake_dcm.model.gait import walked_timeline
from drake_dcm.systems.swing_foot_trajectory import SwingFootTrajectory

STEPS = [("left", [0.3, 0.1]), ("right", [0.6, -0.1]), ("left", [0.6, 0.1])]
LIMITS = SwingLimits(3.0, 30.0)


@pytest.fixture
def plan():
    return FootstepPlan([0.0, 0.1], [0.0, -0.1], STEPS, 1.0, 0.6, 0.2, 2.0, (0.11, 0.065))


def _steps(plan):
    f = np.zeros((plan.n_steps, 3))
    f[:, :2] = plan.nominal[2:]
    return f.ravel()


def _swing(plan, timing, limits=LIMITS):
    sys = SwingFootTrajectory(plan, apex=0.06, period=0.002, limits=limits, timing=timing)
    sim = Simulator(sys)
    ctx = sim.get_mutable_context()
    sys.GetInputPort("footsteps").FixValue(ctx, _steps(plan))
    if timing:
        sys.GetInputPort("timing").FixValue(ctx, plan.timing)
    sim.Initialize()
    return sys, sim, ctx


def _left(sys, ctx):
    """(left target position, left scheduled in contact)."""
    tgt = sys.GetOutputPort("swing_foot_target").Eval(ctx)
    return tgt[:3].copy(), sys.GetOutputPort("contact_schedule").Eval(ctx)[0]


def _run(sys, sim, ctx, t_end):
    """Left-foot targets and schedule sampled at every latch up to t_end."""
    out = []
    while ctx.get_time() < t_end - 1e-9:
        sim.AdvanceTo(ctx.get_time() + 0.002)
        out.append((ctx.get_time(), *_left(sys, ctx)))
    return out


def test_walked_timeline_keeps_the_past():
    walked = np.array([1.0, 1.8, 1.6, 2.4])
    out = walked_timeline(walked, [0.9, 1.7, 1.1, np.nan], 1.2)
    # the passed liftoff kept, the touchdown asked for in the past is now, NaN ignored
    np.testing.assert_array_equal(out, [1.0, 1.7, 1.2, 2.4])


def test_swing_lands_at_an_earlier_touchdown(plan):
    n = plan.n_steps
    sys, sim, ctx = _swing(plan, timing=True)
    assert not sys.GetInputPort("timing").HasValue(sys.CreateDefaultContext())
    before = _run(sys, sim, ctx, 1.2)
    assert before[-1][2] == 0.0                      # footstep 0 (left) in the air
    x_at, _ = _left(sys, ctx)
    branch = ctx.Clone()                             # a clone branches the run
    tau = moved(plan.timing, n, 1, 1.4)              # touchdown 1.6 -> 1.4 s
    sys.GetInputPort("timing").FixValue(ctx, tau)
    x_after, _ = _left(sys, ctx)
    np.testing.assert_array_equal(x_at, x_after)     # the state changes at the latch only
    after = _run(sys, sim, ctx, 1.5)
    t = np.array([r[0] for r in after])
    pos = np.array([r[1] for r in after])
    sched = np.array([r[2] for r in after])
    # the path stays continuous through the retiming (no jump at the first latches)
    assert np.linalg.norm(pos[0] - x_at) < 0.02
    assert np.all(np.linalg.norm(np.diff(pos, axis=0), axis=1) < 0.02)
    # lands at the new touchdown: in the air before 1.4 s, on the footstep from then on
    assert np.all(sched[t < 1.4 - 1e-9] == 0.0) and np.all(sched[t >= 1.4 - 1e-9] == 1.0)
    land = np.searchsorted(t, 1.4 - 1e-9)
    np.testing.assert_allclose(pos[land], [0.3, 0.1, 0.0], atol=1e-9)
    assert pos[land - 30][2] > 0.005                 # 60 ms before it still above ground
    np.testing.assert_allclose(sys.plan_of(ctx).touchdown, tau[n:])
    # the time passed is kept: a later command for the old touchdown does not lift it
    sys.GetInputPort("timing").FixValue(ctx, plan.timing)
    again = _run(sys, sim, ctx, 1.56)
    assert all(r[2] == 1.0 for r in again)
    assert sys.plan_of(ctx).touchdown[0] == pytest.approx(1.4)
    # the later liftoff (not passed at 1.5 s) took the command
    assert sys.plan_of(ctx).liftoff[1] == pytest.approx(plan.liftoff[1])
    # the clone kept the plan's timeline: lands at 1.6 s
    sim2 = Simulator(sys, branch)
    sim2.Initialize()
    sys.GetInputPort("timing").FixValue(branch, plan.timing)
    late = _run(sys, sim2, branch, 1.62)
    tt = np.array([r[0] for r in late])
    ss = np.array([r[2] for r in late])
    assert np.all(ss[tt < 1.6 - 1e-9] == 0.0) and np.all(ss[tt >= 1.6 - 1e-9] == 1.0)


@pytest.mark.parametrize("limits", [LIMITS, None])
def test_a_later_touchdown_slows_the_swing(plan, limits):
    n = plan.n_steps
    sys, sim, ctx = _swing(plan, timing=True, limits=limits)
    _run(sys, sim, ctx, 1.3)
    sys.GetInputPort("timing").FixValue(ctx, moved(plan.timing, n, 1, 1.7))
    out = _run(sys, sim, ctx, 1.72)
    t = np.array([r[0] for r in out])
    sched = np.array([r[2] for r in out])
    assert np.all(sched[t < 1.7 - 1e-9] == 0.0) and sched[-1] == 1.0
    pos = np.array([r[1] for r in out])
    assert np.all(np.linalg.norm(np.diff(pos, axis=0), axis=1) < 0.02)
    np.testing.assert_allclose(pos[np.searchsorted(t, 1.7 - 1e-9)], [0.3, 0.1, 0.0], atol=1e-9)


def test_fixed_timing_is_unchanged(plan):
    """On the plan's own timeline the timing input changes nothing, bit for bit; without
    it there is no timing port."""
    fixed, sim_f, ctx_f = _swing(plan, timing=False)
    timed, sim_t, ctx_t = _swing(plan, timing=True)
    assert not fixed.HasInputPort("timing")
    for t in np.arange(0.05, 2.9, 0.05):
        sim_f.AdvanceTo(t)
        sim_t.AdvanceTo(t)
        for port in ("swing_foot_target", "contact_schedule"):
            np.testing.assert_array_equal(fixed.GetOutputPort(port).Eval(ctx_f),
                                          timed.GetOutputPort(port).Eval(ctx_t))


def test_status_carries_the_timeline():
    from drake_dcm.lcmtypes import controller_status_t
    from drake_dcm.systems.lcm.controller_status_encoder import ControllerStatusEncoder
    st = ControllerStatusEncoder(n_footsteps=3, period=0.01)
    sim = Simulator(st)
    ctx = sim.get_mutable_context()
    m = st.get_output_port().Eval(ctx)
    assert m.next_touchdown == 0.0                   # nothing sent before the first tick
    sim.AdvanceTo(0.001)
    assert st.get_output_port().Eval(ctx).next_touchdown == -1.0     # no timing input
    tau = [1.0, 1.7, 2.5, 1.42, 2.3, 3.1]
    st.GetInputPort("timing").FixValue(ctx, tau)
    for t, nxt in ((1.2, 1.42), (1.5, 2.3), (3.2, -1.0)):
        sim.AdvanceTo(t)
        d = controller_status_t.decode(st.get_output_port().Eval(ctx).encode())
        assert (list(d.liftoff), list(d.touchdown)) == (tau[:3], tau[3:])
        assert d.next_touchdown == nxt, t


def _timing_scenario(mode, force):
    s = load_scenario("paper_comparison")
    s.mpc.mode = mode
    s.push.force = list(force)
    return s


def test_hardware_status_gets_the_mpc_timing():
    from pydrake.lcm import DrakeLcm
    from drake_dcm.stations.hardware_station import build_hardware
    diagram, parts = build_hardware(_timing_scenario("cop+steps+cmp+timing", (0.0, 0.0)),
                                    DrakeLcm("memq://"), log=False)
    ctx = diagram.CreateDefaultContext()
    st = parts["io"]["systems"]["status_encoder"]
    mpc_timing = parts["controller_diagram"].GetOutputPort("mpc_timing")
    sent = st.GetInputPort("timing").Eval(st.GetMyContextFromRoot(ctx))
    np.testing.assert_array_equal(
        sent, mpc_timing.Eval(parts["controller_diagram"].GetMyContextFromRoot(ctx)))
    np.testing.assert_array_equal(sent, parts["plan"].timing)


@pytest.mark.parametrize("mode, falls", [("cop+steps+cmp", True),
                                         ("cop+steps+cmp+timing", False)])
def test_humanoid_forward_push_needs_the_timing(mode, falls):
    """450 N for 0.1 s forward 0.1 s into the first swing: the fixed timing falls, the
    adapted one lands the first step earlier and recovers."""
    from drake_dcm.evaluation.humanoid_metrics import humanoid_summary
    from drake_dcm.simulation.humanoid import run_humanoid
    s = _timing_scenario(mode, (450.0, 0.0))
    log = run_humanoid(s)
    plan = FootstepPlan.from_scenario(s)
    assert bool(log["fell"]) == falls
    if falls:
        np.testing.assert_array_equal(log["touchdown"], plan.touchdown)
        return
    assert humanoid_summary(log, plan, s)["recovered"]
    td = log["touchdown"]
    assert td[0] < plan.touchdown[0] - 0.1           # the first step landed earlier
    np.testing.assert_array_equal(log["timing_planned"], plan.timing)
    # the WBC's schedule switched at the adapted touchdown: the left foot (footstep 0)
    # in the air 20 ms before it, in contact 20 ms after
    t, sched = log["t"], log["contact_schedule"]
    for dt, expect in ((-0.02, 0.0), (0.02, 1.0)):
        assert sched[np.searchsorted(t, td[0] + dt), 0] == expect


def test_plot_shows_the_adapted_timeline(plan):
    from drake_dcm.evaluation.plots import adapted_timing
    n = plan.n_steps
    tau = moved(plan.timing, n, 1, 1.4)
    assert adapted_timing({"mpc_timing": np.array([plan.timing] * 3)}, plan) is None
    assert adapted_timing({}, plan) is None
    got = adapted_timing({"mpc_timing": np.array([plan.timing, tau])}, plan)
    np.testing.assert_array_equal(got, tau)
