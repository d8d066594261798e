"""Where and when the reduced model falls: at the first plant step that leaves the CoM
more than ``sim.fall_com_margin`` outside the support polygon, read back from the log."""
import numpy as np
import pytest

from drake_dcm.evaluation.log import footholds_from_log, make_log
from drake_dcm.model.gait import distance_outside
from drake_dcm.simulation.lipm import run_lipm, run_lipm_verdict

from lipm_plans import quick_comparison


def _felled(margin=None):
    """The ankle strategy alone against a lateral push it cannot hold."""
    s = quick_comparison()
    s.mpc.mode = "cop"
    s.push.force = [0.0, 600.0]
    if margin is not None:
        s.sim.fall_com_margin = margin
    run = run_lipm(s)
    return s, run, make_log(run)


def _outside(log, plan, i):
    pos = footholds_from_log(log, plan)
    return distance_outside(plan.support_polygon(log["t"][i], pos), log["com"][i])


@pytest.mark.parametrize("margin", [None, 0.2])
def test_fall_declared_at_the_step_the_com_passes_the_margin(margin):
    s, run, log = _felled(margin)
    plan, t = run["plan"], log["t"]
    m = s.sim.fall_com_margin
    assert bool(log["fell"]), "a 600 N push on the ankle strategy did not fell the robot"
    fell_at = float(log["fell_at"])
    assert fell_at > s.push.start
    flagged = np.flatnonzero(run["logs"]["fallen"].data()[0] > 0.5)
    i = int(flagged[0])
    assert t[i] == pytest.approx(fell_at, abs=1e-9), \
        f"fell_at {fell_at} s is not the first sample flagged fallen ({t[i]} s)"
    at, before = _outside(log, plan, i), _outside(log, plan, i - 1)
    step = np.linalg.norm(log["com"][i, :2] - log["com"][i - 1, :2])
    assert before <= m < at, (
        f"the fall at t={fell_at:.3f} s: the CoM was {before:.4f} m outside the support "
        f"polygon one step before and {at:.4f} m at the fall; sim.fall_com_margin is {m} m")
    assert at - m <= step, (f"the fall came {at - m:.4f} m past the margin {m} m, more than "
                            f"one step's CoM travel ({step:.4f} m)")
    assert np.all(np.asarray([_outside(log, plan, k) for k in range(i - 50, i)]) <= m)
    assert float(log["t_end"]) == pytest.approx(fell_at, abs=1e-9)


def test_a_smaller_margin_falls_earlier():
    _, _, default = _felled()
    _, _, tight = _felled(0.2)
    assert float(tight["fell_at"]) < float(default["fell_at"]) - 0.01


def test_lean_run_falls_at_the_same_time():
    """The sweep's verdict (block mode, no loggers) declares the same fall."""
    s, _, log = _felled()
    v = run_lipm_verdict(s, early_stop=False)
    assert v["recovered"] is False
    assert v["fell_at"] == pytest.approx(float(log["fell_at"]), abs=1e-9)


def test_lean_run_recovers_where_the_full_run_does():
    """Without a fall, the sweep's verdict (capture in the plant's support polygon at the
    end) is the summary's."""
    from drake_dcm.evaluation.metrics import summarize
    s = quick_comparison()
    s.push.force = [0.0, 150.0]
    run = run_lipm(s)
    full = summarize(make_log(run), run["plan"], s)
    lean = run_lipm_verdict(s, early_stop=False)
    assert full["recovered"] is True and lean["recovered"] is True
    assert lean["fell_at"] is None and not lean["stopped_early"]
