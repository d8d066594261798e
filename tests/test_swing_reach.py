"""The swing-reach rule (drake_dcm.model.swing_reach): the path and its reach, and that a
foothold out of the remaining reach is refused by the MPC and never commanded (the MPC
on its own, the reduced model in closed loop, the humanoid's swing trajectory)."""
import dataclasses as dc

import numpy as np
import pytest

from drake_dcm.config.load import load_scenario, validate
from drake_dcm.model.gait import FootstepPlan
from drake_dcm.model.height import smoothstep5
from drake_dcm.model.swing_reach import (ACC_PEAK, VEL_PEAK, SwingLimits, SwingState,
                                         clip_to_reach, evaluate, previous_same_side,
                                         reach_interval, rest_reach, within_reach)

LIMITS = SwingLimits(3.0, 30.0)


def _peaks(x0, v0, a0, p, T, n=4001):
    """(largest |v|, largest |a|) along the path, densely sampled."""
    vs, acc = [], []
    for tau in np.linspace(0.0, T, n):
        _, v, a = evaluate(x0, v0, a0, p, T, tau)
        vs.append(np.abs(v).max())
        acc.append(np.abs(a).max())
    return max(vs), max(acc)


def test_reach_from_rest_is_the_smoothsteps_peaks():
    for T in (0.05, 0.2, 0.6):
        lo, hi = reach_interval([0.1, -0.2], [0, 0], [0, 0], T, LIMITS)
        r = min(30.0 * T * T / ACC_PEAK, 3.0 * T / VEL_PEAK)
        np.testing.assert_allclose(hi - [0.1, -0.2], [r, r], rtol=2e-3)
        np.testing.assert_allclose([0.1, -0.2] - lo, [r, r], rtol=2e-3)
        assert rest_reach(T, LIMITS) == pytest.approx(r)


def test_path_is_the_plans_while_the_footstep_stays():
    """Re-planned every 10 ms towards the same footstep, the path is the plan's
    p0 + (p1 - p0) q(s)."""
    p0, p1, T = np.array([0.0, 0.1]), np.array([0.3, 0.15]), 0.6
    sw = SwingState.at_rest(0, 0.0, p0)
    for k in range(1, 60):
        sw = sw.advance(p1, T, 0.01 * k)
        q = smoothstep5(0.01 * k / T)[0]
        np.testing.assert_allclose(sw.x, p0 + (p1 - p0) * q, atol=1e-12)
    assert np.allclose(sw.advance(p1, T, T).x, p1)


def test_reach_interval_is_tight():
    """Mid-swing: the ends of the interval keep the path within the limits, 1 cm beyond
    them it is not."""
    x, v, a = evaluate([0.0, 0.0], [0, 0], [0, 0], [0.3, 0.0], 0.6, 0.4)
    T = 0.2
    lo, hi = reach_interval(x, v, a, T, LIMITS)
    assert lo[0] < 0.3 < hi[0]
    for end, step in ((hi, 0.01), (lo, -0.01)):
        vmax, amax = _peaks(x, v, a, end, T)
        assert vmax <= 3.0 * 1.002 and amax <= 30.0 * 1.002
        vmax, amax = _peaks(x, v, a, end + step, T)
        assert vmax > 3.0 or amax > 30.0
    # and it shrinks to the landing as the swing ends
    widths = [np.ptp(reach_interval(x, v, a, TT, LIMITS), axis=0).max() for TT in (0.2, 0.05, 0.01)]
    assert widths[0] > widths[1] > widths[2] and widths[2] < 2e-3


