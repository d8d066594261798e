"""The whole-body controller's centroidal-momentum task on the standing shipped humanoid
(closed loop on the SAP plant): told to follow a planned angular momentum H(t) with its
rate Hdot(t) (``desired_h``, ``desired_hdot``: what the MPC sends), the robot produces it.

The plan is H(t) = H0 sin^2(pi t / T) about one horizontal axis (T = 0.5 s), with the CoM
held: about y H0 = 6 N.m.s (peak Hdot 38 N.m), about x H0 = 3 N.m.s (the computed x
budget of the shipped humanoid's arms and torso is 3.25). Measured (pydrake 1.51, SAP,
the QP at 500 Hz), rms over the plan against its peak:

===================================  ================  ================
momentum-task weight ``w_hdot``      H error, y / x    Hdot error, y / x
===================================  ================  ================
100 (the task dominates)             2.6 % / 6.9 %     3.6 % / 4.1 %
1 (the walking set)                  59 % / 61 %       54 % / 65 %
===================================  ================  ================

The tolerances below are those figures with a margin. With the walking set (w_com = 1e4
on the CoM, w_hdot = 1) the momentum follows the plan's rise by about a half for 0.1 s,
then the upright torso and pelvis tasks and the posture task pull the upper body back:
about y the measured momentum peaks at 1.6 N.m.s at 0.19 s (planned 6 at 0.25 s) and
ends at -1.9, about x at 0.42 N.m.s (planned 3). Walking with the task weighted 10 or 100 fell on paper_fig2 (the momentum task
tracks the whole body's momentum, the swinging leg's included).
"""
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_dcm.config.wbc import walking_wbc_params
from drake_dcm.robots import load_robot
from standing_wbc import standing_wbc

robot = load_robot()     # the shipped humanoid
T = 0.5
PERIOD = 0.002           # the humanoid's WBC period (humanoid.wbc_period)


def _plan(axis, H0):
    """(t, H, Hdot), each H, Hdot (3, n): the planned momentum and its rate, 0 after T."""
    t = np.linspace(0.0, T, 201)
    e = np.zeros(3)
    e[axis] = 1.0
    H = np.outer(e, H0 * np.sin(np.pi * t / T) ** 2)
    Hd = np.outer(e, H0 * np.pi / T * np.sin(2.0 * np.pi * t / T))
    return (np.append(t, T + 10.0), np.c_[H, np.zeros(3)], np.c_[Hd, np.zeros(3)])


def _follow(axis, H0, w_hdot):
    """Closed loop: the standing robot told to follow the plan; (t, L (n, 3), Ldot (n, 3),
    H_des (n,), Hdot_des (n,)) sampled at the QP's period over [0, T]."""
    b = DiagramBuilder()
    P = walking_wbc_params()
    P.period, P.w_hdot = PERIOD, w_hdot
    plant, wbc, com = standing_wbc(b, robot, P)
    ts, H, Hd = _plan(axis, H0)
    for name, values in (("desired_h", H), ("desired_hdot", Hd)):
        src = b.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(ts, values)))
        b.Connect(src.get_output_port(), wbc.GetInputPort(name))
    for name, value in (("desired_com", com), ("desired_com_vel", np.zeros(3)),
                        ("desired_com_acc", np.zeros(3)), ("contact_schedule", np.ones(2)),
                        ("swing_foot_target", np.zeros(12))):
        src = b.AddSystem(ConstantVectorSource(value))
        b.Connect(src.get_output_port(), wbc.GetInputPort(name))
    sim = Simulator(b.Build())
    pctx = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    robot.standing_posture(plant, pctx)
    t = np.arange(int(round(T / PERIOD)) + 1) * PERIOD
    L = []
    for tk in t:
        sim.AdvanceTo(tk)
        c = plant.CalcCenterOfMassPositionInWorld(pctx)
        L.append(plant.CalcSpatialMomentumInWorldAboutPoint(pctx, c).rotational())
    status = wbc.GetOutputPort("status").Eval(wbc.GetMyContextFromRoot(sim.get_context()))
    assert status[2] == 0.0, "a WBC solve failed"
    L = np.array(L)
    Ld = np.gradient(L, t, axis=0)
    return t, L, Ld, np.interp(t, ts, H[axis]), np.interp(t, ts, Hd[axis])


def _rms(e):
    return float(np.sqrt(np.mean(np.square(e))))


@pytest.mark.parametrize("axis,H0,w_hdot,tol_h,tol_hd", [
    (1, 6.0, 100.0, 0.06, 0.08),     # measured 2.6 %, 3.6 %
    (0, 3.0, 100.0, 0.12, 0.08),     # measured 6.9 %, 4.1 %
    (1, 6.0, 1.0, 0.70, 0.65),       # the walking set: measured 59 %, 54 %
    (0, 3.0, 1.0, 0.70, 0.75),       # measured 61 %, 65 %
])
def test_standing_robot_produces_the_planned_momentum(axis, H0, w_hdot, tol_h, tol_hd):
    t, L, Ld, H, Hd = _follow(axis, H0, w_hdot)
    e_h = _rms(L[:, axis] - H) / H0
    e_hd = _rms(Ld[:, axis] - Hd) / (H0 * np.pi / T)
    print(f"\naxis {'xy'[axis]}, w_hdot {w_hdot:g}: H error rms {100 * e_h:.1f} %, "
          f"Hdot error rms {100 * e_hd:.1f} % of the planned peak")
    assert e_h <= tol_h and e_hd <= tol_hd, (e_h, e_hd)
    # the right way while the plan rises, and little about the other horizontal axis
    rising = t <= 0.5 * T
    assert L[rising, axis].max() > 0.1 * H0 and L[rising, axis].min() > -0.05 * H0
    assert np.abs(L[:, 1 - axis]).max() < 0.1 * H0
    if w_hdot >= 100.0:
        assert np.corrcoef(L[:, axis], H)[0, 1] > 0.99
