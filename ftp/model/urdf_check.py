"""URDF text checked before Pinocchio and coal see it: a bounded pre-scan of the XML.

urdfdom, Pinocchio and coal trust the file they are given: a chain of a few
thousand links overflows the stack of Pinocchio's recursive parser (a
segfault), a hundred thousand sibling links keep its parser busy for hours
(it is quadratic: 20,000 take 17 s), an arm of a thousand joints fills the
memory before ftp can refuse it, ``radius="nan"`` becomes a collision sphere
that touches nothing (a certificate for a plan inside an obstacle), and an
axis of norm 0, 1e300 or 1e-300 ends in numpy's ``LinAlgError``.

:func:`check_urdf_text` reads the text with :mod:`xml.etree.ElementTree`
(expat, no DTD: a ``DOCTYPE`` or ``ENTITY`` declaration is refused) as a
stream, so that counts and nesting are refused as soon as they pass their
limit, in time and memory linear in the text (at most
:data:`MAX_URDF_CHARS`). It then checks what urdfdom will read:

* at most :data:`MAX_LINKS` links, :data:`MAX_JOINTS` joints of which at
  most :data:`MAX_MOVABLE_JOINTS` are not ``fixed``, :data:`MAX_GEOMETRIES`
  collision and visual elements, XML nesting :data:`MAX_XML_DEPTH` and
  :data:`MAX_XML_ELEMENTS` elements;
* one tree: unique link and joint names, every joint's parent and child a
  link, every link but one root the child of exactly one joint, no cycle,
  at most :data:`MAX_TREE_DEPTH` joints from the root to any link (walked
  iteratively, never by recursion);
* every number of the kinematic and geometric elements (origin ``xyz`` and
  ``rpy``, ``axis``, ``limit``, ``dynamics``, ``safety_controller``,
  ``calibration``, ``mimic``, ``inertial`` mass and inertia, geometry sizes,
  mesh ``scale``, material ``rgba``) a plain decimal number (no ``nan``,
  ``inf``, hexadecimal or underscores), finite, of magnitude at most
  :data:`MAX_LENGTH` for positions and :data:`MAX_MAGNITUDE` otherwise;
* geometry sizes (sphere radius, box size, cylinder and capsule radius and
  length) between :data:`MIN_SIZE` and :data:`MAX_LENGTH`, mesh scale
  components of magnitude between :data:`MIN_MESH_SCALE` and
  :data:`MAX_MESH_SCALE`;
* axes of norm between :data:`MIN_AXIS_NORM` and :data:`MAX_AXIS_NORM`
  (Pinocchio normalises them);
* ``lower <= upper`` for revolute and prismatic joints.

Each refusal is a one-line :class:`~ftp.exceptions.RobotError` naming the
file, the element and, for a count, the limit. What passes is a model on
which Pinocchio and coal compute finite placements and distances.
"""

from __future__ import annotations

import math
import re
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import cast
from xml.etree import ElementTree

from ..exceptions import RobotError

__all__ = [
    "MAX_AXIS_NORM",
    "MAX_GEOMETRIES",
    "MAX_JOINTS",
    "MAX_LENGTH",
    "MAX_LINKS",
    "MAX_MAGNITUDE",
    "MAX_MESH_SCALE",
    "MAX_MOVABLE_JOINTS",
    "MAX_TREE_DEPTH",
    "MAX_URDF_CHARS",
    "MAX_XML_DEPTH",
    "MAX_XML_ELEMENTS",
    "MIN_AXIS_NORM",
    "MIN_MESH_SCALE",
    "MIN_SIZE",
    "UrdfSummary",
    "check_urdf_text",
]

