"""robot-sim and controller as two processes over UDP multicast on the loopback
(``udpm://239.255.76.67:7667?ttl=0``), ~3 s of paper_comparison (standing, first step),
an lcm-logger recording it and ``plot-log`` plotting the recording.

The machine needs a multicast route on ``lo`` (the CI script adds it; as root the test
adds it when missing: ``ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo``).
robot-sim runs with ``--sync`` (it does not run ahead of the controller's clock) so a
loaded CI machine that cannot run the controller in real time still gives a valid loop.
"""
import contextlib
import os
import re
import signal
import shutil
import subprocess
import sys
import time

import pytest

from drake_dcm.config.load import load_scenario

URL = "udpm://239.255.76.67:7667?ttl=0"


def _cli():
    """The `drake-dcm` console script, or the CLI module where the script is not on PATH."""
    exe = shutil.which("drake-dcm")
    if exe and subprocess.run([exe, "controller", "--help"], capture_output=True).returncode == 0:
        return [exe]
    return [sys.executable, "-m", "drake_dcm.apps.cli"]


def _multicast_route():
    out = subprocess.run(["ip", "route", "show", "224.0.0.0/4"], capture_output=True,
                         text=True)
    if out.returncode == 0 and "224.0.0.0/4" in out.stdout:
        return True
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        subprocess.run(["ip", "link", "set", "lo", "multicast", "on"], check=False)
        subprocess.run(["ip", "route", "add", "224.0.0.0/4", "dev", "lo"], check=False)
        out = subprocess.run(["ip", "route", "show", "224.0.0.0/4"], capture_output=True,
                             text=True)
        return "224.0.0.0/4" in out.stdout
    return False


@pytest.fixture(scope="module")
def route():
    if shutil.which("ip") is None or not _multicast_route():
        pytest.skip("no multicast route on lo (ip route add 224.0.0.0/4 dev lo)")


def test_two_processes_over_udp(route, tmp_path):
    cli = _cli()
    logfile = tmp_path / "run.lcmlog"
    logger_exe = shutil.which("lcm-logger") or os.path.join(os.path.dirname(sys.executable),
                                                            "lcm-logger")
    logger = None
    if os.path.exists(logger_exe):
        # its own session: the console script runs the binary as a child, which only a
        # signal to the whole process group stops
        logger = subprocess.Popen([logger_exe, f"--lcm-url={URL}", "--quiet", str(logfile)],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                  start_new_session=True)
    # rate 0.25: a loaded CI machine (2 shared cores) stalls a process for tens of ms;
    # at rate 1 such a stall is a real 20 ms state gap and trips the watchdog
    common = ["paper_comparison", "--lcm-url", URL, "--duration", "3.0", "--realtime-rate",
              "0.25"]
    robot = subprocess.Popen(cli + ["robot-sim"] + common + ["--sync", "--wait", "60"],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(0.5)         # either order works; the controller waits for the first state
    ctl = subprocess.Popen(cli + ["controller"] + common, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True)
    try:
        c_out, _ = ctl.communicate(timeout=100)
        r_out, _ = robot.communicate(timeout=30)
    finally:
        for p in (ctl, robot):
            if p.poll() is None:
                p.kill()
        if logger is not None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(logger.pid, signal.SIGTERM)
            logger.wait(timeout=10)
    print(r_out, c_out, sep="\n")
    assert robot.returncode == 0 and ctl.returncode == 0, (r_out, c_out)
    assert "fell: no" in r_out
    m = re.search(r"controller: t = ([\d.]+) s .*dropped (\d+) \(.*?\), rejected (\d+).*watchdog "
                  r"trips (\d+).*commands sent (\d+)", c_out)
    assert m, c_out
    t, dropped, rejected, trips, sent = (float(m[1]), int(m[2]), int(m[3]), int(m[4]),
                                         int(m[5]))
    # ROBOT_COMMAND once per WBC period
    period = load_scenario("paper_comparison").humanoid.wbc_period
    assert t == pytest.approx(3.0) and sent >= 0.97 * 3.0 / period
    assert rejected == 0 and trips == 0
    # states the controller never saw: lost on the loopback (~0), or left behind in its
    # receive queue while a long step kept the loop busy (DrakeLcm queues one message per
    # subscription between two handles); a loaded 2-core machine leaves a tenth behind
    assert dropped < 600
    m = re.search(r"robot-sim: t = ([\d.]+) s .*states sent (\d+).*commands received (\d+)",
                  r_out)
    assert m and float(m[1]) == pytest.approx(3.0) and int(m[3]) > 0.83 * 3.0 / period, r_out
    if logger is not None and logfile.exists():
        png = tmp_path / "run.png"
        out = subprocess.run(cli + ["plot-log", str(logfile), "--plot", str(png)],
                             capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        assert png.exists() and png.stat().st_size > 10000
        assert "watchdog trips 0" in out.stdout


def test_bad_url_exits_2():
    out = subprocess.run(_cli() + ["controller", "paper_comparison", "--lcm-url",
                                   "udpm://999.1.1.1:1"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "cannot open LCM URL" in out.stderr
