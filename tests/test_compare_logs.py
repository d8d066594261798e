"""drake-dcm compare-logs: CoM distance of two runs at the plan's touchdowns."""
import json

import numpy as np

from drake_dcm.apps.cli import main
from drake_dcm.model.gait import FootstepPlan
from drake_dcm.config.load import load_scenario


def _log(path, shift):
    t = np.linspace(0.0, 8.0, 801)
    com = np.stack([0.2 * t, 0.0 * t, 0.8 + 0.0 * t], axis=1)
    com[t >= 3.0, 0] += shift                     # the runs part after 3 s
    np.savez(path, t=t, com=com)


def test_distances_at_touchdowns(tmp_path, capsys):
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    _log(a, 0.0)
    _log(b, 0.015)
    assert main(["compare-logs", str(a), str(b), "--scenario", "paper_fig2", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    plan = FootstepPlan.from_scenario(load_scenario("paper_fig2"))
    td = np.array(r["times_s"][:-1])
    assert np.allclose(td, plan.touchdown)
    d = np.array(r["distance_m"][:-1])
    assert np.allclose(d[td < 3.0], 0.0) and np.allclose(d[td >= 3.0], 0.015)
    assert abs(r["max_touchdown_distance_m"] - 0.015) < 1e-12


def test_bad_log_is_a_one_line_error(tmp_path, capsys):
    a, bad = tmp_path / "a.npz", tmp_path / "bad.npz"
    _log(a, 0.0)
    bad.write_text("not a log")
    assert main(["compare-logs", str(a), str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.npz" in err[0]


def test_missing_or_folder_log_is_a_one_line_error(tmp_path, capsys):
    a = tmp_path / "a.npz"
    _log(a, 0.0)
    for other, message in ((tmp_path / "none.npz", "none.npz: no such file"),
                           (tmp_path, "a folder, not a run log")):
        assert main(["compare-logs", str(a), str(other)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err


def test_a_log_without_com_is_a_one_line_error(tmp_path, capsys):
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    _log(a, 0.0)
    np.savez(b, t=np.linspace(0.0, 1.0, 5))
    assert main(["compare-logs", str(a), str(b)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "b.npz: not a run log with 't' and 'com' (KeyError)" in err[0], err


def test_an_npy_array_is_a_one_line_error(tmp_path, capsys):
    a, c = tmp_path / "a.npz", tmp_path / "c.npy"
    _log(a, 0.0)
    np.save(c, np.zeros(3))
    assert main(["compare-logs", str(a), str(c)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "c.npy: not a run log" in err[0], err


def test_set_moves_the_touchdowns_with_the_plan(tmp_path, capsys):
    """The runs' settings give the plan: a longer single support moves the touchdowns to
    those of the plan with that setting."""
    from drake_dcm.config.load import with_settings
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    _log(a, 0.0)
    _log(b, 0.0)
    assert main(["compare-logs", str(a), str(b), "--set", "gait.ssp=0.95", "--json"]) == 0
    td = np.array(json.loads(capsys.readouterr().out)["times_s"][:-1])
    longer = FootstepPlan.from_scenario(with_settings(load_scenario("paper_fig2"),
                                                      ["gait.ssp=0.95"])).touchdown
    default = FootstepPlan.from_scenario(load_scenario("paper_fig2")).touchdown
    assert np.allclose(td, longer[longer <= 8.0])
    assert td[1] > default[1] + 0.1


def test_a_bad_setting_or_robot_is_a_one_line_error(tmp_path, capsys):
    a = tmp_path / "a.npz"
    _log(a, 0.0)
    for argv, what in ((["--set", "gait.nosuch=1"], "gait.nosuch"),
                       (["--robot", "nosuch"], "nosuch")):
        assert main(["compare-logs", str(a), str(a), *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and what in err[0], err
