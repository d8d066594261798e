"""The MPC keeps its state in the Context (Drake's rule): a cloned Context branches it.

* the LIPM loop cloned mid-run (around the push) and advanced tick by tick next to the
  original gives identical states and outputs;
* a clone advanced only after the original has run further, and a fresh Context of
  the same diagram, match a fresh run: nothing of a run stays in the systems;
* the same with the ADMM path alone (OSQP's rho and iterate are state or cache);
* ``pin_landed_feet``: the landed footholds pinned to the measured feet, in the state,
  and the CoP memory clamped into the moved support box.
"""
import dataclasses as dc

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_dcm.model.gait import FootstepPlan
from drake_dcm.model.height import HeightPlan
from drake_dcm.mpc.tick import MpcTick
from drake_dcm.stations.lipm_station import build_lipm
from drake_dcm.systems.dcm_mpc_controller import DcmMpcController
from drake_dcm.systems.lipm_plant import LipmPlant


def _same(a, b, where=""):
    """Equal, field by field (arrays bit for bit), for the MPC's state objects."""
    if dc.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dc.fields(a):
            _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        assert np.array_equal(a, b, equal_nan=True), where
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
    elif hasattr(a, "D") and hasattr(a, "fA"):         # the solver's fixed Scaling
        for k in ("D", "E", "fP", "fA"):
            assert np.array_equal(getattr(a, k), getattr(b, k)), f"{where}.{k}"
    else:
        assert a == b, (where, a, b)


def _check_same(ctrl, ca, cb, plant):
    """The two root contexts hold the same state: the plant's, the MPC's and its outputs
    (all but the wall times of the solves)."""
    assert ca.get_time() == cb.get_time()
    xa = plant.GetMyContextFromRoot(ca).get_discrete_state()
    xb = plant.GetMyContextFromRoot(cb).get_discrete_state()
    for i in range(xa.num_groups()):
        assert np.array_equal(xa.get_vector(i).CopyToVector(), xb.get_vector(i).CopyToVector())
    sa = ctrl.mpc_state(ctrl.GetMyContextFromRoot(ca))
    sb = ctrl.mpc_state(ctrl.GetMyContextFromRoot(cb))
    # (the diagnostics of the last solve are wall times: all but them)
    _same(dc.replace(sa, output=dc.replace(sa.output, solve_time=0.0, solution=None), last=None),
          dc.replace(sb, output=dc.replace(sb.output, solve_time=0.0, solution=None), last=None))
    for x, y in ((sa.last, sb.last), (sa.output.solution, sb.output.solution)):
        assert (x is None) == (y is None)
        if x is not None:
            assert np.array_equal(x.psi, y.psi) and np.array_equal(x.slots, y.slots)
            assert (x.ok, x.status, x.iterations) == (y.ok, y.status, y.iterations)
    for name in ("desired_dcm", "desired_cop", "desired_hdot", "footsteps", "status"):
        port = ctrl.GetOutputPort(name)
        va, vb = port.Eval(ctrl.GetMyContextFromRoot(ca)), port.Eval(ctrl.GetMyContextFromRoot(cb))
        if name == "status":
            va, vb = np.delete(va, 1), np.delete(vb, 1)      # (its solve time: wall time)
        assert np.array_equal(va, vb), name


def _lipm(s):
    diagram, parts = build_lipm(s, log=False)
    return diagram, parts["controller"], parts["plant"]


def _advance(diagram, context, t):
    sim = Simulator(diagram, context)
    sim.Initialize()
    sim.AdvanceTo(t)
    return sim


def _admm_only(s):
    s.mpc.solver.active_set_iters = s.mpc.solver.active_set_after = 0
    return s