def test_within_reach_is_sufficient_and_not_idle():
    """Where within_reach says yes, clipping to reach_interval leaves the footstep exactly
    as it is, also just inside the interval's ends; it says yes for most footsteps well
    inside and no beyond the interval."""
    rng = np.random.default_rng(3)
    inside = said = 0
    for limits in (LIMITS, SwingLimits(0.0, 30.0), SwingLimits(3.0, 0.0), SwingLimits(0.5, 2.0)):
        for _ in range(1500):
            scale = rng.choice([0.01, 0.1, 1.0])
            x0, v0 = rng.normal(size=2), rng.normal(size=2) * scale
            a0 = rng.normal(size=2) * 10 * scale
            T = float(rng.choice([rng.uniform(0.001, 0.8), rng.uniform(0.0, 0.01)]))
            lo, hi = reach_interval(x0, v0, a0, T, limits)
            if not np.all(lo < hi):
                continue
            for f in (0.0, 1e-12, 1e-9, 1e-6, 0.01, 0.5, -1e-6, -0.01):
                p = np.where(rng.random(2) < 0.5, lo + f * (hi - lo), hi - f * (hi - lo))
                yes = within_reach(x0, v0, a0, p, T, limits)
                if yes:
                    assert np.array_equal(clip_to_reach(p, lo, hi), p)
                if f == 0.5:
                    inside += 1
                    said += yes
    assert said > 0.8 * inside
    assert within_reach([0, 0], [0, 0], [0, 0], [0.5 * rest_reach(0.6, LIMITS), 0.0], 0.6, LIMITS)
    assert not within_reach([0, 0], [0, 0], [0, 0], [1.1 * rest_reach(0.6, LIMITS), 0.0], 0.6,
                            LIMITS)
    assert not within_reach([0, 0], [0, 0], [0, 0], [0.0, 0.0], 0.0, LIMITS)


def test_no_limits_no_bound():
    lo, hi = reach_interval([0, 0], [1, 0], [0, 0], 0.1, SwingLimits())
    assert np.all(np.isinf(lo)) and np.all(np.isinf(hi))


# ------------------------------------------------------------------ the MPC and the models
def _late_push(mode="cop+steps+cmp", limits=True):
    s = load_scenario("paper_comparison")
    s.mpc.mode = mode
    s.push.force, s.push.start, s.push.duration = [0.0, 700.0], 1.45, 0.1
    if not limits:
        s.mpc.step_limits.swing_max_speed = s.mpc.step_limits.swing_max_acceleration = 0.0
    return validate(s)


def _replay(plan, times, steps, limits):
    """Replay the swing of footstep 0 through the rule independently of the MPC: the
    largest distance of a commanded footstep outside the reach of the path the commands
    before it made (0: every command within reach)."""
    j = 0
    sw = SwingState.at_rest(j, plan.liftoff[j], plan.nominal[previous_same_side(plan)[j]])
    worst, last = 0.0, None
    for t, p in zip(times, steps):
        if t < plan.liftoff[j] - 1e-9 or t > plan.touchdown[j] - 1e-9:
            continue
        if last is not None and t > sw.t:
            sw = sw.advance(last, plan.touchdown[j], t)
        lo, hi = reach_interval(sw.x, sw.v, sw.a, plan.touchdown[j] - t, limits)
        worst = max(worst, float(np.max(np.maximum(lo - p, p - hi))))
        last = p
    return worst


@pytest.mark.parametrize("mode", ["cop+steps", "cop+steps+cmp"])
def test_mpc_refuses_a_footstep_out_of_reach(mode):
    """The MPC alone, fed a CoM that a late push has thrown sideways: every footstep it
    commands for the swing under way is within the reach; without the rule it commands
    one beyond it (so the case asks for one)."""
    from drake_dcm.mpc.tick import MpcTick
    out = {}
    for limits in (True, False):
        s = _late_push(mode, limits)
        tick = MpcTick(s)
        plan = tick.plan
        state = tick.initial_state()
        times, steps = [], []
        for k in range(int(round(plan.touchdown[0] / s.mpc.period))):
            t = k * s.mpc.period
            ref = plan.cop_reference(t)
            vy = 0.0 if t < 1.45 else 0.9         # the CoM thrown to the left
            com = np.array([ref[0], ref[1] + max(0.0, t - 1.45) * vy, 0.85, 0.0, vy, 0.0])
            state, o = tick.step(state, t, com)
            times.append(t)
            steps.append(o.footsteps[0, :2].copy())
            if limits and state.swing is not None:
                lo, hi = tick.reach.box(state.swing, t, state.footholds, 0)
                assert np.all(o.footsteps[0, :2] >= lo - 1e-12) and \
                    np.all(o.footsteps[0, :2] <= hi + 1e-12)
        out[limits] = _replay(plan, times, steps, LIMITS)
    assert out[True] <= 1e-9
    assert out[False] > 0.01, "the case never asked for a footstep out of reach"


