"""The typed configuration of one run: a scenario.

A scenario is everything a run needs: the reduced-model robot, the footstep plan and
its timing, the CoM height plan, the MPC and its solver, a push, the simulation and
verdict settings of both models, the humanoid's whole-body controller and the LCM
link. Every field is declared with :func:`~drake_dcm.config.fields.param` (its
description, unit and bounds); a YAML file sets only the fields it changes and is read
by :func:`drake_dcm.config.load.load_scenario`.
"""

import dataclasses as dc

from drake_dcm.config.fields import param
from drake_dcm.config.humanoid import Humanoid
from drake_dcm.config.lcm import LcmConfig

MODES = ("cop", "cop+steps", "cop+cmp", "cop+steps+cmp", "cop+steps+timing",
         "cop+steps+cmp+timing")
MAX_FOOTSTEPS = 200          # a plan longer than this is a mistake, not a walk


@dc.dataclass
class Robot:
    """The reduced model's robot (SURENA III-like)."""
    mass: float = param(90.0, "total mass", unit="kg", gt=0.0, le=1e4)
    foot_length: float = param(0.22, "sole length along x", unit="m", gt=0.0, le=2.0)
    foot_width: float = param(0.13, "sole width along y", unit="m", gt=0.0, le=2.0)
    hdot_max: float = param(90.0, "upper body's |dH/dt| per axis (the paper reports 70-90)",
                            unit="N.m", ge=0.0)
    h_max: float = param(12.0, "upper body's angular-momentum budget |H| per axis", unit="N.m.s",
                         ge=0.0)
    leg_reach: float = param(0.60, "largest horizontal hip-to-foot distance at touchdown",
                             unit="m", gt=0.0)


@dc.dataclass
class Footstep:
    side: str = param("left", "which foot is placed", choices=("left", "right"))
    position: list[float] = param(doc="[x, y] of the foot centre, or [x, y, z] with z the "
                                  "height of the sole (without z: the terrain's height under "
                                  "the centre)", unit="m", max_length=3,
                                  factory=lambda: [0.0, 0.0])
    region: list[float] = param(doc="[x_min, x_max, y_min, y_max]: where the MPC may move the "
                                "foot centre (a stone, a tread); []: from its terrain box "
                                "when terrain.regions, else none (the reach limits only)",
                                unit="m", max_length=4, factory=list)


@dc.dataclass
class Gait:
    """The footstep plan and the paper's phase timing (initial DSP, SSP, middle DSP, final DSP)."""
    initial_dsp: float = param(1.0, "initial double support", unit="s", ge=0.0, le=60.0)
    ssp: float = param(0.6, "single support of each step", unit="s", gt=0.0, le=60.0)
    middle_dsp: float = param(0.2, "double support between steps", unit="s", ge=0.0, le=60.0)
    final_dsp: float = param(2.0, "double support after the last step", unit="s", ge=0.0,
                             le=60.0)
    left_foot: list[float] = param(doc="initial left foot centre [x, y]", unit="m", length=2,
                                   factory=lambda: [0.0, 0.1])
    right_foot: list[float] = param(doc="initial right foot centre [x, y]", unit="m", length=2,
                                    factory=lambda: [0.0, -0.1])
    footsteps: list[Footstep] = param(doc="the steps, in order", max_length=MAX_FOOTSTEPS,
                                      factory=list)
    contact_size: list[float] = param(doc="usable contact surface [length, width] under each "
                                      "foot (a rock); 0: the whole sole", unit="m", length=2,
                                      ge=0.0, factory=lambda: [0.0, 0.0])


@dc.dataclass
class Height:
    """The CoM height above the support: constant, or a smooth change over some steps; on
    uneven terrain it follows the footholds' heights (see drake_dcm.model.height)."""
    com_height: float = param(0.85, "CoM height above the support at t = 0", unit="m", gt=0.1,
                              le=10.0)
    change: float = param(0.0, "total height change (negative: lowering)", unit="m")
    change_steps: list[int] = param(doc="[first, last] step (1-based) of the change", length=2,
                                    ge=1, le=MAX_FOOTSTEPS, factory=lambda: [1, 1])
    ground: float = param(0.0, "ground height", unit="m")


