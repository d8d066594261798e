"""The full humanoid loop: MPC + swing feet + whole-body QP on the MultibodyPlant.

paper_comparison (3 steps of 0.3 m) with a shortened final stance so that it
runs in CI time; the walk must not fall, every foot must land within 3 cm of
the MPC's footstep at the time the swing commits to its end point (80 % of the
swing; later re-planning by the MPC is not followed by a descending foot, and the
MPC's foothold is then pinned to the real landing), and the robot must end captured. The push variant adds the paper's 220 N / 0.1 s forward push (absorbed by
stepping or by the upper body's angular momentum, as the MPC chooses).
"""
import numpy as np
import pytest

from drake_dcm.config.humanoid import humanoid_scenario
from drake_dcm.evaluation.humanoid_metrics import humanoid_summary, touchdown_errors
from drake_dcm.simulation.humanoid import run_humanoid
from drake_dcm.model.gait import FootstepPlan
from drake_dcm.config.load import load_scenario


def _short(push):
    s = load_scenario("paper_comparison")
    s.gait.final_dsp = 0.8
    s.sim.settle_time = 0.4
    s.push.force = [220.0, 0.0] if push else [0.0, 0.0]
    return s


@pytest.mark.parametrize("push", [False, True], ids=["no_push", "push_220N"])
def test_humanoid_walks_paper_comparison(push):
    s = _short(push)
    log = run_humanoid(s)
    s_run, notes = humanoid_scenario(s)
    plan = FootstepPlan.from_scenario(s_run)
    sm = humanoid_summary(log, plan, s_run, notes)
    print(f"\n{'push' if push else 'no push'}: RTF {sm['realtime_factor']:.2f}, WBC median "
          f"{sm['wbc_solve_ms']['median']:.2f} ms, touchdown errors {sm['touchdown_error_m']}, "
          f"step adjustment {sm['max_step_adjustment_m']:.3f} m")
    assert not bool(log["fell"]), f"fell at {float(log['fell_at'])}"
    assert float(log["t_end"]) == pytest.approx(float(log["t_stop"]))
    # the MPC's footstep at the moment the swing commits to it (80 % of the swing)
    err = touchdown_errors(log, plan, commit=float(log["retarget_until"]))
    assert np.all(np.isfinite(err)) and np.all(err < 0.03), err
    assert sm["wbc_failures"] == 0
    assert sm["recovered"], (sm["final_dcm_outside_m"], sm["final_com_speed_mps"])
    # the feet really moved: the last footstep pair is 0.6 m ahead
    assert np.nanmean(log["left_foot"][-10:, 0]) > 0.5
    assert np.nanmean(log["right_foot"][-10:, 0]) > 0.5
    assert np.all(np.isfinite(log["tau"]))
    if push:
        # the MPC (cop+steps+cmp) absorbs the push by stepping and/or by the CMP:
        # either the footsteps moved or the upper body produced angular momentum
        assert (sm["max_step_adjustment_m"] > 0.02
                or sm["peak_centroidal_angular_momentum"] > 5.0), sm


def test_verdict_lean_matches_full_run():
    """run_humanoid_verdict (no probe, no loggers: the sweep back end) on the short walk."""
    from drake_dcm.evaluation.humanoid_metrics import captured
    from drake_dcm.simulation.humanoid import run_humanoid_verdict
    s = _short(push=False)
    recovered, fell_at = run_humanoid_verdict(s)
    assert recovered and fell_at is None
    plan = FootstepPlan.from_scenario(humanoid_scenario(s)[0])
    v = s.humanoid.verdict
    ok, out, speed = captured(plan, [0.6, 0.1, 0.0], [0.6, -0.1, 0.0], [0.6, 0.0], [0.0, 0.0], v)
    assert ok and out == 0.0 and speed == 0.0
    ok, out, _ = captured(plan, [0.6, 0.1, 0.0], [0.6, -0.1, 0.0], [0.8, 0.0], [0.0, 0.0], v)
    assert not ok and out > 0.05


def test_early_capture_stop_matches_the_full_verdict():
    """The sweep's early stop (captured in the final stance) on the pushed walk: same
    verdict as the run to the end, reached before the end."""
    from drake_dcm.simulation import humanoid as hs
    s = _short(push=True)
    s.sim.settle_time = 1.0
    stops = []
    real = hs._simulate

    def spy(*a, **k):
        out = real(*a, **k)
        stops.append(out[0].get_time())
        return out
    hs._simulate = spy
    try:
        early = hs.run_humanoid_verdict(s, early_stop=True)
        full = hs.run_humanoid_verdict(s, early_stop=False)
    finally:
        hs._simulate = real
    assert early == full == (True, None)
    assert stops[0] < stops[1] - 1.0, stops


def test_humanoid_walks_paper_fig2_without_its_push():
    """paper_fig2 unpushed, through the first three steps and the start of the height
    change, on its 10 x 8 cm contact patches. It fell at 3.6 s while the pushed walk
    recovered: the straight trailing knee held the swing foot on the ground (now the
    WBC's swing-leg joint-limit rows), and the momentum the upper body took in double
    support, which the MPC did not plan, made the MPC infeasible (now w_hdot)."""
    s = load_scenario("paper_fig2")
    s.push.force = [0.0, 0.0]
    log = run_humanoid(s, t_end=5.3)
    assert not bool(log["fell"]), f"fell at {float(log['fell_at'])}"
    status = np.asarray(log["mpc_status"])
    assert np.sum(status == 1) == 0, "MPC fell back to its previous plan"
    # three steps landed (touchdowns at 3.0, 4.02 and 5.04 s): the feet really moved
    assert np.mean(log["left_sole"][-10:, 0]) > 1.1
    assert np.mean(log["right_sole"][-10:, 0]) > 0.7