@pytest.mark.parametrize("solver", ["default", "admm_only"])
def test_cloned_context_branches_the_lipm_loop(comparison, solver):
    s = comparison if solver == "default" else _admm_only(comparison)
    s.push.force = [0.0, 260.0]
    period = s.mpc.period
    # mid-tick times (a new Simulator on a context at a tick time would not redo that
    # tick's events); the push acts over [1.1, 1.2)
    t1, t2 = 1.125, 1.455
    diagram, ctrl, plant = _lipm(s)
    fresh = diagram.CreateDefaultContext()
    _advance(diagram, fresh, t2)              # the reference: one run from the start

    root = diagram.CreateDefaultContext()
    sim = _advance(diagram, root, t1)
    clone, late = root.Clone(), root.Clone()
    other = Simulator(diagram, clone)
    other.Initialize()
    for k in range(int(t1 / period) + 1, int(t2 / period)):
        t = (k + 0.5) * period                 # mid-tick: both branches' outputs
        sim.AdvanceTo(t)
        other.AdvanceTo(t)
        _check_same(ctrl, root, clone, plant)
    sim.AdvanceTo(t2)
    other.AdvanceTo(t2)
    _check_same(ctrl, root, fresh, plant)
    # Advanced only now, after the original (and the fresh run) went on to t2, from the
    # caches they left behind:
    _advance(diagram, late, t2)
    _check_same(ctrl, late, fresh, plant)
    # ... and the whole run again from a new default context of the same diagram
    again = diagram.CreateDefaultContext()
    _advance(diagram, again, t2)
    _check_same(ctrl, again, fresh, plant)
    state = ctrl.mpc_state(ctrl.GetMyContextFromRoot(fresh))
    assert state.output.status == 0 and state.solver.warm is not None
    if solver == "admm_only":
        assert state.output.solution.osqp_status is not None        # ADMM solved the ticks


def _pinned_loop(s, feet):
    """LipmPlant -> DcmMpcController(pin_landed_feet) with ``feet`` (6: left xyz, right
    xyz) as the measured sole centres."""
    plan = FootstepPlan.from_scenario(s)
    height = HeightPlan.from_scenario(s, plan)
    b = DiagramBuilder()
    ctrl = b.AddNamedSystem("mpc", DcmMpcController(MpcTick(s, plan, height),
                                                    pin_landed_feet=True))
    plant = b.AddNamedSystem("lipm", LipmPlant(s, plan, height))
    measured = b.AddSystem(ConstantVectorSource(np.asarray(feet, dtype=float)))
    b.Connect(measured.get_output_port(), ctrl.GetInputPort("feet_measured"))
    b.Connect(plant.GetOutputPort("com_state"), ctrl.GetInputPort("com_state"))
    for name in ("desired_cop", "desired_hdot", "footsteps"):
        b.Connect(ctrl.GetOutputPort(name), plant.GetInputPort(name))
    zero = b.AddSystem(ConstantVectorSource(np.zeros(3)))
    b.Connect(zero.get_output_port(), plant.GetInputPort("external_force"))
    return b.Build(), ctrl, plant, plan


def test_landed_feet_are_pinned_in_the_state(comparison):
    s = comparison
    plan = FootstepPlan.from_scenario(s)
    assert plan.sides[2] == "left"                   # the first step is the left foot's
    left = plan.nominal[2] + [0.012, -0.008]         # it lands 12 mm ahead, 8 mm inwards
    feet = [*left, 0.0, *plan.nominal[1], 0.0]
    diagram, ctrl, plant, plan = _pinned_loop(s, feet)
    td = float(plan.touchdown[0])
    root = diagram.CreateDefaultContext()
    sim = _advance(diagram, root, td - 0.045)
    before = ctrl.mpc_state(ctrl.GetMyContextFromRoot(root))
    assert before.landings == ()                    # nothing pinned before its touchdown
    clone = root.Clone()
    sim.AdvanceTo(td + 0.105)
    cctx = ctrl.GetMyContextFromRoot(root)
    state = ctrl.mpc_state(cctx)
    (landing,) = state.landings
    assert landing.step == 0 and td - 1e-9 <= landing.t < td + s.mpc.period
    assert np.array_equal(landing.measured, left)
    assert np.abs(landing.planned - plan.nominal[2]).max() < 0.02     # the MPC's, adjusted
    # the MPC's foothold, and its footsteps output, are the measured landing from then on
    assert np.array_equal(state.footholds[2], left)
    steps = ctrl.GetOutputPort("footsteps").Eval(cctx).reshape(-1, 3)
    assert np.array_equal(steps[0, :2], left)
    assert state.output.status == 0 and state.failures == 0
    # the branch from before the landing pins the same way
    _advance(diagram, clone, td + 0.105)
    _check_same(ctrl, clone, root, plant)


