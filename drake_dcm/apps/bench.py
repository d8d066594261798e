"""`drake-dcm bench` (MPC tick timing; ``--controller``: the whole controller,
:mod:`drake_dcm.apps.bench_controller`; ``--lcm``: the LCM stacks,
:mod:`drake_dcm.apps.bench_lcm`; ``--timing``: the tick with step timing,
:mod:`drake_dcm.apps.bench_timing`).

1. Records a closed-loop sequence of (t, com_state) at the MPC tick times from a
   LIPM simulation of the scenario (with its push).
2. Replays it, for every horizon N and preview-step count, first through
   (a) the fast tick: :class:`drake_dcm.mpc.tick.MpcTick` as the controller runs it
       (vectorised builder + persistent OSQP workspace), everything a tick does;
   then, in a second pass over the same ticks, (b) the naive reference: the per-sample builder
       (:func:`drake_dcm.mpc.reference.build_reference`) + the condensed QP of
       :mod:`drake_dcm.mpc.condensed`, a new MathematicalProgram solved with Drake's
       OsqpSolver, on the SAME TickData the fast tick built;
   checks that the decisions agree to TOLERANCE (the commanded CoP and Hdot, the
   footstep slots), reports the same for the whole planned CoP and Hdot (the plan's
   far end, re-planned every tick, is the least determined part of the QP: it is where
   the solutions differ most), and prints median / p95 / p99 / max microseconds per tick:
   wall time (perf_counter) and the calling thread's CPU time (thread_time, which a
   loaded machine inflates much less; not process_time, which also counts helper
   threads that the naive reference's solver leaves spinning), and the median of each phase of the fast
   tick (builder, constraint/cost values, OSQP update, warm start, OSQP solve,
   projection, extraction; the rest of MpcTick.step is the difference).
3. Times a 10 s closed-loop LIPM simulation of the scenario (real-time factor).
4. With ``--robot``: times the scenario's closed loop on that robot's multibody model
   (real-time factor, WBC solve time per tick).

The horizon time stays the scenario's for every N (only the sampling changes).
"""
from __future__ import annotations

from drake_dcm.errors import UserError
from drake_dcm.evaluation.stats import summary_stats

import copy
import json
import time

import numpy as np

from drake_dcm.model.dynamics import COP, HD

TOLERANCE = 1e-4


def _positive_ints(text: str, name: str) -> list[int]:
    out = []
    for v in str(text).split(","):
        v = v.strip()
        try:
            n = int(v)
        except ValueError:
            raise UserError(f"{name}: expected positive integers, got {v!r}")
        if n <= 0:
            raise UserError(f"{name}: expected positive integers, got {v!r}")
        out.append(n)
    return out


def add_parser(sub):
    p = sub.add_parser("bench", help="time the MPC tick against the naive condensed reference "
                                     "(--controller: the whole controller; --lcm: the LCM "
                                     "stacks)")
    p.add_argument("--horizons", default="50,100,200", help="horizon samples N, comma-separated")
    p.add_argument("--steps", default="3", help="preview steps m, comma-separated")
    p.add_argument("--scenario", default=None,
                   help="default paper_comparison (MPC), paper_fig2 (--controller)")
    p.add_argument("--ticks", type=int, default=300, help="ticks replayed per configuration")
    p.add_argument("--controller", action="store_true",
                   help="the controller subdiagram and the controller process's diagram "
                        "over a recorded humanoid run, and the MPC over a recorded LIPM run: "
                        "CPU per simulated second, per system")
    p.add_argument("--paced", action="store_true",
                   help="--controller: the process diagram once more, paced to real time "
                        "(sleeping until each of its stops, as against a robot)")
    p.add_argument("--states", help="--controller: the humanoid states to replay (a "
                                    "`simulate --model humanoid --log` file; default: "
                                    "recorded first)")
    p.add_argument("--timing", action="store_true",
                   help="the MPC tick with step timing (the scenario's mode + timing) against "
                        "the tick with the plan's timing, over the same recorded ticks")
    p.add_argument("--lcm", action="store_true",
                   help="the LCM stacks between two processes: round trips per second, "
                        "CPU per message, latency")
    p.add_argument("--lcm-url", default="udpm://239.255.76.67:7667?ttl=0",
                   help="--lcm: the URL (default LCM's udpm:// on this host)")
    p.add_argument("--duration", type=float, default=5.0,
                   help="--lcm: s of each test (default 5)")
    p.add_argument("--json", help="write the results to this file")
    from drake_dcm.apps.common import add_robot_argument, add_set_argument
    add_robot_argument(p)
    add_set_argument(p)
    p.set_defaults(func=cmd_bench)
    return p


