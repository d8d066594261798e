"""``controller`` / ``robot-sim`` options override the scenario's ``lcm`` section; plot-log
reads the channels that section names."""
import pytest

from drake_dcm.apps.cli import parser
from drake_dcm.apps.lcm_commands import (CONTROLLER_OPTIONS, ROBOT_SIM_OPTIONS,
                                         controller_scenario, lcm_scenario)
from drake_dcm.apps.plot_log import read_lcm_log
from drake_dcm.config.lcm import LcmConfig
from drake_dcm.errors import UserError


def _args(*argv):
    return parser().parse_args(list(argv))


def test_controller_options_override_the_lcm_section():
    s = controller_scenario(_args(
        "controller", "paper_comparison", "--lcm-url", "memq://", "--watchdog-timeout", "0.03",
        "--first-state-timeout", "5", "--max-lead", "0.004", "--mpc-time-limit", "0.002"))
    c = s.lcm
    assert (c.url, c.watchdog_timeout, c.first_state_timeout, c.max_lead, c.mpc_time_limit) \
        == ("memq://", 0.03, 5.0, 0.004, 0.002)
    assert s.mpc.solver.time_limit == 0.002        # the controller's own copy
    assert s.mpc.timing.time_limit == LcmConfig().mpc_search_time_limit > 0.0
    s = controller_scenario(_args("controller", "paper_comparison",
                                  "--mpc-search-time-limit", "0.006"))
    assert (s.lcm.mpc_search_time_limit, s.mpc.timing.time_limit) == (0.006, 0.006)
    d = LcmConfig()
    assert (c.command_timeout, c.max_lag) == (d.command_timeout, d.max_lag)


def test_defaults_and_set_come_from_the_scenario():
    s = controller_scenario(_args("controller", "paper_comparison", "--set",
                                  "lcm.max_lead=0.003", "--set", "lcm.mpc_time_limit=0"))
    assert s.lcm.max_lead == 0.003 and s.lcm.url == LcmConfig().url
    assert s.mpc.solver.time_limit == 0.0
    s = controller_scenario(_args("controller", "paper_comparison", "--set",
                                  "lcm.max_lead=0.003", "--max-lead", "0.001"))
    assert s.lcm.max_lead == 0.001                 # the option after --set


def test_robot_sim_options_override_the_lcm_section():
    s = lcm_scenario(_args("robot-sim", "paper_comparison", "--command-timeout", "0.1",
                           "--max-lag", "0.01", "--lcm-url", "memq://"), ROBOT_SIM_OPTIONS)
    assert (s.lcm.command_timeout, s.lcm.max_lag, s.lcm.url) == (0.1, 0.01, "memq://")
    assert s.lcm.watchdog_timeout == LcmConfig().watchdog_timeout
    assert set(CONTROLLER_OPTIONS.values()) | set(ROBOT_SIM_OPTIONS.values()) <= \
        set(LcmConfig.__dataclass_fields__)


@pytest.mark.parametrize("option,value,field", [
    ("--watchdog-timeout", "-1", "lcm.watchdog_timeout"),
    ("--watchdog-timeout", "nan", "lcm.watchdog_timeout"),
    ("--mpc-time-limit", "-0.001", "lcm.mpc_time_limit"),
    ("--mpc-search-time-limit", "-0.001", "lcm.mpc_search_time_limit"),
    ("--max-lead", "0", "lcm.max_lead"),
])
def test_an_option_out_of_bounds_names_option_and_field(option, value, field):
    with pytest.raises(UserError, match=f"^{option}: {field}: must be"):
        controller_scenario(_args("controller", "paper_comparison", option, value))


def test_plot_log_reads_the_scenario_channels(tmp_path):
    lcm = pytest.importorskip("lcm")
    from drake_dcm.lcmtypes import controller_status_t, robot_state_t
    path = str(tmp_path / "run.lcmlog")
    log = lcm.EventLog(path, "w", overwrite=True)
    st, status = robot_state_t(), controller_status_t()
    for ch, data in (("MY_STATE", st.encode()), ("ROBOT_STATE", st.encode()),
                     ("MY_STATUS", status.encode()), ("MY_NAME", b"paper_fig2"),
                     ("DRAKE_DCM_SCENARIO", b"other")):
        log.write_event(0, ch, data)
    log.close()
    c = LcmConfig(state_channel="MY_STATE", status_channel="MY_STATUS",
                  scenario_channel="MY_NAME")
    states, statuses, name = read_lcm_log(path, c)
    assert (len(states), len(statuses), name) == (1, 1, "paper_fig2")
    states, statuses, name = read_lcm_log(path)      # the default channels
    assert (len(states), len(statuses), name) == (1, 0, "other")
