"""Reading a URDF file: strict XML, then yourdfpy, then checks of the kinematic tree; Pinocchio last.

:func:`read_urdf` names every problem of the file in one line (the key it came from, the file and
the element) before Pinocchio sees it, so urdfdom's own C++ messages never reach the terminal;
:func:`pinocchio_model` builds the pin.Model of a checked file with the C++ stderr silenced all
the same. The transmissions of the file (``<transmission>`` with an ``<actuator>``, ROS style) are
the crane's default inputs: the actuator's name is the input's name, ``mechanicalReduction`` the
ratio of the joint's force to the actuator's (a winch drum of radius r_w: 1 / r_w) and
``rotorInertia`` (crane_sim's extension, after Drake's ``drake:rotor_inertia``) the actuator's own
inertia (J_w of the winch drum).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pickle
import re
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from lxml import etree

from crane_sim import checks
from crane_sim.cache import cache_dir, installed_identity
from crane_sim.checks import BOUNDS, Bounds, one_line, regular_file, show, suggest
from crane_sim.errors import ScenarioError

if TYPE_CHECKING:
    import pinocchio as pin

__all__ = [
    "JOINT_TYPES",
    "MOVABLE_TYPES",
    "UrdfFile",
    "UrdfJoint",
    "UrdfTransmission",
    "pinocchio_model",
    "read_urdf",
]

MOVABLE_TYPES = ("revolute", "prismatic")
"""Joint types a crane may move on (one coordinate each, with limits)."""


@dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>`` of the file.

    Attributes:
        name, type, parent, child: as written (type "revolute", "prismatic", "fixed", ...).
        axis: unit axis in the joint frame.
        lower, upper: position limits [rad or m]; velocity [rad/s or m/s]; effort [N·m or N];
            None where the file gives no ``<limit>``.
        damping: ``<dynamics damping>`` [N·m·s/rad or N·s/m], 0 when absent.
    """

    name: str
    type: str
    parent: str
    child: str
    axis: tuple[float, float, float]
    lower: float | None
    upper: float | None
    velocity: float | None
    effort: float | None
    damping: float


@dataclass(frozen=True)
class UrdfTransmission:
    """One actuator of a ``<transmission>``: the input ``name`` drives ``joint``.

    Attributes:
        reduction: ``mechanicalReduction``, joint force per actuator force (None: 1).
        rotor_inertia: ``rotorInertia`` [kg m²] of the actuator (None: 0).
    """

    name: str
    joint: str
    reduction: float | None
    rotor_inertia: float | None


@dataclass(frozen=True)
class UrdfFile:
    """A checked URDF: its tree of links and joints and its transmissions.

    Attributes:
        path: the file; xml: its text (what Pinocchio is given, so both read the same bytes).
        robot: the robot's name; root: the root link.
        links: link names; joints: name -> :class:`UrdfJoint`, in file order.
        parent_joint: link name -> the joint whose child it is (the root has none).
        transmissions: the file's actuators, in file order.
        visual_bounds: (lowest, highest) corner [m] of the box around the file's boxes, cylinders
            and spheres at q = 0 in world axes (meshes left out), None without such visuals.
    """

    path: Path
    xml: str
    robot: str
    root: str
    links: tuple[str, ...]
    joints: dict[str, UrdfJoint]
    parent_joint: dict[str, str]
    transmissions: tuple[UrdfTransmission, ...]
    visual_bounds: tuple[tuple[float, float, float], tuple[float, float, float]] | None

    def chain(self, link: str) -> list[UrdfJoint]:
        """The joints from the root down to ``link``, in order."""
        joints = []
        while link in self.parent_joint:
            joint = self.joints[self.parent_joint[link]]
            joints.append(joint)
            link = joint.parent
        return joints[::-1]

    def link_names(self, limit: int = 12) -> str:
        """The link names for a message (the first ``limit``)."""
        more = ", ..." if len(self.links) > limit else ""
        return ", ".join(self.links[:limit]) + more