@dc.dataclass
class StepLimits:
    """Footstep reachability relative to the stance foot, and eq. (15)."""
    max_forward: float = param(0.45, "step ahead of the stance foot", unit="m", gt=0.0)
    max_backward: float = param(0.25, "step behind the stance foot", unit="m", gt=0.0)
    min_width: float = param(0.16, "least lateral distance between the feet (no crossing)",
                             unit="m", gt=0.0)
    max_width: float = param(0.40, "largest lateral distance between the feet", unit="m", gt=0.0)
    com_distance: float = param(0.60, "eq. (15): |p_j - x(t_touchdown)| <= l per axis", unit="m",
                                gt=0.0)
    max_rise: float = param(0.25, "highest footstep above the stance foot (a step up)", unit="m",
                            ge=0.0)
    max_drop: float = param(0.25, "lowest footstep below the stance foot (a step down)", unit="m",
                            ge=0.0)
    # the swing-reach rule (drake_dcm.model.swing_reach): the footstep of a swing under way
    # stays where the foot can still land, for the MPC, both robots' swing feet and the
    # capturability yardstick alike
    swing_max_speed: float = param(3.0, "the swing foot's largest horizontal speed per axis "
                                   "(0: no bound)", unit="m/s", ge=0.0)
    swing_max_acceleration: float = param(30.0, "the swing foot's largest horizontal "
                                          "acceleration per axis (0: no bound)", unit="m/s^2",
                                          ge=0.0)


@dc.dataclass
class Weights:
    """Cost weights of eq. (10) in SI units, and of the documented extensions."""
    cop_rate: float = param(1e-3, "alpha_1, on the CoP rate", unit="(m/s)^-2", ge=0.0)
    hdot: float = param(2e-5, "alpha_2, on Hdot", unit="(N.m)^-2", ge=0.0)
    hddot: float = param(1e-8, "alpha_3, on the rate of Hdot", unit="(N.m/s)^-2", ge=0.0)
    cop_tracking: float = param(1.0, "alpha_4, CoP tracking", unit="m^-2", ge=0.0)
    dcm_tracking: float = param(50.0, "alpha_5, DCM tracking", unit="m^-2", ge=0.0)
    step_adjustment: float = param(2.0, "footstep deviation from the plan (Griffin 2016)",
                                   unit="m^-2", ge=0.0)
    angular_momentum: float = param(1e-4, "the upper-body momentum H", unit="(N.m.s)^-2", ge=0.0)
    terminal: float = param(1e4, "cop_N = xi_N of eq. (14) when soft", unit="m^-2", ge=0.0)
    # mild: a horizon that ends in single support otherwise asks the CoM to stop over one foot
    terminal_com: float = param(10.0, "cop_N = x_N of eq. (14) when soft", unit="m^-2", ge=0.0)


@dc.dataclass
class AdmmPhase:
    """One phase of the ADMM fallback's schedule; each continues the last one's iterate."""
    iterations: int = param(9, "iterations of the phase (0: up to the cap)", ge=0, le=100000)
    check_every: int = param(9, "termination check every n iterations", ge=1, le=100000)
    alpha: float = param(1.4, "ADMM relaxation", gt=0.0, lt=2.0)


def _schedule():
    return [AdmmPhase(9, 9, 1.4), AdmmPhase(6, 3, 1.4), AdmmPhase(0, 10, 1.6)]