def test_closed_loop_lipm_never_commands_or_lands_out_of_reach():
    """The reduced model in closed loop after a late push: the MPC's commands stay within
    the reach of the swing they steer, and the foot lands within it; without the rule
    the MPC commands footsteps the foot could not reach."""
    from drake_dcm.simulation.lipm import run_lipm
    worst = {}
    for limits in (True, False):
        s = _late_push(limits=limits)
        run = run_lipm(s)
        plan = run["plan"]
        lg = run["logs"]["mpc_footsteps"]
        steps = lg.data().T.reshape(len(lg.sample_times()), -1, 3)[:, 0, :2]
        # a logger samples before the discrete updates of its time: the sample at
        # t_(k+1) is the command of the tick at t_k
        worst[limits] = _replay(plan, lg.sample_times()[:-1], steps[1:], LIMITS)
        if limits:
            feet = run["logs"]["feet"]
            i = int(np.searchsorted(feet.sample_times(), plan.touchdown[0] + 0.05))
            landed = feet.data().T[i, :2]
            np.testing.assert_allclose(landed, steps[-1], atol=1e-9)
    assert worst[True] <= 1e-9
    assert worst[False] > 0.01


def _rule_landing(x0, p, T, dt):
    """Where the rule lands a foot at rest at x0 (2,) told at once to go to p, T before
    the touchdown, re-planned every dt towards p clipped to the reach (each re-plan
    from a moving state reaches a little farther than the one before)."""
    sw = SwingState.at_rest(0, 0.0, x0)
    for k in range(int(round(T / dt))):
        lo, hi = reach_interval(sw.x, sw.v, sw.a, T - sw.t, LIMITS)
        sw = sw.advance(np.minimum(np.maximum(p, lo), hi), T, (k + 1) * dt)
    return sw.x


def test_lipm_plant_lands_within_reach():
    """The plant lands a foot no farther than its swing can go: a footstep commanded out
    of reach on the last ticks is landed where the rule's path ends, beyond the reach of
    one plan from rest (the re-plans gain) but within a_max T^2 / 4, the farthest any
    path within the acceleration bound covers in T from rest to rest."""
    from pydrake.systems.analysis import Simulator
    from drake_dcm.model.height import HeightPlan
    from drake_dcm.systems.lipm_plant import LipmPlant
    s = load_scenario("paper_comparison")
    plan = FootstepPlan.from_scenario(s)
    height = HeightPlan.from_scenario(s, plan)
    plant = LipmPlant(s, plan, height)
    sim = Simulator(plant)
    ctx = sim.get_mutable_context()
    steps = np.zeros((plan.n_steps, 3))
    steps[:, :2] = plan.nominal[2:]
    plant.GetInputPort("desired_cop").FixValue(ctx, plan.cop_reference(0.0))
    plant.GetInputPort("desired_hdot").FixValue(ctx, np.zeros(2))
    plant.GetInputPort("external_force").FixValue(ctx, np.zeros(3))
    plant.GetInputPort("footsteps").FixValue(ctx, steps.ravel())
    sim.Initialize()
    t_move = plan.touchdown[0] - 0.05
    # past the tick at t_move: the plant reads a command at a tick as the one held over
    # the tick before, so the new one is first read at t_move + mpc.period
    sim.AdvanceTo(t_move + 1e-4)
    far = steps.copy()
    far[0, 1] += 0.3                          # 30 cm sideways, 50 ms before the touchdown
    plant.GetInputPort("footsteps").FixValue(ctx, far.ravel())
    sim.AdvanceTo(plan.touchdown[0] + 0.01)
    landed = plant.footholds(plant.GetMyContextFromRoot(ctx).get_discrete_state(0).value())[2]
    moved = landed[1] - plan.nominal[2][1]
    assert rest_reach(0.05, LIMITS) < moved < 30.0 * 0.05**2 / 4, moved
    expect = _rule_landing(plan.nominal[2], far[0, :2], 0.05, s.mpc.period)
    assert moved == pytest.approx(expect[1] - plan.nominal[2][1], abs=1e-6)
    # without the rule the plant lands where it is told
    s2 = dc.replace(s, mpc=dc.replace(s.mpc, step_limits=dc.replace(
        s.mpc.step_limits, swing_max_speed=0.0, swing_max_acceleration=0.0)))
    plant2 = LipmPlant(s2, plan, height)
    sim2 = Simulator(plant2)
    c2 = sim2.get_mutable_context()
    for name, v in (("desired_cop", plan.cop_reference(0.0)), ("desired_hdot", np.zeros(2)),
                    ("external_force", np.zeros(3)), ("footsteps", steps.ravel())):
        plant2.GetInputPort(name).FixValue(c2, v)
    sim2.Initialize()
    sim2.AdvanceTo(t_move + 1e-4)
    plant2.GetInputPort("footsteps").FixValue(c2, far.ravel())
    sim2.AdvanceTo(plan.touchdown[0] + 0.01)
    landed2 = plant2.footholds(c2.get_discrete_state(0).value())[2]
    assert landed2[1] == pytest.approx(far[0, 1])