def record_states(s):
    """(t (M,), com_state (M, 6)) at the MPC tick times of a closed-loop LIPM run."""
    from drake_dcm.apps.bench_controller import record_lipm_states
    return record_lipm_states(s)


def push_window(s, times, states, n: int):
    """``n`` of the recorded ticks (``times``, ``states``): from a little before the push,
    so that it is inside the window; from the start in a run without a push."""
    start = int(max(0, min(len(times) - n, round((s.push.start - 0.5) / s.mpc.period))))
    if s.push.duration == 0.0 or not any(s.push.force):
        start = 0
    return times[start:start + n], states[start:start + n]


def horizon_time(s) -> float:
    from drake_dcm.model.gait import FootstepPlan
    plan = FootstepPlan.from_scenario(s)
    m = s.mpc
    h = m.horizon_time or m.preview_steps * (plan.ssp + plan.middle_dsp)
    return max(h, m.period * m.horizon_samples)


def configure(s, N: int, steps: int):
    from drake_dcm.config.load import validate
    s = copy.deepcopy(s)
    s.mpc.preview_steps = steps
    s.mpc.horizon_time = horizon_time(s)
    s.mpc.horizon_samples = N
    return validate(s)


def _stats(us):
    return summary_stats(us)


def replay(s, times, states, naive: bool = True):
    """Replay (t, com_state) through the fast tick, then (optionally) the naive reference.

    The two run in separate passes over the same ticks: interleaved, the naive
    reference's solver threads and its memory traffic would inflate the fast tick's own
    time. The naive pass solves, for every tick, the
    problem the fast tick was given (same arguments to the builder)."""
    from drake_dcm.mpc.condensed import CondensedDcmMpc
    from drake_dcm.mpc.reference import build_reference
    from drake_dcm.mpc.tick import OK, MpcTick
    fast = MpcTick(s)
    state = fast.initial_state()
    b = fast.builder
    seen = {}
    build = b.build

    def spy(t, psi0, footholds, estimate=None, tp=None):
        if naive:
            seen["args"] = (t, np.array(psi0), np.array(footholds),
                            None if estimate is None else np.array(estimate))
        t0 = time.perf_counter()
        out = build(t, psi0, footholds, estimate, tp)
        seen["build"] = time.perf_counter() - t0
        return out
    b.build = spy
    t_fast, t_cpu, t_naive, iters = [], [], [], []
    phases = {}
    record = []
    fallbacks = 0
    for t, x in zip(times, states):
        t0, c0 = time.perf_counter(), time.thread_time()
        state, out = fast.step(state, float(t), x)
        t_fast.append(time.perf_counter() - t0)
        t_cpu.append(time.thread_time() - c0)
        iters.append(out.iterations)
        sol = out.solution
        timing = sol.timing if sol is not None else {}
        for k, v in dict(build=seen.get("build", 0.0), **timing).items():
            phases.setdefault(k, []).append(v)
        if out.status != OK:
            fallbacks += 1
        if naive and sol is not None:
            record.append((seen["args"], out.status == OK, sol.psi[:, :, COP].copy(),
                           sol.psi[:, :, HD].copy(), sol.slots.copy()))
    res = dict(N=b.N, steps=b.m, horizon_s=float(b.offsets[-1]), ticks=len(t_fast),
               fast_us=_stats(np.array(t_fast) * 1e6), fast_cpu_us=_stats(np.array(t_cpu) * 1e6),
               phases_median_us={k: float(np.median(v) * 1e6) for k, v in phases.items()},
               fast_iterations_median=float(np.median(iters)),
               fast_iterations_max=int(np.max(iters)), fallbacks=fallbacks)
    if not naive:
        return res
    ref_solver = CondensedDcmMpc(b.N, b.m, b.Tk, s.mpc.weights, b.mg)
    dev = dict(cop=0.0, hdot=0.0, footsteps=0.0, plan_cop=0.0, plan_hdot=0.0, hdot_cmd_Nm=0.0)
    over = over_plan = 0
    for args, ok, cop, hd, slots in record:
        t0 = time.perf_counter()
        d = build_reference(b, *args)
        ref = ref_solver.solve(d)
        t_naive.append(time.perf_counter() - t0)
        if not ok or not ref.ok:
            continue
        # The decisions: what the tick commands (the CoP and Hdot/mg planned at t + dt;
        # the tick outputs their averages with the given values at t) and the footsteps.
        e = dict(cop=np.abs(cop[:, 1] - ref.psi[:, 1, COP]).max(),
                 hdot=np.abs(hd[:, 1] - ref.psi[:, 1, HD]).max(),
                 plan_cop=np.abs(cop - ref.psi[:, :, COP]).max(),
                 plan_hdot=np.abs(hd - ref.psi[:, :, HD]).max())
        used = d.slot_step >= 0
        e["footsteps"] = np.abs(slots[used] - ref.slots[used]).max() if used.any() else 0.0
        e["hdot_cmd_Nm"] = e["hdot"] * b.mg
        for k, v in e.items():
            dev[k] = max(dev[k], float(v))
        over += max(e["cop"], e["hdot"], e["footsteps"]) > TOLERANCE
        over_plan += max(e["plan_cop"], e["plan_hdot"]) > TOLERANCE
    res["naive_us"] = _stats(np.array(t_naive) * 1e6)
    res["speedup_median"] = res["naive_us"]["median"] / res["fast_us"]["median"]
    res["max_deviation"] = dev
    res["ticks_over_tolerance"] = int(over)
    res["ticks_plan_over_tolerance"] = int(over_plan)
    return res


