"""Shared by the tests of the MPC's constraints: a closed-loop reduced-model run that keeps
every plan the MPC made (its own solutions, before the plant clips anything)."""
import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from drake_dcm.config.load import load_scenario
from drake_dcm.stations.lipm_station import build_lipm


def quick_comparison():
    """paper_comparison with a shorter horizon and settle time (quick runs), solved
    exactly: a capped ADMM iterate is never accepted as it is (the active-set solve
    finishes it, or the tick fails and makes no plan), so a plan's constraints hold to
    round-off."""
    s = load_scenario("paper_comparison")
    s.sim.settle_time = 0.8
    s.mpc.horizon_samples = 50
    s.mpc.solver.accept_prim = 1e-7
    return s


def planned_run(s):
    """The closed loop of ``s`` on the reduced model: (plan, [MpcSolution of every tick
    that solved], fell, final MpcState). The plans are read from the controller's
    Context after every plant step."""
    diagram, parts = build_lipm(s, log=False)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    ctrl, plant = parts["controller"], parts["plant"]
    cctx, pctx = ctrl.GetMyContextFromRoot(ctx), plant.GetMyContextFromRoot(ctx)
    plans = []

    def monitor(root):
        last = ctrl.mpc_state(cctx).last
        if last is not None and (not plans or plans[-1] is not last):
            plans.append(last)
        if plant.fallen(pctx):
            return EventStatus.ReachedTermination(plant, "fell")
        return EventStatus.Succeeded()

    sim.set_monitor(monitor)
    sim.Initialize()
    sim.AdvanceTo(parts["plan"].duration + s.sim.settle_time)
    return parts["plan"], plans, plant.fallen(pctx), ctrl.mpc_state(cctx)


def touchdown_sample(times, t_touchdown) -> int:
    """The horizon sample nearest to a touchdown (the earlier one on a tie), -1 when the
    touchdown lies beyond the horizon."""
    if t_touchdown > times[-1] + 1e-9:
        return -1
    return int(np.argmin(np.abs(np.asarray(times) - t_touchdown)))