@dc.dataclass
class Solver:
    """How each tick's QP is solved: the active-set method from the previous solution,
    OSQP's ADMM where it cannot certify a solution (see :mod:`drake_dcm.mpc.qp_solver`)."""
    eps: float = param(1e-5, "OSQP eps_abs = eps_rel", gt=0.0, le=1.0)
    max_iter: int = param(150, "ADMM iteration cap of a tick", ge=1, le=100000)
    streak_iter: int = param(50, "ADMM iteration cap on the ticks after a failed one", ge=1,
                             le=100000)
    schedule: list[AdmmPhase] = param(doc="ADMM phases [iterations, check every, alpha]",
                                      max_length=20, factory=_schedule)
    time_limit: float = param(0.0, "wall-clock limit of a tick's QP solve, from its warm "
                              "start (the assembly of its values before is not counted; 0: "
                              "none; a limit makes results depend on the machine's load)",
                              unit="s", ge=0.0, le=10.0)
    active_set_iters: int = param(10, "factorisations of the active-set solve before ADMM "
                                  "(0: ADMM only)", ge=0, le=1000)
    active_set_after: int = param(12, "factorisations of a second active-set solve from an "
                                  "iterate ADMM left at its cap (0: none)", ge=0, le=1000)
    active_row_scale: float = param(3.0, "ADMM: scaling of the rows the warm start holds active "
                                    "(1: off)", gt=0.0)
    active_dual: float = param(1e-6, "ADMM: |y| above this fraction of max |y| marks a row active",
                               gt=0.0, lt=1.0)
    cold_eps: float = param(0.1, "tolerance factor of a cold-started solve", gt=0.0, le=1.0)
    accept_prim: float = param(1e-3, "constraint violation tolerated in a capped ADMM solve",
                               unit="m", gt=0.0)
    accept_dual: float = param(1e-2, "cost-gradient residual tolerated in a capped ADMM solve",
                               gt=0.0)
    scaling_iters: int = param(2, "passes of the fixed Ruiz equilibration at setup", ge=0, le=50)
    adaptive_rho: bool = param(True, "ADMM: OSQP adapts its step size rho (kept from tick to tick)")
    # fixed: OSQP's default (0) derives the interval from the measured setup time, which
    # would make the iterates depend on the machine's load
    adaptive_rho_interval: int = param(25, "ADMM: iterations between rho adaptations", ge=1,
                                       le=100000)


@dc.dataclass
class Timing:
    """Step timing as a decision of the MPC (modes ``...+timing``, :mod:`drake_dcm.mpc.timing`):
    the touchdown of the swing under way and the end of the double support under way move
    within these bounds, chosen among candidate timings by the QP's cost."""
    min_swing: float = param(0.35, "the shortest single support the leg can do", unit="s",
                             gt=0.0, le=60.0)
    max_swing: float = param(1.0, "the longest single support", unit="s", gt=0.0, le=60.0)
    min_dsp: float = param(0.05, "the shortest double support between steps", unit="s",
                           ge=0.0, le=60.0)
    max_dsp: float = param(0.4, "the longest double support between steps", unit="s",
                           ge=0.0, le=60.0)
    shifts: list[float] = param(doc="the candidate changes of the adapted time tried at a "
                                "tick, besides keeping it (each a QP)", unit="s",
                                max_length=20, ge=-10.0, le=10.0,
                                factory=lambda: [-0.09, -0.03, 0.03, 0.09])
    phases_ahead: int = param(2, "besides the phase under way, how many of the next phases' "
                              "ends the candidates move", ge=0, le=20)
    weight: float = param(5.0, "cost of a phase's duration away from the plan's, on top of "
                          "the QP's", unit="s^-2", ge=0.0)
    trigger: float = param(0.01, "candidates are tried while the DCM is this far from its "
                           "reference, or the timing is off the plan's", unit="m", ge=0.0)
    time_limit: float = param(0.0, "wall-clock budget of a tick's search: no candidate is "
                              "started once this long has passed since its first solve began "
                              "(0: none; the current timeline is always solved)", unit="s",
                              ge=0.0, le=10.0)


@dc.dataclass
class Mpc:
    mode: str = param("cop+steps+cmp", "the control authorities (see the manual)", choices=MODES)
    period: float = param(0.01, "re-solve period, also the first interval", unit="s", gt=0.0,
                          le=1.0)
    horizon_samples: int = param(100, "N, samples of the horizon", ge=2, le=1000)
    preview_steps: int = param(3, "m, footstep slots of the horizon", ge=1, le=20)
    horizon_time: float = param(0.0, "horizon length (0: preview_steps * (ssp + middle_dsp))",
                                unit="s", ge=0.0, le=60.0)
    hull_time: float = param(1.0, "the double-support hull edges apply this far ahead (the "
                             "per-axis support box beyond)", unit="s", gt=0.0, le=60.0)
    terminal: str = param("soft", "eq. (14): hard equalities, or soft (penalised)",
                          choices=("soft", "hard"))
    weights: Weights = param(doc="", factory=Weights)
    step_limits: StepLimits = param(doc="", factory=StepLimits)
    solver: Solver = param(doc="", factory=Solver)
    timing: Timing = param(doc="", factory=Timing)


