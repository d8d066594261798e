"""tools/realtime_runs.py: what it reads from the processes' output, and its bad input."""
import importlib.util
import pathlib

import pytest

_PATH = pathlib.Path(__file__).resolve().parents[1] / "tools" / "realtime_runs.py"
_spec = importlib.util.spec_from_file_location("realtime_runs", _PATH)
tool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tool)

CONTROLLER = ("controller: t = 9.880 s (real-time factor 1.00, CPU 0.71 s per s); states seen "
              "6493, accepted 1235, dropped 3390, rejected 0 {}; watchdog trips 1 at [6.1] s, "
              "re-arms 0, tripped now 1; commands sent 1235 (damping 469, non-finite 0, "
              "clipped 0); overruns: MPC 525, WBC 0, loop 74 (largest lag 20.7 ms)\n")
ROBOT = ("robot-sim: t = 6.155 s (real-time factor 1.00, CPU 0.93 s per s); states sent 6155; "
         "fell: at 6.155 s\n")
COMPARE = "touchdown t =  3.000 s: CoM   1.67 cm apart\nmax at a touchdown: 3.60 cm\n"


def test_the_figures_of_a_run_are_read_from_the_processes_output():
    r = tool._parse(CONTROLLER + ROBOT + COMPARE)
    assert r == dict(ctl_cpu=0.71, sim_cpu=0.93, trips=1, damping=469, mpc_overruns=525,
                     fell="at 6.155 s", touchdown_cm=3.60)
    assert tool._parse("")["fell"] is None          # a run that printed nothing is no walk


@pytest.mark.parametrize("argv, what", [(["--runs", "0"], "--runs"),
                                        (["--variant", "no-settings"], "--variant")])
def test_bad_options_are_refused_in_one_line(argv, what):
    with pytest.raises(SystemExit, match=what):
        tool.main(argv)
