"""The typed description of a robot the humanoid controller runs on (one YAML per robot).

A description names the model file and everything the controller needs to know about
it that the model itself does not say: the floating-base and torso bodies, the sole
frames and their contact rectangle, the joint groups (each leg hip to ankle, torso,
arms, locked joints), the standing posture, limits the model lacks, the upper body's
angular-momentum budget, the whole-body controller's weights and gains, the joint
servo's and the DAMPING mode's gains and the fall thresholds. ``docs/PORTING.md``
explains each field and how to check a new robot; the shipped ones are
``drake_dcm/config/robots/*.yaml`` (``drake-dcm robots``).

:func:`load_description` reads one (a shipped name or a YAML path) with the scenario
loader's field checks: an unknown field, a value of the wrong type or outside its
bounds is a :class:`~drake_dcm.errors.ConfigError` naming the description and the
field (``robot talos: joints.legs.knee: must be >= 0, got -1``). Whether the names it
gives exist in the model is checked when the model is loaded
(:mod:`drake_dcm.robots.checks`).

:func:`scenario_defaults` is what a description contributes to a scenario: the
defaults of ``humanoid.wbc``, ``humanoid.max_com_height``, ``humanoid.swing.apex`` and
``touchdown_depth``, the joint servo's gains (``humanoid.servo``), the fall thresholds of
``humanoid.verdict`` and the DAMPING gains of ``lcm``; a scenario file or ``--set``
that names one of these fields overrides it (:mod:`drake_dcm.config.load`).
"""

import dataclasses as dc
import functools
from importlib import resources
from pathlib import Path

from pydrake.common.yaml import yaml_dump, yaml_load_data, yaml_load_typed

from drake_dcm.config.fields import check_bounds, check_fields, param
from drake_dcm.config.servo import JointServoGains
from drake_dcm.config.wbc import WbcParams, walking_wbc_params
from drake_dcm.errors import ConfigError

#: the robot a scenario runs on unless it names another (``humanoid.robot``)
DEFAULT_ROBOT = "humanoid"
MAX_JOINTS = 200            # a longer joint list is a mistake, not a robot


@dc.dataclass
class Package:
    """A ``package://NAME/...`` root of the model's files."""
    name: str = param("", "the package name used in package:// URIs")
    path: str = param("", "its folder: absolute, relative to the description file, or (with "
                      "distribution) relative to that Python distribution's install folder")
    distribution: str = param("", "a pip-installed distribution that holds the folder (its "
                              "install location is looked up, never downloaded); '' none")


@dc.dataclass
class ModelFile:
    """The model and how it is loaded."""
    file: str = param("", "URDF, SDF or MJCF file: absolute, relative to the description "
                      "file, or package://NAME/path")
    packages: list[Package] = param(doc="package:// roots the model's URIs use",
                                    max_length=20, factory=list)
    prepare: bool = param(True, "load a prepared copy (written once into the user cache "
                          "folder): collision geometry replaced by sole contact spheres, STL "
                          "meshes converted to OBJ, joint friction and mimic tags dropped, "
                          "locked joints welded, actuators added; false: the file as it is "
                          "(it must carry the sole contact geometry and the actuators)")


@dc.dataclass
class Foot:
    """One sole frame: at the centre of the contact rectangle, z up out of the sole
    (x forward, parallel to the ground when the foot is flat)."""
    frame: str = param("", "the sole frame's name: a frame of the model, or one added "
                       "with body and offset")
    body: str = param("", "the foot body a new frame is fixed to ('': the frame is in the "
                      "model)")
    offset: list[float] = param(doc="[x, y, z] of a new frame's origin in the body frame",
                                unit="m", length=3, factory=lambda: [0.0, 0.0, 0.0])
    rpy: list[float] = param(doc="roll, pitch, yaw of a new frame in the body frame",
                             unit="rad", length=3, factory=lambda: [0.0, 0.0, 0.0])


@dc.dataclass
class Feet:
    left: Foot = param(doc="", factory=Foot)
    right: Foot = param(doc="", factory=Foot)


@dc.dataclass
class Sole:
    """The contact rectangle under each sole frame; its 4 corners are the contact points
    of the whole-body controller, the estimator and (prepared models) the plant."""
    length: float = param(0.2, "rectangle length along the sole frame's x", unit="m",
                          gt=0.0, le=2.0)
    width: float = param(0.1, "rectangle width along the sole frame's y", unit="m", gt=0.0,
                         le=2.0)
    sphere_radius: float = param(0.005, "prepared models: radius of the contact sphere at "
                                 "each corner (its bottom on the sole plane)", unit="m",
                                 gt=0.0, le=0.1)
    friction: float = param(1.0, "prepared models: Coulomb friction of the contact spheres",
                            gt=0.0, le=10.0)


