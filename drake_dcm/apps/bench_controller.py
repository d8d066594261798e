"""``drake-dcm bench --controller``: what the controller costs per simulated second, and
which system spends it.

Humanoid. The walking controller subdiagram exactly as both the simulation and the
controller process build it (:func:`~drake_dcm.stations.walking_controller.add_walking_controller`:
estimator, MPC, DCM tracking law, swing-foot trajectory, whole-body QP) is stepped over
a recorded humanoid state trajectory: the plant state of a closed-loop
``simulate --model humanoid`` run at every WBC period (recorded here, or read from a
``simulate --log`` file with ``--states``), fixed on its input before the step that
reads it, so the controller computes what it computed in that run.

Reduced model. The DcmMpcController alone, stepped over the CoM states of a closed-loop
LIPM run at its tick times.

Per-system shares. While the systems are built, every callback they declare (events,
output ports, cache entries) is wrapped in a timer keyed by the system's module; a
callback that evaluates another system's output (an input port) pauses its own timer,
so each system is charged only its own time. The timers read the thread's CPU clock
(a loaded machine preempts the process; CPU time does not count the wait), and cost
about a microsecond per call, charged to the callee. What is left of the process CPU
time is Drake's C++ framework (event dispatch, the C++ systems, port evaluation, the
LCM receive thread) and the replay loop; the process diagram's figures leave out the
replay's encoding and sending of the states (``replay_cpu_per_sim_s``). The MPC tick
and the WBC update are the inclusive CPU time of their events (upstream outputs they
evaluate included); the WBC solve is its own QP solve's CPU time (its ``status``).
"""
from __future__ import annotations

import contextlib
import copy
import sys
import time
from collections import defaultdict

import numpy as np

from drake_dcm.evaluation.stats import summary_stats

_DECLARES = ("DeclarePeriodicDiscreteUpdateEvent", "DeclarePeriodicUnrestrictedUpdateEvent",
             "DeclarePeriodicPublishEvent", "DeclareInitializationDiscreteUpdateEvent",
             "DeclareInitializationUnrestrictedUpdateEvent", "DeclareForcedPublishEvent",
             "DeclareVectorOutputPort", "DeclareAbstractOutputPort")


class SystemTimer:
    """Exclusive Python time per system module, and the inclusive duration of every call
    of chosen callbacks (``per_call``: (module, callback name) pairs)."""

    def __init__(self, per_call=()):
        self.total = defaultdict(float)       # module -> s (exclusive)
        self.calls = defaultdict(int)
        self.samples = {key: [] for key in per_call}
        self._stack = []                      # [module, start] of the running callbacks

    def wrap(self, fn, module):
        name = getattr(fn, "__name__", "")
        sample = self.samples.get((module, name))
        stack, total, calls, clock = self._stack, self.total, self.calls, time.thread_time

        def timed(*args):
            now = clock()
            if stack:
                outer = stack[-1]
                total[outer[0]] += now - outer[1]
            entry = [module, now]
            stack.append(entry)
            t_in = now
            try:
                return fn(*args)
            finally:
                now = clock()
                total[module] += now - entry[1]
                calls[module] += 1
                stack.pop()
                if stack:
                    stack[-1][1] = now
                if sample is not None:
                    sample.append(now - t_in)
        return timed

    @contextlib.contextmanager
    def instrument(self):
        """Within: every LeafSystem built has its callbacks timed."""
        # every binding first: a pydrake module initialised later would find the
        # patched methods and refuse to add its overloads
        import importlib
        importlib.import_module("pydrake.all")
        from pydrake.systems import framework
        LeafSystem = framework.LeafSystem
        saved = {n: getattr(LeafSystem, n) for n in _DECLARES}

        def patch(name):
            orig = saved[name]

            def declare(system, *args, **kw):
                mod = type(system).__module__
                args = [self.wrap(a, mod) if callable(a) and not isinstance(a, type) else a
                        for a in args]
                kw = {k: self.wrap(v, mod) if callable(v) and k in ("calc", "update", "publish")
                      else v for k, v in kw.items()}
                return orig(system, *args, **kw)
            return declare
        producers = {}
        for mod_name, mod in list(sys.modules.items()):
            if mod_name.startswith("drake_dcm.systems.") and hasattr(mod, "ValueProducer"):
                producers[mod] = mod.ValueProducer

                def producer(allocate, calc, _orig=mod.ValueProducer, _mod=mod_name):
                    return _orig(allocate=allocate, calc=self.wrap(calc, _mod))
                mod.ValueProducer = producer
        try:
            for n in _DECLARES:
                setattr(LeafSystem, n, patch(n))
            yield self
        finally:
            for n, f in saved.items():
                setattr(LeafSystem, n, f)
            for mod, f in producers.items():
                mod.ValueProducer = f

    def reset(self):
        self.total.clear()
        self.calls.clear()
        for v in self.samples.values():
            v.clear()


