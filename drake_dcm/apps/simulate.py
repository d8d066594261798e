"""`drake-dcm simulate`: one closed-loop run of a scenario, on the reduced model or the humanoid."""
from __future__ import annotations

from drake_dcm.apps.common import (add_scenario_arguments, check_humanoid_height,
                                   check_output_paths, scenario_with_overrides)
from drake_dcm.config.humanoid import humanoid_scenario
from drake_dcm.config.scenario import Scenario
from drake_dcm.evaluation.humanoid_metrics import humanoid_summary
from drake_dcm.evaluation.log import make_log, save_log
from drake_dcm.evaluation.metrics import dumps, human_summary, summarize
from drake_dcm.model.gait import FootstepPlan


def cmd_simulate(args):
    check_output_paths(args, "--log", "--plot", "--html")
    s = scenario_with_overrides(args)
    if args.model == "humanoid":
        check_humanoid_height(s)
        return run_humanoid_cli(s, args)
    from drake_dcm.simulation.lipm import run_lipm
    run = run_lipm(s)
    log = make_log(run)
    summary = summarize(log, run["plan"], s)
    if args.log:
        save_log(args.log, log)
    if args.plot:
        from drake_dcm.evaluation.plots import plot_run
        plot_run(log, run["plan"], args.plot, title=f"{s.name} [{s.mpc.mode}] push {s.push.force} N")
    print(dumps(summary) if args.json else human_summary(summary))
    return 0


def run_humanoid_cli(s: Scenario, args) -> int:
    meshcat = None
    if getattr(args, "meshcat", False) or getattr(args, "html", None):
        from pydrake.geometry import StartMeshcat
        meshcat = StartMeshcat()
    from drake_dcm.simulation.humanoid import run_humanoid
    log = run_humanoid(s, meshcat=meshcat, html=getattr(args, "html", None))
    s_run, notes = humanoid_scenario(s)
    plan = FootstepPlan.from_scenario(s_run)
    sm = humanoid_summary(log, plan, s_run, notes)
    if args.log:
        save_log(args.log, log)
    if args.plot:
        from drake_dcm.evaluation.plots import plot_run
        plot_run(log, plan, args.plot, title=f"{s.name} [humanoid, {s_run.humanoid.robot}, "
                                             f"{s.mpc.mode}] push {s.push.force} N")
    diagnosis = None
    if getattr(args, "diagnose", False):
        from drake_dcm.evaluation.humanoid_diagnostics import diagnose
        from drake_dcm.robots import load_robot
        from drake_dcm.stations.hardware_station import controller_plant
        diagnosis = diagnose(log, plan, load_robot(s_run.humanoid.robot), controller_plant(s_run))
        sm["diagnosis"] = diagnosis
    if args.json:
        print(dumps(sm))
    else:
        print(human_summary(sm))
        w = sm["wbc_solve_ms"]
        print(f"  humanoid: real-time factor {sm['realtime_factor']:.2f} (on CPU time "
              f"{sm['realtime_factor_cpu']:.2f}; {sm['realtime_factor_without_mpc_solve']:.2f} "
              f"without the MPC solves), WBC solve median "
              f"{w['median']:.2f} ms, p95 {w['p95']:.2f} ms, max {w['max']:.2f} ms, "
              f"failures {sm['wbc_failures']}; peak centroidal L "
              f"{sm['peak_centroidal_angular_momentum']:.1f} N.m.s; touchdown errors "
              f"{sm['touchdown_error_m']} m")
        wc = sm["wbc_solve_cpu_ms"]
        print(f"  WBC solve on thread CPU time: median {wc['median']:.2f} ms, p95 {wc['p95']:.2f} ms")
        co = sm["measured_cop_outside_patch_m"]
        print(f"  measured CoP outside the contact patches (half {sm['contact_patch_half_m']} m): "
              f"max {1e3 * co['max']:.1f} mm, p95 {1e3 * co['p95']:.1f} mm")
        for n in notes:
            print("  note: " + n)
        if diagnosis is not None:
            from drake_dcm.evaluation.humanoid_diagnostics import format_diagnosis
            print(format_diagnosis(diagnosis))
    return 0


def add_parser(sub):
    sim = sub.add_parser("simulate", help="simulate one scenario")
    add_scenario_arguments(sim)
    sim.add_argument("--model", choices=("lipm", "humanoid"), default="lipm")
    sim.add_argument("--horizon", type=int, help="MPC horizon samples N")
    sim.add_argument("--log", help="write the run log (.npz)")
    sim.add_argument("--plot", help="write the plots (.png)")
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.add_argument("--meshcat", action="store_true", help="humanoid: serve a live Meshcat")
    sim.add_argument("--html", help="humanoid: write the Meshcat replay as one HTML file")
    sim.add_argument("--diagnose", action="store_true",
                     help="humanoid: print what went wrong and when (joint and torque limits, "
                          "contacts, CoP, momentum and DCM tracking)")
    sim.set_defaults(func=cmd_simulate)
