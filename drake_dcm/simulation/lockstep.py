"""The controller and robot-sim processes in one process, stepped in lock-step (tests, scores)."""
from __future__ import annotations

from drake_dcm.apps.controller_process import ControllerProcess
from drake_dcm.apps.robot_sim_process import RobotSimProcess


def run_lockstep(scenario, t_end: float, faults=None, step: float = 0.001, on_step=None,
                 lcm=None):
    """robot-sim and controller on one ``memq://`` DrakeLcm, two Simulators stepped
    alternately by ``step`` (robot first), not in real time. The same start-up as
    the two processes: the robot holds, the controller starts on the first state,
    the robot starts on the first command. Both read the scenario's ``lcm`` section
    (e.g. ``lcm.watchdog_timeout``); ``faults`` (StreamFaults) act on the state stream.
    ``on_step(t, rob, ctl)`` is called after each step. Returns (rob, ctl):
    :class:`RobotSimProcess`, :class:`ControllerProcess`."""
    from pydrake.lcm import DrakeLcm
    lcm = lcm or DrakeLcm("memq://")
    rob = RobotSimProcess(scenario, lcm, faults=faults)
    ctl = ControllerProcess(scenario, lcm)
    rob.hold_step(0.0)
    ctl.wait_first_state(timeout=1.0)
    ctl.advance_to(ctl.first_command_time())       # the first command goes out then
    for _ in range(100):
        if rob.hold_step(0.0):
            break
    else:
        raise RuntimeError("lock-step: the controller sent no command")
    rob.start()
    n = int(round(t_end / step))
    for k in range(1, n + 1):
        t = k * step
        rob.advance_to(t)
        if rob.fell_at is not None:
            break
        ctl.advance_to(t)
        if on_step is not None:
            on_step(t, rob, ctl)
    return rob, ctl