def test_pinning_clamps_the_cop_memory_into_the_support_box(comparison):
    """A pin moves the support box; the MPC's CoP memory outside it is clamped back
    (a new state: the given one is not written), and counted."""
    tick = MpcTick(comparison)
    plan = tick.plan
    td = float(plan.touchdown[0])
    s0 = tick.initial_state()
    memory = np.array([[0.0, 0.5, 0.0], [0.0, -0.4, 0.0]])     # far outside any foot
    memory.flags.writeable = False
    s0 = dc.replace(s0, memory=memory)
    feet = [*(plan.nominal[2] + 0.01), 0.0, *plan.nominal[1], 0.0]
    s1 = tick.pin_landings(s0, td, feet)
    assert s1.cop_clamps == 1 and len(s1.landings) == 1
    assert np.array_equal(s0.memory, memory) and s0.landings == ()
    lo, hi = plan.support_box(td, s1.footholds)
    assert np.all(s1.memory[:, 1] >= lo) and np.all(s1.memory[:, 1] <= hi)
    assert np.array_equal(s1.memory[:, [0, 2]], memory[:, [0, 2]])
    # once pinned, not again; a memory inside the box is kept as it is
    s2 = tick.pin_landings(s1, td + 0.01, [0.0] * 6)
    assert s2 is s1
    # non-finite feet pin nothing
    assert tick.pin_landings(s0, td, [np.nan] * 6).landings == ()


class _FirstTickFails:
    """An MPC whose first solve fails for real (no warm start left, streak 1)."""

    def __init__(self, mpc):
        self.mpc, self.calls = mpc, 0

    def solve(self, d, state=None):
        sol = self.mpc.solve(d, state)
        self.calls += 1
        if self.calls == 1:
            failed = dc.replace(sol.solver_state, warm=None, streak=1)
            sol = dc.replace(sol, ok=False, psi=np.full_like(sol.psi, np.nan),
                             solver_state=failed)
        return sol


@pytest.mark.parametrize("case", ["default", "admm_only", "first_tick_fails"])
def test_step_is_a_function_of_its_state(comparison, case):
    """MpcTick.step from a state kept earlier gives, after the tick object has solved
    other ticks (its caches and OSQP's workspace moved on), exactly what it gave then."""
    from drake_dcm.apps.bench import record_states
    from drake_dcm.mpc.sparse_qp import SparseDcmMpc
    s = _admm_only(comparison) if case != "default" else comparison
    times, xs = record_states(s)
    sel = slice(int(round(1.05 / s.mpc.period)), int(round(1.35 / s.mpc.period)))
    times, xs = times[sel], xs[sel]
    if case == "first_tick_fails":
        tick = MpcTick(s, mpc_factory=lambda b: _FirstTickFails(
            SparseDcmMpc.for_problem(b, s.mpc.weights, s.mpc.solver)))
    else:
        tick = MpcTick(s)
    states, outs = [tick.initial_state()], []
    for t, x in zip(times, xs):
        st, out = tick.step(states[-1], float(t), x)
        states.append(st)
        outs.append(out)
    if case == "first_tick_fails":
        assert outs[0].status == 1 and states[1].solver.warm is None    # the next tick is cold
    for j in (len(times) - 1, 1, len(times) // 2):
        st, out = tick.step(states[j], float(times[j]), xs[j])
        _same(dc.replace(st, output=None, last=None), dc.replace(states[j + 1], output=None,
                                                                 last=None), f"tick {j}")
        for f in ("dcm", "com", "cop", "cmp", "hdot", "h", "footsteps", "status", "iterations"):
            assert np.array_equal(getattr(out, f), getattr(outs[j], f)), (j, f)