def _xml_root(path: Path, key: str) -> tuple[str, etree._Element]:
    """The file's text and root element, parsed strictly (no recovery of a broken document)."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{key}: cannot read {path}: {exc.strerror}") from None
    parser = etree.XMLParser(remove_comments=True, resolve_entities=False, no_network=True)
    try:
        root = etree.fromstring(raw, parser=parser)
    except etree.XMLSyntaxError as exc:
        detail = re.sub(r" \(<string>, line \d+\)$", "", one_line(str(exc)))
        raise ScenarioError(f"{key}: {path} is not well-formed XML: {detail}") from None
    if root is None or root.tag != "robot":
        tag = None if root is None else root.tag
        raise ScenarioError(
            f"{key}: {path} is not a URDF file: its root element is {show(tag)}, not <robot>"
        )
    return raw.decode("utf-8", errors="replace"), root


def _number(
    element: etree._Element, attribute: str, where: str, finite: bool = True
) -> float | None:
    """The attribute's number, None if it is absent; ``finite=False`` leaves NaN and ±inf to a
    later check that names the range allowed."""
    text = element.get(attribute)
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise ScenarioError(f"{where}: {attribute} = {show(text)} is not a number") from None
    if finite and not np.isfinite(value):
        raise ScenarioError(f"{where}: {attribute} = {show(text)} must be finite")
    return value


def _child_text(element: etree._Element, tag: str, where: str) -> float | None:
    child = element.find(tag)
    if child is None or child.text is None:
        return None
    try:
        value = float(child.text)
    except ValueError:
        raise ScenarioError(
            f"{where}: <{tag}> {show(child.text.strip())} is not a number"
        ) from None
    if not np.isfinite(value):
        raise ScenarioError(f"{where}: <{tag}> must be finite, got {show(child.text.strip())}")
    return value


def _joints(robot, root: etree._Element, where: str) -> dict[str, UrdfJoint]:
    """The file's joints from yourdfpy's model, their numbers read from the checked XML."""
    elements = {e.get("name"): e for e in root.findall("joint")}
    joints: dict[str, UrdfJoint] = {}
    for joint in robot.joints:
        name = joint.name
        here = f"{where}: joint {name!r}"
        if name in joints:
            raise ScenarioError(f"{where}: two joints are named {name!r}")
        element = elements[name]
        axis = np.array([0.0, 0.0, 1.0] if joint.axis is None else joint.axis, dtype=float)
        if joint.type in MOVABLE_TYPES:
            with np.errstate(over="ignore", under="ignore"):  # named below, not a warning line
                norm = float(np.linalg.norm(axis))
            if not np.isfinite(norm) or norm == 0.0:
                raise ScenarioError(
                    f"{here}: <axis xyz> {show(axis.tolist())} has no direction (its length is "
                    f"{norm:g}: give a unit vector)"
                )
            axis = axis / norm
        limit = element.find("limit")
        values: dict[str, float | None] = dict.fromkeys(("lower", "upper", "velocity", "effort"))
        if limit is not None:
            values = {k: _number(limit, k, f"{here} <limit>") for k in values}
        dynamics = element.find("dynamics")
        damping = 0.0 if dynamics is None else _number(dynamics, "damping", f"{here} <dynamics>")
        joints[name] = UrdfJoint(
            name=name,
            type=joint.type,
            parent=joint.parent,
            child=joint.child,
            axis=(float(axis[0]), float(axis[1]), float(axis[2])),
            damping=damping or 0.0,
            **values,
        )
    return joints


def _transmissions(root: etree._Element, where: str) -> tuple[UrdfTransmission, ...]:
    out = []
    for element in root.findall("transmission"):
        joint = element.find("joint")
        here = f"{where}: transmission {element.get('name')!r}"
        if joint is None or not joint.get("name"):
            raise ScenarioError(f"{here} names no <joint name=...>")
        for actuator in element.findall("actuator"):
            name = actuator.get("name")
            if not name:
                raise ScenarioError(f"{here}: an <actuator> has no name")
            out.append(
                UrdfTransmission(
                    name=name,
                    joint=joint.get("name"),
                    reduction=_child_text(actuator, "mechanicalReduction", here),
                    rotor_inertia=_child_text(actuator, "rotorInertia", here),
                )
            )
    return tuple(out)


@contextlib.contextmanager
def _quiet_yourdfpy() -> Iterator[None]:
    """yourdfpy logs what it finds odd; the checks here report it as one error line instead."""
    import logging  # here: a command line imports this module before it forks its writers

    logger = logging.getLogger("yourdfpy")
    before = logger.disabled
    logger.disabled = True
    try:
        yield
    finally:
        logger.disabled = before


def _tree(joints: dict[str, UrdfJoint], links: tuple[str, ...], where: str):
    """(root link, link -> parent joint) of a single tree; ScenarioError naming what breaks it."""
    known = set(links)
    parent_joint: dict[str, str] = {}
    for joint in joints.values():
        for role in ("parent", "child"):
            link = getattr(joint, role)
            if link not in known:
                raise ScenarioError(
                    f"{where}: joint {joint.name!r} names the {role} link {link!r}, which is not "
                    f"in the file{suggest(link, links)}"
                )
        if joint.child in parent_joint:
            raise ScenarioError(
                f"{where}: link {joint.child!r} is the child of two joints "
                f"({parent_joint[joint.child]!r}, {joint.name!r})"
            )
        parent_joint[joint.child] = joint.name
    roots = [link for link in links if link not in parent_joint]
    if len(roots) != 1:
        raise ScenarioError(
            f"{where}: the links must form one tree with one root; roots found: "
            f"{', '.join(roots) or 'none (a loop)'}"
        )
    for link in links:  # a loop would keep climbing
        seen = {link}
        while link in parent_joint:
            link = joints[parent_joint[link]].parent
            if link in seen:
                raise ScenarioError(f"{where}: the joints form a loop through link {link!r}")
            seen.add(link)
    return roots[0], parent_joint


def _element_name(element: etree._Element) -> str:
    """``joint 's' <origin>``: the element's tag under its named link or joint."""
    parts = []
    while element is not None and element.tag != "robot":
        name = element.get("name") if element.tag in ("link", "joint") else None
        parts.append(f"{element.tag} {name!r}" if name else f"<{element.tag}>")
        element = element.getparent()
    return " ".join(parts[::-1])