#: Characters of URDF text (what a xacro file may expand to).
MAX_URDF_CHARS = 20 << 20
#: XML elements in all (robot files of real arms have a few thousand).
MAX_XML_ELEMENTS = 100_000
#: XML nesting (a URDF nests 5 deep: robot, link, collision, geometry, mesh).
MAX_XML_DEPTH = 64
#: Links (a humanoid has about 100; Pinocchio's parser is quadratic in them).
MAX_LINKS = 512
#: Joints (fixed ones included).
MAX_JOINTS = 512
#: Joints that are not ``fixed`` (an arm has fewer than 20; ftp plans r <= 2).
MAX_MOVABLE_JOINTS = 32
#: Joints on the way from the root to any link (Pinocchio parses the tree by
#: recursion: a chain of 5,000 links overflows its stack).
MAX_TREE_DEPTH = 128
#: Collision and visual elements together.
MAX_GEOMETRIES = 1024
#: Largest position coordinate and geometry size [m].
MAX_LENGTH = 1e3
#: Smallest geometry size (sphere radius, box side, cylinder radius and length) [m]:
#: a nanometre, the shortest link segment :func:`ftp.model.dh.from_dh` draws.
MIN_SIZE = 1e-9
#: Largest magnitude of any other number (angles [rad], limits, masses, gains:
#: example-robot-data's files write limits of 1e16 for propellers); squares stay finite.
MAX_MAGNITUDE = 1e20
#: Smallest and largest norm of a joint axis (Pinocchio normalises it).
MIN_AXIS_NORM = 1e-6
MAX_AXIS_NORM = 1e6
#: Smallest and largest magnitude of a mesh scale component.
MIN_MESH_SCALE = 1e-6
MAX_MESH_SCALE = 1e6

#: Text fed to the XML parser at a time (limits are checked between chunks).
_CHUNK = 1 << 16
_DOCTYPE = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)
#: A plain decimal number: what every URDF parser reads the same way.
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_SIZES = ("radius", "length")
_JOINT_NUMBERS = {
    "limit": ("lower", "upper", "effort", "velocity"),
    "dynamics": ("damping", "friction"),
    "safety_controller": ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity"),
    "calibration": ("rising", "falling", "reference_position"),
    "mimic": ("multiplier", "offset"),
}
_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_LIMITED = ("revolute", "prismatic")
#: Joint types whose axis is used (a fixed or floating joint's is ignored, often "0 0 0").
_AXIS_USED = ("revolute", "continuous", "prismatic", "planar")


@dataclass(frozen=True)
class UrdfSummary:
    """What the pre-scan counted in a URDF that passed it.

    Attributes:
        links: Number of links.
        joints: Number of joints.
        movable_joints: Joints that are not ``fixed``.
        tree_depth: Most joints on the way from the root to a link.
        geometries: Collision and visual elements.
    """

    links: int
    joints: int
    movable_joints: int
    tree_depth: int
    geometries: int


def _local(name: str) -> str:
    """An XML tag or attribute name without its ``{namespace}`` (urdfdom ignores them)."""
    return name.rpartition("}")[2] if name[:1] == "{" else name


def _quoted(text: str, limit: int = 40) -> str:
    """``text`` quoted for a message: escaped, at most ``limit`` characters of it."""
    return repr(text[:limit] + ("..." if len(text) > limit else ""))


class _Refusal:
    """Raises the pre-scan's errors, each naming the file."""

    def __init__(self, where: str) -> None:
        self.where = where

    def __call__(self, reason: str) -> RobotError:
        return RobotError(f"URDF {self.where}: {reason}")


def _children(element: ElementTree.Element, tag: str) -> list[ElementTree.Element]:
    return [child for child in element if _local(child.tag) == tag]


def _attributes(element: ElementTree.Element, name: str) -> list[str]:
    """Every value of attribute ``name`` (with or without a namespace)."""
    return [value for key, value in element.attrib.items() if _local(key) == name]


def _plain_numbers(text: str) -> list[float] | None:
    """The numbers of ``text`` (split on whitespace), or ``None`` if one is not plain and finite."""
    values = []
    for token in text.split():
        if _NUMBER.fullmatch(token) is None:
            return None
        value = float(token)
        if not math.isfinite(value):
            return None
        values.append(value)
    return values


