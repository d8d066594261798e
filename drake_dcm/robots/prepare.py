"""The prepared copy of a URDF model: what the description says the plant should be.

Drake 1.51 does not load every model as published: ``.stl`` collision meshes are
refused, joint ``friction`` draws a warning per joint, a ``<mimic>`` tag on a fixed
joint fails to parse, and many URDFs declare no (or non-simple) transmissions. At first
use :func:`prepared_model` writes a copy into the user cache folder
(``$XDG_CACHE_HOME/drake-dcm/robots/<name>-<hash>/``, ``~/.cache`` without the
variable; never into the package) in which

* every collision element is removed, and 4 contact spheres (``sole.sphere_radius``,
  ``sole.friction``) are added at the corners of each sole's contact rectangle, their
  bottoms on the sole plane: the feet touch the ground only there, as the shipped
  humanoid's do;
* visual ``.stl`` meshes are converted to ``.obj`` (``trimesh``; Meshcat shows them),
  other mesh URIs made absolute;
* joint friction, mimic tags and ``<gazebo>`` extensions are dropped;
* the description's locked joints become fixed joints at their locked angle;
* ``limits`` overrides are written into the joints' ``<limit>``;
* all transmissions are replaced by one SimpleTransmission per actuated joint, in the
  description's actuator order, named after its joint, with the joint's effort limit
  (``actuation.default_effort`` where it has none) and the reflected rotor inertia
  ``actuation.armature_leg`` / ``armature_upper``.

The folder's name hashes the source file, the description's fields that shape the copy
and :data:`FORMAT`, so a changed description gets a new copy; a copy is written to a
temporary folder and renamed into place, so concurrent processes (the sweep's workers)
never read a half-written one.
"""
from __future__ import annotations

import dataclasses as dc
import hashlib
import json
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from drake_dcm.errors import ConfigError
from drake_dcm.robots.paths import resolve_uri

#: the prepared copy's layout version: part of the cache folder's hash
FORMAT = 2
DRAKE_NS = "http://drake.mit.edu"
#: mesh formats Drake reads as they are (visual geometry)
NATIVE_MESHES = (".obj", ".gltf", ".glb", ".vtk")