@dc.dataclass
class Legs:
    """Each leg's actuated joints from the hip to the ankle, and the roles the controller
    needs (indices into the lists, the same for both legs)."""
    left: list[str] = param(doc="left leg joints, hip to ankle", max_length=MAX_JOINTS,
                            factory=list)
    right: list[str] = param(doc="right leg joints, in the same order", max_length=MAX_JOINTS,
                             factory=list)
    hip_pitch: int = param(2, "index of the hip pitch joint", ge=0, le=MAX_JOINTS)
    knee: int = param(3, "index of the knee", ge=0, le=MAX_JOINTS)
    ankle_pitch: int = param(4, "index of the ankle pitch joint", ge=0, le=MAX_JOINTS)
    knee_flexion: int = param(1, "sign of a knee bend in joint angle (+1 or -1)", ge=-1, le=1)


@dc.dataclass
class JointValue:
    name: str = param("", "joint name")
    value: float = param(0.0, "angle", unit="rad")


@dc.dataclass
class Joints:
    """The joint groups. Actuator order (the LCM messages' and the torques') is left leg,
    right leg, torso, arms; every actuated joint of the model is in one group."""
    legs: Legs = param(doc="", factory=Legs)
    torso: list[str] = param(doc="torso (waist) joints", max_length=MAX_JOINTS, factory=list)
    arms: list[str] = param(doc="arm (and head) joints, both sides", max_length=MAX_JOINTS,
                            factory=list)
    locked: list[JointValue] = param(doc="prepared models: joints welded at this angle "
                                     "(wrists, hands, head)", max_length=MAX_JOINTS,
                                     factory=list)


@dc.dataclass
class JointLimit:
    """Limits a joint's model lacks or that the robot's real ones replace (prepared
    models; 0 or []: keep the model's)."""
    name: str = param("", "joint name")
    position: list[float] = param(doc="[lower, upper]; []: keep", unit="rad", max_length=2,
                                  factory=list)
    velocity: float = param(0.0, "velocity limit (0: keep)", unit="rad/s", ge=0.0)
    effort: float = param(0.0, "torque limit (0: keep)", unit="N.m", ge=0.0)


@dc.dataclass
class Actuation:
    """Prepared models: the actuators added to the actuated joints."""
    armature_leg: float = param(0.0, "reflected rotor inertia of each leg actuator",
                                unit="kg.m^2", ge=0.0, le=100.0)
    armature_upper: float = param(0.0, "reflected rotor inertia of each torso and arm "
                                  "actuator", unit="kg.m^2", ge=0.0, le=100.0)
    default_effort: float = param(100.0, "torque limit of an actuated joint whose model and "
                                  "limits give none", unit="N.m", gt=0.0)


@dc.dataclass
class Standing:
    """The nominal standing posture: both soles flat on the ground, centred at
    (0, +-stance_width / 2), pelvis upright, the CoM above the feet centre at a given
    height."""
    method: str = param("ik", "ik: Drake's InverseKinematics, nearest to the nominal "
                        "joint angles; sagittal: the analytic leg IK of a planar "
                        "hip-knee-ankle chain (thigh, shank, ankle_height)",
                        choices=("ik", "sagittal"))
    stance_width: float = param(0.2, "lateral distance between the sole centres", unit="m",
                                gt=0.0, le=2.0)
    max_com_height: float = param(0.8, "highest CoM height the robot walks at with bent "
                                  "knees (the default of humanoid.max_com_height)", unit="m",
                                  gt=0.1, le=5.0)
    nominal: list[JointValue] = param(doc="joint angles of the posture (ik: the target of "
                                      "its cost; sagittal: the non-leg joints); joints not "
                                      "listed: 0", max_length=MAX_JOINTS, factory=list)
    min_knee: float = param(0.1, "ik: least knee bend (the table of postures stops where "
                            "the knees would straighten further)", unit="rad", ge=0.0, le=3.0)
    thigh: float = param(0.4, "sagittal: hip-pitch axis to knee axis", unit="m", gt=0.0)
    shank: float = param(0.4, "sagittal: knee axis to ankle axis", unit="m", gt=0.0)
    ankle_height: float = param(0.08, "sagittal: ankle axis above the sole", unit="m", ge=0.0)
    tolerance: float = param(1e-6, "ik: largest sole position / CoM error accepted", unit="m",
                             gt=0.0, le=0.01)