@dataclass(frozen=True)
class _Rule:
    """What the numbers of one attribute must be.

    Attributes:
        count: How many numbers (1 for a scalar, 3 for a vector).
        low: Smallest magnitude allowed (0: zero allowed).
        high: Largest magnitude allowed.
        positive: Whether every number must be positive.
        text: The requirement, for the message.
    """

    count: int
    low: float
    high: float
    positive: bool
    text: str


_NUMBER_RULE = _Rule(1, 0.0, MAX_MAGNITUDE, False, f"a finite number within +-{MAX_MAGNITUDE:g}")
_VECTOR_RULE = _Rule(3, 0.0, MAX_MAGNITUDE, False, f"3 finite numbers within +-{MAX_MAGNITUDE:g}")
_POSITION_RULE = _Rule(3, 0.0, MAX_LENGTH, False, f"3 finite numbers within +-{MAX_LENGTH:g} m")
_SIZE_RULE = _Rule(
    1, MIN_SIZE, MAX_LENGTH, True, f"a finite positive number from {MIN_SIZE:g} to {MAX_LENGTH:g} m"
)
_BOX_RULE = _Rule(
    3,
    MIN_SIZE,
    MAX_LENGTH,
    True,
    f"3 finite positive numbers from {MIN_SIZE:g} to {MAX_LENGTH:g} m",
)
_SCALE_RULE = _Rule(
    3,
    MIN_MESH_SCALE,
    MAX_MESH_SCALE,
    False,
    f"3 finite non-zero numbers of magnitude {MIN_MESH_SCALE:g} to {MAX_MESH_SCALE:g}",
)
_RGBA_RULE = _Rule(4, 0.0, MAX_MAGNITUDE, False, "4 finite numbers")


def _read(
    element: ElementTree.Element,
    name: str,
    rule: _Rule,
    what: str,
    refuse: _Refusal,
    required: bool = False,
) -> list[float] | None:
    """The numbers of attribute ``name`` checked against ``rule`` (``None`` when absent).

    Raises:
        RobotError: ``"<what> <name>: '<value>' is not <rule>"``, or missing when ``required``.
    """
    found = _attributes(element, name)
    if not found and required:
        raise refuse(f"{what} {name}: missing (must be {rule.text})")
    for text in found:  # a namespaced twin too: checked, though urdfdom reads the plain one
        values = _plain_numbers(text)
        if values is None or len(values) != rule.count or not all(_fits(v, rule) for v in values):
            raise refuse(f"{what} {name}: {_quoted(text)} is not {rule.text}")
    plain = element.get(name)
    return None if plain is None else _plain_numbers(plain)


def _fits(value: float, rule: _Rule) -> bool:
    """Whether one number is within ``rule``'s magnitudes (and positive if it must be)."""
    return rule.low <= abs(value) <= rule.high and (value > 0 or not rule.positive)


def _check_origin(element: ElementTree.Element, what: str, refuse: _Refusal) -> None:
    for origin in _children(element, "origin"):
        _read(origin, "xyz", _POSITION_RULE, f"{what} origin", refuse)
        _read(origin, "rpy", _VECTOR_RULE, f"{what} origin", refuse)


def _check_material(element: ElementTree.Element, what: str, refuse: _Refusal) -> None:
    for material in _children(element, "material"):
        for color in _children(material, "color"):
            _read(color, "rgba", _RGBA_RULE, f"{what} material color", refuse)


def _check_geometry(element: ElementTree.Element, what: str, refuse: _Refusal) -> None:
    """The shapes of one ``<collision>`` or ``<visual>`` element."""
    for geometry in _children(element, "geometry"):
        for shape in geometry:
            kind = _local(shape.tag)
            where = f"{what} {kind}"
            if kind == "sphere":
                _read(shape, "radius", _SIZE_RULE, where, refuse, required=True)
            elif kind == "box":
                _read(shape, "size", _BOX_RULE, where, refuse, required=True)
            elif kind in ("cylinder", "capsule"):
                for name in _SIZES:
                    _read(shape, name, _SIZE_RULE, where, refuse, required=True)
            elif kind == "mesh":
                _read(shape, "scale", _SCALE_RULE, where, refuse)


