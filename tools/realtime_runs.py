"""Real-time runs of the two processes: robot-sim + controller + lcm-logger, N times.

Each run starts ``lcm-logger`` (in its own process group, so that stopping it stops the
logger binary and not only its console-script wrapper), ``drake-dcm robot-sim SCENARIO --log``
and ``drake-dcm controller SCENARIO``, waits for both, stops the logger and compares the
robot's log with an in-process run of the same settings (``drake-dcm compare-logs``). Variants
take turns, so that a change in the machine's speed falls on all of them alike. A variant's
settings go to both processes (robot-side ones, such as ``lcm.state_period``, act in
robot-sim; each process ignores the other's):

    python tools/realtime_runs.py --runs 5                                 # the default loop
    python tools/realtime_runs.py --runs 5 --variant default= \\
        --variant torque500="humanoid.wbc_period=0.002 humanoid.log_period=0.002 \\
        humanoid.servo.kp_leg=0 humanoid.servo.kd_leg=0 humanoid.servo.kp_upper=0 \\
        humanoid.servo.kd_upper=0"

One line per run (controller and robot-sim CPU-s per s, fall, watchdog trips, DAMPING
commands, MPC overruns, the CoM's largest distance from the in-process run at a touchdown),
then per variant: runs that walked to the end with no watchdog trip and no DAMPING command,
and of those the ones within ``--tolerance`` at every touchdown. Needs a multicast route on
the loopback (README). The logs go to ``--dir`` (default: a temporary folder, removed).
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

FIELDS = {
    "ctl_cpu": (r"controller: t = .*?CPU ([0-9.]+) s per s", float),
    "sim_cpu": (r"robot-sim: t = .*?CPU ([0-9.]+) s per s", float),
    "trips": (r"watchdog trips ([0-9]+)", int),
    "damping": (r"\(damping ([0-9]+),", int),
    "mpc_overruns": (r"overruns: MPC ([0-9]+)", int),
    "fell": (r"fell: (no|at [0-9.]+ s)", str),
    "touchdown_cm": (r"max at a touchdown: ([0-9.]+) cm", float),
}


def _exe(name):
    found = shutil.which(name) or os.path.join(os.path.dirname(sys.executable), name)
    if not os.path.exists(found):
        raise SystemExit(f"error: {name} not found (install the package: README command 1)")
    return found


def _parse(text):
    out = {}
    for key, (pattern, kind) in FIELDS.items():
        m = re.search(pattern, text)
        out[key] = kind(m.group(1)) if m else None
    return out


def _sets(settings: str):
    return [a for s in settings.split() for a in ("--set", s)]


def run_once(cli, logger_exe, scenario, sets, extra, inproc, folder, tag):
    log = os.path.join(folder, f"{tag}.lcmlog")
    robot_log = os.path.join(folder, f"{tag}_robot.npz")
    logger = subprocess.Popen([logger_exe, "-s", log], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        sim = subprocess.Popen([cli, "robot-sim", scenario, *sets, "--log", robot_log],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        time.sleep(0.5)
        ctl = subprocess.run([cli, "controller", scenario, *sets, *extra],
                             capture_output=True, text=True, timeout=300)
        sim_out, _ = sim.communicate(timeout=300)
    finally:
        os.killpg(logger.pid, signal.SIGINT)
        logger.wait(timeout=30)
    cmp = subprocess.run([cli, "compare-logs", inproc, robot_log, "--scenario", scenario, *sets],
                         capture_output=True, text=True)
    return _parse(ctl.stdout + ctl.stderr + sim_out + cmp.stdout)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenario", default="paper_fig2")
    p.add_argument("--runs", type=int, default=5, help="runs per variant")
    p.add_argument("--variant", action="append", default=[], metavar="NAME=SETTINGS",
                   help="a name and space-separated PATH=VALUE settings (repeatable; "
                        "default: one variant, the scenario as it is)")
    p.add_argument("--mpc-time-limit", type=float, default=None,
                   help="the controller's --mpc-time-limit (s) for every variant")
    p.add_argument("--tolerance", type=float, default=2.0,
                   help="cm: the CoM's distance from the in-process run at a touchdown")
    p.add_argument("--dir", default=None, help="keep the logs in this folder")
    a = p.parse_args(argv)
    if a.runs < 1:
        raise SystemExit(f"error: --runs: must be >= 1, got {a.runs}")
    variants = []
    for v in a.variant or ["default="]:
        name, sep, settings = v.partition("=")
        if not sep or not name:
            raise SystemExit(f"error: --variant: expected NAME=SETTINGS, got {v!r}")
        variants.append((name, _sets(settings)))
    cli, logger_exe = _exe("drake-dcm"), _exe("lcm-logger")
    extra = [] if a.mpc_time_limit is None else ["--mpc-time-limit", str(a.mpc_time_limit)]
    folder = a.dir or tempfile.mkdtemp(prefix="realtime_runs_")
    os.makedirs(folder, exist_ok=True)
    try:
        inproc = {}
        for name, sets in variants:
            inproc[name] = os.path.join(folder, f"{name}_inproc.npz")
            subprocess.run([cli, "simulate", a.scenario, "--model", "humanoid", *sets,
                            "--log", inproc[name]], check=True, capture_output=True)
        results = {name: [] for name, _ in variants}
        for i in range(1, a.runs + 1):
            for name, sets in variants:
                r = run_once(cli, logger_exe, a.scenario, sets, extra, inproc[name], folder,
                             f"{name}_{i}")
                results[name].append(r)
                print(f"{name} run {i} {time.strftime('%H:%M:%S')}: controller CPU "
                      f"{r['ctl_cpu']} s/s, robot-sim {r['sim_cpu']} s/s, fell {r['fell']}, "
                      f"trips {r['trips']}, damping {r['damping']}, MPC overruns "
                      f"{r['mpc_overruns']}, worst touchdown {r['touchdown_cm']} cm", flush=True)
        for name, rs in results.items():
            clean = [r for r in rs if r["fell"] == "no" and r["trips"] == 0 and r["damping"] == 0]
            close = [r for r in clean if r["touchdown_cm"] is not None
                     and r["touchdown_cm"] <= a.tolerance]
            print(f"{name}: {len(clean)} of {len(rs)} walked with no trip and no DAMPING command; "
                  f"{len(close)} of them within {a.tolerance:g} cm at every touchdown")
    finally:
        if a.dir is None:
            shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
