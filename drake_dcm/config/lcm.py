"""The LCM link between the controller and a robot: URL, channels, rates, timeouts and the
pacing of the two processes.

``lcm:`` in a scenario. Every LCM builder (:mod:`drake_dcm.stations.lcm_interface`,
:mod:`drake_dcm.stations.hardware_station`) and both processes (``drake-dcm controller``,
``drake-dcm robot-sim``) read this section; their command-line options override its
fields (``--watchdog-timeout`` sets ``lcm.watchdog_timeout``, ...).
"""

import dataclasses as dc

from drake_dcm.config.fields import param

@dc.dataclass
class LcmConfig:
    url: str = param("udpm://239.255.76.67:7667?ttl=0", "LCM URL (ttl=0 stays on this host; "
                     "memq:// in-process)")
    state_channel: str = param("ROBOT_STATE", "robot_state_t, robot -> controller")
    command_channel: str = param("ROBOT_COMMAND", "robot_command_t, controller -> robot")
    status_channel: str = param("CONTROLLER_STATUS", "controller_status_t, controller -> monitor")
    rearm_channel: str = param("CONTROLLER_REARM", "any message re-arms a tripped watchdog")
    scenario_channel: str = param("DRAKE_DCM_SCENARIO", "the scenario's name, for plot-log")
    watchdog_timeout: float = param(0.02, "controller: no fresh valid state for this long -> "
                                    "DAMPING (latched until re-armed)", unit="s", gt=0.0, le=10.0)
    command_timeout: float = param(0.05, "robot driver: no fresh command for this long -> damping",
                                   unit="s", gt=0.0, le=10.0)
    quaternion_tolerance: float = param(0.05, "a robot state whose base quaternion norm is "
                                        "further than this from 1 is malformed", gt=0.0, le=1.0)
    state_period: float = param(0.001, "robot-sim: ROBOT_STATE period", unit="s", gt=0.0, le=1.0)
    status_period: float = param(0.01, "controller: CONTROLLER_STATUS period", unit="s", gt=0.0,
                                 le=10.0)
    scenario_period: float = param(1.0, "controller: period of the scenario-name message "
                                   "(controller time)", unit="s", gt=0.0)
    # the MPC and the WBC share the controller's thread: a longer MPC tick delays the next
    # command, so the real-time controller bounds each solve
    mpc_time_limit: float = param(0.0015, "controller: wall-clock limit of an MPC solve, set as "
                                  "its mpc.solver.time_limit (0: none)", unit="s", ge=0.0,
                                  le=10.0)
    # a step-timing tick solves up to a dozen timelines (about 14 ms at N = 100): within
    # half a command period, the WBC's next solve still runs on time
    mpc_search_time_limit: float = param(0.004, "controller: wall-clock budget of a tick's "
                                         "timeline search (the +timing modes), set as its "
                                         "mpc.timing.time_limit (0: none)", unit="s",
                                         ge=0.0, le=10.0)
    # four robot states (1 kHz) behind: half the command period of the 125 Hz WBC
    loop_lag_limit: float = param(0.004, "controller: a loop step that ends more than this "
                                  "behind real time counts as a loop overrun (on the status "
                                  "channel)", unit="s", gt=0.0, le=10.0)
    first_state_timeout: float = param(30.0, "controller: wait this long (wall) for the first "
                                       "state", unit="s", gt=0.0)
    max_lead: float = param(0.002, "controller: its clock may lead the newest robot state by "
                            "this", unit="s", gt=0.0)
    start_grace: float = param(2.0, "controller: wait this long (wall) for the robot's clock to "
                               "start after the first state", unit="s", gt=0.0)
    hold_resend_period: float = param(0.005, "robot-sim: the initial state is re-sent this often "
                                      "(wall) until the first command", unit="s", gt=0.0, le=1.0)
    max_lag: float = param(0.005, "robot-sim --sync: its clock may lead the controller's by this "
                           "(the state stream's added latency is added)", unit="s", gt=0.0)
    sync_timeout: float = param(1.0, "robot-sim --sync: stop waiting for a controller whose clock "
                                "has not advanced for this long (wall)", unit="s", gt=0.0)
    damping_leg: float = param(20.0, "DAMPING mode's gain on the leg joints", unit="N.m.s/rad",
                               ge=0.0)
    damping_upper: float = param(5.0, "DAMPING mode's gain on the other joints",
                                 unit="N.m.s/rad", ge=0.0)