@dc.dataclass
class UpperBody:
    """The upper body's centroidal angular-momentum budget (the MPC's |Hdot| and |H| per
    axis, eq. 7's CMP modulation); 0: computed from the model's torso and arm inertias,
    torque, velocity and range limits at the standing posture."""
    hdot_max: float = param(0.0, "|dH/dt| per axis (0: computed)", unit="N.m", ge=0.0)
    h_max: float = param(0.0, "|H| per axis (0: computed)", unit="N.m.s", ge=0.0)
    fraction: float = param(0.5, "computed budgets: the share of each joint's torque and "
                            "range the momentum may use (the rest holds the posture)",
                            gt=0.0, le=1.0)


@dc.dataclass
class Fall:
    """When the robot counts as fallen (the defaults of humanoid.verdict)."""
    pelvis_height: float = param(0.45, "the base body below this height", unit="m", gt=0.0)
    tilt_deg: float = param(45.0, "the torso or base tilted more than this from vertical",
                            unit="deg", gt=0.0, le=180.0)


@dc.dataclass
class SwingDefaults:
    """The swing foot's size-dependent settings (the defaults of humanoid.swing)."""
    apex: float = param(0.06, "apex of the swing above the line lift-off -> touchdown", unit="m",
                        ge=0.0, le=1.0)
    touchdown_depth: float = param(0.005, "the target ends this far below the footstep (0: on "
                                   "the ground; a foot that strikes the ground early while "
                                   "still moving lands short)", unit="m", ge=0.0, le=0.1)


@dc.dataclass
class Damping:
    """The DAMPING mode's joint gains (the defaults of lcm.damping_leg / damping_upper)."""
    leg: float = param(20.0, "on the leg joints", unit="N.m.s/rad", ge=0.0)
    upper: float = param(5.0, "on the torso and arm joints", unit="N.m.s/rad", ge=0.0)


@dc.dataclass
class PdGains:
    """Implicit joint PD gains of a PD-held stand (tests, :meth:`Robot.set_pd_gains`)."""
    kp_leg: float = param(2000.0, "leg stiffness", unit="N.m/rad", ge=0.0)
    kd_leg: float = param(60.0, "leg damping", unit="N.m.s/rad", ge=0.0)
    kp_upper: float = param(400.0, "torso and arm stiffness", unit="N.m/rad", ge=0.0)
    kd_upper: float = param(15.0, "torso and arm damping", unit="N.m.s/rad", ge=0.0)


@dc.dataclass
class RobotDescription:
    name: str = param("", "name (default: the file's stem)")
    description: str = param("", "one line for `drake-dcm robots`")
    model: ModelFile = param(doc="", factory=ModelFile)
    base_body: str = param("", "the floating-base body (pelvis): upright task, fall check")
    torso_body: str = param("", "the torso body: upright task, where pushes are applied")
    feet: Feet = param(doc="", factory=Feet)
    sole: Sole = param(doc="", factory=Sole)
    joints: Joints = param(doc="", factory=Joints)
    limits: list[JointLimit] = param(doc="limit overrides", max_length=MAX_JOINTS,
                                     factory=list)
    actuation: Actuation = param(doc="", factory=Actuation)
    standing: Standing = param(doc="", factory=Standing)
    upper_body: UpperBody = param(doc="", factory=UpperBody)
    wbc: WbcParams = param(doc="the whole-body QP's weights and gains (the default of "
                           "humanoid.wbc; unset fields: the shipped humanoid's walking set)",
                           factory=walking_wbc_params)
    swing: SwingDefaults = param(doc="", factory=SwingDefaults)
    damping: Damping = param(doc="", factory=Damping)
    servo: JointServoGains = param(doc="the robot driver's joint PD between whole-body commands "
                                   "(the default of humanoid.servo)", factory=JointServoGains)
    fall: Fall = param(doc="", factory=Fall)
    pd_gains: PdGains = param(doc="", factory=PdGains)

    def actuated_joints(self) -> list[str]:
        """The actuated joints in actuator order: left leg, right leg, torso, arms."""
        j = self.joints
        return [*j.legs.left, *j.legs.right, *j.torso, *j.arms]


def shipped_robots() -> list[str]:
    folder = resources.files("drake_dcm.config") / "robots"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def description_path(ref: str, field: str = "humanoid.robot") -> Path:
    """A shipped robot's name or a YAML path -> the description file's absolute path
    (ConfigError naming ``field`` otherwise)."""
    p = Path(ref)
    if p.suffix in (".yaml", ".yml"):
        if not p.is_file():
            raise ConfigError(f"{field}: no such robot description file {ref}")
        return p.resolve()
    candidate = Path(str(resources.files("drake_dcm.config") / "robots" / f"{ref}.yaml"))
    if not ref or "/" in ref or not candidate.is_file():
        raise ConfigError(f"{field}: unknown robot {ref!r} (shipped: "
                          f"{', '.join(shipped_robots())}; or a description's YAML path)")
    return candidate.resolve()