def _element_names(elements: Sequence[ElementTree.Element], kind: str) -> list[str]:
    """Names for messages: ``kind 'name'``, or ``kind #i`` for unnamed ones among several."""
    names = []
    for index, element in enumerate(elements, start=1):
        name = element.get("name")
        if name is not None:
            names.append(f"{kind} {_quoted(name)}")
        else:
            names.append(f"{kind} #{index}" if len(elements) > 1 else kind)
    return names


def _check_link(link: ElementTree.Element, what: str, refuse: _Refusal) -> None:
    """Every number of one link: its inertial, collision and visual elements."""
    for inertial in _children(link, "inertial"):
        _check_origin(inertial, f"{what} inertial", refuse)
        for mass in _children(inertial, "mass"):
            _read(mass, "value", _NUMBER_RULE, f"{what} inertial mass", refuse)
        for inertia in _children(inertial, "inertia"):
            for name in _INERTIA:
                _read(inertia, name, _NUMBER_RULE, f"{what} inertial inertia", refuse)
    for kind in ("collision", "visual"):
        elements = _children(link, kind)
        for element, name in zip(elements, _element_names(elements, kind)):
            _check_origin(element, f"{what} {name}", refuse)
            _check_geometry(element, f"{what} {name}", refuse)
            _check_material(element, f"{what} {name}", refuse)


@dataclass(frozen=True)
class _Joint:
    """One joint of the tree: its name (for messages), parent and child link."""

    what: str
    parent: str
    child: str


def _link_of(joint: ElementTree.Element, role: str, what: str, refuse: _Refusal) -> str:
    """The ``link`` attribute of the joint's ``<parent>`` or ``<child>`` element."""
    found = _children(joint, role)
    name = found[0].get("link") if found else None
    if name is None:
        raise refuse(f'{what}: no {role} link (<{role} link="..."/>)')
    return name


def _check_joint(joint: ElementTree.Element, what: str, refuse: _Refusal) -> _Joint:
    """Every number of one joint, its axis and limits; its parent and child link."""
    _check_origin(joint, what, refuse)
    kind = joint.get("type", "")
    for axis in _children(joint, "axis"):
        values = _read(axis, "xyz", _VECTOR_RULE, f"{what} axis", refuse)
        if values is not None and kind in _AXIS_USED:
            norm = math.sqrt(sum(v * v for v in values))  # no overflow: |v| <= MAX_MAGNITUDE
            if not MIN_AXIS_NORM <= norm <= MAX_AXIS_NORM:
                raise refuse(
                    f"{what} axis xyz: {_quoted(axis.get('xyz', ''))} has norm {norm:g}, not "
                    f"from {MIN_AXIS_NORM:g} to {MAX_AXIS_NORM:g} (MIN_AXIS_NORM, MAX_AXIS_NORM)"
                )
    for tag, names in _JOINT_NUMBERS.items():
        for element in _children(joint, tag):
            for name in names:
                _read(element, name, _NUMBER_RULE, f"{what} {tag}", refuse)
    limits = _children(joint, "limit")
    if kind in _LIMITED and limits:  # urdfdom reads the first <limit>
        lower = (_read(limits[0], "lower", _NUMBER_RULE, f"{what} limit", refuse) or [0.0])[0]
        upper = (_read(limits[0], "upper", _NUMBER_RULE, f"{what} limit", refuse) or [0.0])[0]
        if lower > upper:
            raise refuse(
                f"{what} limit: lower {lower:g} > upper {upper:g} "
                f"(a {kind} joint needs lower <= upper)"
            )
    return _Joint(
        what, _link_of(joint, "parent", what, refuse), _link_of(joint, "child", what, refuse)
    )


