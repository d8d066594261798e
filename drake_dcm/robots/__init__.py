"""Robots the humanoid controller runs on: a typed description
(:mod:`drake_dcm.config.robot_description`, one YAML per robot) turned into a
:class:`~drake_dcm.robots.robot.Robot` (:func:`load_robot`): the model located and, for
URDFs, prepared (:mod:`.prepare`), the sole frames, contact points and joint groups, the
standing posture (:mod:`.posture`), the upper body's momentum budget (:mod:`.budget`)
and the checks a run makes before it starts (:mod:`.checks`)."""
from drake_dcm.robots.robot import Robot, add_ground, add_terrain, load_robot

__all__ = ["Robot", "add_ground", "add_terrain", "load_robot"]
