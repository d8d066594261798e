"""The evaluation: summary statistics, the verdict's three rules, and the summary of a
run log (on logs made by hand, so that each rule can be made to fail)."""
import math

import numpy as np
import pytest

from drake_dcm.config.load import load_scenario
from drake_dcm.evaluation.log import footholds_from_log, save_log
from drake_dcm.evaluation.metrics import dumps, human_summary, summarize
from drake_dcm.evaluation.stats import summary_stats
from drake_dcm.evaluation.verdict import capture, early_capture, reached_end
from drake_dcm.model.gait import FootstepPlan

SQUARE = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])   # CCW


# ------------------------------------------------------------------ stats
def test_summary_stats_of_a_known_sample():
    x = np.arange(1.0, 101.0)                     # 1 .. 100
    st = summary_stats(x)
    assert st == {"median": 50.5, "p95": pytest.approx(95.05), "p99": pytest.approx(99.01),
                  "max": 100.0}
    assert summary_stats(np.random.default_rng(0).permutation(x)) == st
    ms = summary_stats(1e-3 * x, "ms")
    assert ms["max"] == pytest.approx(100.0) and ms["median"] == pytest.approx(50.5)
    assert summary_stats(1e-6 * x, "us")["p95"] == pytest.approx(95.05)
    assert summary_stats([0.002, 0.004], "mm")["median"] == pytest.approx(3.0)


def test_summary_stats_median_is_numpys_median():
    x = np.random.default_rng(1).random(1001) * 1e-3
    assert summary_stats(x, "ms")["median"] == float(np.median(1e3 * x))
    assert summary_stats(x, "ms")["p95"] == float(np.percentile(1e3 * x, 95))


def test_summary_stats_of_an_empty_sample():
    assert summary_stats([]) == dict(median=0.0, p95=0.0, p99=0.0, max=0.0)
    assert all(math.isnan(v) for v in summary_stats([], "ms", empty=math.nan).values())
    with pytest.raises(ValueError):
        summary_stats([1.0], "furlongs")


# ------------------------------------------------------------------ verdict rules
def test_capture_rule():
    c = capture(SQUARE, [0.05, 0.0, 0.8], [0.01, 0.0, 0.3], tolerance=0.02, max_speed=0.05)
    assert c.captured and c.dcm_outside == 0.0 and c.speed == pytest.approx(0.01)
    # the vertical CoM velocity does not count; the DCM just within the tolerance
    assert capture(SQUARE, [0.119, 0.0], [0.0, 0.0, 5.0], 0.02, 0.05).captured
    c = capture(SQUARE, [0.121, 0.0], [0.0, 0.0], 0.02, 0.05)
    assert not c.captured and c.dcm_outside == pytest.approx(0.021)
    c = capture(SQUARE, [0.0, 0.0], [0.03, 0.04], 0.02, 0.049)
    assert not c.captured and c.speed == pytest.approx(0.05)
    assert capture(SQUARE, [0.0, 0.0], [0.03, 0.04], 0.02, 0.051).captured
    ok, out, speed = capture(SQUARE, [0.0, 0.3], [0.0, 0.0], 0.5, 0.1)      # a tuple too
    assert ok and out == pytest.approx(0.2) and speed == 0.0


def test_end_of_run_rule():
    assert reached_end(False, 9.88, 9.88)
    assert reached_end(False, 9.88 - 1e-7, 9.88)          # the clock's rounding
    assert not reached_end(False, 9.87, 9.88)
    assert not reached_end(True, 9.88, 9.88)
    assert reached_end(np.array(False), np.array(10.0), 9.88)


def test_early_capture_rule():
    assert early_capture(SQUARE, [0.0, 0.0], depth=0.02)
    assert early_capture(SQUARE, [0.08, 0.0], depth=0.02)
    assert not early_capture(SQUARE, [0.085, 0.0], depth=0.02)
    assert not early_capture(SQUARE, [0.3, 0.0], depth=0.0)


