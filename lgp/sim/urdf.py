"""A small URDF reader: links (inertials, collision shapes) and joints as typed records.

Only what a MuJoCo model needs is read: joint origins, axes, limits and damping, link
inertials, and collision geometry (mesh, box, cylinder, sphere). Visuals are ignored. Poses are
4x4 ``T_parent_child`` transforms [m] with URDF's rpy convention (``lgp.spatial.rotation_rpy``).
Mesh filenames ``package://PKG/rest`` resolve to ``package_dir / PKG / rest``.

Example
-------
>>> robot = read_urdf(panda_urdf_path(), example_robot_data_share())   # doctest: +SKIP
>>> robot.joint("panda_joint4").effort_nm                              # doctest: +SKIP
87.0
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lgp import spatial
from lgp.errors import ModelError

JOINT_KINDS = ("revolute", "continuous", "prismatic", "fixed")


@dataclass(frozen=True, eq=False)
class Inertial:
    """Mass [kg], centre of mass in the link frame [m], inertia about the COM in link axes [kg·m²]."""

    mass_kg: float
    com_in_link_m: np.ndarray
    inertia_in_link_kgm2: np.ndarray


@dataclass(frozen=True, eq=False)
class Collision:
    """One collision shape: ``kind`` in mesh | box | cylinder | sphere, pose in its link.

    ``size_m`` is the box's full edge lengths (3), (radius, length) of a cylinder or (radius,)
    of a sphere; empty for a mesh, whose file is ``mesh_path`` (scaled by ``mesh_scale``).
    """

    kind: str
    T_link_geom: np.ndarray
    size_m: tuple[float, ...] = ()
    mesh_path: Path | None = None
    mesh_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)


@dataclass(frozen=True, eq=False)
class Link:
    name: str
    inertial: Inertial | None
    collisions: tuple[Collision, ...]

    @property
    def is_massless(self) -> bool:
        return self.inertial is None or self.inertial.mass_kg <= 0.0


@dataclass(frozen=True, eq=False)
class Joint:
    """A URDF joint; limits in [rad] or [m], effort in [N·m] or [N], damping per unit velocity."""

    name: str
    kind: str
    parent: str
    child: str
    T_parent_child: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    effort_nm: float
    damping: float
    mimic: str | None


@dataclass(frozen=True, eq=False)
class Robot:
    name: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]

    def link(self, name: str) -> Link:
        for link in self.links:
            if link.name == name:
                return link
        raise ModelError(f"URDF has no link '{name}' (links: {[lk.name for lk in self.links]})")

    def joint(self, name: str) -> Joint:
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise ModelError(f"URDF has no joint '{name}' (joints: {[j.name for j in self.joints]})")

    @property
    def root(self) -> str:
        """The one link that is no joint's child."""
        children = {j.child for j in self.joints}
        roots = [lk.name for lk in self.links if lk.name not in children]
        if len(roots) != 1:
            raise ModelError(f"URDF must have exactly one root link, found {roots}")
        return roots[0]

    def child_joints(self, link_name: str) -> tuple[Joint, ...]:
        return tuple(j for j in self.joints if j.parent == link_name)


def _floats(text: str | None, default: tuple[float, ...]) -> np.ndarray:
    return np.array(default if text is None else [float(v) for v in text.split()], dtype=float)


def _origin(element: ET.Element | None) -> np.ndarray:
    origin = None if element is None else element.find("origin")
    if origin is None:
        return np.eye(4)
    xyz = _floats(origin.get("xyz"), (0.0, 0.0, 0.0))
    rpy = _floats(origin.get("rpy"), (0.0, 0.0, 0.0))
    return spatial.pose_from_rotation_translation(spatial.rotation_rpy(*rpy), xyz)


def _resolve_mesh(filename: str, package_dir: Path, urdf_dir: Path) -> Path:
    if filename.startswith("package://"):
        path = package_dir / filename[len("package://"):]
    elif filename.startswith("file://"):
        path = Path(filename[len("file://"):])
    else:
        path = urdf_dir / filename
    if not path.is_file():
        raise ModelError(f"collision mesh '{filename}' not found at {path}: check package_dir")
    return path


def _inertial(element: ET.Element | None) -> Inertial | None:
    if element is None:
        return None
    T = _origin(element)
    mass = float(element.find("mass").get("value"))
    i = element.find("inertia")
    get = (lambda key: float(i.get(key, 0.0))) if i is not None else (lambda key: 0.0)
    tensor = np.array([[get("ixx"), get("ixy"), get("ixz")],
                       [get("ixy"), get("iyy"), get("iyz")],
                       [get("ixz"), get("iyz"), get("izz")]])
    R = T[:3, :3]
    return Inertial(mass, T[:3, 3].copy(), R @ tensor @ R.T)


def _collision(element: ET.Element, package_dir: Path, urdf_dir: Path) -> Collision:
    T = _origin(element)
    shape = element.find("geometry")[0]
    if shape.tag == "mesh":
        scale = tuple(_floats(shape.get("scale"), (1.0, 1.0, 1.0)))
        return Collision("mesh", T, mesh_path=_resolve_mesh(shape.get("filename"), package_dir, urdf_dir),
                         mesh_scale=scale)
    if shape.tag == "box":
        return Collision("box", T, size_m=tuple(_floats(shape.get("size"), ())))
    if shape.tag == "cylinder":
        return Collision("cylinder", T, size_m=(float(shape.get("radius")), float(shape.get("length"))))
    if shape.tag == "sphere":
        return Collision("sphere", T, size_m=(float(shape.get("radius")),))
    raise ModelError(f"unsupported URDF collision geometry <{shape.tag}>")


def _joint(element: ET.Element) -> Joint:
    kind = element.get("type")
    if kind not in JOINT_KINDS:
        raise ModelError(f"joint '{element.get('name')}': type '{kind}' not supported (one of {JOINT_KINDS})")
    limit = element.find("limit")
    dynamics = element.find("dynamics")
    mimic = element.find("mimic")
    axis = _floats(element.find("axis").get("xyz") if element.find("axis") is not None else None, (1.0, 0.0, 0.0))
    return Joint(
        name=element.get("name"), kind=kind,
        parent=element.find("parent").get("link"), child=element.find("child").get("link"),
        T_parent_child=_origin(element), axis=axis / np.linalg.norm(axis),
        lower=float(limit.get("lower", "-inf")) if limit is not None else -np.inf,
        upper=float(limit.get("upper", "inf")) if limit is not None else np.inf,
        effort_nm=float(limit.get("effort", "inf")) if limit is not None else np.inf,
        damping=float(dynamics.get("damping", 0.0)) if dynamics is not None else 0.0,
        mimic=mimic.get("joint") if mimic is not None else None,
    )


def read_urdf(urdf_path: Path | str, package_dir: Path | str) -> Robot:
    """Parse ``urdf_path``; ``package_dir`` is the folder holding the packages of ``package://`` URIs."""
    urdf_path = Path(urdf_path)
    try:
        root = ET.parse(urdf_path).getroot()
    except (OSError, ET.ParseError) as err:
        raise ModelError(f"cannot read URDF {urdf_path}: {err}") from err
    package_dir = Path(package_dir)
    links = tuple(
        Link(name=el.get("name"), inertial=_inertial(el.find("inertial")),
             collisions=tuple(_collision(c, package_dir, urdf_path.parent) for c in el.findall("collision")))
        for el in root.findall("link")
    )
    joints = tuple(_joint(el) for el in root.findall("joint"))
    return Robot(name=root.get("name", "robot"), links=links, joints=joints)
