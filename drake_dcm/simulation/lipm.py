"""Runs of the reduced model: ``run_lipm`` simulates the closed loop of
:func:`drake_dcm.stations.lipm_station.build_lipm` to the end of the plan plus the
settle time (or until a fall) and returns its loggers (see
:mod:`drake_dcm.evaluation.log` for the log keys and
:mod:`drake_dcm.evaluation.verdict` for the verdict).
``run_lipm_verdict`` is the sweep's lean run: no loggers, and it may stop early once
the robot is captured for good. :class:`SharedPrefix` gives the same verdicts for runs
that differ only in the push force, simulating their common part once.
"""
from __future__ import annotations

import dataclasses as dc
import math
import time

from pydrake.systems.analysis import InitializeParams, Simulator, SimulatorStatus
from pydrake.systems.framework import EventStatus

from drake_dcm.config.scenario import Scenario
from drake_dcm.model.gait import FootstepPlan
from drake_dcm.evaluation.verdict import capture, early_capture, reached_end
from drake_dcm.stations.lipm_station import build_lipm


def run_lipm(s: Scenario, mpc_factory=None) -> dict:
    diagram, parts = build_lipm(s, mpc_factory)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant, plan = parts["plant"], parts["plan"]
    pctx = plant.GetMyContextFromRoot(ctx)

    def monitor(root):
        if plant.fallen(pctx):
            return EventStatus.ReachedTermination(plant, "fell")
        return EventStatus.Succeeded()

    sim.set_monitor(monitor)
    sim.Initialize()
    t_end = plan.duration + s.sim.settle_time
    wall = time.perf_counter()
    sim.AdvanceTo(t_end)
    wall = time.perf_counter() - wall
    logs = {k: lg.FindLog(ctx) for k, lg in parts["loggers"].items()}
    ctrl = parts["controller"]
    return dict(scenario=s, plan=plan, height=parts["height"], logs=logs, tick=ctrl.tick,
                mpc_state=ctrl.mpc_state(ctrl.GetMyContextFromRoot(ctx)), wall_time=wall,
                t_end=ctx.get_time())


_TERMINATED = SimulatorStatus.ReturnReason.kReachedTerminationCondition


def _on_grid(t: float, period: float) -> bool:
    return abs(t / period - round(t / period)) < 1e-9