def _check_triples(root: etree._Element, where: str) -> None:
    """Every ``<origin xyz rpy>`` and ``<axis xyz>`` holds 3 finite numbers (urdfdom would reject
    a NaN in its own words, yourdfpy a wrong count with numpy's)."""
    for tag, attributes in (("origin", ("xyz", "rpy")), ("axis", ("xyz",))):
        for element in root.iter(tag):
            for attribute in attributes:
                text = element.get(attribute)
                if text is None:
                    continue
                try:
                    values = [float(v) for v in text.split()]
                except ValueError:
                    values = []
                if len(values) != 3 or not np.isfinite(values).all():
                    raise ScenarioError(
                        f"{where}: {_element_name(element)} {attribute} = {show(text)} must be 3 "
                        "finite numbers"
                    )


INERTIA_ATTRIBUTES = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _check_inertial_elements(root: etree._Element, where: str) -> None:
    """A link's ``<inertial>`` (the first, the one urdfdom reads; those of extension blocks such
    as ``<gazebo>`` are not the URDF's) has ``<mass value>`` and ``<inertia>`` with its six
    entries, all numbers, as the specification asks: yourdfpy reads a missing value as 0 kg, so a
    link would silently weigh nothing."""
    for link in root.iterfind("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        here = _element_name(inertial)
        mass = inertial.find("mass")
        if mass is None or _number(mass, "value", f"{where}: {here} <mass>", False) is None:
            got = "no <mass>" if mass is None else "<mass> without a value"
            raise ScenarioError(
                f'{where}: {here} has {got}; write <mass value="..."/> in kg '
                f"({LINK_MASS.describe()})"
            )
        inertia = inertial.find("inertia")
        where_inertia = f"{where}: {here} <inertia>"
        missing = [
            a for a in INERTIA_ATTRIBUTES
            if inertia is None or _number(inertia, a, where_inertia, False) is None
        ]  # fmt: skip
        if missing:
            got = "no <inertia>" if inertia is None else f"<inertia> without {', '.join(missing)}"
            raise ScenarioError(
                f"{where}: {here} has {got}; write <inertia "
                + " ".join(f'{a}="..."' for a in INERTIA_ATTRIBUTES)
                + "/> in kg·m² (0 for a point mass)"
            )


JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
"""The joint types of the URDF specification."""


def _parse(root: etree._Element, where: str):
    """yourdfpy's model of the robot, element by element, so a failure names its element."""
    import yourdfpy

    robot = yourdfpy.Robot(name=root.get("name") or "robot")
    for tag, parse, into in (
        ("link", yourdfpy.URDF._parse_link, robot.links),
        ("joint", yourdfpy.URDF._parse_joint, robot.joints),
    ):
        for element in root.findall(tag):
            name = element.get("name")
            if not name:
                raise ScenarioError(f"{where}: a <{tag}> has no name")
            here = f"{where}: {tag} {name!r}"
            if tag == "joint":
                kind = element.get("type")
                if kind not in JOINT_TYPES:
                    raise ScenarioError(
                        f"{here}: type = {show(kind)} is not a URDF joint type "
                        f"({', '.join(JOINT_TYPES)})"
                    )
                for role in ("parent", "child"):
                    found = element.find(role)
                    if found is None or not found.get("link"):
                        raise ScenarioError(f"{here} has no <{role} link=...>")
            try:
                with _quiet_yourdfpy():
                    into.append(parse(element))
            except Exception as exc:  # yourdfpy raises whatever its parsing meets (ValueError, ...)
                detail = one_line(str(exc)) or type(exc).__name__
                raise ScenarioError(f"{here}: {detail}") from None
    return robot


LINK_MASS = Bounds(0.0, BOUNDS["crane.bridge_mass"].high, "kg")
LINK_INERTIA = Bounds(0.0, BOUNDS["crane.bridge_inertia"].high, "kg·m²")
"""A link's ``<mass>`` and principal moments of ``<inertia>``: as much as a [crane] override allows."""


def _check_inertials(robot, where: str) -> None:
    """Every ``<inertial>`` a physical body: a mass in :data:`LINK_MASS`, an inertia tensor with
    finite entries whose principal moments are in :data:`LINK_INERTIA` and obey the triangle
    inequality (each at most the sum of the other two). Pinocchio takes a negative or infinite
    inertia as it is (or drops a NaN mass), and the run ends with exit 0 and a wrong answer."""
    for link in robot.links:
        inertial = link.inertial
        if inertial is None:
            continue
        here = f"{where}: link {link.name!r}"
        mass = float(inertial.mass)  # present: _check_inertial_elements
        if not (np.isfinite(mass) and LINK_MASS.allows(mass)):
            raise ScenarioError(
                f"{here}: <mass value> must be {LINK_MASS.describe()}, got {show(mass)}"
            )
        tensor = np.asarray(inertial.inertia)
        entries = dict(zip(("ixx", "iyy", "izz", "ixy", "ixz", "iyz"),
                           tensor[(0, 1, 2, 0, 0, 1), (0, 1, 2, 1, 2, 2)].tolist(), strict=True))  # fmt: skip
        bad = [f"{k} = {show(v)}" for k, v in entries.items() if not np.isfinite(v)]
        if bad:
            raise ScenarioError(f"{here}: <inertia> must be finite, got {', '.join(bad)}")
        moments = np.linalg.eigvalsh(tensor)  # ascending
        slack = 1e-9 * max(abs(moments).max(), 1e-12)
        physical = moments[0] >= -slack and moments[2] <= moments[0] + moments[1] + slack
        if not (physical and LINK_INERTIA.allows(float(moments[2]))):
            shown = ", ".join(f"{m:.6g}" for m in moments)
            raise ScenarioError(
                f"{here}: <inertia> has principal moments [{shown}] kg·m²; they must be "
                f"{LINK_INERTIA.describe()} and each at most the sum of the other two"
            )


def _visual_bounds(robot, joints: dict, parent_joint: dict[str, str]):
    """The world box around the visual boxes, cylinders and spheres of every link at q = 0."""
    origins = {
        j.name: np.eye(4) if j.origin is None else np.asarray(j.origin) for j in robot.joints
    }

    def placement(link: str) -> np.ndarray:
        pose = np.eye(4)
        while link in parent_joint:
            name = parent_joint[link]
            pose = origins[name] @ pose
            link = joints[name].parent
        return pose

    corners = []
    unit = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1)
    for link in robot.links:
        for visual in link.visuals:
            shape = visual.geometry
            if shape is None:
                continue
            if shape.box is not None:
                half = np.asarray(shape.box.size, dtype=float) / 2
            elif shape.cylinder is not None:
                r, length = shape.cylinder.radius, shape.cylinder.length
                half = np.array([r, r, length / 2])
            elif shape.sphere is not None:
                half = np.full(3, shape.sphere.radius)
            else:
                continue  # a mesh: its size is in the mesh file
            local = np.eye(4) if visual.origin is None else np.asarray(visual.origin)
            pose = placement(link.name) @ local
            corners.append(pose[:3, :3] @ (half[:, None] * unit) + pose[:3, 3:])
    if not corners:
        return None
    points = np.hstack(corners)
    return tuple(points.min(axis=1).tolist()), tuple(points.max(axis=1).tolist())