class _Counts:
    """Counts kept while the XML streams in; each refused as soon as it passes its limit."""

    def __init__(self, refuse: _Refusal) -> None:
        self.refuse = refuse
        self.elements = self.links = self.joints = self.movable = 0
        self.counted = 0  # children of the root counted so far

    def over(self, count: int, limit: int, what: str, name: str) -> None:
        """Refuse ``count`` if it is more than ``limit`` (``name``, for the message)."""
        if count > limit:
            raise self.refuse(f"more than {limit} {what} ({name}; a robot arm has far fewer)")

    def add_elements(self, count: int) -> None:
        """Count elements opened."""
        self.elements += count
        self.over(self.elements, MAX_XML_ELEMENTS, "XML elements", "MAX_XML_ELEMENTS")

    def add_children(self, root: ElementTree.Element) -> None:
        """Count the links and joints among the root's children opened since the last call."""
        for child in root[self.counted :]:  # the last one may be open: its attributes are read
            tag = _local(child.tag)
            if tag == "link":
                self.links += 1
                self.over(self.links, MAX_LINKS, "links", "MAX_LINKS")
            elif tag == "joint":
                self.joints += 1
                self.over(self.joints, MAX_JOINTS, "joints", "MAX_JOINTS")
                if child.get("type") != "fixed":
                    self.movable += 1
                    self.over(
                        self.movable, MAX_MOVABLE_JOINTS, "movable joints", "MAX_MOVABLE_JOINTS"
                    )
        self.counted = len(root)


def _parse(urdf_text: str, refuse: _Refusal) -> tuple[ElementTree.Element, _Counts]:
    """The XML tree of the text, fed in chunks with the counts checked between them.

    Memory stays bounded: at most :data:`MAX_XML_ELEMENTS` elements are
    built, and links and joints are refused within a chunk of passing their
    limits.
    """
    counts = _Counts(refuse)
    parser: ElementTree.XMLPullParser[ElementTree.Element] = ElementTree.XMLPullParser(
        events=("start",)
    )
    root: ElementTree.Element | None = None
    try:
        for start in range(0, len(urdf_text), _CHUNK):
            parser.feed(urdf_text[start : start + _CHUNK])
            events = list(parser.read_events())
            if root is None and events:
                root = cast(tuple[str, ElementTree.Element], events[0])[1]
            counts.add_elements(len(events))
            if root is not None:
                counts.add_children(root)
        parser.close()
    except ElementTree.ParseError as exc:
        raise RobotError(f"cannot parse URDF {refuse.where}: {exc}") from None
    if root is None:  # pragma: no cover - expat refuses a document without an element
        raise RobotError(f"cannot parse URDF {refuse.where}: no element")
    return root, counts


def _check_nesting(root: ElementTree.Element, refuse: _Refusal) -> None:
    """Refuse XML nested deeper than :data:`MAX_XML_DEPTH` (walked level by level, no recursion)."""
    level = [root]
    for _ in range(MAX_XML_DEPTH):
        level = [child for element in level for child in element]
        if not level:
            return
    raise refuse(f"more than {MAX_XML_DEPTH} levels of XML nesting (MAX_XML_DEPTH; a URDF has 5)")