# ------------------------------------------------------------------ the summary
@pytest.fixture
def fig2():
    s = load_scenario("paper_fig2")
    return s, FootstepPlan.from_scenario(s)


def _log(s, plan, dcm_end=None, com_vel_end=(0.0, 0.0, 0.0), t_end=None, fell=False):
    """A run log that stands still over the final feet, ending at ``t_end``."""
    t_stop = plan.duration + s.sim.settle_time
    t_end = t_stop if t_end is None else t_end
    t = np.linspace(0.0, t_end, 50)
    planned = np.zeros((plan.n_steps, 3))
    planned[:, :2] = plan.nominal[2:]
    centre = plan.nominal[-2:].mean(axis=0)
    com = np.tile([centre[0], centre[1], s.height.com_height], (len(t), 1))
    dcm = com.copy()
    com_vel = np.zeros_like(com)
    if dcm_end is not None:
        dcm[-1, :2] = dcm_end
    com_vel[-1] = com_vel_end
    mpc_t = np.arange(0.0, t_end, 0.5)
    return dict(t=t, com=com, com_vel=com_vel, dcm=dcm, cop=com[:, :2], cmp=com[:, :2],
                hdot=np.zeros((len(t), 2)), angular_momentum=np.zeros((len(t), 2)),
                force=np.zeros((len(t), 3)), footsteps_planned=planned,
                footsteps_final=planned.copy(), mpc_t=mpc_t,
                mpc_solve_s=np.r_[0.0, np.full(len(mpc_t) - 1, 2e-3)],
                mpc_status=np.zeros(len(mpc_t)), mpc_desired_cop=np.tile(centre, (len(mpc_t), 1)),
                fell=np.array(fell), fell_at=np.array(3.0 if fell else np.nan),
                t_end=np.array(t_end), plan_end=np.array(plan.duration),
                wall_time=np.array(1.0))


def test_summary_verdict(fig2):
    s, plan = fig2
    centre = plan.nominal[-2:].mean(axis=0)
    assert summarize(_log(s, plan), plan, s)["recovered"]
    # the DCM far outside the final support, too fast, too short, fallen: not recovered
    assert not summarize(_log(s, plan, dcm_end=centre + [0.5, 0.0]), plan, s)["recovered"]
    assert not summarize(_log(s, plan, com_vel_end=(0.2, 0.0, 0.0)), plan, s)["recovered"]
    short = _log(s, plan, t_end=plan.duration)
    assert not summarize(short, plan, s)["recovered"]
    fell = summarize(_log(s, plan, fell=True), plan, s)
    assert not fell["recovered"] and fell["fell_at"] == 3.0
    assert "FELL at t = 3.000 s" in human_summary(fell)
    # the thresholds are the scenario's
    s.sim.capture_speed = 0.3
    assert summarize(_log(s, plan, com_vel_end=(0.2, 0.0, 0.0)), plan, s)["recovered"]


def test_summary_numbers(fig2, tmp_path):
    s, plan = fig2
    log = _log(s, plan)
    log["footsteps_final"][1, 0] += 0.03
    log["mpc_desired_cop"][3] = plan.nominal[0] + [0.0, -0.5]
    sm = summarize(log, plan, s)
    assert sm["max_step_adjustment_m"] == pytest.approx(0.03)
    assert sm["max_cop_violation_m"] > 0.3
    # the held tick (zero solve time) is left out of the solve statistics
    assert sm["mpc_solve_ms"] == pytest.approx(dict(median=2.0, p95=2.0, p99=2.0, max=2.0))
    assert dumps(sm).startswith('{"scenario":"paper_fig2"')
    assert np.allclose(footholds_from_log(log, plan)[3], log["footsteps_final"][1, :2])
    save_log(str(tmp_path / "x.npz"), log)
    with np.load(tmp_path / "x.npz") as z:
        assert set(z.files) == set(log) and np.array_equal(z["dcm"], log["dcm"])