def _cache_entry(xml: str) -> Path:
    """Where the check of ``xml`` is kept: keyed by the text, this module and the value checks,
    and the installed yourdfpy (what the check depends on)."""
    digest = hashlib.sha256(xml.encode("utf-8"))
    for module in (__file__, checks.__file__):
        digest.update(Path(module).read_bytes())
    digest.update(installed_identity("yourdfpy").encode())
    return cache_dir() / "urdf" / f"{digest.hexdigest()}.pickle"


def _remembered(entry: Path, xml: str) -> UrdfFile | None:
    """The checked file of an earlier run with the same text, from the cache (None: none usable).

    Importing yourdfpy (trimesh, scipy) costs about a second; a file checked once is not parsed
    by it again. A damaged or unreadable entry is ignored (and replaced after the check).
    """
    try:
        checked = pickle.loads(entry.read_bytes())
    except Exception:  # absent, unreadable, truncated, from another version: check again
        return None
    return checked if isinstance(checked, UrdfFile) and checked.xml == xml else None


def _remember(entry: Path, checked: UrdfFile) -> None:
    """Keep a checked file at ``entry`` (atomically; a cache that cannot be written is skipped)."""
    part = None
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=entry.parent, suffix=".part", delete=False) as part:
            part.write(pickle.dumps(checked, protocol=pickle.HIGHEST_PROTOCOL))
        os.replace(part.name, entry)
    except OSError:
        if part is not None:
            with contextlib.suppress(OSError):
                os.unlink(part.name)


