"""`drake-dcm robots [NAME|PATH ...]`: the shipped robot descriptions, one line each; with
names or paths, each one checked against its model (names, actuators, standing
posture) with its mass, joints, sole, standing height and upper-body budget."""
from __future__ import annotations

from drake_dcm.config.robot_description import load_description, shipped_robots


def describe_robot(ref: str) -> list[str]:
    """The lines ``drake-dcm robots NAME`` prints for one robot (its model loaded and
    checked: ConfigError naming the field otherwise)."""
    from drake_dcm.robots import load_robot
    from drake_dcm.robots.checks import check_model, check_standing
    robot = load_robot(ref, field="robot")
    d = robot.description
    plant = check_model(robot)
    check_standing(robot, plant, d.standing.max_com_height, "standing.max_com_height")
    hdot, h = robot.upper_body_budget()
    c = robot.computed_budget()
    given = d.upper_body.hdot_max > 0 and d.upper_body.h_max > 0
    return [
        f"{robot.name}: {d.description}",
        f"  description {robot.source}",
        f"  model {robot.model_path}" + (f" (prepared copy {robot.model_file})"
                                         if d.model.prepare else ""),
        f"  mass {robot.mass():.2f} kg; {robot.num_joints} actuated joints ({robot.n_leg} per "
        f"leg, {len(d.joints.torso)} torso, {len(d.joints.arms)} arms), "
        f"{len(d.joints.locked)} locked",
        f"  sole {d.sole.length:g} x {d.sole.width:g} m, stance width "
        f"{d.standing.stance_width:g} m, CoM up to {d.standing.max_com_height:g} m "
        f"({d.standing.method} posture)",
        f"  upper-body budget {hdot:g} N.m, {h:g} N.m.s ({'given' if given else 'computed'}; "
        f"computed x: {c['axes']['x'][0]:.1f} N.m, {c['axes']['x'][1]:.2f} N.m.s, y: "
        f"{c['axes']['y'][0]:.1f} N.m, {c['axes']['y'][1]:.2f} N.m.s)",
    ]


def cmd_robots(args) -> int:
    if not args.robots:
        for name in shipped_robots():
            d, _ = load_description(name, field="robot")
            print(f"{name:12s} {d.description}")
        return 0
    for ref in args.robots:
        print("\n".join(describe_robot(ref)))
    return 0


def add_parser(sub):
    p = sub.add_parser("robots", help="list the shipped robots, or check and describe some")
    p.add_argument("robots", nargs="*", metavar="NAME|PATH",
                   help="robot descriptions to load, check and describe")
    p.set_defaults(func=cmd_robots)