@dc.dataclass
class Push:
    force: list[float] = param(doc="push force [fx, fy], world", unit="N", length=2,
                               factory=lambda: [0.0, 0.0])
    start: float = param(0.0, "push onset", unit="s", ge=0.0)
    duration: float = param(0.0, "push duration", unit="s", ge=0.0)
    point: str = param("torso", "where the humanoid is pushed: at its torso's centre of mass, "
                       "or through its whole-body CoM, as the reduced model is (no moment "
                       "about the CoM)", choices=("torso", "com"))


@dc.dataclass
class Sim:
    """The simulation and the reduced model's verdict."""
    plant_period: float = param(0.001, "plant step", unit="s", gt=0.0, le=0.1)
    settle_time: float = param(1.0, "simulated after the plan ends", unit="s", ge=0.0, le=60.0)
    fall_com_margin: float = param(0.35, "a fall: the CoM this far outside the support polygon",
                                   unit="m", gt=0.0)
    capture_tolerance: float = param(0.02, "recovered: final DCM within this of the support "
                                     "polygon", unit="m", ge=0.0)
    capture_speed: float = param(0.05, "recovered: final CoM speed below this", unit="m/s", ge=0.0)
    capture_depth: float = param(0.02, "the sweep's early stop: the DCM this deep inside the "
                                 "final support polygon after the last touchdown", unit="m",
                                 ge=0.0)
    capture_delay: float = param(0.0, "the early-stop check starts this long after the last "
                                 "touchdown", unit="s", ge=0.0)


@dc.dataclass
class TerrainBox:
    """A box standing on the floor (height.ground): a stair tread, a stepping stone."""
    center: list[float] = param(doc="[x, y] of its top's centre", unit="m", length=2,
                                factory=lambda: [0.0, 0.0])
    size: list[float] = param(doc="[length along x, width along y] of its top", unit="m",
                              length=2, gt=0.0, le=100.0, factory=lambda: [0.3, 1.0])
    top: float = param(0.15, "height of its top surface", unit="m", ge=-10.0, le=10.0)


@dc.dataclass
class Terrain:
    """Uneven terrain: boxes on the floor. Each footstep stands on the top under its centre;
    the simulated humanoid collides with the boxes."""
    boxes: list[TerrainBox] = param(doc="the boxes", max_length=MAX_FOOTSTEPS, factory=list)
    regions: bool = param(True, "a footstep on a box without its own region may be moved "
                          "within the box's top, region_margin inside its edges")
    region_margin: float = param(0.02, "a derived region keeps the contact patch (or, on a top "
                                 "shorter than the patch, the foot centre) this far inside the "
                                 "top's edges", unit="m", ge=0.0, le=1.0)
    support_margin: float = param(0.02, "a foot's support on a box top (the CoP bounds, the "
                                  "whole-body controller's contact forces) stays this far "
                                  "inside the top's edges, where the foot would roll; the "
                                  "simulated soles' contact points are this far apart",
                                  unit="m", gt=0.0, le=0.1)


@dc.dataclass
class Scenario:
    name: str = param("", "name (default: the file's stem)")
    description: str = param("", "one line for `drake-dcm scenarios`")
    robot: Robot = param(doc="", factory=Robot)
    gait: Gait = param(doc="", factory=Gait)
    height: Height = param(doc="", factory=Height)
    mpc: Mpc = param(doc="", factory=Mpc)
    push: Push = param(doc="", factory=Push)
    terrain: Terrain = param(doc="", factory=Terrain)
    sim: Sim = param(doc="", factory=Sim)
    humanoid: Humanoid = param(doc="", factory=Humanoid)
    lcm: LcmConfig = param(doc="", factory=LcmConfig)