@lru_cache(maxsize=64)
def _read(path: Path, key: str, stamp: str) -> UrdfFile:
    xml, root = _xml_root(path, key)
    entry = _cache_entry(xml)
    remembered = _remembered(entry, xml)
    if remembered is not None:
        return replace(remembered, path=path)
    checked = _check(path, key, xml, root)
    _remember(entry, checked)
    return checked


def _check(path: Path, key: str, xml: str, root: etree._Element) -> UrdfFile:
    """Every check of the file (yourdfpy's parse included) and the :class:`UrdfFile` it gives."""
    where = f"{key}: {path}"
    _check_triples(root, where)
    _check_inertial_elements(root, where)
    robot = _parse(root, where)
    _check_inertials(robot, where)
    links = tuple(link.name for link in robot.links)
    if not links:
        raise ScenarioError(f"{where}: the file has no <link>")
    if len(set(links)) != len(links):
        raise ScenarioError(f"{where}: two links have the same name")
    joints = _joints(robot, root, where)
    top, parent_joint = _tree(joints, links, where)
    return UrdfFile(
        path=path,
        xml=xml,
        robot=robot.name,
        root=top,
        links=links,
        joints=joints,
        parent_joint=parent_joint,
        transmissions=_transmissions(root, where),
        visual_bounds=_visual_bounds(robot, joints, parent_joint),
    )


def read_urdf(path: str | Path, key: str = "crane.urdf") -> UrdfFile:
    """Read and check the URDF at ``path``; errors name ``key``, the file and the element.

    Raises:
        ScenarioError: not a readable regular file (a folder, a device such as /dev/null),
            not well-formed XML, not a <robot>, bad numbers, links and joints not one tree.
    """
    path = Path(path)
    regular_file(path, "URDF", key)
    return _read(path.resolve(), key, file_stamp(path))


def file_stamp(path: Path) -> str:
    """The sha256 of a file's bytes: what is made from the file in this process is keyed by it,
    so an edit is seen whatever the file's time stamp (a copy that keeps the time, a coarse clock).

    Raises:
        OSError: the file cannot be read.
    """
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@contextlib.contextmanager
def _silenced_stderr() -> Iterator[list[str]]:
    """Redirect file descriptor 2 (where urdfdom's C++ code prints) and collect what it wrote."""
    captured: list[str] = []
    with tempfile.TemporaryFile(mode="w+b") as sink:
        saved = os.dup(2)
        try:
            os.dup2(sink.fileno(), 2)
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.extend(sink.read().decode("utf-8", errors="replace").splitlines())


def pinocchio_model(urdf: UrdfFile, key: str = "crane.urdf") -> pin.Model:
    """The pin.Model of a file :func:`read_urdf` checked; urdfdom's stderr never shows."""
    import pinocchio as pin  # here: reading and checking a URDF (a recording's writer) needs no model

    try:
        with _silenced_stderr() as printed:
            model = pin.buildModelFromXML(urdf.xml)
    except (RuntimeError, ValueError) as exc:
        detail = one_line(" ".join([*printed, str(exc)]))
        raise ScenarioError(f"{key}: Pinocchio cannot load {urdf.path}: {detail}") from None
    return model