class _LeanRun:
    """The sweep's lean run of one scenario: no loggers, a monitor that ends it at a
    fall or (``early_stop``) at early capture; it can be advanced in pieces.

    Early capture: once every footstep has landed, the DCM lying ``sim.capture_depth``
    inside the final support polygon means the CoP alone can hold it (0-step
    capturability, Koolen 2012), so the rest of the run cannot fall; checked from
    ``sim.capture_delay`` after the last touchdown.

    The plant runs in block mode (one event per controller tick, the same steps bit
    for bit; see :class:`LipmPlant`) where everything the run reads between events
    falls on the controller ticks: the early-capture checks and the end time.
    ``block=1`` forces the plant's per-step events."""

    def __init__(self, s: Scenario, early_stop: bool, block: int | None = None):
        plan = FootstepPlan.from_scenario(s)
        self.next_check = (plan.touchdown[-1] if plan.n_steps else 0.0) + s.sim.capture_delay
        self.t_end = plan.duration + s.sim.settle_time
        if block is None:
            K = s.mpc.period / s.sim.plant_period
            block = int(round(K))
            if (block < 2 or abs(K - block) > 1e-9 or not _on_grid(self.t_end, s.mpc.period)
                    or not _on_grid(self.next_check, s.mpc.period)):
                block = 1
        self.block = block
        # memoise: the cases of a SharedPrefix meet its ticks again
        diagram, parts = build_lipm(s, log=False, block=block, plan=plan, memoise=True)
        self.s, self.early_stop = s, early_stop
        self.sim = Simulator(diagram)
        ctx = self.sim.get_mutable_context()
        self.plant, self.plan, self.height = parts["plant"], parts["plan"], parts["height"]
        self.push, self.controller = parts["push"], parts["controller"]
        self.pctx = self.plant.GetMyContextFromRoot(ctx)
        self.captured = self.ended = False
        self.sim.set_monitor(self._monitor)
        self.sim.Initialize()

    def snapshot(self):
        """The run's state now, to continue from later (:meth:`restore`): a clone of the
        context (every system keeps its state there, the MPC's included) and the run's
        own flags."""
        return self.sim.get_context().Clone(), (self.next_check, self.captured, self.ended)

    def restore(self, snap) -> None:
        ctx, flags = snap
        self.sim.get_mutable_context().SetTimeStateAndParametersFrom(ctx)
        self.next_check, self.captured, self.ended = flags
        self.sim.Initialize(InitializeParams(suppress_initialization_events=True))

    def set_force(self, force) -> None:
        ctx = self.sim.get_mutable_context()
        if self.push is None:
            self.plant.set_force(self.plant.GetMyMutableContextFromRoot(ctx), force)
        else:
            self.push.set_force(self.push.GetMyMutableContextFromRoot(ctx), force)

    def before_push(self) -> float:
        """The latest time the run can be advanced to with no plant step having read
        the push force yet (half a step before the event that first reads it)."""
        dt, K = self.s.sim.plant_period, self.block
        first = math.ceil((self.s.push.start - 1e-9) / dt - 1e-9)    # first step it can act on
        if K == 1:
            t = (first - 0.5) * dt
        else:
            t = (first // K * K + 0.5) * dt          # the event of step first is at (first//K*K + 1) dt
        return min(max(0.0, t), self.t_end)

    def _dcm_and_polygon(self, t):
        com = self.plant.GetOutputPort("com_state").Eval(self.pctx)
        w = float(self.height.omega(t))
        return (com[:2] + com[3:5] / w, com[3:5],
                self.plant.support_polygon(self.pctx))

    def _monitor(self, root):
        if self.plant.fallen(self.pctx):
            return EventStatus.ReachedTermination(self.plant, "fell")
        t = root.get_time()
        if self.early_stop and t >= self.next_check - 1e-12 and self.plant.all_landed(self.pctx):
            self.next_check = t + self.s.mpc.period
            dcm, _, poly = self._dcm_and_polygon(t)
            if early_capture(poly, dcm, self.s.sim.capture_depth):
                self.captured = True
                return EventStatus.ReachedTermination(self.plant, "captured")
        return EventStatus.Succeeded()

    def advance(self, t: float) -> None:
        if not self.ended:
            self.ended = self.sim.AdvanceTo(t).reason() == _TERMINATED

    def verdict(self) -> dict:
        """Runs to the end (or the termination) and judges it: see run_lipm_verdict."""
        self.advance(self.t_end)
        t = self.sim.get_context().get_time()
        fallen = self.plant.GetOutputPort("fallen").Eval(self.pctx)
        out = dict(t_end=t, stopped_early=self.captured)
        if fallen[0] > 0.5:
            # (the run ends at the fall, or in block mode at the next controller tick)
            return dict(out, t_end=float(fallen[1]), recovered=False, fell_at=float(fallen[1]))
        if self.captured:
            return dict(out, recovered=True, fell_at=None)
        dcm, com_vel, poly = self._dcm_and_polygon(t)
        sim = self.s.sim
        ok = reached_end(False, t, self.t_end) and capture(
            poly, dcm, com_vel, sim.capture_tolerance, sim.capture_speed).captured
        return dict(out, recovered=bool(ok), fell_at=None)


def run_lipm_verdict(s: Scenario, early_stop: bool = True) -> dict:
    """(recovered, fell_at, t_end, stopped_early) of one run, without loggers.

    Without ``early_stop`` it is the verdict of :func:`drake_dcm.evaluation.metrics.summarize`:
    no fall until the end of the plan plus the settle time, and then the DCM within
    ``capture_tolerance`` of the support polygon and the CoM slower than
    ``capture_speed``. With it the run also ends, recovered, as soon as the early
    capture rule above holds (tests check both give the same verdicts)."""
    return _LeanRun(s, early_stop).verdict()


class SharedPrefix:
    """:func:`run_lipm_verdict` for runs that differ only in the push force, exactly.

    The force acts from ``push.start`` on and the MPC does not know it, so all such runs
    are one simulation up to there. It is advanced once, to before the first plant step
    that reads the force (:meth:`_LeanRun.before_push`), and its state is kept
    (:meth:`_LeanRun.snapshot`); each force's run restores it and goes on from there.
    The last ``keep`` prefixes are kept (a sweep has one per mode and push start), and
    the verdict of a force already run is reused. Not thread-safe: one per thread."""

    def __init__(self, keep: int = 8):
        self.keep = keep
        self.prefixes: dict[str, tuple[_LeanRun, dict]] = {}     # least recently used first

    def verdict(self, s: Scenario, early_stop: bool = True) -> dict:
        # The scenario without its force, as text: repr round-trips every float exactly.
        key = repr((dc.replace(s, push=dc.replace(s.push, force=[0.0, 0.0])), early_stop))
        if key not in self.prefixes:
            run = _LeanRun(s, early_stop)
            run.advance(run.before_push())
            # A run that ended before the push (a fall, or captured) is every force's.
            snap = None if run.ended else run.snapshot()
            self.prefixes[key] = run, snap, {}
            if len(self.prefixes) > self.keep:
                del self.prefixes[next(iter(self.prefixes))]
        run, snap, verdicts = self.prefixes[key] = self.prefixes.pop(key)
        force = tuple(float(v) + 0.0 for v in s.push.force)    # + 0.0: -0.0 is 0.0
        if force not in verdicts:
            if snap is not None:
                run.restore(snap)
                run.set_force(force)
            verdicts[force] = run.verdict()
        return dict(verdicts[force])