def simulation_timing(s, total: float = 10.0):
    from drake_dcm.simulation.lipm import run_lipm
    from drake_dcm.model.gait import FootstepPlan
    s = copy.deepcopy(s)
    s.sim.settle_time = max(0.0, total - FootstepPlan.from_scenario(s).duration)
    run = run_lipm(s)
    return dict(simulated_s=float(run["t_end"]), wall_s=float(run["wall_time"]),
                real_time_factor=float(run["t_end"] / run["wall_time"]))


def humanoid_timing(s) -> dict:
    """Real-time factor and WBC solve time of the scenario's closed loop on the humanoid
    (``humanoid.robot``), from a full run."""
    from drake_dcm.config.humanoid import humanoid_scenario
    from drake_dcm.evaluation.humanoid_metrics import humanoid_summary
    from drake_dcm.model.gait import FootstepPlan
    from drake_dcm.simulation.humanoid import run_humanoid
    log = run_humanoid(s)
    s_run, notes = humanoid_scenario(s)
    sm = humanoid_summary(log, FootstepPlan.from_scenario(s_run), s_run, notes)
    return dict(robot=s.humanoid.robot, recovered=sm["recovered"], fell_at=sm["fell_at"],
                simulated_s=sm["sim_time_s"], wall_s=sm["wall_time_s"],
                real_time_factor=sm["realtime_factor"], wbc_solve_ms=sm["wbc_solve_ms"],
                wbc_solve_cpu_ms=sm["wbc_solve_cpu_ms"], mpc_solve_ms=sm["mpc_solve_ms"])


