"""LipmPlant: the reduced model the MPC is proven on (eqs. 1, 5, 7 with the real support polygon)."""
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_dcm.model.gait import FootstepPlan, distance_outside
from drake_dcm.model.height import HeightPlan
from drake_dcm.systems.lipm_plant import LipmPlant



def _plant(s):
    plan = FootstepPlan.from_scenario(s)
    height = HeightPlan.from_scenario(s, plan)
    return plan, height, LipmPlant(s, plan, height)


def _fix(system, context, values):
    for name, v in values.items():
        system.GetInputPort(name).FixValue(context, np.asarray(v, dtype=float))


def _closed_loop(s, block):
    from drake_dcm.stations.lipm_station import build_lipm
    diagram, parts = build_lipm(s, log=False, block=block)
    sim = Simulator(diagram)
    plant = parts["plant"]
    ctx = plant.GetMyContextFromRoot(sim.get_context())
    sim.Initialize()
    return sim, plant, ctx


def test_lipm_plant_equilibrium_and_push(comparison):
    plan, height, plant = _plant(comparison)
    ctx = plant.CreateDefaultContext()
    steps = plan.nominal[2:]
    _fix(plant, ctx, {"desired_cop": [0.0, 0.0], "desired_hdot": [0.0, 0.0],
                      "footsteps": np.column_stack([steps, np.zeros(len(steps))]).ravel(),
                      "external_force": [90.0, 0.0, 0.0]})
    sim = Simulator(plant, ctx)
    sim.AdvanceTo(0.1)
    com = plant.GetOutputPort("com_state").Eval(ctx)
    # CoM starts on the CoP at rest: only the push moves it, x = (F/m)/w^2 (cosh(wt) - 1).
    w = math.sqrt(9.81 / 0.85)
    assert com[0] == pytest.approx((1.0 / w**2) * (math.cosh(w * 0.1) - 1.0), rel=1e-6)
    assert abs(com[1]) < 1e-12 and com[2] == pytest.approx(0.85)


def test_lipm_plant_clips_cop_and_hdot(comparison):
    plan, height, plant = _plant(comparison)
    ctx = plant.CreateDefaultContext()
    steps = plan.nominal[2:]
    _fix(plant, ctx, {"desired_cop": [1.0, 0.0], "desired_hdot": [0.0, 500.0],
                      "footsteps": np.column_stack([steps, np.zeros(len(steps))]).ravel(),
                      "external_force": [0.0, 0.0, 0.0]})
    sim = Simulator(plant, ctx)
    sim.AdvanceTo(0.01)
    cop = plant.GetOutputPort("cop").Eval(ctx)
    assert distance_outside(plan.support_polygon(0.0), cop) < 1e-12
    assert cop[0] == pytest.approx(plan.foot_half[0])
    hdot = plant.GetOutputPort("hdot").Eval(ctx)
    assert hdot[1] == pytest.approx(comparison.robot.hdot_max)
    cmp = plant.GetOutputPort("cmp").Eval(ctx)
    assert cmp[0] == pytest.approx(cop[0] + hdot[1] / (comparison.robot.mass * 9.81))
    sim.AdvanceTo(1.0)   # the momentum budget saturates: Hdot falls to zero
    assert abs(plant.GetOutputPort("angular_momentum").Eval(ctx)[1]) == pytest.approx(
        comparison.robot.h_max)
    assert plant.GetOutputPort("hdot").Eval(ctx)[1] == pytest.approx(0.0, abs=1e-9)


def test_lipm_plant_places_foot_at_adjusted_step(comparison):
    plan, height, plant = _plant(comparison)
    ctx = plant.CreateDefaultContext()
    steps = np.column_stack([plan.nominal[2:], np.zeros(plan.n_steps)])
    steps[0, :2] += [0.07, 0.03]
    _fix(plant, ctx, {"desired_cop": plan.cop_reference(0.0), "desired_hdot": [0.0, 0.0],
                      "footsteps": steps.ravel(), "external_force": [0.0, 0.0, 0.0]})
    sim = Simulator(plant, ctx)
    sim.AdvanceTo(plan.touchdown[0] + 0.01)
    feet = plant.GetOutputPort("feet").Eval(ctx)
    assert np.allclose(feet[:2], steps[0, :2])
    ctx2 = plant.CreateDefaultContext()
    _fix(plant, ctx2, {"desired_cop": [0, 0], "desired_hdot": [0, 0], "footsteps": steps.ravel(),
                       "external_force": [0, 0, 0]})
    ctx2.SetTime(plan.liftoff[0] + 0.1)
    assert np.all(np.isnan(plant.GetOutputPort("feet").Eval(ctx2)[:3]))   # left foot in the air


@pytest.mark.parametrize("mode,force,start,duration", [
    ("cop+steps", [0.0, 330.0], 1.1037, 0.0571),     # a push off the controller's grid
    ("cop+steps+cmp", [900.0, 0.0], 1.1, 0.1),       # falls
])
def test_lipm_plant_block_mode_is_the_per_step_plant(comparison, mode, force, start, duration):
    """One event per controller tick (block mode) does the plant's per-step events bit
    for bit: the closed-loop state is identical at every tick, through footstep
    touchdowns, a push that starts and ends between ticks, and a fall."""
    import dataclasses as dc
    s = dc.replace(comparison, mpc=dc.replace(comparison.mpc, mode=mode),
                   push=dc.replace(comparison.push, force=force, start=start, duration=duration))
    sim1, p1, c1 = _closed_loop(s, 1)
    simk, pk, ck = _closed_loop(s, 10)
    pk.set_force(pk.GetMyMutableContextFromRoot(simk.get_mutable_context()), force)
    period, landed = s.mpc.period, 0
    for k in range(1, 330):
        sim1.AdvanceTo(k * period)
        simk.AdvanceTo(k * period)
        x1, xk = p1._xv(c1), pk._xv(ck)
        assert np.array_equal(x1, xk), (k * period, np.flatnonzero(x1 != xk))
        landed = max(landed, int(p1.placed(x1).sum()))
    fell = p1.GetOutputPort("fallen").Eval(c1)[0] > 0.5
    assert fell == (force[0] > 0)
    assert fell or landed == p1.nf               # (the two initial feet count as landed)
