"""Run logs: the ``.npz`` keys of a reduced-model run, written by ``simulate --log``.

Log keys (n plant samples, k footsteps, M MPC ticks):
    t (n), com (n,3), com_vel (n,3), dcm (n,3) measured xi = x + xdot/omega,
    cop (n,2), cmp (n,2), hdot (n,2) applied, angular_momentum (n,2) upper-body H,
    force (n,3) push, omega (n), left_foot, right_foot (n,3) foot centres (NaN in the air),
    foot_half_size (2) of the contact surface, sole_half_size (2), footsteps_planned,
    footsteps_final (k,3), mass,
    mpc_t (M), mpc_solve_s (M), mpc_status (M), mpc_iterations (M),
    mpc_desired_dcm (M,3), mpc_desired_cop (M,2), mpc_desired_cmp (M,2), mpc_desired_hdot (M,2),
    mpc_timing (M,2k) the timeline [liftoff, touchdown] per tick, timing_planned (2k),
    fell, fell_at (s), wall_time (s), t_end (s) the run's last time, plan_end (s) the plan's
    duration.
The humanoid's log (:mod:`drake_dcm.evaluation.humanoid_log`) has these keys and more.
"""
from __future__ import annotations

import numpy as np


def make_log(run: dict) -> dict:
    """The log (keys above) of a :func:`~drake_dcm.simulation.lipm.run_lipm` result."""
    L = run["logs"]
    plan, height, s = run["plan"], run["height"], run["scenario"]
    com_log = L["com_state"]
    t = com_log.sample_times()
    cs = com_log.data().T
    omega = np.asarray(height.omega(t), dtype=float)
    dcm = cs[:, :3] + cs[:, 3:] / omega[:, None]
    feet = L["feet"].data().T
    mpc_t = L["mpc_status"].sample_times()
    status = L["mpc_status"].data().T
    final = L["mpc_footsteps"].data().T[-1].reshape(-1, 3) if plan.n_steps else np.zeros((0, 3))
    planned = np.zeros((plan.n_steps, 3))
    planned[:, :2] = plan.nominal[2:]
    planned[:, 2] = plan.heights[2:]
    fallen = L["fallen"].data().T[-1]
    return dict(
        t=t, com=cs[:, :3], com_vel=cs[:, 3:], dcm=dcm,
        cop=L["cop"].data().T, cmp=L["cmp"].data().T, hdot=L["hdot"].data().T,
        angular_momentum=L["angular_momentum"].data().T, force=L["force"].data().T,
        omega=omega, left_foot=feet[:, :3], right_foot=feet[:, 3:],
        foot_half_size=plan.foot_half.copy(),
        sole_half_size=np.array([0.5 * s.robot.foot_length, 0.5 * s.robot.foot_width]),
        footsteps_planned=planned,
        footsteps_final=final, mass=np.array(s.robot.mass),
        mpc_t=mpc_t, mpc_solve_s=status[:, 1], mpc_status=status[:, 0],
        mpc_iterations=status[:, 2],
        mpc_desired_dcm=L["mpc_desired_dcm"].data().T, mpc_desired_cop=L["mpc_desired_cop"].data().T,
        mpc_desired_cmp=L["mpc_desired_cmp"].data().T,
        mpc_desired_hdot=L["mpc_desired_hdot"].data().T,
        mpc_timing=L["mpc_timing"].data().T, timing_planned=plan.timing.copy(),
        fell=np.array(fallen[0] > 0.5), fell_at=np.array(fallen[1]),
        wall_time=np.array(run["wall_time"]), t_end=np.array(run["t_end"]),
        plan_end=np.array(plan.duration),
    )


def footholds_from_log(log: dict, plan) -> np.ndarray:
    """The footholds the run stood on: the plan's initial feet, then the MPC's final
    (adjusted) footsteps, (2 + k, 2)."""
    pos = plan.nominal.copy()
    pos[2:] = log["footsteps_final"][:, :2]
    return pos


def save_log(path: str, log: dict) -> None:
    """Write ``log`` as a compressed ``.npz`` (one array per key)."""
    np.savez_compressed(path, **{k: np.asarray(v) for k, v in log.items()})