def test_swing_trajectory_follows_within_the_limits():
    """The humanoid's swing target: a footstep moved 30 cm late in the swing is followed
    only as far as the reach allows (where the rule's re-planned path ends, within
    a_max T^2 / 4), with the target's speed and acceleration within the limits; a
    footstep within reach is reached."""
    from pydrake.systems.analysis import Simulator
    from drake_dcm.systems.swing_foot_trajectory import SwingFootTrajectory
    steps = [("left", [0.3, 0.1]), ("right", [0.6, -0.1]), ("left", [0.6, 0.1])]
    plan = FootstepPlan([0.0, 0.1], [0.0, -0.1], steps, 1.0, 0.6, 0.2, 2.0, (0.11, 0.065))
    period = 0.002
    results = {}
    for dy in (0.3, 0.01):
        sys = SwingFootTrajectory(plan, apex=0.06, period=period, limits=LIMITS)
        sim = Simulator(sys)
        ctx = sim.get_mutable_context()
        fs = np.zeros((3, 3))
        fs[:, :2] = plan.nominal[2:]
        sys.GetInputPort("footsteps").FixValue(ctx, fs.ravel())
        sim.Initialize()
        t_move = plan.touchdown[0] - 0.1
        ts, pos = [], []
        t = plan.liftoff[0]
        while t < plan.touchdown[0] - 1e-9:
            sim.AdvanceTo(t)
            if abs(t - t_move) < 1e-9:
                # past the latch at t_move (a latch reads its input as the one held
                # over the period it closes): the new footstep is followed from t_move
                sim.AdvanceTo(t + 1e-7)
                fs[0, 1] += dy
                sys.GetInputPort("footsteps").FixValue(ctx, fs.ravel())
            tgt = sys.GetOutputPort("swing_foot_target").Eval(ctx)
            ts.append(t)
            pos.append(tgt[:2].copy())
            t = round(t / period + 1) * period
        pos = np.array(pos)
        vel = np.diff(pos, axis=0) / period
        acc = np.diff(vel, axis=0) / period
        assert np.abs(vel).max() <= 3.0 * 1.02 and np.abs(acc).max() <= 30.0 * 1.05
        results[dy] = pos[-1]
    moved = results[0.3][1] - 0.1
    assert rest_reach(0.1, LIMITS) < moved < 30.0 * 0.1**2 / 4, results[0.3]
    expect = _rule_landing([0.3, 0.1], [0.3, 0.4], 0.1, period)
    assert moved == pytest.approx(expect[1] - 0.1, abs=1e-3)
    assert results[0.01][1] == pytest.approx(0.11, abs=1e-3)


def test_yardstick_obeys_the_reach():
    """The capturability yardstick's first step within the swing's reach: a push late in
    the swing is limited by it, one early in the swing is not."""
    from drake_dcm.apps.sweep import Case, capturability_limit
    s = load_scenario("paper_comparison")
    off = validate(dc.replace(s, mpc=dc.replace(s.mpc, step_limits=dc.replace(
        s.mpc.step_limits, swing_max_speed=0.0, swing_max_acceleration=0.0))))
    early = [capturability_limit(x, Case("cop+steps+cmp", "left", 1.1, 0.0)) for x in (s, off)]
    late = [capturability_limit(x, Case("cop+steps+cmp", "left", 1.5, 0.0)) for x in (s, off)]
    assert early[0] == pytest.approx(early[1])
    assert late[0] < 0.8 * late[1]
