"""The rules between configuration fields: each broken rule is refused with a one-line
ConfigError that names the field, from a scenario file and from ``--set``; a scenario
that keeps the rule loads."""
import pytest

from drake_dcm.config.load import load_scenario, with_settings
from drake_dcm.errors import ConfigError

BASE = """
gait:
  left_foot: [0.0, 0.1]
  right_foot: [0.0, -0.1]
  footsteps:
    - {side: left, position: [0.3, 0.1]}
    - {side: right, position: [0.6, -0.1]}
"""


def _load(tmp_path, extra: str):
    p = tmp_path / "case.yaml"
    p.write_text(BASE + extra)
    return load_scenario(str(p))


def refusal(load, what: str) -> str:
    """The ConfigError message of ``load()``; the test fails, saying so, if it loads."""
    try:
        load()
    except ConfigError as e:
        return str(e)
    pytest.fail(f"{what} was accepted: the rule between the fields is not enforced")


def _refused(tmp_path, extra, field):
    msg = refusal(lambda: _load(tmp_path, extra), f"a scenario with {extra.strip()!r}")
    assert msg.startswith(field + ":") and "\n" not in msg, \
        f"refused, but the message does not name {field} on one line: {msg!r}"
    return msg


# (YAML added to BASE, the field named) for each rule broken
BROKEN = [
    ("mpc: {period: 0.0105}\n", "mpc.period"),
    ("mpc: {period: 0.01}\nsim: {plant_period: 0.003}\n", "mpc.period"),
    ("mpc: {step_limits: {min_width: 0.40, max_width: 0.40}}\n", "mpc.step_limits.min_width"),
    ("mpc: {step_limits: {min_width: 0.45, max_width: 0.40}}\n", "mpc.step_limits.min_width"),
    ("humanoid: {wbc_period: 0.0025}\n", "humanoid.wbc_period"),
    ("mpc: {timing: {min_swing: 0.5, max_swing: 0.4}}\n", "mpc.timing.min_swing"),
    ("mpc: {timing: {min_dsp: 0.3, max_dsp: 0.2}}\n", "mpc.timing.min_dsp"),
    ("push: {point: chest}\n", "push.point"),
]


@pytest.mark.parametrize("extra,field", BROKEN)
def test_broken_rule_is_refused_naming_the_field(tmp_path, extra, field):
    _refused(tmp_path, extra, field)


def test_period_message_says_what_is_wrong(tmp_path):
    msg = _refused(tmp_path, "mpc: {period: 0.0105}\n", "mpc.period")
    assert "sim.plant_period" in msg and "0.0105" in msg


# the same rules kept (boundary cases included)
KEPT = [
    "mpc: {period: 0.012}\n",
    "mpc: {period: 0.01}\nsim: {plant_period: 0.002}\n",
    "mpc: {period: 0.03}\nsim: {plant_period: 0.003}\nhumanoid: {wbc_period: 0.003}\n",
    "mpc: {step_limits: {min_width: 0.39, max_width: 0.40}}\n",
    "humanoid: {wbc_period: 0.003}\n",
    "mpc: {mode: cop+steps+cmp+timing, timing: {min_swing: 0.4, max_swing: 0.4}}\n",
]


@pytest.mark.parametrize("extra", KEPT)
def test_kept_rule_loads(tmp_path, extra):
    _load(tmp_path, extra)


@pytest.mark.parametrize("left,right", [([0.0, -0.1], [0.0, 0.1]), ([0.0, 0.0], [0.0, 0.0]),
                                        ([0.1, -0.05], [0.0, -0.02])])
def test_initial_feet_that_cross_are_refused(tmp_path, left, right):
    p = tmp_path / "cross.yaml"
    p.write_text(f"gait: {{left_foot: {left}, right_foot: {right}}}\n")
    msg = refusal(lambda: load_scenario(str(p)), f"left foot {left}, right foot {right}")
    assert msg.startswith("gait.left_foot:") and "cross" in msg, msg


@pytest.mark.parametrize("steps,index", [
    ("[{side: left, position: [0.3, -0.15]}]", 0),                      # left under the right
    ("[{side: left, position: [0.3, 0.1]}, {side: right, position: [0.6, 0.2]}]", 1),
    ("[{side: right, position: [0.3, 0.1]}]", 0),                       # right onto the left
])
def test_footsteps_that_cross_are_refused(tmp_path, steps, index):
    p = tmp_path / "steps.yaml"
    p.write_text(f"gait: {{footsteps: {steps}}}\n")
    msg = refusal(lambda: load_scenario(str(p)), f"the footsteps {steps}")
    assert msg.startswith(f"gait.footsteps[{index}]:"), msg


def test_feet_side_by_side_load(tmp_path):
    p = tmp_path / "ok.yaml"
    p.write_text("gait: {left_foot: [0.0, 0.01], right_foot: [0.0, -0.01], footsteps: "
                 "[{side: left, position: [0.2, 0.0]}, {side: right, position: [0.4, -0.01]}]}\n")
    s = load_scenario(str(p))
    assert len(s.gait.footsteps) == 2


@pytest.mark.parametrize("settings,field", [
    (["mpc.period=0.0105"], "mpc.period"),
    (["sim.plant_period=0.004"], "mpc.period"),
    (["mpc.step_limits.min_width=0.5"], "mpc.step_limits.min_width"),
    (["mpc.step_limits.max_width=0.1"], "mpc.step_limits.min_width"),
    (["gait.left_foot=[0.0, -0.2]"], "gait.left_foot"),
    (["gait.right_foot=[0.3, 0.5]"], "gait.left_foot"),
])
def test_set_breaking_a_rule_is_refused(settings, field):
    s = load_scenario("paper_comparison")
    msg = refusal(lambda: with_settings(s, settings), f"--set {settings[0]}")
    assert msg.startswith(field + ":"), msg


def test_set_keeping_the_rules_is_applied():
    s = with_settings(load_scenario("paper_comparison"),
                      ["sim.plant_period=0.002", "mpc.period=0.02",
                       "mpc.step_limits.min_width=0.3"])
    assert (s.sim.plant_period, s.mpc.period, s.mpc.step_limits.min_width) == (0.002, 0.02, 0.3)