def robot_ref(ref: str, field: str = "humanoid.robot") -> str:
    """The value ``humanoid.robot`` holds for ``ref``: a shipped name as it is, a file as
    its absolute path (so that every process of a run finds it)."""
    p = description_path(ref, field)
    shipped = Path(str(resources.files("drake_dcm.config") / "robots")).resolve()
    return p.stem if p.parent == shipped and p.suffix == ".yaml" else str(p)


def check_description(d: RobotDescription, where: str) -> None:
    """The rules between fields (names against the model: drake_dcm.robots.checks)."""
    legs = d.joints.legs
    if not d.model.file:
        raise ConfigError(f"{where}: model.file: a model file is required")
    for field in ("base_body", "torso_body"):
        if not getattr(d, field):
            raise ConfigError(f"{where}: {field}: a body name is required")
    for side in ("left", "right"):
        if not getattr(d.feet, side).frame:
            raise ConfigError(f"{where}: feet.{side}.frame: a frame name is required")
    if not legs.left or len(legs.left) != len(legs.right):
        raise ConfigError(f"{where}: joints.legs.right: {len(legs.right)} joints, the left "
                          f"leg has {len(legs.left)} (both legs list their joints, hip to "
                          f"ankle)")
    for role in ("hip_pitch", "knee", "ankle_pitch"):
        if getattr(legs, role) >= len(legs.left):
            raise ConfigError(f"{where}: joints.legs.{role}: index {getattr(legs, role)} is "
                              f"past the {len(legs.left)} leg joints")
    if legs.knee_flexion == 0:
        raise ConfigError(f"{where}: joints.legs.knee_flexion: must be +1 or -1, got 0")
    names = d.actuated_joints()
    seen = set()
    for n in names:
        if n in seen:
            raise ConfigError(f"{where}: joints: {n!r} is in more than one group")
        seen.add(n)
    for i, lk in enumerate(d.joints.locked):
        if lk.name in seen:
            raise ConfigError(f"{where}: joints.locked[{i}]: {lk.name!r} is also actuated")
    for i, lim in enumerate(d.limits):
        if lim.position and (len(lim.position) != 2 or lim.position[0] >= lim.position[1]):
            raise ConfigError(f"{where}: limits[{i}].position: expected [lower, upper] with "
                              f"lower < upper, got {lim.position}")
    for i, p in enumerate(d.model.packages):
        if not p.name or not p.path:
            raise ConfigError(f"{where}: model.packages[{i}]: name and path are required")


def scenario_defaults(d: RobotDescription) -> dict:
    """The scenario fields a description sets, as a raw scenario mapping (the layer
    under a scenario file's own values)."""
    return {
        "humanoid": {
            "max_com_height": d.standing.max_com_height,
            "wbc": dc.asdict(d.wbc),
            "verdict": {"fall_pelvis_height": d.fall.pelvis_height,
                        "fall_tilt_deg": d.fall.tilt_deg},
            "swing": {"apex": d.swing.apex, "touchdown_depth": d.swing.touchdown_depth},
            "servo": dc.asdict(d.servo),
        },
        "lcm": {"damping_leg": d.damping.leg, "damping_upper": d.damping.upper},
    }


def load_description_file(path: Path) -> RobotDescription:
    """The robot description in the YAML file ``path``, checked (the field rules of
    :func:`~drake_dcm.config.robot_description.check_description`); ConfigError naming
    the robot and the field otherwise. Whether its names exist in the model is checked
    when the model is loaded (:mod:`drake_dcm.robots.checks`)."""
    where = f"robot {path.stem}"
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"robot {path}: cannot read ({type(e).__name__})") from None
    try:
        raw = yaml_load_data(text) or {}
    except Exception as e:  # the YAML parser's own message names line and column
        raise ConfigError(f"robot {path}: not valid YAML: {' '.join(str(e).split())}") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"robot {path}: expected a mapping of fields, got {raw!r}")
    try:
        raw = check_fields(RobotDescription, raw)
        d = yaml_load_typed(schema=RobotDescription, data=yaml_dump(raw)) if raw else \
            RobotDescription()
        check_bounds(d)
    except ConfigError as e:
        raise ConfigError(f"{where}: {e}") from None
    if not d.name:
        d.name = path.stem
    check_description(d, where)
    return d


@functools.lru_cache(maxsize=16)
def _description_cached(path: str, mtime_ns: int) -> RobotDescription:
    return load_description_file(Path(path))


def load_description(ref: str, field: str = "humanoid.robot") -> tuple[RobotDescription, Path]:
    """(description, its file) of a shipped robot's name or a YAML path. The description
    is shared by every caller (cached per file and modification time): do not change it."""
    path = description_path(ref, field)
    return _description_cached(str(path), path.stat().st_mtime_ns), path
