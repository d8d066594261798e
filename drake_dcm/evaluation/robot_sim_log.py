"""The robot-side log of an LCM run (``robot-sim --log``), from build_robot_sim's loggers."""
from __future__ import annotations

import numpy as np

from drake_dcm.evaluation.humanoid_log import probe_log


def robot_sim_log(parts, root_context, fell_at=None) -> dict:
    """The robot-side log in the keys of :func:`drake_dcm.evaluation.plots.plot_run` (plus
    q, v, tau, command_timed_out, command_mode, command_latency) of
    :func:`drake_dcm.stations.hardware_station.build_robot_sim`'s ``parts`` (built with
    ``log=True``). The MPC keys are empty: the robot does not know them (the controller
    sends them on CONTROLLER_STATUS, drawn by ``drake-dcm plot-log``)."""
    L = {k: lg.FindLog(root_context) for k, lg in parts["loggers"].items()}
    log = probe_log(parts["plan"], parts["height"], parts["plant"], L)
    return dict(
        **log, hdot=log["hdot_measured"][:, :2],
        footsteps_final=log["footsteps_planned"].copy(), mpc_t=np.zeros(0),
        mpc_solve_s=np.zeros(0),
        command_timed_out=L["command_timed_out"].data()[0],
        command_mode=L["command_mode"].data()[0],
        command_latency=L["command_latency"].data()[0],
        fell=np.array(fell_at is not None),
        fell_at=np.array(np.nan if fell_at is None else fell_at))
