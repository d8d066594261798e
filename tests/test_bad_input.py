"""Bad scenarios and options: one line naming the field, exit 2, no traceback."""
import subprocess
import sys
from importlib import resources

import numpy as np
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


# ------------------------------------------------------------------ sizes and numbers
def _one_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("drake-dcm: error: "), err
    return err[0]


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if a run starts (the command should have refused its input first)."""
    import drake_dcm.simulation.humanoid as humanoid
    import drake_dcm.simulation.lipm as lipm

    def refuse(*a, **k):
        raise AssertionError("a simulation started")
    for mod, name in ((lipm, "run_lipm"), (lipm, "_LeanRun"), (humanoid, "run_humanoid")):
        monkeypatch.setattr(mod, name, refuse)


def test_huge_horizon_is_refused(tmp_path, capsys, no_simulation):
    path = _variant(tmp_path, "  horizon_samples: 100", "  horizon_samples: 100000")
    assert main(["simulate", path]) == 2
    assert "mpc.horizon_samples: must be <= 1000, got 100000" in _one_line(capsys)
    for argv in (["simulate", "paper_comparison", "--horizon", "100000"],
                 ["simulate", "paper_comparison", "--set", "mpc.horizon_samples=100000"],
                 ["bench", "--horizons", "50,5000"]):
        assert main(argv) == 2
        assert "mpc.horizon_samples: must be <= 1000" in _one_line(capsys)


def test_exponent_notation_is_a_number(tmp_path, capsys, no_simulation):
    path = _variant(tmp_path, "  ssp: 0.6", "  ssp: 1e9")
    assert main(["simulate", path]) == 2
    assert "gait.ssp: must be <= 60, got 1e+09" in _one_line(capsys)
    from drake_dcm.config.load import load_scenario
    assert load_scenario(_variant(tmp_path, "  force: [220.0, 0.0]",
                                  "  force: [1e3, 0]")).push.force == [1000.0, 0.0]


def test_random_bytes_scenario(tmp_path, capsys, no_simulation):
    path = tmp_path / "noise.yaml"
    path.write_bytes(bytes(np.random.default_rng(7).integers(0, 256, 4000, dtype=np.uint8)))
    assert main(["simulate", str(path)]) == 2
    line = _one_line(capsys)
    assert str(path) in line and "not UTF-8 text" in line


def test_low_com_height_is_blamed_on_itself(tmp_path, capsys, no_simulation):
    path = _variant(tmp_path, "  com_height: 0.85", "  com_height: 0.01")
    assert main(["simulate", path]) == 2
    line = _one_line(capsys)
    assert "height.com_height: must be > 0.1" in line and "height.change" not in line


def test_unreachable_humanoid_height(tmp_path, capsys, no_simulation):
    path = _variant(tmp_path, "  com_height: 0.85", "  com_height: 1.2")
    with open(path, "a") as f:
        f.write("humanoid:\n  max_com_height: 1.5\n")
    assert main(["simulate", path, "--model", "humanoid"]) == 2
    assert "height.com_height: the humanoid cannot stand" in _one_line(capsys)


@pytest.mark.parametrize("argv,message", [
    (["simulate", "paper_comparison", "--model", "stilts"], "--model"),
    (["simulate", "paper_comparison", "--set", "mpc.weights.hdott=1"], "mpc.weights.hdott"),
    (["simulate", "paper_comparison", "--set", "mpc.period"], "--set: expected PATH=VALUE"),
    (["simulate", "paper_comparison", "--push", "inf,0"], "push.force[0]: must be finite"),
    (["sweep", "paper_comparison", "--max-force", "inf"], "--max-force"),
    (["sweep", "paper_comparison", "--push-starts", "-1"], "push.start: must be >= 0"),
    (["sweep", "paper_comparison", "--set", "gait.ssp=0"], "gait.ssp: must be > 0"),
    (["bench", "--set", "mpc.period=-1"], "mpc.period: must be > 0"),
    (["bench", "--paced"], "--paced: only with --controller"),
    (["controller", "paper_comparison", "--set", "lcm.state_period=5"], "lcm.state_period"),
])
def test_more_bad_options(capsys, no_simulation, argv, message):
    assert main(argv) == 2
    assert message in _one_line(capsys)


# ------------------------------------------------------------------ output paths
MISSING = "/nonexistent/dir/x"
OUTPUT_CASES = [
    (["simulate", "paper_comparison", "--log", MISSING + ".npz"], "--log"),
    (["simulate", "paper_comparison", "--plot", MISSING + ".png"], "--plot"),
    (["simulate", "paper_comparison", "--model", "humanoid", "--html", MISSING + ".html"],
     "--html"),
    (["sweep", "paper_comparison", "--out", MISSING + ".json"], "--out"),
    (["sweep", "paper_comparison", "--plot", MISSING + ".png"], "--plot"),
    (["sweep", "paper_comparison", "--resume", MISSING + ".json"], "--resume"),
    (["bench", "--json", MISSING + ".json"], "--json"),
    (["controller", "paper_comparison", "--log", MISSING + ".npz"], "--log"),
    (["robot-sim", "paper_comparison", "--log", MISSING + ".npz"], "--log"),
    (["plot-log", "run.lcmlog", "--plot", MISSING + ".png"], "--plot"),
]


@pytest.fixture
def no_work(monkeypatch, no_simulation):
    """Fail the test if the command reads its scenario or log (it should refuse an
    output path first)."""
    import drake_dcm.apps.common as common
    import drake_dcm.apps.plot_log as plot_log

    def refuse(*a, **k):
        raise AssertionError("the command started working")
    monkeypatch.setattr(common, "load_scenario", refuse)
    monkeypatch.setattr(plot_log, "read_lcm_log", refuse)


@pytest.mark.parametrize("argv,option", OUTPUT_CASES)
def test_output_in_a_missing_folder(capsys, no_work, argv, option):
    assert main(argv) == 2
    line = _one_line(capsys)
    assert line.startswith(f"drake-dcm: error: {option}: ") and "no such folder" in line


@pytest.mark.parametrize("argv,option", OUTPUT_CASES)
def test_output_is_a_folder(tmp_path, capsys, no_work, argv, option):
    argv = [str(tmp_path) if a.startswith(MISSING) else a for a in argv]
    assert main(argv) == 2
    line = _one_line(capsys)
    assert line.startswith(f"drake-dcm: error: {option}: ") and "names a folder" in line
    assert tmp_path.is_dir() and not any(tmp_path.iterdir())


def test_output_in_a_read_only_folder(tmp_path, capsys, monkeypatch, no_work):
    import os
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    if os.access(folder, os.W_OK):          # root ignores the mode: let access() follow it
        real = os.access
        monkeypatch.setattr(os, "access", lambda p, mode, *a, **k: real(p, mode, *a, **k) and (
            not mode & os.W_OK or bool(os.stat(p).st_mode & 0o200)))
    try:
        assert main(["simulate", "paper_comparison", "--log", str(folder / "x.npz")]) == 2
        assert "--log: " in (line := _one_line(capsys)) and "not writable" in line
        assert not any(folder.iterdir())
    finally:
        folder.chmod(0o700)


def test_existing_outputs_are_kept_when_refused(tmp_path, capsys, no_simulation):
    log = tmp_path / "x.npz"
    log.write_bytes(b"an earlier run")
    assert main(["simulate", "paper_comparison", "--log", str(log), "--plot",
                 MISSING + ".png"]) == 2
    assert "--plot" in _one_line(capsys) and log.read_bytes() == b"an earlier run"


# ------------------------------------------------------------------ progress bars
@pytest.mark.parametrize("tty", [False, True])
def test_sweep_progress_only_on_a_terminal(capsys, monkeypatch, tty):
    import drake_dcm.apps.sweep as sweep
    seen = {}

    class Stop(Exception):
        pass

    def fake_sweep(*a, **k):
        seen.update(k)
        raise Stop

    class NoRunner:
        def __init__(self, *a):
            pass

        def close(self):
            pass
    monkeypatch.setattr(sweep, "Sweep", fake_sweep)
    monkeypatch.setattr(sweep, "LocalRunner", NoRunner)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: tty)
    with pytest.raises(Stop):
        main(["sweep", "paper_comparison", "--modes", "cop", "--directions", "fwd"])
    assert seen["progress"] is tty


@pytest.mark.parametrize("argv,message", [
    (["simulate", "paper_comparison", "--plot", "x.foo"], "--plot: x.foo: unknown image format"),
    (["sweep", "paper_comparison", "--plot", "x.docx"], "--plot: x.docx: unknown image format"),
    (["plot-log", "run.lcmlog", "--plot", "x.txt"], "--plot: x.txt: unknown image format"),
    (["simulate", "paper_comparison", "--log", "/tmp/no_such_folder_drake_dcm/"], "names a folder"),
])
def test_output_names_refused_before_the_run(capsys, no_work, argv, message):
    assert main(argv) == 2
    assert message in _one_line(capsys)


STAIRS = (resources.files("drake_dcm.config") / "scenarios" / "stairs_up.yaml").read_text()

TERRAIN_CASES = [       # the bad input of uneven terrain, on stairs_up
    ("{side: right, position: [0.35, -0.1]}", "{side: right, position: [0.35, 0.05]}",
     "gait.footsteps[1]: the right foot at [0.35, 0.05] overlaps the other foot"),
    ("{side: left, position: [0.35, 0.1]}  ",
     "{side: left, position: [0.35, 0.1], region: [0.40, 0.45, 0.0, 0.2]}",
     "gait.footsteps[0].region: its region x [0.4, 0.45], y [0, 0.2] does not contain"),
    ("{side: left, position: [0.35, 0.1]}  ", "{side: left, position: [0.25, 0.1]}",
     "gait.footsteps[0].region: its terrain box's (terrain.boxes[0]"),
    ("    max_rise: 0.25", "    max_rise: 0.10",
     "gait.footsteps[0].position: a rise of 0.15 m from the stance foot"),
    ("- {center: [0.35, 0.0], size: [0.30, 1.0], top: 0.15}",
     "- {center: [0.2, 0.0], size: [0.30, 1.0], top: 0.15}",
     "terrain.boxes[0]: intersects the initial left foot"),
    ("{side: left, position: [0.35, 0.1]}  ", "{side: left, position: [0.35, 0.1, 0.2]}",
     "gait.footsteps[0].position: z = 0.2 m is not the height of the terrain"),
    ("{side: left, position: [0.35, 0.1]}  ", "{side: left, position: [0.35]}",
     "gait.footsteps[0].position: expected [x, y] or [x, y, z]"),
    ("{side: left, position: [0.35, 0.1]}  ", "{side: left, position: [0.35, 0.1, 0.15, 1.0]}",
     "gait.footsteps[0].position: at most 3 values"),
]


@pytest.mark.parametrize("old,new,message", TERRAIN_CASES)
def test_bad_terrain_input(tmp_path, capsys, old, new, message):
    assert old in STAIRS
    p = tmp_path / "bad.yaml"
    p.write_text(STAIRS.replace(old, new, 1))
    assert main(["simulate", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_stairs_with_z_given_load(tmp_path):
    """The same stairs with each footstep's z given (equal to its tread's) load."""
    from drake_dcm.config.load import load_scenario
    p = tmp_path / "z.yaml"
    p.write_text(STAIRS.replace("position: [0.35, 0.1]", "position: [0.35, 0.1, 0.15]", 1))
    s = load_scenario(str(p))
    assert s.gait.footsteps[0].position == [0.35, 0.1, 0.15]


@pytest.mark.parametrize("flag,value", [("--latency", "nan"), ("--latency", "-0.001"),
                                        ("--cut-duration", "inf"), ("--cut-start", "nan")])
def test_robot_sim_fault_times_must_be_finite(capsys, monkeypatch, flag, value):
    """A NaN fault time passes every comparison: it is refused by name before the bus
    is opened."""
    import drake_dcm.apps.lcm_commands as lc

    def refuse(*a, **k):
        raise AssertionError("the bus was opened")
    monkeypatch.setattr(lc, "open_lcm", refuse)
    assert main(["robot-sim", "paper_comparison", flag, value]) == 2
    line = _one_line(capsys)
    assert line.startswith(f"drake-dcm: error: {flag}: ") and value in line