def cache_root() -> Path:
    """The folder prepared models are written to."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "drake-dcm" / "robots"


def _digest(description, source: Path) -> str:
    h = hashlib.sha256()
    h.update(str(FORMAT).encode())
    h.update(source.read_bytes())
    h.update(str(source).encode())
    shaping = {k: dc.asdict(getattr(description, k)) for k in
               ("feet", "sole", "joints", "actuation")}
    shaping["limits"] = [dc.asdict(x) for x in description.limits]
    h.update(json.dumps(shaping, sort_keys=True).encode())
    return h.hexdigest()[:16]


def prepared_model(description, source: Path, roots: dict, where: str) -> Path:
    """The prepared copy of the URDF ``source`` (written on first use); ConfigError
    naming the field when the model does not parse, a mesh cannot be converted or a
    name of the description is not in the model."""
    if source.suffix.lower() != ".urdf":
        raise ConfigError(f"{where}: model.prepare: only URDF models are prepared (got "
                          f"{source.suffix}); set prepare: false and give the model its "
                          f"sole contact geometry and actuators")
    folder = cache_root() / f"{description.name}-{_digest(description, source)}"
    target = folder / "model.urdf"
    if target.is_file():
        return target
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=folder.name + ".", dir=folder.parent))
    except OSError as e:
        raise ConfigError(f"{where}: model.prepare: cannot write the prepared copy into "
                          f"{folder.parent} ({e.strerror or type(e).__name__}; set "
                          f"XDG_CACHE_HOME to a writable folder)") from None
    try:
        text = _prepare(description, source, roots, where, tmp / "meshes")
        (tmp / "model.urdf").write_text(text, encoding="utf-8")
        try:
            os.rename(tmp, folder)
        except OSError:       # another process wrote it first
            if not target.is_file():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return target


def _rotation(rpy):
    from pydrake.math import RollPitchYaw
    return RollPitchYaw(*rpy).ToRotationMatrix().matrix()


def _rpy(R):
    from pydrake.math import RollPitchYaw, RotationMatrix
    return RollPitchYaw(RotationMatrix(R)).vector()


def _floats(text, n, default):
    if text is None:
        return np.array(default, float)
    vals = [float(v) for v in text.split()]
    return np.array(vals if len(vals) == n else default, float)


def _fmt(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def _convert_mesh(path: Path, meshes: Path, field: str) -> Path:
    """``path`` converted to an OBJ file in ``meshes`` (named by the path's hash)."""
    out = meshes / (hashlib.sha1(str(path).encode()).hexdigest()[:16] + ".obj")
    if out.is_file():
        return out
    try:
        import trimesh
        mesh = trimesh.load(str(path), force="mesh")
        if mesh.is_empty:
            raise ValueError("no triangles")
        meshes.mkdir(parents=True, exist_ok=True)
        mesh.export(str(out))
    except Exception as e:  # noqa: BLE001 - trimesh raises many types for bad files
        raise ConfigError(f"{field}: cannot convert the mesh {path} to OBJ "
                          f"({type(e).__name__}: {' '.join(str(e).split())[:120]})") from None
    return out


def _prepare(d, source: Path, roots: dict, where: str, meshes: Path) -> str:
    ET.register_namespace("drake", DRAKE_NS)
    try:
        tree = ET.parse(source)
    except ET.ParseError as e:
        raise ConfigError(f"{where}: model.file: {source} does not parse ({e})") from None
    robot = tree.getroot()
    if robot.tag != "robot":
        raise ConfigError(f"{where}: model.file: {source} is not a URDF (root <{robot.tag}>)")
    links = {link.get("name"): link for link in robot.findall("link")}
    joints = {j.get("name"): j for j in robot.findall("joint")}

    # geometry: no collision elements; visual meshes Drake and Meshcat read
    for link in links.values():
        for col in link.findall("collision"):
            link.remove(col)
        for vis in link.findall("visual"):
            mesh = vis.find("geometry/mesh")
            if mesh is None or not mesh.get("filename"):
                continue
            uri = mesh.get("filename")
            field = f"{where}: model.file: link {link.get('name')!r}"
            try:
                path = resolve_uri(uri, roots, source.parent)
            except KeyError:
                raise ConfigError(f"{field}: mesh {uri}: its package is not in "
                                  f"model.packages") from None
            if not path.is_file():
                raise ConfigError(f"{field}: no such mesh file {path}")
            if path.suffix.lower() in NATIVE_MESHES:
                mesh.set("filename", str(path))
            else:     # (relative to the copy: the folder is renamed into place)
                obj = _convert_mesh(path, meshes, field)
                mesh.set("filename", f"{meshes.name}/{obj.name}")
    for tag in ("gazebo", "transmission"):
        for el in robot.findall(tag):
            robot.remove(el)

    # joints: no friction, no mimic; locked ones welded; limits
    for j in joints.values():
        dyn = j.find("dynamics")
        if dyn is not None and "friction" in dyn.attrib:
            del dyn.attrib["friction"]
        for m in j.findall("mimic"):
            j.remove(m)
    for i, lk in enumerate(d.joints.locked):
        j = joints.get(lk.name)
        if j is None:
            raise ConfigError(f"{where}: joints.locked[{i}]: no joint {lk.name!r} in the model")
        _weld(j, lk.value)
    for i, lim in enumerate(d.limits):
        j = joints.get(lim.name)
        if j is None:
            raise ConfigError(f"{where}: limits[{i}]: no joint {lim.name!r} in the model")
        el = j.find("limit")
        if el is None:
            el = ET.SubElement(j, "limit")
        if lim.position:
            el.set("lower", repr(float(lim.position[0])))
            el.set("upper", repr(float(lim.position[1])))
        if lim.velocity > 0:
            el.set("velocity", repr(float(lim.velocity)))
        if lim.effort > 0:
            el.set("effort", repr(float(lim.effort)))

    # actuators, in the description's order
    legs = set(d.joints.legs.left) | set(d.joints.legs.right)
    for k, name in enumerate(d.actuated_joints()):
        j = joints.get(name)
        if j is None:
            raise ConfigError(f"{where}: joints: no joint {name!r} in the model")
        if j.get("type") not in ("revolute", "continuous", "prismatic"):
            raise ConfigError(f"{where}: joints: {name!r} is a {j.get('type')} joint, not a "
                              f"1-dof joint to actuate")
        el = j.find("limit")
        if el is None:
            el = ET.SubElement(j, "limit")
        if float(el.get("effort", "0") or 0) <= 0:
            el.set("effort", repr(float(d.actuation.default_effort)))
        tr = ET.SubElement(robot, "transmission", name=f"{name}_trans")
        ET.SubElement(tr, "type").text = "transmission_interface/SimpleTransmission"
        ET.SubElement(ET.SubElement(tr, "joint", name=name), "hardwareInterface").text = \
            "hardware_interface/EffortJointInterface"
        act = ET.SubElement(tr, "actuator", name=name)
        arm = d.actuation.armature_leg if name in legs else d.actuation.armature_upper
        ET.SubElement(act, f"{{{DRAKE_NS}}}rotor_inertia", value=repr(float(arm)))
        ET.SubElement(act, f"{{{DRAKE_NS}}}gear_ratio", value="1.0")

    # the sole contact spheres
    r = d.sole.sphere_radius
    hx, hy = 0.5 * d.sole.length, 0.5 * d.sole.width
    corners = [(hx, hy), (hx, -hy), (-hx, hy), (-hx, -hy)]
    for side in ("left", "right"):
        foot = getattr(d.feet, side)
        body = foot.body or foot.frame
        link = links.get(body)
        if link is None:
            field = f"feet.{side}.{'body' if foot.body else 'frame'}"
            raise ConfigError(f"{where}: {field}: no link {body!r} in the model")
        R = _rotation(foot.rpy) if foot.body else np.eye(3)
        p = np.asarray(foot.offset, float) if foot.body else np.zeros(3)
        for k, (x, y) in enumerate(corners):
            col = ET.SubElement(link, "collision", name=f"{foot.frame}_corner_{k}")
            ET.SubElement(col, "origin", xyz=_fmt(p + R @ np.array([x, y, r])), rpy="0 0 0")
            ET.SubElement(ET.SubElement(col, "geometry"), "sphere", radius=repr(float(r)))
            props = ET.SubElement(col, f"{{{DRAKE_NS}}}proximity_properties")
            for tag, value in (("mu_dynamic", d.sole.friction), ("mu_static", d.sole.friction),
                               ("hunt_crossley_dissipation", 1.0)):
                ET.SubElement(props, f"{{{DRAKE_NS}}}{tag}", value=repr(float(value)))
    return ET.tostring(robot, encoding="unicode")


def _weld(joint, q: float) -> None:
    """Turn a 1-dof URDF joint into a fixed joint at the position ``q``."""
    kind = joint.get("type")
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    xyz = _floats(origin.get("xyz"), 3, [0.0, 0.0, 0.0])
    R = _rotation(_floats(origin.get("rpy"), 3, [0.0, 0.0, 0.0]))
    axis_el = joint.find("axis")
    axis = _floats(axis_el.get("xyz") if axis_el is not None else None, 3, [1.0, 0.0, 0.0])
    axis = axis / max(np.linalg.norm(axis), 1e-12)
    if kind in ("revolute", "continuous"):
        from pydrake.common.eigen_geometry import AngleAxis
        R = R @ AngleAxis(float(q), axis).rotation()
    elif kind == "prismatic":
        xyz = xyz + R @ axis * float(q)
    origin.set("xyz", _fmt(xyz))
    origin.set("rpy", _fmt(_rpy(R)))
    joint.set("type", "fixed")
    for tag in ("axis", "limit", "dynamics", "safety_controller", "calibration"):
        for el in joint.findall(tag):
            joint.remove(el)