def cmd_bench(args):
    from drake_dcm.apps.common import check_output_path, scenario_with_overrides
    check_output_path(args.json, "--json")
    if args.paced and not args.controller:
        raise UserError("--paced: only with --controller")
    if args.lcm:
        from drake_dcm.apps import bench_lcm
        from drake_dcm.lcm_io.bus import open_lcm
        if args.duration <= 0:
            raise UserError(f"--duration: expected a positive number, got {args.duration}")
        open_lcm(args.lcm_url)                  # a bad URL is refused before any work
        res = bench_lcm.run(args.lcm_url, duration=args.duration)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(res, fh, indent=2)
        return 0
    if args.scenario is None:
        args.scenario = "paper_fig2" if args.controller else "paper_comparison"
    if args.controller:
        from drake_dcm.apps import bench_controller
        if args.states:
            from pathlib import Path
            if not Path(args.states).is_file():
                raise UserError(f"--states: no such file {args.states!r}")
        res = bench_controller.run(scenario_with_overrides(args), args.states,
                                  paced=args.paced)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(res, fh, indent=2)
        return 0
    horizons = _positive_ints(args.horizons, "--horizons")
    steps = _positive_ints(args.steps, "--steps")
    if args.ticks <= 0:
        raise UserError(f"--ticks: expected a positive integer, got {args.ticks}")
    s = scenario_with_overrides(args)
    if args.timing:
        from drake_dcm.apps import bench_timing
        rows = bench_timing.run(s, horizons, args.ticks, configure)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(dict(scenario=s.name, timing=rows), fh, indent=2)
        return 0
    if args.robot:
        from drake_dcm.apps.common import check_humanoid_height
        check_humanoid_height(s)
    for m in steps:         # a configuration the scenario refuses is refused before the recording
        for N in horizons:
            configure(s, N, m)
    times, states = push_window(s, *record_states(s), args.ticks)
    print(f"bench {s.name}: {len(times)} recorded ticks t = {times[0]:.2f}..{times[-1]:.2f} s "
          f"(push {s.push.force} N at {s.push.start} s)")
    hdr = (f"{'m':>2} {'N':>4} {'horizon':>7} | {'fast us: median':>15} {'p95':>7} {'p99':>7} "
           f"{'max':>7} {'iters':>5} | {'cpu us: median':>14} {'p99':>6} | "
           f"{'naive us: median':>16} {'p99':>8} | {'ratio':>6} | "
           f"{'max dev: cop':>12} {'hdot/mg':>8} {'steps':>8} {'>tol':>4} | "
           f"{'plan cop':>8} {'hdot/mg':>8} {'>tol':>4} | {'fallb':>5}")
    print(hdr)
    print("-" * len(hdr))
    rows = []
    for m in steps:
        for N in horizons:
            cfg = configure(s, N, m)
            r = replay(cfg, times, states)
            rows.append(r)
            f, n, dv = r["fast_us"], r["naive_us"], r["max_deviation"]
            print(f"{m:>2} {N:>4} {r['horizon_s']:>6.2f}s | {f['median']:>15.0f} {f['p95']:>7.0f} "
                  f"{f['p99']:>7.0f} {f['max']:>7.0f} {r['fast_iterations_median']:>5.0f} | "
                  f"{r['fast_cpu_us']['median']:>14.0f} {r['fast_cpu_us']['p99']:>6.0f} | "
                  f"{n['median']:>16.0f} {n['p99']:>8.0f} | {r['speedup_median']:>5.1f}x | "
                  f"{dv['cop']:>12.1e} {dv['hdot']:>8.1e} {dv['footsteps']:>8.1e} "
                  f"{r['ticks_over_tolerance']:>4d} | {dv['plan_cop']:>8.1e} {dv['plan_hdot']:>8.1e} "
                  f"{r['ticks_plan_over_tolerance']:>4d} | {r['fallbacks']:>5d}", flush=True)
    print("max dev: the commanded CoP (m) and Hdot/mg (m) and the footsteps (m) against the "
          f"naive reference, ticks beyond {TOLERANCE:g}; plan: the same over the whole horizon")
    print("fast tick phases, median us (wall):")
    for r in rows:
        ph = r["phases_median_us"]
        print(f"  m={r['steps']} N={r['N']:>4}: " + "  ".join(f"{k} {v:.0f}" for k, v in ph.items())
              + f"  | sum {sum(ph.values()):.0f} of tick {r['fast_us']['median']:.0f}")
    sim = simulation_timing(s)
    print(f"closed-loop LIPM simulation of {s.name}: {sim['simulated_s']:.2f} s simulated in "
          f"{sim['wall_s']:.2f} s wall, real-time factor {sim['real_time_factor']:.2f}")
    hum = None
    if args.robot:
        hum = humanoid_timing(s)
        w, c = hum["wbc_solve_ms"], hum["wbc_solve_cpu_ms"]
        print(f"closed loop on the {s.humanoid.robot} model: {hum['simulated_s']:.2f} s simulated "
              f"in {hum['wall_s']:.2f} s wall, real-time factor {hum['real_time_factor']:.2f}; "
              f"WBC solve median {w['median']:.2f} ms, p95 {w['p95']:.2f} ms, max "
              f"{w['max']:.2f} ms (thread CPU median {c['median']:.2f} ms); "
              f"{'recovered' if hum['recovered'] else 'not recovered'}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(scenario=s.name, tolerance=TOLERANCE, configurations=rows,
                           simulation=sim, humanoid=hum), fh, indent=2)
    return 0
