"""Bad scenarios and options: one line naming the field, exit 2, no traceback."""
import subprocess
import sys
from importlib import resources

import pytest

from drake_dcm.apps.cli import main

BASE = (resources.files("drake_dcm.config") / "scenarios" / "paper_comparison.yaml").read_text()


def _variant(tmp_path, old, new):
    assert old in BASE
    p = tmp_path / "bad.yaml"
    p.write_text(BASE.replace(old, new, 1))
    return str(p)


CASES = [
    ("  ssp: 0.6", "  ssp: 0.6\n  sspp: 0.7", "gait.sspp: unknown field"),
    ("  middle_dsp: 0.2", "  middle_dsp: -0.2", "gait.middle_dsp: must be >= 0"),
    ("  foot_length: 0.22 ", "  foot_length: 0.0 ", "robot.foot_length: must be > 0"),
    ("  mass: 90.0", "  mass: -90.0", "robot.mass: must be > 0"),
    ("  horizon_samples: 100", "  horizon_samples: 0", "mpc.horizon_samples: must be >= 2"),
    ("{side: right, position: [0.6, -0.1]}", "{side: right, position: [0.6, 0.15]}",
     "gait.footsteps[1]: the right foot"),
    ("  force: [220.0, 0.0]", "  force: [abc, 0.0]", "push.force[0]: expected a number"),
    ("  mode: cop+steps+cmp", "  mode: hip", "mpc.mode: must be one of"),
]


@pytest.mark.parametrize("old,new,message", CASES)
def test_bad_scenario_field(tmp_path, capsys, old, new, message):
    path = _variant(tmp_path, old, new)
    assert main(["simulate", path]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


@pytest.mark.parametrize("argv,message", [
    (["simulate", "no_such_scenario"], "unknown scenario"),
    (["simulate", "paper_comparison", "--push", "1,x"], "--push"),
    (["simulate", "paper_comparison", "--mode", "ankle"], "--mode"),
    (["simulate", "paper_comparison", "--push-duration", "-1"], "push.duration"),
    (["controller", "paper_comparison", "--mpc-time-limit", "-1"], "--mpc-time-limit"),
])
def test_bad_options(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_no_traceback_from_the_console_script(tmp_path):
    path = _variant(tmp_path, "  mass: 90.0", "  mass: -90.0")
    r = subprocess.run([sys.executable, "-m", "drake_dcm.apps.cli", "simulate", path],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and r.stderr.count("\n") == 1