def _short(module: str) -> str:
    return module.rsplit(".", 1)[-1]


def record_humanoid_states(s):
    """(t, x) of a closed-loop humanoid run: the plant state at every WBC period."""
    from drake_dcm.simulation.humanoid import run_humanoid
    log = run_humanoid(s)
    return np.asarray(log["t"]), np.hstack([log["q"], log["v"]])


def record_lipm_states(s):
    """(t (M,), com_state (M, 6)) at the MPC tick times of a closed-loop LIPM run."""
    from drake_dcm.simulation.lipm import run_lipm
    run = run_lipm(s)
    log = run["logs"]["com_state"]
    ts, xs = log.sample_times(), log.data().T
    tt = np.arange(0.0, run["t_end"] - 1e-9, s.mpc.period)
    idx = np.minimum(np.searchsorted(ts, tt - 1e-9), len(ts) - 1)
    return tt, xs[idx]


def load_states(path):
    z = np.load(path)
    if not {"t", "q", "v"} <= set(z.files):
        from drake_dcm.errors import UserError
        raise UserError(f"--states: {path} has no t, q, v (a `simulate --model humanoid "
                        "--log` file)")
    return np.asarray(z["t"]), np.hstack([z["q"], z["v"]])


def humanoid_controller(s, times, states, warmup: float = 0.2):
    """The controller subdiagram over the recorded (times, states); the figures."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from drake_dcm.config.humanoid import humanoid_scenario
    from drake_dcm.model.gait import FootstepPlan
    from drake_dcm.model.height import HeightPlan
    from drake_dcm.stations.hardware_station import controller_plant
    from drake_dcm.stations.walking_controller import add_walking_controller
    from drake_dcm.systems import dcm_mpc_controller, whole_body_controller
    s, _ = humanoid_scenario(s)
    plan = FootstepPlan.from_scenario(s)
    height = HeightPlan.from_scenario(s, plan)
    plant = controller_plant(s)
    mpc_mod, wbc_mod = dcm_mpc_controller.__name__, whole_body_controller.__name__
    timer = SystemTimer(per_call=[(mpc_mod, "_tick"), (wbc_mod, "_discrete_update")])
    b = DiagramBuilder()
    with timer.instrument():
        ctl, parts = add_walking_controller(b, s, plant, plan, height)
    b.ExportInput(ctl.GetInputPort("plant_state"), "plant_state")
    diagram = b.Build()
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    port = diagram.get_input_port(0)
    port.FixValue(root, states[0])
    sim.Initialize()
    cctx = ctl.GetMyContextFromRoot(root)
    wbc_status, mpc_status = ctl.GetOutputPort("wbc_status"), ctl.GetOutputPort("mpc_status")
    wbc_solve, mpc_solve = [], []
    period = s.humanoid.wbc_period
    dt = float(np.median(np.diff(times)))
    if abs(dt - period) > 1e-9:
        from drake_dcm.errors import UserError
        raise UserError(f"the states are {dt * 1e3:g} ms apart; the controller needs one "
                        f"every WBC period ({period * 1e3:g} ms)")
    n = len(times)
    start = None
    last_mpc = -1.0
    for k in range(n - 1):
        if start is None and times[k] >= warmup - 1e-9:
            timer.reset()
            start = (k, time.process_time(), time.perf_counter())
        port.FixValue(root, states[k])
        sim.AdvanceTo(times[k + 1])
        if start is not None:
            w = wbc_status.Eval(cctx)
            wbc_solve.append(w[3])
            m = mpc_status.Eval(cctx)
            t_mpc = np.floor(times[k] / s.mpc.period + 1e-9) * s.mpc.period
            if t_mpc > last_mpc:
                mpc_solve.append(m[1])
                last_mpc = t_mpc
    k0, c0, w0 = start
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    sim_s = times[n - 1] - times[k0]
    return _figures(timer, cpu, wall, sim_s, dict(
        mpc_tick_cpu=timer.samples[(mpc_mod, "_tick")],
        wbc_update_cpu=timer.samples[(wbc_mod, "_discrete_update")],
        wbc_solve_cpu=wbc_solve, mpc_solve_wall=mpc_solve), scenario=s.name)


def hardware_controller(s, times, states, warmup: float = 0.2, paced: bool = False):
    """The controller process's diagram (:func:`~drake_dcm.stations.hardware_station.build_hardware`:
    the LCM interface, the controller subdiagram, the status encoder) on an in-process
    ``memq://`` bus, fed the recorded states as robot_state_t messages at the robot's rate
    (``lcm.state_period``: each state recorded at a WBC period is sent again at every state
    period until the next one, so the process handles as many messages as against a
    robot), stepped to the controller loop's stops
    (:func:`~drake_dcm.apps.controller_process.next_stop`), each state sent before the
    first stop at or after its time: everything the process computes but its real-time
    pacing. The CPU time of encoding and sending those states (the robot's side of the
    link) is not counted. ``paced``: before each stop, sleep until the wall clock reaches
    it on the real-time schedule, as the process waits for the robot: what the sleeps cost
    the work after them is then in the figures (on some machines about as much as the
    work itself)."""
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.analysis import Simulator
    from drake_dcm.lcm_io.joint_map import state_bytes
    from drake_dcm.apps.controller_process import loop_timing, next_stop
    from drake_dcm.stations.hardware_station import build_hardware
    from drake_dcm.systems import dcm_mpc_controller, whole_body_controller
    lcm = DrakeLcm("memq://")
    mpc_mod, wbc_mod = dcm_mpc_controller.__name__, whole_body_controller.__name__
    timer = SystemTimer(per_call=[(mpc_mod, "_tick"), (wbc_mod, "_discrete_update")])
    with timer.instrument():
        diagram, parts = build_hardware(s, lcm, log=False)
    s = parts["scenario"]
    jm = parts["decoder"].jmap
    channel = s.lcm.state_channel
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    step = s.lcm.state_period
    seq = 1
    lcm.Publish(channel, state_bytes(jm, states[0], 0, seq))
    lcm.HandleSubscriptions(0)
    parts["decoder"].preload(root, state_bytes(jm, states[0], 0, seq))
    sim.Initialize()
    start = None
    replay = 0.0        # CPU s of encoding and sending the states: the robot's work
    sent = 0            # states sent after the warm-up
    t0 = times[0]
    n = len(times)
    per_state = max(int(round((times[1] - times[0]) / step)), 1) if n > 1 else 1
    # the robot's states at its rate: each recorded one again until the next one
    stream = [(times[k] - t0 + i * step, k) for k in range(n - 1) for i in range(per_state)]
    t_end = times[-1] - t0
    period, offset = loop_timing(parts)
    j = 0
    wall0 = time.perf_counter()
    while root.get_time() < t_end - 1e-9:
        now = root.get_time()
        if paced:
            rest = wall0 + now - time.perf_counter()
            if rest > 0.0:
                time.sleep(rest)
        # the states the robot has sent by now, then the controller loop's next stop
        while j < len(stream) and stream[j][0] <= now + 1e-9:
            t, k = stream[j]
            j += 1
            if start is None and t >= warmup - 1e-9:
                timer.reset()
                start = (now, time.process_time(), time.perf_counter())
            seq += 1
            c1 = time.thread_time()
            lcm.Publish(channel, state_bytes(jm, states[k], int(round(t * 1e6)), seq))
            if start is not None:
                replay += time.thread_time() - c1
                sent += 1
        sim.AdvanceTo(min(t_end, next_stop(now, period, offset)))
    t_s, c0, w0 = start
    cpu, wall = time.process_time() - c0 - replay, time.perf_counter() - w0
    sim_s = root.get_time() - t_s
    r = _figures(timer, cpu, wall, sim_s, dict(
        mpc_tick_cpu=timer.samples[(mpc_mod, "_tick")],
        wbc_update_cpu=timer.samples[(wbc_mod, "_discrete_update")]), scenario=s.name)
    r["replay_cpu_per_sim_s"] = float(replay / sim_s)     # not in cpu_per_sim_s
    r["states_per_sim_s"] = float(sent / sim_s)
    return r


def lipm_controller(s, warmup: float = 0.2):
    """The DcmMpcController over the CoM states of a closed-loop LIPM run."""
    from pydrake.systems.analysis import Simulator
    from drake_dcm.mpc.tick import MpcTick
    from drake_dcm.systems import dcm_mpc_controller
    from drake_dcm.systems.dcm_mpc_controller import DcmMpcController
    times, states = record_lipm_states(s)
    mod = dcm_mpc_controller.__name__
    timer = SystemTimer(per_call=[(mod, "_tick")])
    with timer.instrument():
        mpc = DcmMpcController(MpcTick(s))
    sim = Simulator(mpc)
    ctx = sim.get_mutable_context()
    port = mpc.GetInputPort("com_state")
    port.FixValue(ctx, states[0])
    sim.Initialize()
    status = mpc.GetOutputPort("status")
    solve = []
    start = None
    for k in range(len(times) - 1):
        if start is None and times[k] >= warmup - 1e-9:
            timer.reset()
            start = (k, time.process_time(), time.perf_counter())
        port.FixValue(ctx, states[k])
        sim.AdvanceTo(times[k + 1])
        if start is not None:
            solve.append(status.Eval(ctx)[1])
    k0, c0, w0 = start
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    return _figures(timer, cpu, wall, times[-1] - times[k0],
                    dict(mpc_tick_cpu=timer.samples[(mod, "_tick")], mpc_solve_wall=solve),
                    scenario=s.name)


def _figures(timer, cpu, wall, sim_s, samples, scenario):
    shares = {_short(m): v / sim_s for m, v in sorted(timer.total.items(), key=lambda kv: -kv[1])}
    python = sum(timer.total.values())
    return dict(scenario=scenario, simulated_s=float(sim_s), cpu_s=float(cpu),
                wall_s=float(wall), cpu_per_sim_s=float(cpu / sim_s),
                systems_cpu_per_sim_s=shares,
                framework_cpu_per_sim_s=float(max(cpu - python, 0.0) / sim_s),
                calls_per_sim_s={_short(m): c / sim_s for m, c in timer.calls.items()},
                timings_ms={k: summary_stats(v, "ms") for k, v in samples.items()},
                samples={k: len(v) for k, v in samples.items()})


def print_figures(title, r, out=sys.stdout):
    print(f"{title}: {r['simulated_s']:.2f} s simulated in {r['wall_s']:.2f} s wall, "
          f"{r['cpu_per_sim_s']:.3f} CPU-s per simulated s", file=out)
    for name, v in r["systems_cpu_per_sim_s"].items():
        print(f"  {name:<28} {v:7.3f} CPU-s/s  ({100 * v / r['cpu_per_sim_s']:4.1f} %, "
              f"{r['calls_per_sim_s'][name]:7.0f} calls/s)", file=out)
    fw = r["framework_cpu_per_sim_s"]
    print(f"  {'Drake framework + loop':<28} {fw:7.3f} CPU-s/s  "
          f"({100 * fw / r['cpu_per_sim_s']:4.1f} %)", file=out)
    for k, st in r["timings_ms"].items():
        print(f"  {k:<15} median {st['median']:.3f} ms, p99 {st['p99']:.3f} ms, max "
              f"{st['max']:.3f} ms (n={r['samples'][k]})", file=out)
    out.flush()


def run(s, states_file=None, humanoid=True, lipm=True, out=sys.stdout, paced=False):
    """Both benchmarks of scenario ``s``; the figures by name. ``paced``: the process
    diagram once more, paced to real time (:func:`hardware_controller`)."""
    res = {}
    if humanoid:
        if states_file:
            times, states = load_states(states_file)
            print(f"humanoid states: {states_file} ({len(times)} samples)", file=out)
        else:
            print(f"recording a closed-loop humanoid run of {s.name} ...", file=out, flush=True)
            times, states = record_humanoid_states(copy.deepcopy(s))
        res["humanoid"] = humanoid_controller(copy.deepcopy(s), times, states)
        print_figures(f"controller subdiagram ({s.name}, humanoid)", res["humanoid"], out)
        res["process"] = hardware_controller(copy.deepcopy(s), times, states)
        print_figures(f"controller process diagram ({s.name}, LCM interface on memq://, no "
                      "real-time pacing)", res["process"], out)
        if paced:
            res["process_paced"] = hardware_controller(copy.deepcopy(s), times, states,
                                                       paced=True)
            print_figures(f"controller process diagram ({s.name}, paced to real time: it "
                          "sleeps until each stop's time)", res["process_paced"], out)
    if lipm:
        res["lipm"] = lipm_controller(copy.deepcopy(s))
        print_figures(f"DcmMpcController ({s.name}, reduced model)", res["lipm"], out)
    return res