def _tree_depth(links: Iterable[str], joints: Sequence[_Joint], refuse: _Refusal) -> int:
    """The most joints from the root to a link, walked breadth first (no recursion).

    Raises:
        RobotError: If a joint names a link that does not exist, a link has
            two parents, there is not exactly one root, a link is not
            reachable from it (a cycle), or the tree is deeper than
            :data:`MAX_TREE_DEPTH`.
    """
    names = list(links)
    known = set(names)
    parent_of: dict[str, str] = {}
    children: dict[str, list[str]] = {}
    for joint in joints:
        for role, link in (("parent", joint.parent), ("child", joint.child)):
            if link not in known:
                raise refuse(
                    f"{joint.what}: {role} link {_quoted(link)} is not a link of the robot"
                )
        if joint.child in parent_of:
            raise refuse(
                f"{joint.what}: link {_quoted(joint.child)} is already the child of "
                f"{parent_of[joint.child]} (a link has one parent joint)"
            )
        parent_of[joint.child] = joint.what
        children.setdefault(joint.parent, []).append(joint.child)
    roots = [name for name in names if name not in parent_of]
    if len(roots) != 1:
        listed = ", ".join(_quoted(r) for r in roots[:5]) + (", ..." if len(roots) > 5 else "")
        raise refuse(
            f"{len(roots)} root links ({listed or 'every link has a parent joint: a cycle'}); "
            "a robot's links form one tree"
        )
    depth = {roots[0]: 0}
    queue = deque(roots)
    while queue:
        link = queue.popleft()
        for child in children.get(link, ()):
            if child in depth:
                raise refuse(f"link {_quoted(child)} is reached twice (the joints form a cycle)")
            depth[child] = depth[link] + 1
            if depth[child] > MAX_TREE_DEPTH:
                raise refuse(
                    f"link {_quoted(child)} is more than {MAX_TREE_DEPTH} joints from the root "
                    f"(MAX_TREE_DEPTH; a robot arm has far fewer)"
                )
            queue.append(child)
    for name in names:
        if name not in depth:
            raise refuse(
                f"link {_quoted(name)} is not connected to the root link {_quoted(roots[0])} "
                "(its joints form a cycle)"
            )
    return max(depth.values())


def _unique(elements: Sequence[ElementTree.Element], kind: str, refuse: _Refusal) -> list[str]:
    """The ``name`` attributes of links or joints, each present and unique."""
    names: list[str] = []
    seen: set[str] = set()
    for element in elements:
        name = element.get("name")
        if name is None:
            raise refuse(f'a {kind} without a name (<{kind} name="...">)')
        if name in seen:
            raise refuse(f"two {kind}s named {_quoted(name)}")
        seen.add(name)
        names.append(name)
    return names


def check_urdf_text(urdf_text: str, where: str = "<urdf text>") -> UrdfSummary:
    """Check URDF text against the limits of this module before any parser of Pinocchio reads it.

    Args:
        urdf_text: The URDF XML.
        where: The robot file (or ``"<urdf text>"``), for messages.

    Returns:
        What was counted, for a URDF that passed.

    Raises:
        RobotError: One line naming ``where``, the element and the rule (or
            limit) it breaks.
    """
    refuse = _Refusal(where)
    if len(urdf_text) > MAX_URDF_CHARS:
        raise refuse(
            f"{len(urdf_text)} characters, more than the {MAX_URDF_CHARS} allowed (MAX_URDF_CHARS)"
        )
    if _DOCTYPE.search(urdf_text):
        raise refuse(
            "a DOCTYPE or ENTITY declaration (entities are not expanded; robot files need none)"
        )
    root, counts = _parse(urdf_text, refuse)
    _check_nesting(root, refuse)
    if _local(root.tag) != "robot":
        raise refuse(f"the root element is {_quoted(_local(root.tag))}, not 'robot'")
    top: dict[str, list[ElementTree.Element]] = {"link": [], "joint": [], "material": []}
    for child in root:
        kind = _local(child.tag)
        if kind in top:
            top[kind].append(child)
    for material in top["material"]:
        for color in _children(material, "color"):
            _read(
                color,
                "rgba",
                _RGBA_RULE,
                f"material {_quoted(material.get('name', ''))} color",
                refuse,
            )
    link_elements = top["link"]
    geometries = sum(
        len(_children(link, k)) for link in link_elements for k in ("collision", "visual")
    )
    counts.over(geometries, MAX_GEOMETRIES, "collision and visual elements", "MAX_GEOMETRIES")
    link_names = _unique(link_elements, "link", refuse)
    for link, name in zip(link_elements, link_names):
        _check_link(link, f"link {_quoted(name)}", refuse)
    joint_elements = top["joint"]
    joint_names = _unique(joint_elements, "joint", refuse)
    joints = [
        _check_joint(joint, f"joint {_quoted(name)}", refuse)
        for joint, name in zip(joint_elements, joint_names)
    ]
    depth = _tree_depth(link_names, joints, refuse)
    return UrdfSummary(counts.links, counts.joints, counts.movable, depth, geometries)
